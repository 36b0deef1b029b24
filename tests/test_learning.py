"""The learning pipeline on small real problems: policies in TorchRL rollouts and
collectors, imitation losses, memmap buffers, recipes, training with resume, eval."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.env import PickPlace2DEnv
from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
from tamprl.recipes import RecipeError, Recipe, load_recipe
from tamprl.train import Trainer, build_policy, evaluate, load_policy



def test_relative_motion_inputs_ignore_where_the_robot_is(tmp_path):
    """policy.motion_inputs: relative: π_lo reads the attention, the heading and the
    gripper flag, so moving the whole scene (robot, objects, targets) leaves its control
    unchanged, and LIDAR is no input; the default reads both. A resumed run must keep
    the setting."""
    r = Recipe(objects=2)
    r.policy.motion_inputs, r.policy.obstacles = "relative", 2
    policy = build_policy(r)
    assert keys.LIDAR not in policy.motion_policy.in_keys
    env = PickPlace2DEnv(2, seed=0)
    td = env.reset()
    shifted = td.clone()
    obs = shifted[keys.OBSERVATION].clone()
    shift = torch.tensor([1.5, -0.7])
    obs[:2] += shift
    obs[5:9] += shift.repeat(2)
    goal = shifted[keys.GOAL].clone().unflatten(-1, (2, geo.N_TARGETS + 2))
    goal[..., geo.N_TARGETS:] += shift
    shifted[keys.OBSERVATION], shifted[keys.GOAL] = obs, goal.flatten(-2)
    shifted[keys.LIDAR] = torch.rand_like(shifted[keys.LIDAR])
    targ0 = int(td[keys.GOAL].unflatten(-1, (2, geo.N_TARGETS + 2))[0, : geo.N_TARGETS].argmax())
    for task, params in ((0, [0, -1]), (1, [0, targ0])):  # grasp can0; carry it to its target
        for t in (td, shifted):
            t[keys.TASK], t[keys.TASK_PARAMS] = torch.tensor(task), torch.tensor(params)
        with torch.no_grad():
            a = policy.motion_policy(policy.attention(td.clone()))[keys.ACTION]
            b = policy.motion_policy(policy.attention(shifted.clone()))[keys.ACTION]
        assert torch.allclose(a, b, atol=1e-5)
    _, batch = _labelled_batch()
    out = MotionImitationLoss(policy.motion_policy, attention=policy.attention)(batch)
    out["loss_motion"].backward()
    assert policy.motion_policy.nets[0][0].weight.grad.abs().sum() > 0
    r.policy.motion_inputs = "all"
    default = build_policy(r)
    assert keys.LIDAR in default.motion_policy.in_keys
    with torch.no_grad():  # the default reads the absolute positions and LIDAR: it moves
        a = default.motion_policy(default.attention(td.clone()))[keys.ACTION]
        b = default.motion_policy(default.attention(shifted.clone()))[keys.ACTION]
    assert not torch.allclose(a, b, atol=1e-3)
    from tamprl.train import read_checkpoint

    r.policy.motion_inputs = "relative"
    run = tmp_path / "run"
    run.mkdir()
    torch.save({"recipe": r.to_dict(), "policy": {}}, run / "checkpoint.pt")
    with pytest.raises(ValueError, match="trained with policy.motion_inputs 'relative', the recipe says 'all'; "
                                         "resume with policy.motion_inputs=relative"):
        read_checkpoint(Recipe(objects=2), run)
    old = Recipe(objects=2).to_dict()
    old["policy"] = {k: v for k, v in old["policy"].items() if k not in ("motion_inputs", "target_prior")}
    torch.save({"recipe": old, "policy": {}}, run / "checkpoint.pt")
    assert read_checkpoint(Recipe(objects=2), run) is not None  # saved before the keys: the defaults
    with pytest.raises(RecipeError, match="policy.motion_inputs must be one of all, relative, got 'none'"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["policy.motion_inputs=none"])
    with pytest.raises(RecipeError, match="only policy.kind 'hierarchical' has"):
        load_recipe("recipes/pickplace2d/1obj-flat.yaml", ["policy.target_prior=true"])


def test_target_prior_picks_the_held_objects_goal_target():
    """policy.target_prior: an untrained π_hi already names the held object's goal
    target in a transfer's target slot, and at act time it does so even when the trunk
    outbids the bias; an object the goal leaves out gets no bias."""
    r = Recipe(objects=2)
    r.policy.target_prior = True
    policy = build_policy(r)
    g = torch.zeros(2, geo.N_TARGETS + 2)
    g[0, 5], g[1, 2] = 1.0, 1.0  # can0 -> targ5, can1 -> targ2
    g[:, geo.N_TARGETS:] = torch.tensor([[3.0, 1.0], [-2.0, 1.0]])
    obs = torch.zeros(11)
    obs[2], obs[4] = 1.0, 1.0  # heading +x, gripper closed
    transfer = features.SCHEMA_INDEX["transfer"]
    for held, want in ((0, 5), (1, 2)):
        o = obs.clone()
        o[9 + held] = 1.0
        td = TensorDict({keys.OBSERVATION: o[None], keys.GOAL: g.flatten()[None]}, [1])
        heads = policy.task_policy.heads(policy.task_policy.logits(td), torch.tensor([transfer]))
        assert int(heads[2].argmax(-1)) == want
        # a trunk that outbids the bias (as at targets moved outside training): the act-time rule still decides
        last = policy.task_policy.trunk[-1]
        with torch.no_grad():
            push = torch.zeros_like(last.bias)
            push[3 + transfer * (2 + geo.N_TARGETS) + 2] = 100.0  # transfer's target slot: targ0
            push[transfer] = 100.0  # and the type head: transfer
            last.bias.add_(push)
            assert int(policy.task_policy.heads(policy.task_policy.logits(td), torch.tensor([transfer]))[2].argmax(-1)) == 0
            task, params = policy.task_policy.choose(td, policy.task_policy.logits(td))
            assert int(task[0]) == transfer and int(params[0, 1]) == want
            last.bias.sub_(push)
    prior = features.target_prior(obs[None], torch.zeros(1, 2 * (geo.N_TARGETS + 2)), 2)
    assert prior.abs().sum() == 0  # nothing held the goal names: no bias
    assert prior.shape[-1] == 3 * (1 + 2 + geo.N_TARGETS)


def test_held_proximity_reads_the_held_objects_distance_at_the_postcondition_scale(tmp_path):
    """policy.held_proximity: one more π_hi input, the held object's distance to its goal
    target over the transfer tolerance (1 at the postcondition's edge), saturating at
    PROXIMITY_CAP; nothing held, or a held object the goal leaves out, reads the cap.
    A checkpoint trained without it does not resume with it."""
    from tamprl.domains.pickplace2d.execute import TRANSFER_DONE_TOL
    from tamprl.train import read_checkpoint

    assert features.PROXIMITY_TOL == TRANSFER_DONE_TOL  # a copy, kept to the monitor's postcondition
    g = torch.zeros(2, geo.N_TARGETS + 2)
    g[0, 5] = 1.0  # can0 -> targ5 at (3, 1); can1 is not in the goal
    g[:, geo.N_TARGETS:] = torch.tensor([[3.0, 1.0], [-2.0, 1.0]])
    obs = torch.zeros(11)
    obs[2], obs[4] = 1.0, 1.0
    obs[5:9] = torch.tensor([3.05, 1.0, -2.0, 1.0])  # can0 0.05 from its target; can1 on its (unnamed) one
    cases = {0: 0.5, 1: features.PROXIMITY_CAP, None: features.PROXIMITY_CAP}
    for held, want in cases.items():
        o = obs.clone()
        if held is not None:
            o[9 + held] = 1.0
        got = features.held_proximity(o, g.flatten(), 2)
        assert got.shape == (1,) and abs(float(got) - want) < 1e-3, (held, float(got))
    far = obs.clone()
    far[5], far[9] = -5.0, 1.0  # held, 8 away: saturated
    assert abs(float(features.held_proximity(far, g.flatten(), 2)) - features.PROXIMITY_CAP) < 1e-6
    r = Recipe(objects=2)
    r.policy.held_proximity = True
    policy = build_policy(r)
    assert policy.task_policy.trunk[0].in_features == build_policy(Recipe(objects=2)).task_policy.trunk[0].in_features + 1
    run = tmp_path / "run"
    run.mkdir()
    torch.save({"recipe": Recipe(objects=2).to_dict(), "policy": {}}, run / "checkpoint.pt")
    with pytest.raises(ValueError, match="trained with policy.held_proximity False, the recipe says True"):
        read_checkpoint(r, run)

def test_goal_proximity_reads_which_goal_objects_are_done(tmp_path):
    """policy.goal_proximity: n more π_hi inputs, each object's distance to its goal
    target over the transfer tolerance, saturating at PROXIMITY_CAP, 0 for an object the
    goal leaves out; the same with the targets moved (it reads the goal's positions). A
    checkpoint trained without it does not resume with it."""
    from tamprl.train import read_checkpoint

    g = torch.zeros(3, geo.N_TARGETS + 2)
    g[0, 5], g[1, 2] = 1.0, 1.0  # can0 -> targ5, can1 -> targ2; can2 is not in the goal
    g[:, geo.N_TARGETS:] = torch.tensor([[3.0, 1.0], [-2.0, 1.0], [0.0, 0.0]])
    obs = torch.zeros(5 + 3 * 3)
    obs[2] = 1.0
    obs[5:11] = torch.tensor([3.0, 1.05, 6.0, 5.0, 4.0, 4.0])  # can0 0.05 off; can1 5 off; can2 anywhere
    got = features.goal_proximity(obs, g.flatten(), 3)
    assert got.shape == (3,) and torch.allclose(got, torch.tensor([0.5, features.PROXIMITY_CAP, 0.0]), atol=1e-3)
    moved = g.clone()
    moved[:, geo.N_TARGETS:] += torch.tensor([4.0, -3.0])  # targets and objects moved alike: the same reading
    shifted = obs.clone()
    shifted[5:11] += torch.tensor([4.0, -3.0]).repeat(3)
    assert torch.allclose(features.goal_proximity(shifted, moved.flatten(), 3), got, atol=1e-3)
    r = Recipe(objects=3)
    r.policy.goal_proximity = True
    base = build_policy(Recipe(objects=3)).task_policy.trunk[0].in_features
    assert build_policy(r).task_policy.trunk[0].in_features == base + 3
    r.policy.held_proximity = True
    assert build_policy(r).task_policy.trunk[0].in_features == base + 4
    run = tmp_path / "run"
    run.mkdir()
    held_only = Recipe(objects=3)
    held_only.policy.held_proximity = True
    torch.save({"recipe": held_only.to_dict(), "policy": {}}, run / "checkpoint.pt")
    with pytest.raises(ValueError, match="trained with policy.goal_proximity False, the recipe says True"):
        read_checkpoint(r, run)


def test_relative_task_inputs_read_no_position(tmp_path):
    """policy.task_inputs: relative: π_hi's logits do not change when the robot, the
    objects and the targets all move by one offset (what moving the targets to the edges
    does to a state seen in training, up to the walls), and do change with the robot
    alone; the input width is that of relative_progress; the key is checked on resume."""
    from tensordict import TensorDict

    from tamprl.domains.pickplace2d.env import encode_goal, obs_dim
    from tamprl.train import read_checkpoint

    n = 3
    for scale in ("uniform", "per-entry"):
        r = Recipe(objects=n)
        r.policy.task_inputs, r.policy.input_scale, r.policy.goal_proximity = "relative", scale, True
        torch.manual_seed(0)
        task = build_policy(r).eval().task_policy
        base = Recipe(objects=n)
        base.policy.input_scale, base.policy.goal_proximity = scale, True
        assert task.trunk[0].in_features == build_policy(base).task_policy.trunk[0].in_features + 3 * n
        obs = torch.zeros(obs_dim(n))
        obs[:4] = torch.tensor([1.0, -2.0, 0.6, 0.8])
        obs[5:5 + 2 * n] = torch.tensor([3.0, 1.0, -4.0, 2.0, 0.5, -3.0])
        goal = torch.from_numpy(encode_goal({"can0": "targ1", "can2": "targ4"}, n))
        shift = torch.tensor([4.0, -1.5])

        def logits(o, g):
            return task.logits(TensorDict({keys.OBSERVATION: o, keys.GOAL: g}, batch_size=[]))

        moved_obs, moved_goal = obs.clone(), goal.clone().reshape(n, geo.N_TARGETS + 2)
        moved_obs[:2] += shift
        moved_obs[5:5 + 2 * n] += shift.repeat(n)
        named = moved_goal[:, : geo.N_TARGETS].sum(-1) > 0.5
        moved_goal[named, geo.N_TARGETS:] += shift
        with torch.no_grad():
            want = logits(obs, goal)
            assert torch.allclose(logits(moved_obs, moved_goal.flatten()), want, atol=1e-5), scale
            robot_only = obs.clone()
            robot_only[:2] += shift
            assert not torch.allclose(logits(robot_only, goal), want, atol=1e-3), scale
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: 2\npolicy:\n  task_inputs: polar\n")
    with pytest.raises(RecipeError, match="policy.task_inputs must be one of all, relative, got 'polar'"):
        load_recipe(bad)
    run = tmp_path / "run"
    run.mkdir()
    torch.save({"recipe": Recipe(objects=n).to_dict(), "policy": {}}, run / "checkpoint.pt")
    r = Recipe(objects=n)
    r.policy.task_inputs = "relative"
    with pytest.raises(ValueError, match="trained with policy.task_inputs 'all', the recipe says 'relative'"):
        read_checkpoint(r, run)


def tiny_recipe(**over) -> Recipe:
    r = Recipe(objects=1)
    r.collect.episodes_per_round = 2
    r.train.rounds = 1
    r.train.steps_per_round = 20
    r.train.batch_size = 32
    r.eval.episodes = 2
    r.buffers.capacity = 5000
    for k, v in over.items():
        setattr(r.train, k, v)
    return r


@pytest.mark.parametrize("kind", ["hierarchical", "flat"])
def test_policies_run_in_rollout_and_collector(kind):
    r = Recipe(objects=2)
    r.policy.kind = kind
    policy = build_policy(r)
    env = PickPlace2DEnv(2, seed=0)
    roll = env.rollout(5, policy)
    assert roll[keys.ACTION].shape == (5, 4) and roll[keys.ACTION].abs().max() <= 1
    if kind == "hierarchical":
        assert roll[keys.TASK].shape == (5,) and roll[keys.ATTENTION].shape == (5, features.ATTENTION_DIM)
        moveto = roll[keys.TASK] == 0
        assert (roll[keys.TASK_PARAMS][moveto][:, 1] == -1).all()  # unused slot masked
    collector = Collector(env, policy, frames_per_batch=8, total_frames=16)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and batches[0].numel() == 8


def _labelled_batch(n=64):
    r = Recipe(objects=2)
    policy = build_policy(r)
    td = TensorDict(
        {
            keys.OBSERVATION: torch.randn(n, 11),
            keys.GOAL: torch.randn(n, 20),
            keys.LIDAR: torch.rand(n, 39) * 10,
            keys.TASK: torch.randint(0, 3, (n,)),
            keys.TASK_PARAMS: torch.stack([torch.randint(0, 2, (n,)), torch.randint(0, 8, (n,))], -1),
            keys.ACTION: torch.rand(n, 4) * 2 - 1,
        },
        [n],
    )
    td[keys.ATTENTION] = features.attention(td[keys.OBSERVATION], td[keys.TASK], td[keys.TASK_PARAMS], 2)
    return policy, td


def _optimize(loss, opt, td, key, steps):
    for _ in range(steps):
        out = loss(td)
        opt.zero_grad()
        out[key].backward()
        opt.step()
    return out


def test_task_loss_learns_labels_and_pushes_negatives_down():
    policy, td = _labelled_batch()
    loss = TaskImitationLoss(policy.task_policy)
    opt = torch.optim.Adam(policy.task_policy.parameters(), lr=1e-2)
    first = float(loss(td)["loss_task"])
    out = _optimize(loss, opt, td, "loss_task", 150)
    assert float(out["loss_task"]) < 0.5 * first
    assert float(out["accuracy_task"]) > 0.8

    def likelihood():
        heads = policy.task_policy.heads(policy.task_policy.logits(td))
        return torch.softmax(heads[0], -1).gather(-1, td[keys.TASK][:, None]).mean()

    before = float(likelihood())
    td["negative"] = torch.ones(len(td), dtype=torch.bool)
    _optimize(loss, opt, td, "loss_task", 50)
    assert float(likelihood()) < 0.5 * before


def test_motion_loss_fits_controls():
    policy, td = _labelled_batch()
    loss = MotionImitationLoss(policy.motion_policy)
    opt = torch.optim.Adam(policy.motion_policy.parameters(), lr=3e-3)
    first = float(loss(td)["loss_motion"])
    out = _optimize(loss, opt, td, "loss_motion", 200)
    assert float(out["loss_motion"]) < 0.5 * first


def test_motion_loss_recomputes_attention_with_obstacle_slots():
    """Buffers keep the expert's 5-wide attention; a policy with policy.obstacles reads
    its own, wider one, recomputed by the loss from the same rows."""
    _, td = _labelled_batch()
    recipe = Recipe(objects=2)
    recipe.policy.obstacles = 2
    policy = build_policy(recipe)
    assert td[keys.ATTENTION].shape[-1] == features.ATTENTION_DIM
    loss = MotionImitationLoss(policy.motion_policy, attention=policy.attention)
    out = loss(td)
    assert td[keys.ATTENTION].shape[-1] == features.ATTENTION_DIM  # the batch is left as it was
    wide = policy.attention(td.clone())
    assert wide[keys.ATTENTION].shape[-1] == features.attention_dim(2)
    assert torch.allclose(out["loss_motion"], MotionImitationLoss(policy.motion_policy)(wide)["loss_motion"])
    out["loss_motion"].backward()
    assert policy.motion_policy.nets[0][0].weight.grad.abs().sum() > 0
    with pytest.raises(RecipeError, match="policy.obstacles must be an integer from 0 to 4"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["policy.obstacles=7"])
    with pytest.raises(RecipeError, match="only policy.kind 'hierarchical' has"):
        load_recipe("recipes/pickplace2d/1obj-flat.yaml", ["policy.obstacles=1"])


def test_buffer_round_trip_with_plain_torchrl(tmp_path):
    rb = B.make_buffer(100, 8)
    rb.extend(TensorDict({keys.OBSERVATION: torch.arange(30.0).reshape(10, 3)}, [10]))
    B.save_buffer(rb, tmp_path / "task")
    B.save_buffer(rb, tmp_path / "task")  # overwrite goes through the swap
    plain = TensorDictReplayBuffer(storage=LazyMemmapStorage(100))
    plain.loads(tmp_path / "task")
    assert len(plain) == 10 and torch.equal(plain[:10][keys.OBSERVATION], rb[:10][keys.OBSERVATION])
    assert not (tmp_path / "task.tmp").exists() and not (tmp_path / "task.old").exists()
    # killed between the two renames: the previous copy is still found
    (tmp_path / "task").rename(tmp_path / "task.old")
    assert len(B.load_buffer(tmp_path / "task", 100)) == 10


def test_every_shipped_recipe_loads_and_the_ablations_differ_where_they_say():
    """Each file under recipes/ is a valid recipe (a typo in one an experiment extends
    would only show at its launch), and a variant changes only what its comment says."""
    from dataclasses import asdict
    from pathlib import Path

    paths = sorted(Path("recipes").rglob("*.yaml"))
    assert len(paths) >= 20
    recipes = {str(p.relative_to("recipes")): load_recipe(p) for p in paths}  # raises RecipeError, naming the file, on a bad one
    parent = asdict(recipes["pickplace2d/5obj-task.yaml"])

    def changed(variant: dict, base: dict = parent) -> set:
        keys_ = {(section, k) for section in base if isinstance(base[section], dict)
                 for k in base[section] if base[section][k] != variant[section][k]}
        return keys_ | {(key, None) for key in base if not isinstance(base[key], dict) and base[key] != variant[key]}

    goon, polish = (asdict(recipes[f"pickplace2d/experiments/5obj-task-{x}.yaml"]) for x in ("goon", "polish"))
    assert changed(goon) == {("exploration", "push_ends_rollout")} and not goon["exploration"]["push_ends_rollout"]
    assert changed(polish) == {("train", "polish_min")} and polish["train"]["polish_min"] == 5
    # the tamp arm of the same: motion feedback on (motion_after only applies with it)
    tamp = asdict(recipes["pickplace2d/5obj.yaml"])
    assert changed(tamp) == {("feedback", "motion"), ("feedback", "motion_after")} and tamp["feedback"]["motion"]
    # the motion arm: the tamp arm with task feedback off
    motion = asdict(recipes["pickplace2d/5obj-motion.yaml"])
    assert changed(motion) == {("feedback", "motion"), ("feedback", "motion_after"), ("feedback", "task")}
    assert motion["feedback"]["motion"] and not motion["feedback"]["task"]
    # the no-feedback arm of the same: both off, the task arm with task feedback off (motion_after
    # is the motion recipe's, inert with motion feedback off)
    none = asdict(recipes["pickplace2d/5obj-nofeedback.yaml"])
    assert changed(none) == {("feedback", "task"), ("feedback", "motion_after")} and not none["feedback"]["motion"] and not none["feedback"]["task"]
    # the moved-targets recipe with the held object's proximity: that key alone
    centre = asdict(recipes["pickplace2d/2obj-centre-proximity.yaml"])
    assert changed(centre, asdict(recipes["pickplace2d/2obj-centre.yaml"])) == {("policy", "held_proximity")}
    assert centre["policy"]["held_proximity"]
    # and with every goal object's proximity too: that key alone on top
    both = asdict(recipes["pickplace2d/2obj-centre-goal-proximity.yaml"])
    assert changed(both, centre) == {("policy", "goal_proximity")} and both["policy"]["goal_proximity"]
    rel = asdict(recipes["pickplace2d/2obj-centre-relative.yaml"])
    assert changed(rel, both) == {("policy", "task_inputs")} and rel["policy"]["task_inputs"] == "relative"
    five = asdict(recipes["pickplace2d/experiments/5obj-tamp-goal-proximity.yaml"])
    assert changed(five, tamp) == {("policy", "goal_proximity")} and five["policy"]["goal_proximity"]
    # PPO at 5 objects: the 2-object PPO recipe on the 5-object env, with the longer budget
    ppo2, ppo5 = (asdict(recipes[f"pickplace2d/{n}obj-ppo.yaml"]) for n in (2, 5))
    assert changed(ppo5, ppo2) == {("objects", None), ("train", "time_budget_min"), ("eval", "episodes")}
    assert ppo5["train"]["time_budget_min"] >= 90 and ppo5["train"]["algorithm"] == "ppo"
    five_rel = asdict(recipes["pickplace2d/experiments/5obj-tamp-relative.yaml"])
    assert changed(five_rel, five) == {("policy", "task_inputs")} and five_rel["policy"]["task_inputs"] == "relative"


def test_recipe_errors_name_file_and_key(tmp_path):
    bad = tmp_path / "typo.yaml"
    bad.write_text("objects: 1\ntrain:\n  stpes_per_round: 3\n")
    with pytest.raises(RecipeError, match=r"typo.yaml: unknown key train.stpes_per_round"):
        load_recipe(bad)
    bad.write_text("objects: two\n")
    with pytest.raises(RecipeError, match=r"typo.yaml: objects must be int, got 'two'"):
        load_recipe(bad)
    bad.write_text("domain: kitchen\n")
    with pytest.raises(RecipeError, match="unknown domain 'kitchen'"):
        load_recipe(bad)
    with pytest.raises(RecipeError, match="recipe not found"):
        load_recipe(tmp_path / "nope.yaml")
    r = load_recipe("recipes/pickplace2d/smoke.yaml", ["train.rounds=7", "train.task_lr=0.01"])
    assert r.train.rounds == 7 and r.train.task_lr == 0.01
    with pytest.raises(RecipeError, match="policy.input_scale must be one of per-entry, uniform, got 'log'"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["policy.input_scale=log"])
    with pytest.raises(RecipeError, match="gaussian .PPO. policy scales its inputs uniformly"):
        load_recipe("recipes/pickplace2d/1obj-ppo.yaml", ["policy.input_scale=per-entry"])
    with pytest.raises(RecipeError, match="exploration.stall_steps must be >= 0 and exploration.stall_distance > 0, "
                                          "got 20 and 0.0"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["exploration.stall_steps=20", "exploration.stall_distance=0"])
    with pytest.raises(RecipeError, match=r"planner.clearance must be in \[0, 0.3\) .* got 0.35"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["planner.clearance=0.35"])
    from tamprl.domains.pickplace2d.predicates import SAFETY

    assert load_recipe("recipes/pickplace2d/smoke.yaml").domain_options() == {"clearance": SAFETY}  # the recipe default is the domain's


def test_per_entry_input_scale_keeps_flags_and_one_hots(tmp_path):
    """Positions enter x0.1, the held one-hot and target one-hots as they are; a
    checkpoint saved before the setting existed loads with the uniform x0.1 it was
    trained with, and a run folder refuses a recipe that scales differently."""
    n = 2
    per_entry = Recipe(objects=n)
    per_entry.policy.input_scale = "per-entry"
    policy = build_policy(per_entry)
    env = PickPlace2DEnv(n, seed=0)
    td = env.reset()
    obs, goal = td[keys.OBSERVATION], td[keys.GOAL]
    x = policy.task_policy.scale(obs, goal)
    held = slice(5 + 2 * n, 5 + 3 * n)
    assert torch.equal(x[held], obs[held]) and torch.allclose(x[:2], 0.1 * obs[:2])
    g = x[len(obs):].reshape(n, -1)
    assert torch.equal(g[:, :8], goal.reshape(n, -1)[:, :8]) and torch.allclose(g[:, 8:], 0.1 * goal.reshape(n, -1)[:, 8:])
    legacy = {k: v for k, v in Recipe(objects=n).to_dict().items()}
    legacy["policy"] = {k: v for k, v in legacy["policy"].items() if k != "input_scale"}
    ck = tmp_path / "old.pt"
    torch.save({"recipe": legacy, "policy": build_policy(Recipe(objects=n)).state_dict()}, ck)
    old_policy, old_recipe = load_policy(ck)
    assert old_recipe.policy.input_scale == "uniform"
    assert torch.allclose(old_policy.task_policy.scale(obs, goal), 0.1 * torch.cat([obs, goal]))
    run = tmp_path / "run"
    run.mkdir()
    torch.save({"recipe": legacy, "policy": {}}, run / "checkpoint.pt")
    from tamprl.train import read_checkpoint

    with pytest.raises(ValueError, match="resume with policy.input_scale=uniform"):
        read_checkpoint(per_entry, run)
    assert read_checkpoint(Recipe(objects=n), run) is not None  # the default is uniform


def test_train_resume_eval_inspect(tmp_path):
    run = tmp_path / "run"
    t = Trainer(tiny_recipe(), run, progress=False, verbose=False)
    hist = t.run()
    assert len(hist) == 1 and hist[0]["kept"] > 0 and hist[0]["motion_buffer"] == hist[0]["kept"]
    assert (run / "checkpoint.pt").exists() and (run / "success_vs_time.png").exists()
    plain = TensorDictReplayBuffer(storage=LazyMemmapStorage(5000))
    plain.loads(run / "buffers" / "motion")
    assert len(plain) == hist[0]["kept"]
    # the run's event log: the experts' plans and trajectories, evaluation rollouts, metrics
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", "export-mcap", str(run), str(tmp_path / "run.mcap")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    counts = dict(kv.split("=") for kv in out.stdout.split()[1:])
    assert int(counts["plans"]) == hist[0]["plans"] and int(counts["trajectories"]) >= 3 * hist[0]["plans"] - 3
    assert int(counts["rollouts"]) == 2 and int(counts["metrics"]) == 1
    # the shipped weights are the moving average, not the last iterate
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    name = "module.2.nets.0.0.weight"
    assert torch.equal(state["policy"][name], t.ema.module.state_dict()[name])
    assert not torch.equal(state["policy"][name], state["train_policy"][name])
    # resume: a second session continues at round 1 with the saved buffers
    r2 = tiny_recipe()
    r2.train.rounds = 2
    t2 = Trainer(r2, run, progress=False, verbose=False)
    assert t2.round == 1 and len(t2.motion_buffer) == len(plain)
    assert int(t2.ema.n_averaged) == int(t.ema.n_averaged) > 0
    t2.run()
    assert t2.round == 2 and len(t2.motion_buffer) > len(plain)
    policy, recipe = load_policy(run / "checkpoint.pt")
    res = evaluate(policy, recipe.objects, 2, seed=123)
    assert res.episodes == 2 and 0.0 <= res.success_rate <= 1.0
    out = subprocess.run(
        [sys.executable, "-m", "tamprl.cli", "eval", str(run / "checkpoint.pt"), "--episodes", "2", "--json"],
        capture_output=True, text=True, timeout=300,
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    for k in ("success_rate", "distance_reduced", "mean_length", "episodes"):
        assert k in summary
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", "export-policy", str(run / "checkpoint.pt"),
                          str(tmp_path / "small.pt")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    small = torch.load(tmp_path / "small.pt", weights_only=False)
    assert "motion_opt" not in small and set(small["policy"]) == set(policy.state_dict())
    assert load_policy(tmp_path / "small.pt")[1].objects == recipe.objects
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", "inspect", str(run / "buffers" / "task")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "rows per abstract action" in out.stdout and "plans:" in out.stdout


def test_eval_rejects_what_is_not_a_checkpoint(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_text("hello")
    for path in (junk, tmp_path / "missing.pt"):
        out = subprocess.run([sys.executable, "-m", "tamprl.cli", "eval", str(path)], capture_output=True, text=True)
        assert out.returncode == 2 and str(path.name) in out.stderr and "Traceback" not in out.stderr
    ck = "assets/checkpoints/pickplace2d/1obj.pt"
    for sizes, why in (("2", "--goal-sizes 2: sizes must lie in 1..1"), ("a,b", "not a list of integers: 'a,b'")):
        out = subprocess.run([sys.executable, "-m", "tamprl.cli", "eval", ck, "--goal-sizes", sizes],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 2 and why in out.stderr and ck in out.stderr and "Traceback" not in out.stderr


def test_polish_with_empty_buffers_ends_the_run_without_training(tmp_path, capsys):
    """A Ray run on a loaded machine can reach its polish before one batch has arrived:
    the polish then says so and ends the run (evaluation, checkpoint) with 0 steps."""
    t = Trainer(tiny_recipe(polish_min=0.05), tmp_path / "run", progress=False, verbose=False)
    assert len(t.motion_buffer) == 0
    row = t.polish({"plans": 0}, elapsed=0.0)
    assert row["polish_steps"] == 0 and t.polished and (tmp_path / "run" / "checkpoint.pt").exists()
    assert "polish skipped: the buffers hold 0 transitions" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="no data to train on"):
        t.fit(1)


def test_train_cli_overrides_and_bad_recipe(tmp_path):
    run = tmp_path / "run"
    args = ["train", "recipes/pickplace2d/smoke.yaml", "--out", str(run), "train.rounds=1", "collect.episodes_per_round=1",
            "train.steps_per_round=5", "eval.episodes=1", "train.polish_min=0.05", "--quiet"]
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1])["rounds"] == 2  # the round, then the polish
    assert (run / "logs").exists() and (run / "checkpoint.pt").exists() and (run / "policy-before-polish.pt").exists()
    polished = json.loads((run / "history.json").read_text())[-1]
    assert polished["polish_steps"] >= 100 and polished["round"] == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: 1\ntrian:\n  rounds: 2\n")
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", "train", str(bad), "--out", str(run)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "bad.yaml: unknown key trian" in out.stderr


@pytest.mark.parametrize("objects,name", [(1, "1obj-nofeedback"), (2, "2obj-nofeedback"), (2, "2obj-motion-early"),
                                          (2, "2obj-tamp-early"), (1, "1obj"), (2, "2obj")])
def test_shipped_checkpoint_evaluates_on_a_fresh_clone(objects, name):
    policy, recipe = load_policy(f"assets/checkpoints/pickplace2d/{name}.pt")
    assert recipe.objects == objects and recipe.policy.kind == "hierarchical"
    if name == "2obj":  # the final 2-object policy: obstacle features, trained with the push watch
        assert recipe.policy.obstacles == 2 and recipe.exploration.push_tolerance > 0
    res = evaluate(policy, objects, 10, seed=2_000_000)  # seeded: the same 10 held-out problems every run
    assert res.success_rate >= 0.8 and res.distance_reduced > 75


def test_shipped_5_object_checkpoint_evaluates():
    """The interim 5-object tamp-feedback policy (71.5% on 200 held out): these 6
    seeded held-out problems give 4 successes."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj-tamp-early.pt")
    assert recipe.objects == 5 and recipe.feedback.motion and recipe.feedback.task
    res = evaluate(policy, 5, 6, seed=2_000_000)
    assert res.success_rate >= 0.5 and res.distance_reduced > 50


def test_shipped_final_5_object_checkpoint_evaluates():
    """The shipped 5-object policy, tamp feedback with π_hi reading the held object's
    proximity (91.0% on 200 held out from seed 2000000, 90.3% on 300): obstacle features,
    the push watch, push recovery, the stall watch, plans keeping 0.2 off obstacles.
    Seeded: problems 2000042-2000047 give 5 successes (2000047 is one of its failures)."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj.pt")
    assert recipe.objects == 5 and recipe.feedback.motion and recipe.feedback.task
    assert recipe.policy.obstacles == 2 and recipe.policy.held_proximity and recipe.exploration.push_tolerance > 0
    assert recipe.exploration.push_recovery and recipe.exploration.stall_steps == 20
    assert recipe.planner.clearance == 0.2
    res = evaluate(policy, 5, 6, seed=2_000_042)
    assert abs(res.success_rate - 5 / 6) < 1e-9 and res.distance_reduced > 75


def test_shipped_5_object_no_feedback_checkpoint_evaluates():
    """The no-feedback arm of the 5-object ablation (62.0% on 200 held out, README): the
    same recipe as the shipped tamp policy with both feedback loops off. Seeded: problems
    2000000-2000005 give 3 successes; 2000001 and 2000002 are transfers that reach the
    target with π_hi never switching to place, the failure task feedback exists for."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj-noprox-nofeedback.pt")
    assert recipe.objects == 5 and not recipe.feedback.motion and not recipe.feedback.task
    assert recipe.policy.obstacles == 2 and recipe.planner.clearance == 0.2
    res = evaluate(policy, 5, 6, seed=2_000_000)
    assert abs(res.success_rate - 0.5) < 1e-9 and res.distance_reduced > 50


