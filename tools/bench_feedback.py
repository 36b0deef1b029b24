"""Benchmark motion feedback: SCO cold against SCO warm-started from π_lo (paper 3.3).

For N sampled problems of the checkpoint's domain, each action of the cold TAMP solution
is refined twice from the same start state: from the domain's own initialization (cold),
and from the domain's rollout of the checkpoint's π_lo (``Domain.policy_warm_start``:
MuJoCo in 2D, the kinematic rollout in robosuite), resampled to the horizon, with the
rollout-deviation cost (warm). Refinement time is SCO's; the rollout's own time is
reported beside it, and ``net`` is cold / (warm + rollout): the whole cost of a refined
plan with feedback. In 2D the same rollout also runs through the torch modules (the
reference of the NumPy π_lo it runs, :mod:`tamprl.domains.pickplace2d.motion_numpy`).
The table gives per-action medians by schema and the median over problems of a
problem's whole refinement (the sum over its actions); ``speedup`` and ``net_speedup``
in the JSON are the latter, as ratios of those medians. The paper reports 2x (RoboSuite) and 2.6x (RoboDesk).

    python tools/bench_feedback.py --checkpoint assets/checkpoints/pickplace2d/2obj-nofeedback.pt --problems 20 [--json]
    python tools/bench_feedback.py --checkpoint runs/rs-cm-motion/checkpoint.pt --problems 20   # a run's checkpoint
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402


def torch_columns(torch_ms: float, numpy_ms: float) -> str:
    """The torch reference's columns: its time and the NumPy rollout's gain (2D only)."""
    if torch_ms != torch_ms:  # no torch reference (nan)
        return f"{'-':>10}{'-':>8}"
    return f"{torch_ms:>10.1f}{torch_ms / max(numpy_ms, 1e-9):>7.2f}x"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--seed", type=int, default=3_000_000, help="first problem seed")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    from tamprl.policies.cpu import small_net_cpu_mode

    small_net_cpu_mode()

    from tamprl.tamp.run import make_solver
    from tamprl.tamp.solver import TAMPStats
    from tamprl.training.checkpoints import load_policy

    policy, recipe = load_policy(args.checkpoint)
    domain = recipe.make_domain()
    solver = make_solver(domain)  # the recipe's planner settings (domain.clearance)
    warm = domain.policy_warm_start(policy)
    if warm is None:
        raise SystemExit(f"{args.checkpoint}: domain {domain.name} has no motion-feedback rollout (policy_warm_start)")
    # 2D's rollout runs a NumPy copy of π_lo; the same rollout through the torch modules is its reference
    warm_torch = domain.reference_warm_start(policy)
    rows = []
    for seed in tqdm(range(args.seed, args.seed + args.problems), desc="problems", disable=args.json):
        problem = domain.sample_problem(seed, evaluation=True)
        sol = solver.solve(problem, seed=seed)
        world = solver.domain.initial_world(problem)
        for step in sol.steps:
            row = {"schema": step.action.strip("()").split()[0], "problem": seed}
            s = TAMPStats()
            t = time.perf_counter()
            cold, _ = solver.refine(world, step.action, np.random.default_rng(seed), s)
            row.update(cold_s=time.perf_counter() - t, cold_it=s.sco_iterations, cold_ok=cold is not None)
            t = time.perf_counter()
            path = warm(world, step.action)
            row["rollout_s"] = time.perf_counter() - t
            t = time.perf_counter()
            if warm_torch is not None:
                warm_torch(world, step.action)
            row["rollout_torch_s"] = time.perf_counter() - t if warm_torch is not None else float("nan")
            s = TAMPStats()
            t = time.perf_counter()
            hot, _ = solver.refine(world, step.action, np.random.default_rng(seed), s, reference=path, init=path)
            row.update(warm_s=time.perf_counter() - t, warm_it=s.sco_iterations, warm_ok=hot is not None)
            rows.append(row)
            world = solver.domain.apply(world, step.action, step.traj)

    def summary(rs):
        med = lambda k: statistics.median(r[k] for r in rs)  # noqa: E731
        return {
            "actions": len(rs),
            "median_cold_ms": 1000 * med("cold_s"), "median_warm_ms": 1000 * med("warm_s"),
            "speedup": med("cold_s") / max(med("warm_s"), 1e-12),
            "net_speedup": med("cold_s") / max(med("warm_s") + med("rollout_s"), 1e-12),
            "iterations_without": med("cold_it"), "iterations_with": med("warm_it"),
            "solved_without": float(np.mean([r["cold_ok"] for r in rs])),
            "solved_with": float(np.mean([r["warm_ok"] for r in rs])),
            "median_rollout_ms": 1000 * med("rollout_s"),
            "median_rollout_torch_ms": 1000 * med("rollout_torch_s"),
        }

    per_problem = {}
    for r in rows:
        p = per_problem.setdefault(r["problem"], {"cold_s": 0.0, "warm_s": 0.0, "rollout_s": 0.0,
                                                   "rollout_torch_s": 0.0})
        for k in p:
            p[k] += r[k]
    problems = list(per_problem.values())

    print(f"# motion feedback, {domain.name}, objects {domain.config.objects}, {args.problems} problems (seeds {args.seed}..), "
          f"checkpoint {args.checkpoint}; net = cold / (warm + rollout)")
    print(f"{'schema':<18}{'actions':>8}{'cold ms':>9}{'warm ms':>9}{'speedup':>9}{'net':>8}{'it cold':>9}{'it warm':>9}"
          f"{'ok cold':>9}{'ok warm':>9}{'rollout ms':>12}{'torch ms':>10}{'numpy':>8}")
    groups = {s: [r for r in rows if r["schema"] == s] for s in dict.fromkeys(r["schema"] for r in rows)}
    groups["all"] = rows
    for name, rs in groups.items():
        m = summary(rs)
        print(f"{name:<18}{m['actions']:>8}{m['median_cold_ms']:>9.1f}{m['median_warm_ms']:>9.1f}{m['speedup']:>8.2f}x"
              f"{m['net_speedup']:>7.2f}x"
              f"{m['iterations_without']:>9.1f}{m['iterations_with']:>9.1f}{m['solved_without']:>9.2f}"
              f"{m['solved_with']:>9.2f}{m['median_rollout_ms']:>12.1f}"
              f"{torch_columns(m['median_rollout_torch_ms'], m['median_rollout_ms'])}")
    pmed = lambda k: statistics.median(p[k] for p in problems)  # noqa: E731
    print(f"{'per problem':<18}{len(problems):>8}{1000 * pmed('cold_s'):>9.1f}{1000 * pmed('warm_s'):>9.1f}"
          f"{pmed('cold_s') / max(pmed('warm_s'), 1e-12):>8.2f}x"
          f"{pmed('cold_s') / max(pmed('warm_s') + pmed('rollout_s'), 1e-12):>7.2f}x{'':>36}{1000 * pmed('rollout_s'):>12.1f}"
          f"{torch_columns(1000 * pmed('rollout_torch_s'), 1000 * pmed('rollout_s'))}")
    if args.json:
        out = summary(rows)
        out["speedup_per_action"] = out.pop("speedup")
        # The headline: a problem's refinement (all its actions), median over problems.
        out["speedup"] = pmed("cold_s") / max(pmed("warm_s"), 1e-12)
        out["net_speedup"] = pmed("cold_s") / max(pmed("warm_s") + pmed("rollout_s"), 1e-12)
        out["median_problem_cold_ms"] = 1000 * pmed("cold_s")
        out["median_problem_warm_ms"] = 1000 * pmed("warm_s")
        out["median_problem_rollout_ms"] = 1000 * pmed("rollout_s")
        out["median_problem_rollout_torch_ms"] = 1000 * pmed("rollout_torch_s")
        print(json.dumps(out))


if __name__ == "__main__":
    main()
