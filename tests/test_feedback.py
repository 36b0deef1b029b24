"""Motion feedback: π_lo rollouts as SCO warm starts (paper 3.3)."""

import numpy as np
import pytest

from conftest import domain_2d
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.warm_start import PolicyWarmStart
from tamprl.domains.pickplace2d.world import sample_problem
from tamprl.motion.resample import resample
from tamprl.tamp.run import make_solver
from tamprl.training.checkpoints import load_policy


def test_resample_spreads_points_along_the_path():
    path = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    out = resample(path, 4)
    assert np.allclose(out[:, 0], [0.0, 1.0, 2.0, 3.0]) and np.allclose(out[:, 1:], 0.0)
    # a path that does not move repeats its point
    assert np.allclose(resample(np.zeros((3, 3)) + 2.0, 5), 2.0)
    # heading counts with its weight
    turn = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    mid = resample(turn, 3, np.array([1.0, 1.0, 0.5]))[1]
    assert np.allclose(mid, [0.25, 0.0, 1.0])


@pytest.fixture(scope="module")
def warm():
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/2obj-nofeedback.pt")
    return PolicyWarmStart(policy, recipe.domain.objects)


def test_rollout_of_the_learned_policy_heads_for_the_object(warm):
    problem = sample_problem(2, 3_000_001)
    world = problem.world
    path = warm(world, "(moveto-and-grasp can0)")
    assert path.shape[1] == 3 and np.allclose(path[0], world.robot)
    grasp_end = path[-1, :2] + geo.GRASP_OFFSET * np.array([np.cos(path[-1, 2]), np.sin(path[-1, 2])])
    start_gap = np.linalg.norm(world.grasp_point() - world.obj_pos[0])
    assert np.linalg.norm(grasp_end - world.obj_pos[0]) < 0.25 * start_gap


def test_the_reference_rollout_runs_the_torch_modules_to_the_same_path(warm):
    """2D's warm start runs a NumPy copy of π_lo; the protocol's reference rollout (what
    tools/bench_feedback.py times beside it) runs the torch modules to the same path."""
    policy, recipe = load_policy("assets/checkpoints/pickplace2d/2obj-nofeedback.pt")
    reference = recipe.make_domain().reference_warm_start(policy)
    world = sample_problem(2, 3_000_001).world
    fast, slow = warm(world, "(moveto-and-grasp can0)"), reference(world, "(moveto-and-grasp can0)")
    assert fast.shape == slow.shape and np.allclose(fast, slow, atol=1e-4)


def test_solver_with_motion_feedback_solves_and_executes(warm):
    from tamprl.domains.pickplace2d.execute import execute_plan

    solver = make_solver(domain_2d(), warm_start=warm)
    problem = sample_problem(2, 3_000_002)
    sol = solver.solve(problem, seed=1)
    assert sol.solved and all(s.warm for s in sol.steps)
    assert execute_plan(problem, sol.steps).success


def test_warm_init_ends_on_the_goal_and_sco_keeps_a_feasible_rollout(warm):
    """The bent rollout meets the action's end constraints (by construction, every
    step); SCO, its objective the deviation from that rollout, then solves, and in most
    steps in one convexification, moving nothing the constraints do not ask for
    (Dragan-style adaptation, paper 3.3). Where a rollout passes close to an obstacle
    SCO takes a few more iterations and moves it a little: which steps those are
    depends on the rollout (measured on problems 3000000-3000029: 1 iteration and no
    change in 89% of the steps, at most 6 iterations and 0.18)."""
    solver = make_solver(domain_2d())
    problem = sample_problem(2, 3_000_003)
    world = solver.domain.initial_world(problem)
    cold = solver.solve(problem, seed=0)
    assert cold.solved and len(cold.steps) == 6
    untouched = 0
    for step in cold.steps:
        path = warm(world, step.action)
        prob = solver.domain.motion_problem(world, step.action)
        init = solver.domain.warm_init(world, step.action, path, len(prob.init))
        assert init.shape == prob.init.shape and np.allclose(init[0], world.robot)
        lin = solver.sco._linearize(prob.blocks, init, prob.max_step)
        assert lin.eq.val.size == 0 or np.abs(lin.eq.val).max() < 1e-6, step.action
        prob.init, prob.reference = init, init.copy()
        res = solver.sco.solve(prob)
        moved = np.abs(res.traj - init).max()
        assert res.success and moved < 0.3, (step.action, res.iterations, moved)
        untouched += res.iterations == 1 and moved < 1e-6
        world = solver.domain.apply(world, step.action, res.traj)
    assert untouched >= 4  # 5 of 6 where measured


@pytest.mark.parametrize("recipe_file, overrides", [
    ("recipes/pickplace2d/5obj-noprox-nofeedback.yaml", ["domain.input_scale=per-entry"]),  # per-entry scales, 2 obstacle slots
    ("recipes/pickplace2d/2obj-centre.yaml", []),  # relative inputs: no position, no LIDAR
    ("recipes/pickplace2d/1obj-nofeedback.yaml", ["domain.obstacles=3", "domain.input_scale=uniform"]),  # padded slots
])
def test_numpy_motion_step_matches_the_torch_modules(recipe_file, overrides):
    """The warm start's NumPy π_lo gives the torch policy's controls on random states of
    every schema (the slots padded when there are fewer objects than obstacle slots)."""
    import torch
    from tensordict import TensorDict

    from tamprl.data import keys
    from tamprl.domains.pickplace2d import features
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv, encode_goal
    from tamprl.domains.pickplace2d.motion_numpy import NumpyMotionStep
    from tamprl.domains.pickplace2d.symbolic import target_names
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import load_recipe

    recipe = load_recipe(recipe_file, overrides)
    n = recipe.domain.objects
    torch.manual_seed(0)
    policy = build_policy(recipe).eval()
    fast = NumpyMotionStep(policy, n)
    assert fast.obstacles == recipe.domain.obstacles
    env = PickPlace2DEnv(n)
    rng = np.random.default_rng(0)
    tried = set()
    for trial in range(30):
        problem = sample_problem(n, 3_100_000 + trial)
        env.reset_problem(problem)
        env.sim.step(np.append(rng.uniform(-1, 1, 3) * 0.5, -1.0))  # some heading, some offset
        obs, lidar = env.observation_vector(), env.sim.lidar().astype(np.float32)
        obj = f"can{rng.integers(n)}"
        action = [f"(moveto-and-grasp {obj})", f"(transfer {obj} targ{rng.integers(8)})",
                  f"(place-and-retreat {obj} targ{rng.integers(8)})"][trial % 3]
        task, params = features.label(action)
        targ = action.split()[-1].rstrip(")") if trial % 3 else target_names()[0]
        goal = encode_goal({obj: targ}, n, problem.world.targets)
        td = TensorDict({keys.OBSERVATION: torch.from_numpy(obs), keys.LIDAR: torch.from_numpy(lidar),
                         keys.TASK: torch.tensor(task), keys.TASK_PARAMS: torch.tensor(params),
                         keys.GOAL: torch.from_numpy(goal)}, batch_size=[])
        with torch.no_grad():
            want = policy.motion_policy(policy.attention(td))[keys.ACTION].numpy()
        fast.start(task, params, goal)
        got = fast.controls(obs, lidar)
        assert np.allclose(got, want, atol=1e-5), (action, got, want)
        tried.add(task)
    assert tried == {0, 1, 2}