def test_shipped_5_object_task_feedback_checkpoint_evaluates():
    """The task-feedback arm of the 5-object ablation (86.5% on 200 held out, README):
    the exploration node on, motion feedback off. Seeded: problems 2000004-2000009 give
    5 successes; 2000009 is a transfer that stops 0.51 short of its target."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj-noprox-task.pt")
    assert recipe.objects == 5 and recipe.feedback.task and not recipe.feedback.motion
    assert recipe.exploration.push_recovery and recipe.exploration.episodes_per_plan == 0.5
    res = evaluate(policy, 5, 6, seed=2_000_004)
    assert abs(res.success_rate - 5 / 6) < 1e-9 and res.distance_reduced > 80


def test_shipped_5_object_proximity_checkpoint_evaluates():
    """The fifth task-feedback run, with policy.held_proximity (90.0% on 200 held out,
    README). Seeded: problems 2000020-2000025 give 4 successes; 2000020 and 2000025 are
    grasps that never close after a push, 800 steps each."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj-task.pt")
    assert recipe.objects == 5 and recipe.feedback.task and recipe.policy.held_proximity
    failed = []
    res = evaluate(policy, 5, 6, seed=2_000_020, on_failure=lambda trace, problem: failed.append((problem.seed, len(trace))))
    assert abs(res.success_rate - 4 / 6) < 1e-9 and failed == [(2_000_020, 800), (2_000_025, 800)]


