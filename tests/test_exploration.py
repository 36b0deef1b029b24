"""Task feedback: the execution monitor, negative examples, requests back to Q_task (appendix A)."""

import numpy as np
import pytest
import torch

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.domain import PickPlace2DDomain
from tamprl.domains.pickplace2d.world import World, sample_problem
from tamprl.nodes import ExplorationNode, PriorityQueue, WeightStore
from tamprl.objectives import TaskImitationLoss
from tamprl.training.checkpoints import load_policy

CKPT = "assets/checkpoints/pickplace2d/2obj-nofeedback.pt"


def test_monitor_reads_pre_and_postconditions_off_the_state():
    dom = PickPlace2DDomain()
    world = sample_problem(2, 5).world
    assert dom.preconditions_hold(world, "(moveto-and-grasp can0)")
    assert not dom.preconditions_hold(world, "(transfer can0 targ1)")  # not holding it
    assert not dom.preconditions_hold(world, "(place-and-retreat can0 targ1)")
    assert not dom.postconditions_hold(world, "(moveto-and-grasp can0)")
    held = world.copy()
    held.held = 0
    assert dom.postconditions_hold(held, "(moveto-and-grasp can0)")
    assert dom.preconditions_hold(held, "(transfer can0 targ1)")
    assert not dom.preconditions_hold(held, "(moveto-and-grasp can1)")  # the gripper is full
    # carried over targ1: the transfer is done, the place may start
    over = held.copy()
    over.obj_pos[0] = geo.TARGETS[1]
    over.robot[:2] = geo.TARGETS[1] - geo.GRASP_OFFSET * np.array([np.cos(over.robot[2]), np.sin(over.robot[2])])
    assert dom.postconditions_hold(over, "(transfer can0 targ1)")
    assert dom.preconditions_hold(over, "(place-and-retreat can0 targ1)")
    assert not dom.postconditions_hold(held, "(transfer can0 targ1)")
    # a target taken by the other object cannot be transferred to
    blocked = held.copy()
    blocked.obj_pos[1] = geo.TARGETS[1]
    assert not dom.preconditions_hold(blocked, "(transfer can0 targ1)")


def test_action_names_round_trip():
    for a in ("(moveto-and-grasp can1)", "(transfer can0 targ7)", "(place-and-retreat can1 targ0)"):
        assert features.action_name(*features.label(a)) == a


@pytest.fixture()
def node_with(tmp_path):
    def make(policy_edit=None, **overrides):
        policy, recipe = load_policy(CKPT)
        recipe.feedback.task_after = 1
        for k, v in overrides.items():
            setattr(recipe.exploration, k, v)
        if policy_edit is not None:
            policy_edit(policy)
        weights = WeightStore()
        weights.publish(policy.state_dict())
        q, neg = PriorityQueue(), B.make_buffer(10_000)
        return ExplorationNode(recipe, q, neg, weights, seed=0), q, neg

    return make


def _always_place(policy):
    """π_hi's type head forced to say place-and-retreat, whatever it sees."""
    with torch.no_grad():
        last = policy.task_policy.trunk[-1]
        last.bias[features.SCHEMA_INDEX["place-and-retreat"]] += 100.0


def test_invalid_proposals_become_negatives_and_a_request_from_the_current_state(node_with, tmp_path):
    from tamprl.data.inspect import inspect_buffer

    node, q, neg = node_with(_always_place, max_candidates=5)
    problem = sample_problem(2, 11)
    out = node.explore(node.policy(), problem)
    # place is never valid from the start; the sampled alternatives are drawn from the
    # same (place-heavy) logits at a growing temperature until one is valid or 5 failed
    assert node.stats["precondition"] >= 1 and out["negatives"] >= 1
    rows = neg[: len(neg)]  # in the order they were written
    assert rows["negative"].all()
    assert rows[keys.TASK][0] == features.SCHEMA_INDEX["place-and-retreat"]
    start = torch.tensor(problem.world.robot[:2], dtype=torch.float32)
    assert torch.allclose(rows[keys.OBSERVATION][0, :2], start, atol=1e-4)  # rejected at the start state
    req = q.pop()
    assert req.origin == "explore" and req.world.held is None
    assert np.allclose(req.world.obj_pos, problem.world.obj_pos, atol=1e-3)
    assert req.problem.goal == problem.goal
    B.save_buffer(neg, tmp_path / "neg")  # what a run writes to RUN_DIR/buffers/neg
    assert f"negative examples (actions the execution monitor rejected): {len(neg)}" in inspect_buffer(tmp_path / "neg")


