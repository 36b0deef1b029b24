"""Benchmark qpsolvers backends on QPs captured from tamprl's own SCO.

Two tables: (1) each captured QP solved by every backend (median ms, worst constraint
residual, objective gap to the best backend, failures); (2) whole refinements with
each backend as the SCO setting (median ms per action, SCO iterations, solved %).
Ratios are against the reference backend (--reference, default: the current default).

    python tools/bench_qp.py --problems 4 --objects 5
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import qpsolvers

from tamprl.domains.pickplace2d.domain import PickPlace2DDomain
from tamprl.domains.pickplace2d.world import sample_problem
from tamprl.motion.config import DEFAULT_QP_SOLVER, SCOConfig
from tamprl.motion.sco import SCOSolver

warnings.filterwarnings("ignore")


def plan_actions(goal: dict[str, str]) -> list[str]:
    out = []
    for o, t in sorted(goal.items()):
        out += [f"(moveto-and-grasp {o})", f"(transfer {o} {t})", f"(place-and-retreat {o} {t})"]
    return out


def refinement_problems(n_problems: int, n_objects: int):
    """(world, action) pairs along a straightforward plan of each sampled problem."""
    domain = PickPlace2DDomain()
    solver = SCOSolver(SCOConfig(qp_solver=DEFAULT_QP_SOLVER))
    out = []
    for seed in range(n_problems):
        prob = sample_problem(n_objects, seed)
        world = prob.world
        for action in plan_actions(prob.goal):
            out.append((world, action))
            res = solver.solve(domain.motion_problem(world, action))
            world = domain.apply(world, action, res.traj)
    return domain, out


def residual(qp, x) -> float:
    P, q, G, h, A, b, lb, ub = qp
    r = 0.0
    if G is not None:
        r = max(r, float(np.max(G @ x - h, initial=0.0)))
    if A is not None:
        r = max(r, float(np.max(np.abs(A @ x - b), initial=0.0)))
    r = max(r, float(np.max(lb - x, initial=0.0)), float(np.max(x - ub, initial=0.0)))
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=3)
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--max-qps", type=int, default=300, help="QPs to time in table 1")
    ap.add_argument("--reference", default=DEFAULT_QP_SOLVER)
    args = ap.parse_args()
    backends = [s for s in ("osqp", "piqp", "daqp", "clarabel", "highs", "proxqp") if s in qpsolvers.available_solvers]
    domain, items = refinement_problems(args.problems, args.objects)

    capture = SCOSolver(SCOConfig(qp_solver=args.reference), capture_qps=True)
    qps = []
    for world, action in items:
        qps += capture.solve(domain.motion_problem(world, action)).qps
    rng = np.random.default_rng(0)
    if len(qps) > args.max_qps:
        qps = [qps[i] for i in sorted(rng.choice(len(qps), args.max_qps, replace=False))]
    sizes = [qp[0].shape[0] for qp in qps]
    rows = [qp[0].shape[0] + (0 if qp[2] is None else qp[2].shape[0]) for qp in qps]
    print(
        f"# {len(qps)} QPs captured from SCO on {len(items)} refinements "
        f"({args.problems} problems x {args.objects} objects): variables median {int(np.median(sizes))} "
        f"(max {max(sizes)}), variables+inequalities median {int(np.median(rows))}"
    )
    times, objs, res, fails = {}, {}, {}, {}
    for s in backends:
        t, o, r, f = [], [], [], 0
        for qp in qps:
            P, q, G, h, A, b, lb, ub = qp
            t0 = time.perf_counter()
            x = qpsolvers.solve_qp(P, q, G, h, A, b, lb, ub, solver=s)
            t.append(time.perf_counter() - t0)
            if x is None or not np.all(np.isfinite(x)):
                f += 1
                o.append(np.nan)
                r.append(np.nan)
                continue
            o.append(0.5 * x @ (P @ x) + q @ x)
            r.append(residual(qp, x))
        times[s], objs[s], res[s], fails[s] = np.array(t), np.array(o), np.array(r), f
    best = np.nanmin(np.vstack([objs[s] for s in backends]), axis=0)
    ref_t = np.median(times[args.reference])
    print("\nTable 1: one QP per call (qpsolvers.solve_qp, sparse)")
    print(f"{'backend':<10}{'median ms':>10}{'p90 ms':>9}{'vs ' + args.reference:>10}{'max resid':>11}{'median obj gap':>16}{'fails':>7}")
    for s in backends:
        gap = np.nanmedian(np.abs(objs[s] - best) / np.maximum(1.0, np.abs(best)))
        print(
            f"{s:<10}{1e3 * np.median(times[s]):>10.2f}{1e3 * np.percentile(times[s], 90):>9.2f}"
            f"{np.median(times[s]) / ref_t:>9.2f}x{np.nanmax(res[s]):>11.1e}{gap:>16.1e}{fails[s]:>7}"
        )

    print("\nTable 2: whole refinements with the backend as the SCO setting")
    print(
        f"{'backend':<10}{'median ms/action':>17}{'mean ms':>9}{'mean vs ' + args.reference[:4]:>10}{'SCO its':>9}{'QPs':>6}"
        f"{'solved %':>10}{'cost vs best':>14}"
    )
    stats = {}
    for s in backends:
        solver = SCOSolver(SCOConfig(qp_solver=s))
        t, its, qn, ok, cost = [], [], [], 0, []
        for world, action in items:
            r = solver.solve(domain.motion_problem(world, action))
            t.append(r.time_s)
            its.append(r.iterations)
            qn.append(r.qp_solves)
            ok += r.success
            cost.append(r.cost if r.success else np.nan)
        stats[s] = (np.median(t), np.mean(t), np.median(its), np.median(qn), 100.0 * ok / len(items), np.array(cost))
    best_cost = np.nanmin(np.vstack([stats[s][5] for s in backends]), axis=0)
    for s in backends:
        m, mean, it, qn, ok, cost = stats[s]
        # smoothness cost of the refined trajectories relative to the best backend's (1.00 = as smooth)
        rel = np.nanmedian(cost / np.maximum(best_cost, 1e-9))
        print(
            f"{s:<10}{1e3 * m:>17.1f}{1e3 * mean:>9.1f}{mean / stats[args.reference][1]:>9.2f}x{it:>9.1f}{qn:>6.1f}"
            f"{ok:>10.1f}{rel:>14.3f}"
        )


if __name__ == "__main__":
    main()