def test_shipped_matched_ablation_arms_evaluate():
    """The matched 5-object arms without task feedback (README, "The 5-object ablation":
    motion feedback 89.0% on 400 held out, no feedback 85.75%). Seeded, problems
    2000023-2000028: motion feedback fails 2000028, no feedback 2000025 and 2000028."""
    for name, motion, want_failed in (("motion", True, [2_000_028]),
                                      ("nofeedback", False, [2_000_025, 2_000_028])):
        policy, recipe = load_policy(f"assets/checkpoints/pickplace2d/5obj-{name}.pt")
        assert recipe.objects == 5 and recipe.policy.held_proximity and not recipe.feedback.task
        assert recipe.feedback.motion == motion
        failed = []
        res = evaluate(policy, 5, 6, seed=2_000_023, on_failure=lambda trace, problem: failed.append(problem.seed))
        assert failed == want_failed, name
        assert abs(res.success_rate - (6 - len(want_failed)) / 6) < 1e-9


def test_shipped_5_object_goal_proximity_checkpoint_evaluates():
    """The tamp arm with every goal object's proximity too (88.0% on 400 held out against
    the shipped tamp policy's 89.75%, README). Seeded, problems 2000000-2000005: only
    2000004 fails (a grasp after a push), as in the held-out run."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj-tamp-goal-proximity.pt")
    assert recipe.objects == 5 and recipe.policy.goal_proximity and recipe.policy.held_proximity
    assert recipe.feedback.motion and recipe.feedback.task
    failed = []
    res = evaluate(policy, 5, 6, seed=2_000_000, on_failure=lambda trace, problem: failed.append(problem.seed))
    assert failed == [2_000_004] and abs(res.success_rate - 5 / 6) < 1e-9


def test_shipped_goal_size_checkpoint_solves_a_held_out_size():
    """The policy trained on goals naming 1, 2 or 4 of 4 objects (62.0% on 200 goals
    naming 3, README). Seeded: held-out size-3 problems 2000010-2000015 all succeed;
    the 3-object goals reach the policy as goal vectors with one object all zero."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/4obj-goals124.pt")
    assert recipe.objects == 4 and recipe.env.goal_sizes == [1, 2, 4]
    res = evaluate(policy, 4, 6, seed=2_000_010, goal_sizes=(3,))
    assert res.success_rate == 1.0 and res.distance_reduced > 75