def test_a_good_policy_rolls_out_under_the_monitor(node_with):
    node, q, neg = node_with()
    results = [node.explore(node.policy(), sample_problem(2, 100 + i)) for i in range(4)]
    # the shipped 2-object policy is 96% on its own, 39 of 40 under the monitor where measured
    assert sum(r["success"] for r in results) >= 3
    assert node.stats["episodes"] == 4
    assert node.stats["negatives"] == len(neg) and node.stats["requests"] == q.size()
    # every request carries a state to plan from and the episode's goal
    while q.size():
        r = q.pop()
        assert r.origin == "explore" and isinstance(r.world, World) and r.problem.goal


def test_negative_rows_push_the_likelihood_down(node_with):
    node, _, neg = node_with(_always_place, max_candidates=3)
    node.explore(node.policy(), sample_problem(2, 12))
    policy, _ = load_policy(CKPT)
    _always_place(policy)
    loss = TaskImitationLoss(policy.task_policy)
    batch = neg[: len(neg)]
    before = loss(batch)["loss_task"]
    opt = torch.optim.Adam(policy.task_policy.parameters(), lr=1e-2)
    for _ in range(30):
        out = loss(batch)
        opt.zero_grad()
        out["loss_task"].backward()
        opt.step()
    assert out["loss_task"] < before  # -log(1 - p(rejected action)) falls


def test_a_push_ends_the_rollout_and_requests_a_plan_from_before_the_contact(node_with):
    """Seed 2000017: can1 lies between the robot and can0, and the shipped 2-object
    policy drives through it on its way to can0. The monitor stops there and asks
    the planner for the state push_backup steps earlier, before anything moved."""
    node, q, neg = node_with(push_tolerance=0.1, push_backup=3)
    problem = sample_problem(2, 2000017)
    out = node.explore(node.policy(), problem)
    assert node.stats["collision"] == 1 and out["requests"] == 1 and not out["success"]
    assert node.stats["unfinished"] == 0  # a collision's request replaces the end-of-rollout one
    req = q.pop()
    assert req.origin == "explore" and req.world.held is None
    assert np.allclose(req.world.obj_pos, problem.world.obj_pos, atol=1e-3)  # nothing pushed yet
    travelled = np.linalg.norm(req.world.robot[:2] - problem.world.robot[:2])
    assert 0.5 < travelled < 3.0  # on its way, a few steps short of can1
    # unwatched (the default), the same rollout runs on past the push, to its end
    node, q, _ = node_with()
    node.explore(node.policy(), problem)
    assert node.stats["collision"] == 0 and node.stats["successes"] + node.stats["unfinished"] == 1
    # watched but not ending the rollout: the same request, and the rollout goes on to its end
    node, q, _ = node_with(push_tolerance=0.1, push_backup=3, push_ends_rollout=False)
    out = node.explore(node.policy(), problem)
    assert node.stats["collision"] >= 1 and node.stats["successes"] + node.stats["unfinished"] == 1
    first = q.pop()
    assert first.origin == "explore" and np.allclose(first.world.robot, req.world.robot)
    assert 1 <= out["requests"] <= node.cfg.requests_per_episode


