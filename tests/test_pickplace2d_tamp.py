"""The 2D domain end to end: predicates, sampler, plan-refine-expand, MuJoCo execution."""

import warnings

import numpy as np
import pytest

from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.execute import execute_plan
from tamprl.domains.pickplace2d.schemas import SCHEMAS
from tamprl.domains.pickplace2d.world import PickPlaceProblem, World, goal_satisfied, sample_problem
from tamprl.tamp.run import make_solver
from conftest import domain_2d

warnings.filterwarnings("ignore")


@pytest.fixture(scope="module")
def solver():
    return make_solver(domain_2d())


def test_sampler_is_seeded_and_respects_geometry():
    a, b = sample_problem(5, 3), sample_problem(5, 3)
    assert np.array_equal(a.world.obj_pos, b.world.obj_pos) and a.goal == b.goal
    assert not np.array_equal(a.world.obj_pos, sample_problem(5, 4).world.obj_pos)
    p = a.world.obj_pos
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(5) * 99
    assert d.min() >= geo.MIN_OBJ_DIST
    assert np.all((p[:, 0] >= -7) & (p[:, 0] < 7) & (p[:, 1] >= -6) & (p[:, 1] < 0))
    assert len(set(a.goal.values())) == 5
    with pytest.raises(ValueError, match="1 to 5 objects"):
        sample_problem(6, 0)


def test_fluents_from_geometry():
    w = World(np.array([0.0, 0.0, 0.0]), np.array([geo.TARGETS[2] + [0.1, 0.0], [3.0, -3.0]]))
    f = w.fluents()
    assert "(handempty)" in f and "(at can0 targ2)" in f
    assert not any(x.startswith("(at can1") for x in f)
    w.held = 1
    w.robot = np.array([geo.TARGETS[5][0] - geo.GRASP_OFFSET, geo.TARGETS[5][1], 0.0])
    f = w.fluents()
    assert "(holding can1)" in f and "(over can1 targ5)" in f and "(handempty)" not in f


def test_fluents_from_the_simulator_state():
    from tamprl.core.problem import Problem
    from tamprl.domains.pickplace2d.sim import PickPlaceSim

    prob = sample_problem(2, 0)
    assert isinstance(prob, Problem) and "(handempty)" in prob.phi0
    sim = PickPlaceSim(2)
    # can0 on targ4, can1 in the gripper (robot pose puts the grasp point on it)
    robot = np.array([0.0, -3.0, 0.0])
    grasp = robot[:2] + [geo.GRASP_OFFSET, 0.0]
    sim.reset(robot, np.array([geo.TARGETS[4], grasp]), gripper_closed=True)
    f = World.from_sim(sim).fluents()
    assert "(at can0 targ4)" in f and "(holding can1)" in f and "(handempty)" not in f


def test_obstructs_fluent_from_geometry():
    robot = np.array([0.0, -8.0, np.pi / 2])
    # can1 sits on the straight line from the robot to can0; can2 is off to the side
    w = World(robot, np.array([[0.0, -2.0], [0.0, -5.0], [4.0, -5.0]]))
    obs = w.obstructions()
    assert "(obstructs can1 can0)" in obs
    assert not any(o.startswith("(obstructs can2") for o in obs)


@pytest.mark.parametrize("schema", sorted(SCHEMAS))
def test_constraint_jacobians_match_finite_differences(schema):
    rng = np.random.default_rng(0)
    prob = sample_problem(3, 1)
    world = prob.world.copy()
    args = ("can0",) if schema == "moveto-and-grasp" else ("can0", "targ3")
    if schema != "moveto-and-grasp":
        world.held = 0
    poses = np.column_stack([rng.uniform(-5, 5, (7, 2)), rng.uniform(-3, 3, 7)])
    for block in SCHEMAS[schema].constraint_blocks(world, args):
        vals, jac, labels = block.fn(poses)
        assert vals.shape == jac.shape[:2] and len(labels) == vals.shape[1]
        num = np.zeros_like(jac)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-6
            num[:, :, k] = (block.fn(poses + e)[0] - block.fn(poses - e)[0]) / 2e-6
        assert np.allclose(jac, num, atol=1e-5), block.predicate


