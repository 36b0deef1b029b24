"""Benchmark SCO refinements: QP structure built once per problem against every iteration.

Refines each action of a straightforward plan (grasp, transfer, place per object) of
sampled 2D problems, the way a motion node does, with two solvers alternated on the
same problems: the reference (``SCOConfig(reuse_structure=False)``: Jacobian indices
and QP matrices rebuilt from COO triplets at every iteration) and the default
(``tamprl/motion/qp_layout.py``: built once, matrices assembled in CSC directly).
Prints the median over repeats of the milliseconds an action, the ratio (reference
over default) and how many refinements came out identical (trajectory, iterations
and QP count); they all should.

    python tools/bench_sco.py --objects 1,2,5 --problems 10 --repeats 3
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

from bench_qp import refinement_problems  # noqa: E402  (tools/ is the script's folder)


def _time(solver, problems) -> tuple[float, list]:
    t0 = time.perf_counter()
    results = [solver.solve(p) for p in problems]
    return time.perf_counter() - t0, results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="1,2,5")
    ap.add_argument("--problems", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    from tamprl.motion.config import SCOConfig
    from tamprl.motion.sco import SCOSolver

    rows = []
    for n_obj in [int(x) for x in args.objects.split(",")]:
        domain, items = refinement_problems(args.problems, n_obj)
        problems = [domain.motion_problem(world, action) for world, action in items]
        ref, new = SCOSolver(SCOConfig(reuse_structure=False)), SCOSolver(SCOConfig())
        times = {"reference": [], "reused": []}
        for _ in range(args.repeats):
            t_ref, res_ref = _time(ref, problems)
            t_new, res_new = _time(new, problems)
            times["reference"].append(t_ref)
            times["reused"].append(t_new)
        same = sum(np.array_equal(a.traj, b.traj) and (a.iterations, a.qp_solves) == (b.iterations, b.qp_solves)
                   for a, b in zip(res_ref, res_new))
        ms = {k: 1000 * statistics.median(v) / len(problems) for k, v in times.items()}
        rows.append({"objects": n_obj, "actions": len(problems), "qps": sum(r.qp_solves for r in res_new),
                     "iterations": float(np.mean([r.iterations for r in res_new])),
                     "ms_reference": ms["reference"], "ms_reused": ms["reused"],
                     "ratio": ms["reference"] / ms["reused"], "identical": same})
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"# SCO refinements, {args.problems} problems per size, median of {args.repeats} repeats, one core")
    print("| objects | actions | QPs | SCO it/action | reference ms/action | reused ms/action | ratio | identical |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['objects']} | {r['actions']} | {r['qps']} | {r['iterations']:.1f} | {r['ms_reference']:.2f} | "
              f"{r['ms_reused']:.2f} | {r['ratio']:.2f}x | {r['identical']}/{r['actions']} |")


if __name__ == "__main__":
    main()
