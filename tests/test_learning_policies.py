"""The 2D policies' inputs and losses: what π_hi and π_lo read under each domain
setting (relative inputs, target prior, proximities, input scales), the imitation
losses, and rollouts in TorchRL's env.rollout and Collector. A run folder refuses a
recipe whose setting changes what the saved weights mean, naming ``domain.<key>``."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector

from conftest import make_recipe
from learning_helpers import labelled_batch, legacy_recipe, optimize, run_with_checkpoint, small_nets  # noqa: F401
from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.env import PickPlace2DEnv
from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
from tamprl.policies.kinds import build_policy
from tamprl.recipes import RecipeError, load_recipe
from tamprl.training.checkpoints import load_policy, read_checkpoint

pytestmark = pytest.mark.usefixtures("small_nets")


def test_relative_motion_inputs_ignore_where_the_robot_is(tmp_path):
    """domain.motion_inputs: relative: π_lo reads the attention, the heading and the
    gripper flag, so moving the whole scene (robot, objects, targets) leaves its control
    unchanged, and LIDAR is no input; the default reads both. A resumed run must keep
    the setting."""
    policy = build_policy(make_recipe(objects=2, motion_inputs="relative", obstacles=2))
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
    _, batch = labelled_batch()
    out = MotionImitationLoss(policy.motion_policy, attention=policy.attention)(batch)
    out["loss_motion"].backward()
    assert policy.motion_policy.nets[0][0].weight.grad.abs().sum() > 0
    default = build_policy(make_recipe(objects=2, motion_inputs="all", obstacles=2))
    assert keys.LIDAR in default.motion_policy.in_keys
    with torch.no_grad():  # the default reads the absolute positions and LIDAR: it moves
        a = default.motion_policy(default.attention(td.clone()))[keys.ACTION]
        b = default.motion_policy(default.attention(shifted.clone()))[keys.ACTION]
    assert not torch.allclose(a, b, atol=1e-3)

    run = run_with_checkpoint(tmp_path, make_recipe(objects=2, motion_inputs="relative").to_dict())
    with pytest.raises(ValueError, match="trained with domain.motion_inputs 'relative', the recipe says 'all'; "
                                         "resume with domain.motion_inputs=relative"):
        read_checkpoint(make_recipe(objects=2), run)
    # saved before the keys existed (the old layout, no motion_inputs or target_prior): the defaults
    old = run_with_checkpoint(tmp_path, legacy_recipe(2, input_scale="uniform", obstacles=0), "old")
    assert read_checkpoint(make_recipe(objects=2), old) is not None
    with pytest.raises(RecipeError, match="command-line override 'domain.motion_inputs=none': "
                                          "domain.motion_inputs must be one of all, relative, got 'none'"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["domain.motion_inputs=none"])
    with pytest.raises(RecipeError, match="only policy.kind 'hierarchical' has"):
        load_recipe("recipes/pickplace2d/1obj-flat.yaml", ["domain.target_prior=true"])


def test_target_prior_picks_the_held_objects_goal_target():
    """domain.target_prior: an untrained π_hi already names the held object's goal
    target in a transfer's target slot, and at act time it does so even when the trunk
    outbids the bias; an object the goal leaves out gets no bias."""
    policy = build_policy(make_recipe(objects=2, target_prior=True))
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
    """domain.held_proximity: one more π_hi input, the held object's distance to its goal
    target over the transfer tolerance (1 at the postcondition's edge), saturating at
    PROXIMITY_CAP; nothing held, or a held object the goal leaves out, reads the cap.
    A checkpoint trained without it does not resume with it."""
    from tamprl.domains.pickplace2d.execute import TRANSFER_DONE_TOL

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
    r = make_recipe(objects=2, held_proximity=True)
    policy = build_policy(r)
    assert policy.task_policy.trunk[0].in_features == build_policy(make_recipe(objects=2)).task_policy.trunk[0].in_features + 1
    run = run_with_checkpoint(tmp_path, make_recipe(objects=2).to_dict())
    with pytest.raises(ValueError, match="trained with domain.held_proximity False, the recipe says True"):
        read_checkpoint(r, run)


def test_goal_proximity_reads_which_goal_objects_are_done(tmp_path):
    """domain.goal_proximity: n more π_hi inputs, each object's distance to its goal
    target over the transfer tolerance, saturating at PROXIMITY_CAP, 0 for an object the
    goal leaves out; the same with the targets moved (it reads the goal's positions). A
    checkpoint trained without it does not resume with it."""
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
    r = make_recipe(objects=3, goal_proximity=True)
    base = build_policy(make_recipe(objects=3)).task_policy.trunk[0].in_features
    assert build_policy(r).task_policy.trunk[0].in_features == base + 3
    r = make_recipe(objects=3, goal_proximity=True, held_proximity=True)
    assert build_policy(r).task_policy.trunk[0].in_features == base + 4
    run = run_with_checkpoint(tmp_path, make_recipe(objects=3, held_proximity=True).to_dict())
    with pytest.raises(ValueError, match="trained with domain.goal_proximity False, the recipe says True"):
        read_checkpoint(r, run)


def test_relative_task_inputs_read_no_position(tmp_path):
    """domain.task_inputs: relative: π_hi's logits do not change when the robot, the
    objects and the targets all move by one offset (what moving the targets to the edges
    does to a state seen in training, up to the walls), and do change with the robot
    alone; the input width is that of relative_progress; the key is checked on resume."""
    from tamprl.domains.pickplace2d.env import encode_goal, obs_dim

    n = 3
    for scale in ("uniform", "per-entry"):
        torch.manual_seed(0)
        task = build_policy(make_recipe(objects=n, task_inputs="relative", input_scale=scale,
                                        goal_proximity=True)).eval().task_policy
        base = make_recipe(objects=n, input_scale=scale, goal_proximity=True)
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
    bad.write_text("domain:\n  name: pickplace2d\n  objects: 2\n  task_inputs: polar\n")
    with pytest.raises(RecipeError, match="bad.yaml: domain.task_inputs must be one of all, relative, got 'polar'"):
        load_recipe(bad)
    run = run_with_checkpoint(tmp_path, make_recipe(objects=n).to_dict())
    with pytest.raises(ValueError, match="trained with domain.task_inputs 'all', the recipe says 'relative'"):
        read_checkpoint(make_recipe(objects=n, task_inputs="relative"), run)


def test_per_entry_input_scale_keeps_flags_and_one_hots(tmp_path):
    """Positions enter x0.1, the held one-hot and target one-hots as they are; a
    checkpoint saved before the setting existed loads with the uniform x0.1 it was
    trained with, and a run folder refuses a recipe that scales differently."""
    n = 2
    per_entry = make_recipe(objects=n, input_scale="per-entry")
    policy = build_policy(per_entry)
    env = PickPlace2DEnv(n, seed=0)
    td = env.reset()
    obs, goal = td[keys.OBSERVATION], td[keys.GOAL]
    x = policy.task_policy.scale(obs, goal)
    held = slice(5 + 2 * n, 5 + 3 * n)
    assert torch.equal(x[held], obs[held]) and torch.allclose(x[:2], 0.1 * obs[:2])
    g = x[len(obs):].reshape(n, -1)
    assert torch.equal(g[:, :8], goal.reshape(n, -1)[:, :8]) and torch.allclose(g[:, 8:], 0.1 * goal.reshape(n, -1)[:, 8:])
    legacy = legacy_recipe(n)  # the old layout, saved before policy.input_scale existed
    ck = tmp_path / "old.pt"
    torch.save({"recipe": legacy, "policy": build_policy(make_recipe(objects=n)).state_dict()}, ck)
    old_policy, old_recipe = load_policy(ck)
    assert old_recipe.domain.input_scale == "uniform" and old_recipe.domain.objects == n
    assert torch.allclose(old_policy.task_policy.scale(obs, goal), 0.1 * torch.cat([obs, goal]))
    run = run_with_checkpoint(tmp_path, legacy)
    with pytest.raises(ValueError, match="resume with domain.input_scale=uniform"):
        read_checkpoint(per_entry, run)
    assert read_checkpoint(make_recipe(objects=n), run) is not None  # the default is uniform


@pytest.mark.parametrize("kind", ["hierarchical", "flat"])
def test_policies_run_in_rollout_and_collector(kind):
    policy = build_policy(make_recipe(objects=2, policy={"kind": kind}))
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


def test_task_loss_learns_labels_and_pushes_negatives_down():
    torch.manual_seed(0)
    policy, td = labelled_batch()
    loss = TaskImitationLoss(policy.task_policy)
    opt = torch.optim.Adam(policy.task_policy.parameters(), lr=1e-2)
    first = float(loss(td)["loss_task"])
    out = optimize(loss, opt, td, "loss_task", 150)
    assert float(out["loss_task"]) < 0.5 * first
    assert float(out["accuracy_task"]) > 0.8

    def likelihood():
        heads = policy.task_policy.heads(policy.task_policy.logits(td))
        return torch.softmax(heads[0], -1).gather(-1, td[keys.TASK][:, None]).mean()

    before = float(likelihood())
    td["negative"] = torch.ones(len(td), dtype=torch.bool)
    optimize(loss, opt, td, "loss_task", 50)
    assert float(likelihood()) < 0.5 * before


def test_motion_loss_fits_controls():
    torch.manual_seed(0)
    policy, td = labelled_batch()
    loss = MotionImitationLoss(policy.motion_policy)
    opt = torch.optim.Adam(policy.motion_policy.parameters(), lr=3e-3)
    first = float(loss(td)["loss_motion"])
    out = optimize(loss, opt, td, "loss_motion", 200)
    assert float(out["loss_motion"]) < 0.5 * first


def test_motion_loss_recomputes_attention_with_obstacle_slots():
    """Buffers keep the expert's 5-wide attention; a policy with domain.obstacles reads
    its own, wider one, recomputed by the loss from the same rows."""
    _, td = labelled_batch()
    policy = build_policy(make_recipe(objects=2, obstacles=2))
    assert td[keys.ATTENTION].shape[-1] == features.ATTENTION_DIM
    loss = MotionImitationLoss(policy.motion_policy, attention=policy.attention)
    out = loss(td)
    assert td[keys.ATTENTION].shape[-1] == features.ATTENTION_DIM  # the batch is left as it was
    wide = policy.attention(td.clone())
    assert wide[keys.ATTENTION].shape[-1] == features.attention_dim(2)
    assert torch.allclose(out["loss_motion"], MotionImitationLoss(policy.motion_policy)(wide)["loss_motion"])
    out["loss_motion"].backward()
    assert policy.motion_policy.nets[0][0].weight.grad.abs().sum() > 0
    with pytest.raises(RecipeError, match="command-line override 'domain.obstacles=7': "
                                          "domain.obstacles must be an integer from 0 to 4"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["domain.obstacles=7"])
    with pytest.raises(RecipeError, match="only policy.kind 'hierarchical' has"):
        load_recipe("recipes/pickplace2d/1obj-flat.yaml", ["domain.obstacles=1"])