@pytest.mark.parametrize("n_objects,seed", [(1, 0), (2, 1), (3, 2)])
def test_solve_and_execute_in_mujoco(solver, n_objects, seed):
    prob = sample_problem(n_objects, seed)
    sol = solver.solve(prob, seed=seed)
    assert sol.solved, sol.reason
    assert len(sol.actions) >= 3 * n_objects
    assert sol.actions[0].startswith("(moveto-and-grasp")
    assert goal_satisfied(sol.final_world.obj_pos, prob.goal)  # in plan space
    ex = execute_plan(prob, sol.steps)
    assert ex.success, ex.message  # judged from the simulator state
    assert ex.max_tracking_error < 0.2


def test_same_seed_same_plan(solver):
    prob = sample_problem(3, 7)
    a, b = solver.solve(prob, seed=7), solver.solve(prob, seed=7)
    assert a.actions == b.actions
    for s, t in zip(a.steps, b.steps):
        assert np.array_equal(s.traj, t.traj)


def ring_problem():
    """can0 sits inside a ring of four objects: no approach exists until one moves."""
    c = np.array([0.0, -3.0])
    ring = [c + np.array([np.cos(a), np.sin(a)]) for a in np.pi / 4 + np.arange(4) * np.pi / 2]
    return PickPlaceProblem(World(np.array([0.0, -8.0, np.pi / 2]), np.array([c] + ring)), {"can0": "targ3"}, 0)


def test_obstruction_expands_the_task_plan(solver):
    prob = ring_problem()
    sol = solver.solve(prob, seed=0)
    assert sol.solved, sol.reason
    assert sol.stats.task_replans >= 1
    assert any("gripper-clear" in f or "robot-clear" in f for f in sol.stats.failures)
    first_can0 = sol.actions.index("(moveto-and-grasp can0)")
    assert first_can0 > 0  # an obstacle was moved out of the way first
    moved = {a.split()[1] for a in sol.actions[:first_can0] if a.startswith("(moveto")}
    assert moved and "can0" not in moved
    assert execute_plan(prob, sol.steps).success


def test_a_robot_against_an_object_plans_its_way_out(solver):
    """The state a push is caught in: the body 0.05 inside can1's clearance. The
    start breaks robot-clear for every grasp, which no trajectory can mend; SCO
    forgives that on the first segment, so the plan backs off and goes on."""
    prob = sample_problem(2, 1)
    w = prob.world
    w.robot[:2] = w.obj_pos[1] + [0.0, -(geo.ROBOT_RADIUS + geo.OBJ_RADIUS - 0.05)]
    d = w.obj_pos[0] - w.robot[:2]
    w.robot[2] = np.arctan2(d[1], d[0])
    blocks = SCHEMAS["moveto-and-grasp"].constraint_blocks(w, ("can0",))
    clear = next(b for b in blocks if b.predicate == "robot-clear")
    assert clear.fn(w.robot[None])[0].max() > 0.04  # the start violates it
    sol = solver.solve(prob, seed=0)
    assert sol.solved, sol.reason
    ex = execute_plan(prob, sol.steps)
    assert ex.success, ex.message


def test_unsolvable_goal_is_reported(solver):
    prob = sample_problem(2, 0)
    prob.goal = {"can0": "targ1", "can1": "targ1"}  # two objects on one target
    sol = solver.solve(prob, seed=0)
    assert not sol.solved
    assert "task planner" in sol.reason and sol.failure == "task planner"


def test_goals_that_name_only_some_objects_plan_and_execute():
    """The held-out-goal-size test (paper 4.2): a 3-object world whose goal names 2."""
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv, decode_goal, encode_goal

    full = sample_problem(3, 21)
    part = sample_problem(3, 21, goal_sizes=(2,))
    assert len(part.goal) == 2 and set(part.goal.items()) <= set(full.goal.items())
    assert np.allclose(part.world.obj_pos, full.world.obj_pos)  # the same scene, a smaller goal
    assert decode_goal(encode_goal(part.goal, 3), 3) == part.goal
    sol = make_solver(domain_2d()).solve(part, seed=0)
    assert sol.solved and len(sol.steps) == 6  # two objects moved, the third left alone
    assert execute_plan(part, sol.steps).success
    env = PickPlace2DEnv(3, goal_sizes=(1,))
    env.reset()
    assert len(env.problem.goal) == 1
    with pytest.raises(ValueError, match="goal sizes"):
        sample_problem(2, 0, goal_sizes=(3,))


