"""Penalty SQP on small real problems: every QP goes through qpsolvers."""

import numpy as np
import pytest

from tamprl.core.predicate import ConstraintBlock
from tamprl.core.schema import Condition
from tamprl.motion import SCOConfig, SCOSolver, TrajectoryProblem

T = 12


def disc_avoid(centre, radius, label="obs"):
    centre = np.asarray(centre, float)

    def fn(poses):
        diff = poses[:, :2] - centre
        dist = np.linalg.norm(diff, axis=1)
        jac = np.zeros((len(poses), 1, poses.shape[1]))
        jac[:, 0, :2] = -diff / dist[:, None]
        return (radius - dist)[:, None], jac, [(label,)]

    return fn


def reach(goal):
    goal = np.asarray(goal, float)

    def fn(poses):
        jac = np.zeros((len(poses), 2, poses.shape[1]))
        jac[:, 0, 0] = jac[:, 1, 1] = 1.0
        return poses[:, :2] - goal, jac, [("goal",), ("goal",)]

    return fn


def mid_window():
    times, alphas = Condition(None, (), "mid").window(T)
    return times, alphas


def problem(obstacle=(2.5, 0.05), radius=1.0, goal=(5.0, 0.0), **kw):
    init = np.zeros((T, 3))
    init[:, 0] = np.linspace(0.0, 4.0, T)  # ends short of the goal: SCO must fix it
    fixed = np.zeros((T, 3), bool)
    fixed[0] = True
    times, alphas = mid_window()
    blocks = [
        ConstraintBlock("avoid", ("obs",), "ineq", disc_avoid(obstacle, radius), times, alphas),
        ConstraintBlock("reach", ("goal",), "eq", reach(goal), np.array([T - 1]), np.array([0.0])),
    ]
    return TrajectoryProblem(init=init, blocks=blocks, fixed=fixed, **kw)


def dense_min_distance(traj, centre):
    a = np.linspace(0, 1, 20)[:, None, None]
    dense = ((1 - a) * traj[None, :-1, :2] + a * traj[None, 1:, :2]).reshape(-1, 2)
    return np.linalg.norm(dense - np.asarray(centre), axis=1).min()


@pytest.mark.parametrize("solver", ["piqp", "osqp", "clarabel"])
def test_avoids_obstacle_and_reaches_goal(solver):
    res = SCOSolver(SCOConfig(qp_solver=solver)).solve(problem(max_step=np.array([1.0, 1.0, 1.0])))
    assert res.success, res.message
    assert np.allclose(res.traj[-1, :2], [5.0, 0.0], atol=1e-3)
    assert np.allclose(res.traj[0], 0.0)  # the start is fixed
    assert dense_min_distance(res.traj, (2.5, 0.05)) > 0.95
    assert res.iterations >= 2 and res.qp_solves >= res.iterations


def test_step_limit_is_enforced():
    res = SCOSolver().solve(problem(max_step=np.array([0.5, 0.5, 0.5])))
    assert res.success
    assert np.abs(np.diff(res.traj, axis=0)).max() <= 0.5 + 1e-3


def test_infeasible_reports_violated_predicate():
    # The goal lies inside the obstacle: no trajectory satisfies both.
    res = SCOSolver(SCOConfig(max_iter=30)).solve(problem(obstacle=(5.0, 0.0), radius=1.0))
    assert not res.success
    names = {v.predicate for v in res.violations}
    assert names & {"avoid", "reach"}
    v = res.violations[0]
    assert v.amount > 1e-3 and v.timesteps and max(v.timesteps) <= T - 1
    assert "at t=" in str(v)


def test_a_start_inside_an_obstacle_is_forgiven_on_the_first_segment_only():
    """A robot that has run into something starts inside its clearance: no trajectory
    can mend a fixed start, so that violation is forgiven at t = 0 and fades out by
    t = 1; from there on the obstacle is kept out as usual."""
    start = np.array([2.0, 0.0, 0.0])
    obstacle = np.array([2.6, 0.2])  # off the straight line, so SCO can tell which way round
    p = problem(obstacle=obstacle, radius=1.0, max_step=np.array([1.0, 1.0, 1.0]))
    p.init[:, :2] = np.linspace(start[:2], [5.0, 0.0], T)
    p.init[:, 2] = 0.0
    res = SCOSolver().solve(p)
    assert res.success, res.message
    assert np.allclose(res.traj[0], start)
    after = res.traj[1:]
    assert np.linalg.norm(after[:, :2] - obstacle, axis=1).min() > 0.99  # clear from t = 1 on
    # the forgiven amount is the start's own violation, not a blanket pass
    v0 = 1.0 - np.linalg.norm(start[:2] - obstacle)
    block = p.blocks[0].forgiving_start(start)
    vals = block.fn(block.sample_poses(np.tile(start, (T, 1))))[0][:, 0]
    assert np.isclose(vals[0], 0.0) and np.isclose(vals.max(), v0)
    # a start that violates nothing leaves the block as it was
    assert p.blocks[0].forgiving_start(np.zeros(3)) is p.blocks[0]


def test_rollout_deviation_pulls_toward_reference_shape():
    # Reference: a rollout that bulges upward; the deviation cost should follow it.
    ref = np.zeros((T, 3))
    ref[:, 0] = np.linspace(0.0, 5.0, T)
    ref[:, 1] = 1.5 * np.sin(np.linspace(0.0, np.pi, T))
    free = problem(obstacle=(50.0, 50.0), radius=0.1)
    plain = SCOSolver().solve(free)
    guided = SCOSolver(SCOConfig(deviation_weight=5.0)).solve(
        TrajectoryProblem(free.init, free.blocks, free.fixed, reference=ref)
    )
    assert plain.success and guided.success
    assert np.abs(plain.traj[:, 1]).max() < 1e-3  # smoothness alone: a straight line
    assert guided.traj[T // 2, 1] > 0.5  # the rollout's bulge survives


def test_warm_start_from_solution_converges_immediately():
    solver = SCOSolver()
    first = solver.solve(problem(max_step=np.array([1.0, 1.0, 1.0])))
    warm = problem(max_step=np.array([1.0, 1.0, 1.0]))
    warm.init = first.traj.copy()
    second = solver.solve(warm)
    assert second.success
    assert second.iterations < first.iterations


def test_unknown_qp_backend_is_a_clear_error():
    with pytest.raises(Exception, match="nope"):
        SCOSolver(SCOConfig(qp_solver="nope", qp_fallback=None)).solve(problem())