def test_push_recovery_requests_the_caught_state_and_the_planner_gets_out_of_the_contact(node_with):
    """With push_recovery the same push (seed 2000017) also sends the state it was
    caught in: can1 already moved, the robot against it. The planner refines a way
    out from there that reaches the goal in MuJoCo: the supervision for a π_lo that
    has run into something. (This state happens to be clear of the start's
    constraints; tests/test_pickplace2d_tamp.py has one that needs SCO's forgiving
    start.)"""
    from tamprl.domains.pickplace2d.execute import execute_plan
    from tamprl.domains.pickplace2d.world import PickPlaceProblem
    from tamprl.tamp.run import make_solver

    from conftest import domain_2d

    node, q, _ = node_with(push_tolerance=0.1, push_backup=3, push_recovery=True)
    problem = sample_problem(2, 2000017)
    out = node.explore(node.policy(), problem)
    assert out["requests"] == 2 and node.stats["collision"] == node.stats["recovery"] == 1
    before, caught = q.pop(), q.pop()
    assert (before.reason, caught.reason) == ("collision", "recovery")
    assert np.allclose(before.world.obj_pos, problem.world.obj_pos, atol=1e-3)
    moved = np.linalg.norm(caught.world.obj_pos - problem.world.obj_pos, axis=1)
    assert moved[1] > node.cfg.push_tolerance  # caught after can1 moved
    sub = PickPlaceProblem(caught.world.copy(), dict(problem.goal), problem.seed)
    solution = make_solver(domain_2d()).solve(sub, seed=0)
    assert solution.solved, solution.reason
    assert execute_plan(sub, solution.steps).success