def test_shipped_moved_targets_checkpoints_reach_the_edges():
    """The policies trained with targets on the centre ring (94.5% on 200 with targets at
    the edges, README), the second also reading the held object's proximity. Seeded:
    edge problems 2000000-2000005 all succeed."""
    for name, held_proximity in (("centre", False), ("centre-proximity", True)):
        policy, recipe = load_policy(f"assets/checkpoints/pickplace2d/2obj-{name}.pt")
        assert recipe.env.targets == "centre" and recipe.policy.motion_inputs == "relative" and recipe.policy.target_prior
        assert recipe.policy.held_proximity == held_proximity
        res = evaluate(policy, 2, 6, seed=2_000_000, targets="edges")
        assert res.success_rate == 1.0 and res.distance_reduced > 90, name


def test_shipped_relative_task_inputs_checkpoint_reaches_the_edges():
    """The centre-trained policy with π_hi reading no absolute position (100% of 200 at
    the edges, README). Seeded: the edge problems the goal-proximity policy fails
    (2000000, 2000001, 2000004) succeed, with the rest of 2000000-2000005."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/2obj-centre-relative.pt")
    assert recipe.env.targets == "centre" and recipe.policy.task_inputs == "relative"
    assert recipe.policy.motion_inputs == "relative" and recipe.policy.goal_proximity
    res = evaluate(policy, 2, 6, seed=2_000_000, targets="edges")
    assert res.success_rate == 1.0 and res.distance_reduced > 90


def test_shipped_goal_proximity_checkpoint_fails_where_measured_at_the_edges():
    """The centre-trained policy also reading every goal object's proximity (99.5% on the
    centre layout, 91.0% at the edges on 200, README). Seeded, edge problems
    2000000-2000005: 2000000, 2000001 and 2000004 fail, as in the held-out run (a
    transfer chosen with nothing held, after the first place at the right edge)."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/2obj-centre-goal-proximity.pt")
    assert recipe.env.targets == "centre" and recipe.policy.goal_proximity and recipe.policy.held_proximity
    failed = []
    res = evaluate(policy, 2, 6, seed=2_000_000, targets="edges",
                   on_failure=lambda trace, problem: failed.append(problem.seed))
    assert failed == [2_000_000, 2_000_001, 2_000_004]
    assert abs(res.success_rate - 0.5) < 1e-9


