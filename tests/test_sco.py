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


def _same_csc(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return (a.shape == b.shape and np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
            and np.array_equal(a.data, b.data) and a.indices.dtype == b.indices.dtype)


def test_reused_qp_structure_gives_the_reference_qps_and_steps():
    """With the Jacobian indices and QP sparsity built once per problem (qp_layout.py),
    SCO hands the backend the very matrices the per-iteration COO build gives, and so
    takes the same steps: on a 2-object problem's six refinements (walls, clearances,
    step limits, a grasp's equalities), QP for QP and trajectory for trajectory."""
    from tamprl.domains.pickplace2d.domain import PickPlace2DDomain
    from tamprl.domains.pickplace2d.world import sample_problem

    domain = PickPlace2DDomain()
    fast = SCOSolver(SCOConfig(), capture_qps=True)
    ref = SCOSolver(SCOConfig(reuse_structure=False), capture_qps=True)
    prob = sample_problem(2, 3)
    world, qps = prob.world, 0
    for o, t in sorted(prob.goal.items()):
        for action in (f"(moveto-and-grasp {o})", f"(transfer {o} {t})", f"(place-and-retreat {o} {t})"):
            p = domain.motion_problem(world, action)
            a, b = ref.solve(p), fast.solve(p)
            assert a.success and b.success, action
            assert np.array_equal(a.traj, b.traj) and (a.iterations, a.qp_solves) == (b.iterations, b.qp_solves)
            assert len(a.qps) == len(b.qps) > 0
            for qa, qb in zip(a.qps, b.qps):
                P, q, G, h, A, bb, lb, ub = qa
                P2, q2, G2, h2, A2, bb2, lb2, ub2 = qb
                assert _same_csc(P, P2) and _same_csc(G, G2) and _same_csc(A, A2)
                for x, y in ((q, q2), (h, h2), (bb, bb2), (lb, lb2), (ub, ub2)):
                    assert (x is None and y is None) or np.array_equal(x, y)
                qps += 1
            world = domain.apply(world, action, b.traj)
    assert qps >= 12


def test_repeated_jacobian_entries_fall_back_to_scipy_conversion():
    """Two entries at one position are summed by scipy's COO conversion; the direct CSC
    build cannot represent that, so the layout is not ``direct`` (SCO then builds the
    QP matrices through scipy). Without repeats, the direct A equals scipy's."""
    import scipy.sparse as sp

    from tamprl.motion.qp_layout import QPLayout, RowLayout

    rows, cols = np.array([0, 1, 0]), np.array([2, 0, 2])
    layout = QPLayout()
    layout.set(RowLayout(rows, cols, 2), RowLayout(np.array([0]), np.array([1]), 1), 3)
    assert not layout.direct
    layout.set(RowLayout(rows[:2], cols[:2], 2), RowLayout(np.array([0]), np.array([1]), 1), 3)
    assert layout.direct
    A = layout.equality_matrix(np.array([5.0, 7.0]), 3, 5)  # ns = 2 * 2 eq slacks + 1 ineq slack
    expect = sp.csc_matrix((np.array([5.0, 7.0, -1, -1, 1, 1]), (np.array([0, 1, 0, 1, 0, 1]),
                                                                 np.array([2, 0, 3, 4, 5, 6]))), shape=(2, 8))
    assert _same_csc(A, expect)


def test_a_block_whose_row_count_changes_is_a_clear_error():
    """The reused layout assumes each block's rows are fixed; one that is not says so."""
    calls = []

    def shifty(poses):
        calls.append(1)
        m = 1 if len(calls) == 1 else 2
        return np.full((len(poses), m), 0.5), np.ones((len(poses), m, poses.shape[1])), [("x",)] * m

    p = problem()
    p.blocks.append(ConstraintBlock("shifty", ("x",), "eq", shifty, np.array([T - 1]), np.array([0.0])))
    with pytest.raises(ValueError, match="must not depend on the trajectory"):
        SCOSolver().solve(p)
    calls.clear()
    assert not SCOSolver(SCOConfig(reuse_structure=False)).solve(p).success  # the reference path copes