def _motionless(policy):
    """π_lo's control nets zeroed: tanh(0) = 0, the robot stands where it is."""
    with torch.no_grad():
        for net in policy.motion_policy.nets:
            last = [m for m in net.modules() if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.zero_()


def test_a_stall_ends_the_rollout_and_requests_the_stalled_state(node_with):
    """A π_lo that does not move: after stall_steps steps with the grasp unfinished the
    monitor stops and asks for the state it stands in, in place of the end-of-rollout
    request from the last transition. A policy that moves is never flagged."""
    node, q, _ = node_with(_motionless, stall_steps=20)
    problem = sample_problem(2, 2000000)
    out = node.explore(node.policy(), problem)
    assert node.stats["stalled"] == 1 and out["requests"] == 1 and not out["success"]
    assert node.stats["unfinished"] == 0
    req = q.pop()
    assert req.reason == "stalled" and np.allclose(req.world.robot, problem.world.robot, atol=1e-2)
    # the stalled state outranks an earlier request when only one may be made
    def leaning_to_place(policy):  # π_hi proposes place first, and a grasp is drawn next
        _motionless(policy)
        with torch.no_grad():
            policy.task_policy.trunk[-1].bias[features.SCHEMA_INDEX["place-and-retreat"]] += 40.0

    node, q, _ = node_with(leaning_to_place, stall_steps=20, requests_per_episode=1)
    out = node.explore(node.policy(), problem)
    assert node.stats["precondition"] >= 1 and node.stats["stalled"] == 1 and out["requests"] == 1
    assert q.pop().reason == "stalled"
    # unwatched (the default), the same policy runs to the end and asks from the last transition
    node, q, _ = node_with(_motionless)
    node.explore(node.policy(), problem)
    assert node.stats["stalled"] == 0 and node.stats["unfinished"] == 1
    # the shipped policy moves: watched, it solves most of these problems and is seldom
    # flagged (38 of 40 solved and 2 stalls on seeds 2000000-2000039 where measured)
    node, q, _ = node_with(stall_steps=20)
    solved = sum(node.explore(node.policy(), sample_problem(2, seed))["success"] for seed in (2000000, 2000002, 2000006))
    assert solved >= 2 and node.stats["stalled"] <= 1
    assert node.stats["successes"] == solved and node.stats["episodes"] == 3


@pytest.mark.parametrize("recipe_file, overrides", [
    ("recipes/pickplace2d/5obj-noprox-nofeedback.yaml", []),  # uniform scales
    ("recipes/pickplace2d/5obj-noprox-nofeedback.yaml", ["domain.input_scale=per-entry"]),
    ("recipes/pickplace2d/2obj-centre.yaml", []),  # target prior and the held-target rule
    ("recipes/pickplace2d/5obj-task.yaml", []),  # the held object's proximity feature
    ("recipes/pickplace2d/2obj-centre-goal-proximity.yaml", []),  # and every goal object's
    ("recipes/pickplace2d/2obj-centre-relative.yaml", []),  # π_hi without positions
    ("recipes/pickplace2d/5obj.yaml", ["domain.task_inputs=relative", "domain.input_scale=per-entry"]),
])
def test_numpy_task_step_matches_the_torch_module(recipe_file, overrides):
    """The exploration node's NumPy π_hi gives the torch module's logits and choice on
    random states: objects held or not, goals naming some objects or all."""
    from tensordict import TensorDict

    from tamprl.domains.pickplace2d.env import encode_goal, obs_dim
    from tamprl.domains.pickplace2d.symbolic import target_names
    from tamprl.domains.pickplace2d.task_numpy import NumpyTaskStep
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import load_recipe

    recipe = load_recipe(recipe_file, overrides)
    n = recipe.domain.objects
    torch.manual_seed(0)
    task_policy = build_policy(recipe).eval().task_policy
    with torch.no_grad():  # larger weights than at initialization, so the choices vary
        for p in task_policy.trunk.parameters():
            p.mul_(3.0)
    fast = NumpyTaskStep(task_policy, n)
    rng = np.random.default_rng(0)
    types, held_rule = set(), 0
    for trial in range(60):
        obs = np.zeros(obs_dim(n), dtype=np.float32)
        obs[:2] = rng.uniform(-8, 8, 2)
        heading = rng.uniform(-np.pi, np.pi)
        obs[2:4] = np.cos(heading), np.sin(heading)
        obs[5:5 + 2 * n] = rng.uniform(-8, 8, 2 * n)
        held = rng.integers(-1, n)  # -1: nothing held
        if held >= 0:
            obs[4] = 1.0
            obs[5 + 2 * n + held] = 1.0
        named = rng.permutation(n)[: rng.integers(1, n + 1)]
        targ = {i: rng.integers(geo.N_TARGETS) for i in named}
        goal = encode_goal({f"can{i}": target_names()[t] for i, t in targ.items()}, n)
        for i, t in targ.items():  # some objects on or near their targets: the proximity features' range
            if rng.random() < 0.5:
                obs[5 + 2 * i: 7 + 2 * i] = np.asarray(geo.TARGETS[t]) + rng.normal(0, 0.1, 2)
        td = TensorDict({keys.OBSERVATION: torch.from_numpy(obs), keys.GOAL: torch.from_numpy(goal)}, batch_size=[])
        with torch.no_grad():
            want = task_policy.logits(td)
            task, params = task_policy.choose(td, want)
        got = fast.logits(obs, goal)
        assert np.allclose(got, want.numpy(), atol=1e-4), trial
        assert fast.choose(obs, goal, got) == (int(task), [int(p) for p in params]), trial
        # the choice alone, on logits far from the trunk's (the held-target rule overrides them)
        shaken = got + rng.normal(0, 20, got.shape).astype(np.float32)
        task, params = task_policy.choose(td, torch.from_numpy(shaken))
        assert fast.choose(obs, goal, shaken) == (int(task), [int(p) for p in params]), trial
        types.add(int(task))
        held_rule += bool(held in named and features.SLOT_USED[int(task), 1])
    assert len(types) >= 2
    if recipe.domain.target_prior:
        assert held_rule > 0  # the held-target rule was exercised


def test_the_numpy_step_loop_explores_as_env_step_does(node_with):
    """``node.fast``: π_hi and π_lo through the domain's NumPy steps and the env through
    its advance, or the torch modules and env.step. The same rollouts: the same
    outcomes, stats, negatives and requests, for a good policy (4 episodes) and one that
    proposes place everywhere (2). NumPy's and torch's float32 arithmetic differ in the
    last bits, so the states the rows and requests hold agree to a tolerance (within
    4e-5 over 20 more episodes where measured), the choices and counts exactly."""
    for edit, kw, seeds in ((None, dict(push_tolerance=0.1, push_recovery=True, stall_steps=20), range(300, 304)),
                            (_always_place, dict(max_candidates=3), range(12, 14))):
        runs = []
        for fast in (True, False):
            node, q, neg = node_with(edit, **kw)
            node.fast = fast
            outs = [node.explore(node.policy(), sample_problem(2, s)) for s in seeds]
            reqs = []
            while q.size():
                r = q.pop()
                reqs.append((r.reason, r.world.held, np.r_[r.world.robot, r.world.obj_pos.ravel()]))
            runs.append((outs, dict(node.stats), neg[: len(neg)], reqs))
        (outs_a, stats_a, neg_a, reqs_a), (outs_b, stats_b, neg_b, reqs_b) = runs
        assert outs_a == outs_b and stats_a == stats_b
        assert [r[:2] for r in reqs_a] == [r[:2] for r in reqs_b]
        assert all(np.allclose(a[2], b[2], atol=1e-3) for a, b in zip(reqs_a, reqs_b))
        assert stats_a["episodes"] == len(seeds) and stats_a["negatives"] >= 1 and reqs_a
        assert len(neg_a) == len(neg_b) == stats_a["negatives"]
        for k in neg_a.keys():
            if neg_a[k].is_floating_point():
                assert torch.allclose(neg_a[k], neg_b[k], atol=1e-3), k
            else:
                assert torch.equal(neg_a[k], neg_b[k]), k


def _always_grasp(policy):
    """π_hi's type head forced to say moveto-and-grasp: after a grasp it never moves on."""
    with torch.no_grad():
        policy.task_policy.trunk[-1].bias[features.SCHEMA_INDEX["moveto-and-grasp"]] += 100.0


def test_delay_steps_tolerates_a_late_switch(node_with):
    """A switch is delayed (a negative and a request) only once the postcondition has held
    for more than exploration.delay_steps steps (or the schema's own entry in
    delay_steps_by_schema); the rollout itself is the same."""
    settings = {"none": {"delay_steps": 0}, "long": {"delay_steps": 1000},
                "grasp's own": {"delay_steps": 1000, "delay_steps_by_schema": {"moveto-and-grasp": 0}},
                "another's own": {"delay_steps": 1000, "delay_steps_by_schema": {"place-and-retreat": 0}}}
    delayed = dict.fromkeys(settings, 0)
    for seed in (3, 5, 21):  # grasps that complete, then π_hi stays
        problem = sample_problem(2, seed)
        stats = {}
        for name, overrides in settings.items():
            node, q, _ = node_with(_always_grasp, stuck_steps=20, **overrides)
            node.explore(node.policy(), problem)
            reasons = [q.pop().reason for _ in range(q.size())]
            delayed[name] += node.stats["delayed"]
            assert (node.stats["delayed"] > 0) == ("delayed" in reasons)
            stats[name] = {k: v for k, v in node.stats.items() if k not in ("delayed", "negatives", "requests")}
        assert all(st == stats["none"] for st in stats.values())  # the same rollout every time
    assert delayed["none"] >= 2 and delayed["long"] == 0
    assert delayed["grasp's own"] == delayed["none"] and delayed["another's own"] == 0
    with pytest.raises(ValueError, match="delay_steps_by_schema names 'grasp'"):
        node_with(delay_steps_by_schema={"grasp": 2})
