"""Benchmark the whole TAMP solver on sampled 2D problems (plan, refine, execute).

Prints, per object count: solved %, executed-to-goal % (judged in MuJoCo), median and
p90 seconds per problem, SCO iterations per action, and plans per minute per core
next to the paper's system (1600 plans in 2 h on ~18 motion processes, about 0.74
plans per minute per process, at 5 objects).

    python tools/bench_tamp.py --problems 100 --objects 1,2,5
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import warnings  # noqa: E402
from multiprocessing import get_context  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

PAPER_PLANS_PER_MIN_PER_PROC = 1600 / (120 * 18)
_PLANNER: tuple[str, str | None] = ("ff", None)  # (planner, qp_solver) of this worker's solvers
_SOLVERS: dict = {}  # object count -> solver (its domain's objects setting samples the problems)


def _init(planner: str, qp_solver: str | None) -> None:
    global _PLANNER
    warnings.filterwarnings("ignore")
    _PLANNER = (planner, qp_solver)


def _solver(n: int):
    if n not in _SOLVERS:
        from tamprl.domains import make_domain
        from tamprl.tamp.run import make_solver

        _SOLVERS[n] = make_solver(make_domain("pickplace2d", {"objects": n}), *_PLANNER)
    return _SOLVERS[n]


def _run(job: tuple[int, int]) -> dict:
    from tamprl.tamp.run import plan_and_execute

    n, seed = job
    return plan_and_execute(_solver(n), seed).summary()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=100)
    ap.add_argument("--objects", default="1,2,5")
    ap.add_argument("--seed", type=int, default=0, help="first problem seed")
    ap.add_argument("--planner", default="ff")
    ap.add_argument("--qp-solver", default=None)
    ap.add_argument("--workers", type=int, default=1, help="processes (one core each)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON on the last line")
    args = ap.parse_args()
    counts = [int(x) for x in args.objects.split(",")]
    rows = []
    ctx = get_context("spawn")
    with ctx.Pool(args.workers, initializer=_init, initargs=(args.planner, args.qp_solver)) as pool:
        for n in counts:
            jobs = [(n, args.seed + i) for i in range(args.problems)]
            res = list(tqdm(pool.imap(_run, jobs), total=len(jobs), desc=f"{n} objects", leave=False))
            t = np.array([r["total_s"] for r in res])
            its = np.array([r["sco_iterations_per_action"] for r in res if r["solved"]])
            failures = [(r["seed"], r["reason"]) for r in res if not r["executed_success"]]
            rows.append(
                {
                    "objects": n,
                    "problems": len(res),
                    "solved_pct": 100.0 * np.mean([r["solved"] for r in res]),
                    "executed_pct": 100.0 * np.mean([r["executed_success"] for r in res]),
                    "median_s": float(np.median(t)),
                    "p90_s": float(np.percentile(t, 90)),
                    "median_refine_s": float(np.median([r["refine_s"] for r in res])),
                    "median_execute_s": float(np.median([r["execute_s"] for r in res])),
                    "sco_its_per_action": float(np.median(its)) if len(its) else float("nan"),
                    "replans_mean": float(np.mean([r["task_replans"] for r in res])),
                    "plans_per_min_per_core": 60.0 * np.mean([r["executed_success"] for r in res]) / np.mean(t),
                    "failures": failures[:10],
                }
            )
    print(f"# TAMP 2D pick-place, planner={args.planner}, seeds {args.seed}..{args.seed + args.problems - 1}, one core per process")
    hdr = (
        f"{'objects':>7}{'solved%':>9}{'exec%':>8}{'median s':>10}{'p90 s':>8}{'refine s':>10}"
        f"{'exec s':>8}{'SCO it/act':>11}{'replans':>9}{'plans/min/core':>16}{'vs paper':>10}"
    )
    print(hdr)
    for r in rows:
        print(
            f"{r['objects']:>7}{r['solved_pct']:>9.1f}{r['executed_pct']:>8.1f}{r['median_s']:>10.2f}{r['p90_s']:>8.2f}"
            f"{r['median_refine_s']:>10.2f}{r['median_execute_s']:>8.2f}{r['sco_its_per_action']:>11.1f}"
            f"{r['replans_mean']:>9.2f}{r['plans_per_min_per_core']:>16.1f}"
            + (f"{r['plans_per_min_per_core'] / PAPER_PLANS_PER_MIN_PER_PROC:>9.0f}x" if r["objects"] == 5 else f"{'-':>10}")
        )
    for r in rows:
        for seed, reason in r["failures"]:
            print(f"# {r['objects']} objects, seed {seed}: {reason}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