def test_numpy_policy_follows_the_torch_policy_and_evaluates_alike():
    """Evaluation's NumPy snapshot writes what the torch policy writes, state by state
    along a torch rollout (5 objects, 2 obstacle slots); a batch goes to torch; and
    seeded evaluations agree episode for episode (lengths to a step)."""
    from tamprl.domains.pickplace2d.policy_numpy import NumpyHierarchicalPolicy

    policy, recipe = load_policy("assets/checkpoints/pickplace2d/5obj-noprox-task.pt")
    fast = NumpyHierarchicalPolicy(policy, 5)
    env = PickPlace2DEnv(5, seed=0)
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([2_000_004])))
    with torch.no_grad():
        roll = env.rollout(120, policy, tensordict=td, auto_reset=False)
    changes = 0
    for t in range(roll.shape[0]):
        state = roll[t].select(keys.OBSERVATION, keys.LIDAR, keys.GOAL).clone()
        got = fast(state.clone())
        for k in (keys.TASK, keys.TASK_PARAMS):
            assert torch.equal(got[k], roll[t][k]), (t, k)
        for k in (keys.TASK_LOGITS, keys.ATTENTION, keys.ACTION):
            assert torch.allclose(got[k], roll[t][k], atol=1e-5), (t, k)
        changes += t > 0 and not torch.equal(roll[t][keys.TASK], roll[t - 1][keys.TASK])
    assert changes >= 1  # the rollout crossed an action switch
    batch = roll[:4].select(keys.OBSERVATION, keys.LIDAR, keys.GOAL).clone()
    assert torch.allclose(fast(batch.clone())[keys.ACTION], roll[:4][keys.ACTION], atol=1e-5)
    # problems 2000004-2000009: 5 successes and one transfer stopping short (2000009)
    outcomes = []
    for numpy in (True, False):
        failed = []
        res = evaluate(policy, 5, 6, seed=2_000_004, numpy=numpy,
                       on_failure=lambda trace, problem: failed.append((problem.seed, len(trace))))
        outcomes.append((res.success_rate, res.mean_length, failed, res.distance_reduced))
    assert outcomes[0][0] == outcomes[1][0] and outcomes[0][2] == outcomes[1][2] == [(2_000_009, 800)]
    # torch's float32 kernels round differently on some CPUs (seen on an AMD EPYC): an
    # action switch may come a step earlier or later, so lengths agree to a step, not exactly
    assert outcomes[0][1] == pytest.approx(outcomes[1][1], abs=1.0)
    assert outcomes[0][3] == pytest.approx(outcomes[1][3], abs=0.1)
    # the NumPy policy steps the env by env.advance, and a failure analysis's trace is
    # the one env.rollout records for the same policy: 2000009's, array for array
    from tamprl.domains.pickplace2d.failures import EpisodeTrace, classify

    traced = []
    light = evaluate(policy, 5, 6, seed=2_000_004, on_failure=lambda trace, problem: traced.append((trace, problem)))
    assert (light.success_rate, light.mean_length, light.distance_reduced) == (
        outcomes[0][0], outcomes[0][1], outcomes[0][3])
    (trace, problem), = traced
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([2_000_009])))
    with torch.no_grad():
        roll = env.rollout(env.max_steps, NumpyHierarchicalPolicy(policy, 5), tensordict=td, auto_reset=False,
                           break_when_any_done=True)
    reference = EpisodeTrace.from_rollout(roll)
    assert len(trace) == len(reference) == 800
    for field in ("task", "params", "obs"):
        assert np.array_equal(getattr(trace, field), getattr(reference, field)), field
    assert classify(trace, problem, 5) == classify(reference, env.problem, 5)