def test_goal_sizes_from_a_command_line():
    from tamprl.domains.pickplace2d.world import parse_goal_sizes

    assert parse_goal_sizes("3", 4) == (3,) and parse_goal_sizes("1, 2", 4) == (1, 2) and parse_goal_sizes("", 4) == ()
    with pytest.raises(ValueError, match="not a list of integers: 'x'"):
        parse_goal_sizes("x", 4)
    with pytest.raises(ValueError, match=r"5: sizes must lie in 1\.\.4"):
        parse_goal_sizes("5", 4)


def test_moved_targets_plan_execute_and_reach_the_policy_inputs():
    """The moved-targets test (paper 4.1): the same scene with targets at the edges."""
    import torch

    from tamprl.domains.pickplace2d import features
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv, encode_goal

    row, edges = sample_problem(2, 31), sample_problem(2, 31, targets="edges")
    assert np.allclose(row.world.obj_pos, edges.world.obj_pos) and row.goal == edges.goal
    assert np.allclose(edges.world.targets, geo.TARGET_LAYOUTS["edges"])
    sol = make_solver(domain_2d()).solve(edges, seed=0)
    assert sol.solved and execute_plan(edges, sol.steps).success
    assert not execute_plan(row, sol.steps).success  # the plan went to the moved targets
    # π_lo's attention reads the target from the goal vector: unchanged for the training
    # layout, following the targets when they move
    obs = torch.zeros(5 + 3 * 2)
    obs[2] = 1.0  # robot and objects at the origin, heading +x: the robot frame is the world frame
    task, params = torch.tensor(features.SCHEMA_INDEX["transfer"]), torch.tensor([0, int(row.goal["can0"][4:])])
    for problem in (row, edges):
        goal = torch.from_numpy(encode_goal(problem.goal, 2, problem.world.targets))
        att = features.attention(obs, task, params, 2, goal)
        t = problem.world.targets[int(problem.goal["can0"][4:])]
        assert np.allclose(att[:2].numpy(), t, atol=1e-5)
    default = features.attention(obs, task, params, 2)
    goal_row = torch.from_numpy(encode_goal(row.goal, 2, row.world.targets))
    assert torch.allclose(default, features.attention(obs, task, params, 2, goal_row))
    env = PickPlace2DEnv(2, targets="edges")
    env.reset()
    assert np.allclose(env.problem.world.targets, geo.TARGET_LAYOUTS["edges"])
    with pytest.raises(ValueError, match="layout"):
        sample_problem(2, 0, targets="corners")


def test_centre_layout_keeps_objects_off_the_targets():
    for seed in range(20):
        p = sample_problem(3, seed, targets="centre")
        d = np.linalg.norm(p.world.obj_pos[:, None, :] - geo.TARGET_LAYOUTS["centre"][None], axis=-1)
        assert d.min() >= geo.TARGET_START_CLEARANCE
    from tamprl.recipes import load_recipe

    assert load_recipe("recipes/pickplace2d/2obj-centre.yaml").domain.targets == "centre"


def _first_grasp_clearance(solution, problem) -> float:
    """Closest approach of the robot body to an object other than the first grasp's own,
    beyond touching, over that grasp (t >= 1: the start is given)."""
    from tamprl.domains.pickplace2d.domain import parse_action

    step = solution.steps[0]
    own = int(parse_action(step.action)[1][0][3:])
    others = np.delete(problem.world.obj_pos, own, 0)
    d = np.linalg.norm(step.traj[1:, None, :2] - others[None], axis=2)
    return float(d.min() - geo.ROBOT_RADIUS - geo.OBJ_RADIUS)


def test_planner_clearance_widens_the_margin_and_still_reaches_the_goal(solver):
    """Seed 4's first grasp passes an obstacle at the default 0.05; with clearance 0.2 it
    keeps 0.2 and the plan still executes to the goal in MuJoCo."""
    problem = sample_problem(5, 4)
    tight = solver.solve(problem, seed=0)
    wide_solver = make_solver(domain_2d(clearance=0.2))
    wide = wide_solver.solve(problem, seed=0)
    assert tight.solved and wide.solved
    assert _first_grasp_clearance(tight, problem) < 0.1
    assert _first_grasp_clearance(wide, problem) >= 0.2 - 1e-2
    assert execute_plan(problem, wide.steps).success
    with pytest.raises(ValueError, match="clearance must be in"):
        make_solver(domain_2d(clearance=0.3))
