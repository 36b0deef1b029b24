"""RoboSuite pick-place's TAMP teacher: seeded plans, refined trajectories that meet
their constraints, plan-refine-expand around an obstructing object, execution in
robosuite judged by both success measures, videos, and the command line's errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tamprl.domains import make_domain
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.motion import parse_action
from tamprl.tamp.run import make_solver, plan_and_execute

SEEDS = (0, 1, 2)  # a majority must execute: planning is seeded, physics is not bit-stable across CPUs


@pytest.fixture(scope="module")
def two():
    domain = make_domain("robosuite-pickplace", {"objects": "cereal,milk"})
    return domain, make_solver(domain)


@pytest.fixture(scope="module")
def two_runs(two):
    _, solver = two
    return [plan_and_execute(solver, s) for s in SEEDS]


def test_same_seed_same_plan_and_trajectories(two):
    domain, solver = two
    a = solver.solve(domain.sample_problem(4), seed=4)
    b = make_solver(domain).solve(domain.sample_problem(4), seed=4)
    assert a.solved and a.actions == b.actions
    assert all(np.array_equal(x.traj, y.traj) for x, y in zip(a.steps, b.steps))
    assert domain.sample_problem(5).world.obj_pos.tolist() != domain.sample_problem(4).world.obj_pos.tolist()


def test_a_plan_moves_each_object_with_the_four_schemas(two_runs):
    for run in two_runs:
        assert run.solution.solved, run.solution.reason
        names = [parse_action(a) for a in run.solution.actions]
        for obj in ("cereal", "milk"):
            assert [n for n, o in names if o == obj] == ["moveto", "grasp", "moveholding", "putdown"]


def test_refined_trajectories_meet_their_constraints(two, two_runs):
    """Joint limits and step limits hold, the grasp ends where the object is, and the
    sphere model keeps the arm clear of the bins by the clearance (SCO's tolerance aside)."""
    domain, _ = two
    arm = domain.arm
    for run in two_runs:
        world = domain.initial_world(run.problem)
        for step in run.solution.steps:
            q = step.traj[:, :7]
            assert (q >= arm.q_low - 1e-6).all() and (q <= arm.q_high + 1e-6).all()
            assert np.abs(np.diff(q, axis=0)).max() <= 0.25 + 1e-3
            name, obj = parse_action(step.action)
            if name == "grasp":
                i = world.index(obj)
                p, R = arm.site(q[-1])
                want = world.obj_pos[i] + np.array([0.0, 0.0, scene.GRASP_HEIGHT[obj]])
                assert np.abs(p[0] - want).max() < 2.5e-3 and R[0][2, 2] < -0.99  # at the grasp (its 2 mm band), pointing down
            bins = arm.collision(arm.bin_boxes)
            d = bins.values(q, bins.all_pairs())
            assert d.min() > domain.config.clearance - 5e-3, (step.action, d.min())
            world = domain.apply(world, step.action, step.traj)


def test_plans_execute_in_robosuite_by_both_measures(two_runs):
    executed = [r.execution is not None and r.execution.success for r in two_runs]
    near = [r.execution is not None and r.execution.within_12cm for r in two_runs]
    assert sum(executed) * 2 > len(SEEDS) and sum(near) * 2 > len(SEEDS), [r.summary() for r in two_runs]
    for r in two_runs:
        if r.execution is not None and r.execution.success:
            for o, p in r.execution.final_obj_pos.items():
                assert scene.in_compartment(o, np.array(p)), (o, p)


def test_an_object_in_the_way_is_moved_first(two):
    """The cereal box set where the hand must pass to reach the milk carton: refining
    the milk's moveto fails, names the cereal, and the replan takes the cereal first."""
    domain, _ = two
    problem = domain.sample_problem(0)
    world = problem.world
    c, m = world.index("cereal"), world.index("milk")
    world.obj_pos[c] = world.obj_pos[m] + np.array([0.0, 0.0, 0.2])  # hovering in the milk's approach
    solver = make_solver(domain)
    plan = solver.task_plan(world, frozenset(), problem.goal_facts())
    assert plan.actions[0] == "(moveto milk)"  # the symbolic plan alone starts with the milk
    sol = solver.solve(problem, seed=0)
    assert sol.solved, sol.reason
    assert sol.stats.task_replans >= 1 and any("cereal" in f for f in sol.stats.failures), sol.stats.failures
    assert sol.actions[0] == "(moveto cereal)"


def test_a_grasp_blocked_by_a_neighbour_replans_from_before_its_approach(two):
    """Problem 2000002: the cereal box stands where the fingers must close on the milk
    carton. The grasp's refinement fails and names the cereal; the replan starts where
    the hand had not yet come over the milk, so the plan goes to the cereal first, with
    no approach to the milk that it then leaves."""
    domain, solver = two
    sol = solver.solve(domain.sample_problem(2_000_002), seed=2_000_002)
    assert sol.solved, sol.reason
    assert any(f.startswith("(grasp milk)") and "cereal" in f for f in sol.stats.failures), sol.stats.failures
    assert sol.actions[0] == "(moveto cereal)"
    names = [parse_action(a)[0] for a in sol.actions]
    assert all(not (a == b == "moveto") for a, b in zip(names, names[1:])), sol.actions
    # the planner's view: an approach is no place to replan from; a put-down object is
    world = domain.initial_world(domain.sample_problem(2_000_002))
    assert domain.is_stable(world)
    for step in sol.steps:
        world = domain.apply(world, step.action, step.traj)
        assert domain.is_stable(world) == (parse_action(step.action)[0] == "putdown")


def test_video_of_an_executed_plan(tmp_path):
    import imageio.v2 as imageio

    from tamprl.rendering import osmesa_available

    if not osmesa_available():
        pytest.skip("no OSMesa: apt-get install -y libosmesa6")
    out = tmp_path / "can.mp4"
    proc = subprocess.run([sys.executable, "-m", "tamprl.cli", "plan", "--domain", "robosuite-pickplace", "--objects",
                           "can", "--seed", "1", "--video", str(out), "--json"], capture_output=True, text=True,
                          timeout=600)
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["solved"] and summary["video_frames"] == summary["control_steps"] + 1
    frames = [f for f in imageio.get_reader(str(out), format="FFMPEG")]  # list() asks len(): inf for a stream
    assert len(frames) == summary["video_frames"] and frames[0].shape == (128, 128, 3)
    assert np.std(frames[0]) > 10  # a picture, not a blank


@pytest.mark.parametrize("args, says", [
    (["--objects", "spoon"], "unknown object 'spoon'"),
    (["--objects", "can,can"], "names an object twice"),
    (["--objects", "can", "robot=Panda"], "domain.robot"),
])
def test_bad_input_exits_2_and_says_what(args, says):
    proc = subprocess.run([sys.executable, "-m", "tamprl.cli", "plan", "--domain", "robosuite-pickplace", *args],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and says in proc.stderr, proc.stderr[-1000:]


@pytest.mark.parametrize("obj", ["milk", "cereal"])
def test_a_grasp_from_a_turned_approach_turns_to_the_grasp_yaw(two, obj):
    """A learner that arrives above a carton with its wrist 23 degrees off (the handoff
    collection starts the expert there): the expert's grasp ends on the carton's nearest
    grasp yaw, at the grasp point."""
    from tamprl.domains.robosuite_pickplace.motion import nearest_grasp_yaw
    from tamprl.tamp.solver import TAMPStats

    domain, solver = two
    world = domain.initial_world(domain.sample_problem(1))
    rng = np.random.default_rng(0)
    moveto, _ = solver.refine(world, f"(moveto {obj})", rng, TAMPStats())
    assert moveto is not None
    world = domain.apply(world, moveto.action, moveto.traj)
    i = world.index(obj)
    _, R0 = domain.arm.site(world.robot[:7])
    yaw0 = float(np.arctan2(R0[0][1, 0], R0[0][0, 0]))
    world.robot[6] += 0.4  # the last joint turns the hand about its downward axis
    grasp, violations = solver.refine(world, f"(grasp {obj})", rng, TAMPStats())
    assert grasp is not None, violations
    p, R = domain.arm.site(grasp.traj[-1, :7])
    yaw = float(np.arctan2(R[0][1, 0], R[0][0, 0]))
    want = nearest_grasp_yaw(world, i, yaw)
    assert abs(np.sin(yaw - want)) < 0.01 and abs(np.sin(yaw - yaw0)) < 0.05  # back on the face it approached
    assert np.abs(p[0] - (world.obj_pos[i] + np.array([0.0, 0.0, scene.GRASP_HEIGHT[obj]]))).max() < 2.5e-3


def test_the_neighbour_rule_turns_the_grasp_across_the_neighbour_and_off_keeps_the_hands_yaw(two):
    """The cereal box 8 cm from the milk carton along the carton's x axis: the rule closes
    the fingers across the line to it; with ``neighbour_yaw`` off the first yaw is the
    allowed one nearest the hand's, whatever stands beside (what π_lo sees with
    motion_inputs=robot)."""
    from tamprl.domains.robosuite_pickplace.motion import grasp_yaws
    from tamprl.domains.robosuite_pickplace.kinematics import quat_to_mat
    from tamprl.domains.robosuite_pickplace.world import yaw_of

    domain, _ = two
    world = domain.initial_world(domain.sample_problem(0))
    m, c = world.index("milk"), world.index("cereal")
    base = yaw_of(quat_to_mat(world.obj_quat[m]))
    world.obj_pos[c, :2] = world.obj_pos[m, :2] + 0.08 * np.array([np.cos(base), np.sin(base)])
    hand = base + 0.2
    with_rule = grasp_yaws(world, m, hand)
    without = grasp_yaws(world, m, hand, neighbour=False)
    assert abs(np.cos(with_rule[0] - base)) < 1e-6  # the fingers close across the base-to-neighbour line
    assert abs(np.sin(without[0] - base)) < 1e-6 and abs(without[0] - hand) <= np.pi / 2
    assert sorted(np.round(np.mod(with_rule, np.pi), 6)) == sorted(np.round(np.mod(without, np.pi), 6))
    world.obj_pos[c, :2] = world.obj_pos[m, :2] + 0.3 * np.array([np.cos(base), np.sin(base)])
    assert np.allclose(grasp_yaws(world, m, hand), without)  # no neighbour within NEIGHBOUR_XY: the same


def test_retime_with_stop_decel_runs_at_speed_then_slows_into_the_last_waypoint():
    from tamprl.domains.robosuite_pickplace.execute import TRACK_SPEED, retime

    dt, decel = 0.05, 2.5
    path = np.zeros((4, 7))
    path[:, 0] = [0.0, 0.3, 0.3, 0.7]  # a repeated waypoint adds no stop
    path[:, 3] = [0.0, -0.1, -0.1, -0.2]
    ref = retime(path, dt, decel=decel)
    assert np.allclose(ref[0], path[0]) and np.allclose(ref[-1], path[-1])
    steps = np.max(np.abs(np.diff(ref, axis=0)), axis=1) / dt  # the fastest joint's speed per step
    assert steps.max() <= TRACK_SPEED + 1e-9 and np.all(np.diff(ref[:, 0]) > 0)
    left = np.max(np.abs(ref[:-1] - path[-1]), axis=1)  # how far the path still goes, per step
    assert np.all(steps <= np.sqrt(2 * decel * left) + 1e-9)  # the speed is bounded by the distance left
    plain = retime(path, dt)
    plain_steps = np.max(np.abs(np.diff(plain, axis=0)), axis=1) / dt
    # the same speeds until the slowing, and the plain path's full speed to its end
    assert steps[0] == pytest.approx(plain_steps[0]) and steps[-1] < 0.5 * plain_steps[-1]
    assert plain_steps[-1] == pytest.approx(TRACK_SPEED) and len(ref) >= len(plain)  # the slowing costs steps


def test_stop_decel_slows_the_expert_near_an_actions_end(two, two_runs):
    """The expert's commands (π_lo's labels) near the end of an approach: full speed
    until the last waypoint without ``stop_decel``, a speed that falls with the distance
    left with it."""
    from tamprl.domains.robosuite_pickplace import sim
    from tamprl.domains.robosuite_pickplace.execute import StepProgram, normalized, robosuite_action

    domain, _ = two
    problem, step = two_runs[0].problem, two_runs[0].solution.steps[0]
    assert parse_action(step.action)[0] == "moveto"
    env = domain.env
    near = {}
    for decel in (0.0, 1.0):
        domain.set_scene(env, problem)
        adapter = sim.JointVelocityAction.for_env(env)  # it integrates from the arm's state
        prog = StepProgram(step.traj, 1.0 / env.control_freq, decel)
        speeds = []
        while (cmd := prog.command(sim.arm_q(env), sim.gripper_q(env))) is not None:
            if np.max(np.abs(sim.arm_q(env) - step.traj[-1, :7])) < 0.03:
                speeds.append(np.max(np.abs(cmd[:7])))
            env.step(robosuite_action(adapter, normalized(cmd)))
        near[decel] = max(speeds)
    assert near[1.0] < 0.7 * near[0.0], near