def test_killed_run_resumes_from_its_last_checkpoint(tmp_path):
    """SIGKILL in the middle of round 2; the same command continues from round 1's
    checkpoint and buffers."""
    import os
    import signal
    import time

    run = tmp_path / "run"
    args = [sys.executable, "-m", "tamprl.cli", "train", "recipes/pickplace2d/smoke.yaml", "--out", str(run), "train.rounds=3",
            "collect.episodes_per_round=2", "train.steps_per_round=400", "eval.episodes=1", "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    ck = run / "checkpoint.pt"
    deadline = time.time() + 240
    while not ck.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert ck.exists(), "no checkpoint after round 1"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    first = torch.load(ck, weights_only=False)
    assert first["round"] in (1, 2)
    kept = first["history"][0]["kept"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    final = torch.load(ck, weights_only=False)
    assert final["round"] == 3 and len(final["history"]) == 3
    assert final["history"][0]["kept"] == kept  # round 1 was not redone
    assert not (run / "buffers" / "motion.tmp").exists()
    # nothing lost (a kill between the buffer swap and the checkpoint write keeps the extra rows)
    assert len(B.load_buffer(run / "buffers" / "motion", 20000)) >= sum(h["kept"] for h in final["history"])


def test_mixed_batches_follow_the_shares_and_flag_negatives(tmp_path):
    """train.mix: base / exploration / negatives; an empty buffer's share goes to the rest."""
    recipe = load_recipe("recipes/pickplace2d/smoke.yaml", ["train.batch_size=100", "train.mix=[0.5, 0.3, 0.2]"])
    trainer = Trainer(recipe, tmp_path / "run", progress=False, verbose=False)

    def rows(n, task, negative=None):
        td = TensorDict({keys.OBSERVATION: torch.zeros(n, 8), keys.LIDAR: torch.zeros(n, 39), keys.GOAL: torch.zeros(n, 10),
                         keys.TASK: torch.full((n,), task), keys.TASK_PARAMS: torch.zeros(n, 2, dtype=torch.int64),
                         keys.PLAN_ID: torch.zeros(n, dtype=torch.int64)}, [n])
        if negative is not None:
            td.set("negative", torch.full((n,), negative))
        return td

    trainer.buffers["task"].extend(rows(50, 0))
    only = trainer._task_batch()  # a single source gives the whole batch
    assert len(only) == 100 and not only["negative"].any() and set(only[keys.TASK].tolist()) == {0}
    trainer.buffers["explore_task"].extend(rows(50, 1))
    trainer.buffers["neg"].extend(rows(50, 2, negative=True))
    batch = trainer._task_batch()
    counts = torch.bincount(batch[keys.TASK], minlength=3).tolist()
    assert counts == [50, 30, 20] and batch["negative"].sum() == 20
    assert bool((batch["negative"] == (batch[keys.TASK] == 2)).all())


def test_fit_task_offline_compares_input_scales(tmp_path):
    """tools/fit_task_offline.py on a task buffer of real expert plans (1 object, 12
    plans from a task and a motion node): one table row per setting."""
    from tamprl.nodes import MotionNode, PriorityQueue, TaskNode

    q_task, q_motion = PriorityQueue(), PriorityQueue()
    task_rb, motion_rb = B.make_buffer(20_000), B.make_buffer(20_000)
    task = TaskNode("pickplace2d", 1, q_task, q_motion, seed=0, sample_prob=1.0)
    motion = MotionNode(Recipe(objects=1), q_task, q_motion, task_rb, motion_rb, seed=0)
    for _ in range(12):
        task.step()
        motion.step()
    B.save_buffer(task_rb, tmp_path / "task")
    out = subprocess.run([sys.executable, "tools/fit_task_offline.py", str(tmp_path / "task"), "--objects", "1",
                          "--steps", "30"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines[-2:]] == ["uniform", "per-entry"]
    assert all(0.0 <= float(ln.split()[2].rstrip("%")) <= 100.0 for ln in lines[-2:])
    bad = subprocess.run([sys.executable, "tools/fit_task_offline.py", str(tmp_path / "task"), "--objects", "1",
                          "--input-scale", "log"], capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "known settings are per-entry, uniform" in bad.stderr


def test_fit_motion_offline_compares_obstacle_settings(tmp_path):
    """tools/fit_motion_offline.py on a real 2-object run directory (one round of
    expert supervision): π_lo retrained per setting, π_hi kept, both evaluated."""
    r = tiny_recipe()
    r.objects = 2
    Trainer(r, tmp_path / "run", progress=False, verbose=False).run()
    out = subprocess.run([sys.executable, "tools/fit_motion_offline.py", str(tmp_path / "run"), "--obstacles", "0,1",
                          "--steps", "20", "--episodes", "2", "--save-dir", str(tmp_path / "pol")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = out.stdout.strip().splitlines()[-2:]
    assert [int(ln.split()[0]) for ln in rows] == [0, 1]
    policy, recipe = load_policy(tmp_path / "pol" / "obstacles1.pt")
    assert recipe.policy.obstacles == 1 and policy.motion_policy.nets[0][0].in_features == 11 + 39 + 8
    run_policy, _ = load_policy(tmp_path / "run" / "checkpoint.pt")
    same, _ = load_policy(tmp_path / "pol" / "obstacles0.pt")
    for name, w in run_policy.task_policy.state_dict().items():  # π_hi is the run's, untouched
        assert torch.equal(w, policy.task_policy.state_dict()[name]) and torch.equal(w, same.task_policy.state_dict()[name])
    assert not torch.equal(run_policy.motion_policy.nets[0][0].weight, same.motion_policy.nets[0][0].weight)


def test_storage_sampler_draws_stored_rows_and_follows_a_reloaded_storage(tmp_path):
    """The training step's sampler reads rows of the TorchRL buffer as they are stored
    (uniformly, with replacement), only the keys asked for, and a storage loaded anew."""
    from tamprl.data import buffers as B
    from tamprl.data.sampling import StorageSampler

    buf = B.make_buffer(1000)
    n = 300
    buf.extend(TensorDict({keys.OBSERVATION: torch.arange(n, dtype=torch.float32)[:, None].repeat(1, 8),
                           keys.TASK: torch.arange(n) % 3, keys.LIDAR: torch.zeros(n, 39)}, [n]))
    sampler = StorageSampler(buf, (keys.OBSERVATION, keys.TASK, "negative"))
    torch.manual_seed(0)
    batch = sampler.sample(20_000)
    assert set(batch.keys()) == {keys.OBSERVATION, keys.TASK}  # no lidar; no "negative" stored
    row = batch[keys.OBSERVATION][:, 0].long()
    assert torch.equal(batch[keys.OBSERVATION], row[:, None].float().repeat(1, 8)) and torch.equal(batch[keys.TASK], row % 3)
    counts = torch.bincount(row, minlength=n)
    assert counts.min() > 0 and int(row.max()) < n and counts.float().std() / counts.float().mean() < 0.2
    B.save_buffer(buf, tmp_path / "b")
    buf2 = B.load_buffer(tmp_path / "b", 1000)
    sampler2 = StorageSampler(buf2, (keys.OBSERVATION,))
    assert sampler2.sample(10)[keys.OBSERVATION].shape == (10, 8)
    buf2.loads(tmp_path / "b")  # a storage loaded in place of the one the views were made on
    more = TensorDict({keys.OBSERVATION: torch.full((5, 8), -1.0), keys.TASK: torch.zeros(5, dtype=torch.int64),
                       keys.LIDAR: torch.zeros(5, 39)}, [5])
    buf2.extend(more)
    assert len(buf2) == n + 5 and (sampler2.sample(20_000)[keys.OBSERVATION] == -1).any()


def test_fit_updates_the_average_as_averaged_model_does(tmp_path):
    """Trainer._update_ema (tensor lists built once) against AveragedModel's own update."""
    import copy

    recipe = load_recipe("recipes/pickplace2d/smoke.yaml", ["train.batch_size=64", "train.ema_decay=0.99"])
    trainer = Trainer(recipe, tmp_path / "run", progress=False, verbose=False)
    reference = copy.deepcopy(trainer.ema)
    for _ in range(30):
        with torch.no_grad():
            for p in trainer.policy.parameters():
                p.add_(torch.randn_like(p) * 0.1)
        trainer._update_ema()
        reference.update_parameters(trainer.policy)
    assert int(trainer.ema.n_averaged) == int(reference.n_averaged) == 30
    ours, theirs = trainer.ema.state_dict(), reference.state_dict()
    assert all(torch.equal(ours[k], theirs[k]) for k in theirs)
    name, param = next(iter(trainer.policy.named_parameters()))
    assert not torch.equal(ours["module." + name], param)  # an average, not a copy
