"""Benchmark the whole TAMP solver on seeded RoboSuite pick-place problems (plan, refine, execute).

Per object set (robosuite PickPlace, Sawyer, joint-velocity action): solved %, executed %
by robosuite's own bin test (``env._check_success()``) and by the authors' 0.12 m test,
median and p90 seconds per plan (solve only, and solve + execution in robosuite), the
median breakdown (task planning; SCO split into building the problem, FK/pose
constraints, collision constraints, QP solves and the rest; execution), SCO iterations
and seconds per action, replans and control steps; then the issue's targets (#31) with
the measured value, its ratio to the target and pass/fail, and the failed seeds.

The SCO split is timed inside this script only: each TrajectoryProblem's constraint
functions (``collision-free`` blocks -> collision, the others -> pose) and
``qpsolvers.solve_qp`` (what tamprl/motion/sco.py calls) are wrapped with perf_counter
accumulators; "build" is the domain's ``motion_problem`` (IK, collision-pair pruning);
"rest" is what is left of the solver's refine time (linearization bookkeeping, QP
assembly, line search). One core: BLAS threads are pinned to 1, one process by default.
Each process first solves one untimed warm-up problem per object set (seed 1000007): the
first builds the robosuite env and compiles robosuite's numba code.

    python tools/bench_tamp_robosuite.py --problems 100 --objects can cereal,milk all
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
import warnings  # noqa: E402
from multiprocessing import get_context  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

DEFAULT_SETS = ("can", "cereal,milk", "all")
# issue 31's targets on this 2-core machine
EXEC_TARGET_PCT = {"can": 99.0, "cereal,milk": 97.0, "all": 95.0}
MEDIAN_PLAN_TARGET_S = {"can": 2.0, "all": 10.0}
SCO_PER_ACTION_TARGET_S = 0.3
WARMUP_SEED = 10**6 + 7  # each process solves this once per object set before timing

_PLANNER: tuple[str, str | None] = ("ff", None)  # (planner, qp_solver) of this process's solvers
_SOLVERS: dict = {}  # object set -> solver (one domain per set per process)
_T: dict[str, float] = {}  # this problem's timers (seconds) and call counts


def _reset_timers() -> None:
    _T.clear()
    _T.update(build=0.0, pose=0.0, collision=0.0, qp=0.0, execute=0.0, pose_calls=0, collision_calls=0, qp_calls=0)


def _timed(fn, key: str):
    calls = key + "_calls"

    def wrapped(*a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            _T[key] += time.perf_counter() - t0
            _T[calls] += 1

    wrapped.__wrapped__ = fn
    return wrapped


def _install_qp_timer() -> None:
    """Time ``qpsolvers.solve_qp``: sco.py calls it as a module attribute, so patching
    the module (in this process, not on disk) catches the main solver and the fallback."""
    import qpsolvers

    if not hasattr(qpsolvers.solve_qp, "__wrapped__"):
        qpsolvers.solve_qp = _timed(qpsolvers.solve_qp, "qp")


def _instrument(domain) -> None:
    """Wrap this domain instance's motion_problem (build time) and every constraint
    block's fn of the problems it returns; and execute_plan (execution time)."""
    motion_problem, execute_plan = domain.motion_problem, domain.execute_plan

    def timed_problem(*a, **k):
        t0 = time.perf_counter()
        try:
            problem = motion_problem(*a, **k)
        finally:
            _T["build"] += time.perf_counter() - t0
        problem.blocks = [
            dataclasses.replace(b, fn=_timed(b.fn, "collision" if b.predicate == "collision-free" else "pose"))
            for b in problem.blocks
        ]
        return problem

    def timed_execute(*a, **k):
        t0 = time.perf_counter()
        try:
            return execute_plan(*a, **k)
        finally:
            _T["execute"] += time.perf_counter() - t0

    domain.motion_problem = timed_problem
    domain.execute_plan = timed_execute


_DOMAIN_EXTRA: dict = {}  # --domain KEY=VALUE settings, the same in every worker


def make_robosuite_domain(objects: str):
    from tamprl.domains import make_domain

    return make_domain("robosuite-pickplace", {**_DOMAIN_EXTRA, "objects": objects})


def _init(planner: str, qp_solver: str | None, domain_extra: dict | None = None) -> None:
    global _PLANNER
    warnings.filterwarnings("ignore")
    _PLANNER = (planner, qp_solver)
    _DOMAIN_EXTRA.update(domain_extra or {})
    _install_qp_timer()


def _solver(objects: str):
    if objects not in _SOLVERS:
        from tamprl.tamp.run import make_solver, plan_and_execute

        domain = make_robosuite_domain(objects)
        _instrument(domain)
        solver = make_solver(domain, *_PLANNER)
        # Warm-up, untimed: the first problem builds the robosuite env (robosuite's numba
        # code compiles, 2-7 s) and the arm model; a seed outside the benchmark's.
        try:
            plan_and_execute(solver, WARMUP_SEED)
        except Exception:
            pass
        _SOLVERS[objects] = solver
    return _SOLVERS[objects]


def _run(job: tuple[str, int]) -> dict:
    from tamprl.tamp.run import plan_and_execute

    objects, seed = job
    solver = _solver(objects)
    _reset_timers()
    t0 = time.perf_counter()
    try:
        run = plan_and_execute(solver, seed)
    except Exception as exc:  # a crash is a failed problem, not the end of the benchmark
        return {"objects": objects, "seed": seed, "solved": False, "executed_success": False, "within_12cm": False,
                "error": True, "reason": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(),
                "total_s": time.perf_counter() - t0, **{k: _T[k] for k in ("build", "pose", "collision", "qp")}}
    s = run.summary()
    ex = run.execution
    execute_s = _T["execute"]
    refine_s = run.solution.stats.refine_s
    sco_rest = refine_s - _T["build"] - _T["pose"] - _T["collision"] - _T["qp"]
    steps = [{"action": st.action, "iterations": st.iterations, "time_s": round(st.time_s, 5), "attempts": st.attempts}
             for st in run.solution.steps]
    return {
        "objects": objects,
        "seed": seed,
        "solved": bool(s["solved"]),
        "executed_success": bool(s["executed_success"]),
        "within_12cm": bool(ex is not None and ex.within_12cm),
        "error": False,
        "solve_s": round(run.total_s - execute_s, 5),
        "total_s": round(run.total_s, 5),
        "task_plan_s": round(run.solution.stats.task_plan_s, 5),
        "refine_s": round(refine_s, 5),
        "sco_build_s": round(_T["build"], 5),
        "sco_pose_s": round(_T["pose"], 5),
        "sco_collision_s": round(_T["collision"], 5),
        "sco_qp_s": round(_T["qp"], 5),
        "sco_rest_s": round(sco_rest, 5),
        "execute_s": round(execute_s, 5),
        "pose_calls": _T["pose_calls"],
        "collision_calls": _T["collision_calls"],
        "qp_solves": _T["qp_calls"],
        "actions": len(steps),
        "sco_iterations": s["sco_iterations"],
        "refinements": s["refinements"],
        "task_replans": s["task_replans"],
        "control_steps": s["control_steps"],
        "failure": run.solution.failure,
        "reason": s["reason"],
        "steps": steps,
    }


def _med(xs) -> float:
    return float(np.median(xs)) if len(xs) else float("nan")


def summarize(objects: str, rows: list[dict]) -> dict:
    ok = [r for r in rows if not r["error"]]
    solved = [r for r in ok if r["solved"]]
    steps = [st for r in solved for st in r["steps"]]
    total = [r["total_s"] for r in ok]
    solve = [r["solve_s"] for r in ok]
    out = {
        "objects": objects,
        "problems": len(rows),
        "errors": len(rows) - len(ok),
        "solved_pct": 100.0 * np.mean([r["solved"] for r in rows]),
        "executed_pct": 100.0 * np.mean([r["executed_success"] for r in rows]),
        "within_12cm_pct": 100.0 * np.mean([r["within_12cm"] for r in rows]),
        "median_solve_s": _med(solve),
        "p90_solve_s": float(np.percentile(solve, 90)) if solve else float("nan"),
        "median_total_s": _med(total),
        "p90_total_s": float(np.percentile(total, 90)) if total else float("nan"),
    }
    for k in ("task_plan_s", "refine_s", "sco_build_s", "sco_pose_s", "sco_collision_s", "sco_qp_s", "sco_rest_s",
              "execute_s"):
        out["median_" + k] = _med([r[k] for r in ok])
    out["mean_share_pct"] = {  # of the summed solve+execute time, so the parts add up
        k: 100.0 * sum(r[k] for r in ok) / max(1e-12, sum(total))
        for k in ("task_plan_s", "sco_build_s", "sco_pose_s", "sco_collision_s", "sco_qp_s", "sco_rest_s", "execute_s")}
    # the rest of a problem: sampling it (an env reset), the solver's own bookkeeping
    out["mean_share_pct"]["other"] = max(0.0, 100.0 - sum(out["mean_share_pct"].values()))
    out["sco_its_per_action"] = _med([st["iterations"] for st in steps])
    out["sco_s_per_action"] = _med([st["time_s"] for st in steps])
    out["p90_sco_s_per_action"] = float(np.percentile([st["time_s"] for st in steps], 90)) if steps else float("nan")
    out["sco_s_per_action_by_schema"] = {
        k: _med([st["time_s"] for st in steps if st["action"].strip("()").split()[0] == k])
        for k in sorted({st["action"].strip("()").split()[0] for st in steps})}
    out["qp_solves_per_action"] = _med([r["qp_solves"] / max(1, r["actions"]) for r in solved])
    out["replans_mean"] = float(np.mean([r.get("task_replans", 0) for r in ok])) if ok else float("nan")
    out["replans_max"] = int(max([r.get("task_replans", 0) for r in ok], default=0))
    out["control_steps"] = _med([r["control_steps"] for r in solved])
    out["failures"] = [(r["seed"], _why(r)) for r in rows if not (r["executed_success"] and r["within_12cm"])]
    return out


def _why(r: dict) -> str:
    if r["error"]:
        return "crashed: " + r["reason"]
    if not r["solved"]:
        return "unsolved: " + r["reason"]
    if not r["executed_success"]:
        return "executed, " + (r["reason"] or "robosuite's bin test failed") + \
            ("" if not r["within_12cm"] else " (the 0.12 m test passed)")
    return "executed, robosuite's bin test passed but the 0.12 m test failed"


def targets(s: dict) -> list[tuple[str, str, float, float, bool]]:
    """(metric, target text, target, measured, pass) for one set's summary."""
    out = []
    o = s["objects"]
    if o in EXEC_TARGET_PCT:
        t = EXEC_TARGET_PCT[o]
        out.append(("executed % (robosuite's check)", f">= {t:g}", t, s["executed_pct"], s["executed_pct"] >= t))
    if o in MEDIAN_PLAN_TARGET_S:
        t = MEDIAN_PLAN_TARGET_S[o]
        out.append(("median s per plan (solve+exec)", f"<= {t:g}", t, s["median_total_s"], s["median_total_s"] <= t))
        out.append(("median s per plan (solve only)", f"<= {t:g}", t, s["median_solve_s"], s["median_solve_s"] <= t))
    t = SCO_PER_ACTION_TARGET_S
    out.append(("median SCO s per action", f"<= {t:g}", t, s["sco_s_per_action"], s["sco_s_per_action"] <= t))
    return out


def _commit() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True,
                              cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip() or "?"
    except OSError:
        return "?"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=100, help="seeded problems per object set")
    ap.add_argument("--objects", nargs="+", default=list(DEFAULT_SETS),
                    help="object sets, each can|milk|bread|cereal|cereal,milk|all (default: can cereal,milk all)")
    ap.add_argument("--seed", type=int, default=0, help="first problem seed")
    ap.add_argument("--planner", default="ff")
    ap.add_argument("--qp-solver", default=None)
    ap.add_argument("--workers", type=int, default=1,
                    help="processes, one core each (1: run in this process; more: a spawn pool, one domain per worker)")
    ap.add_argument("--domain", nargs="*", default=[], metavar="KEY=VALUE",
                    help="more domain settings, as in a recipe's domain: section (e.g. neighbour_yaw=false)")
    ap.add_argument("--json", nargs="?", const="-", default=None, metavar="PATH",
                    help="write the per-set summaries and all per-problem rows as JSON to PATH "
                         "(no PATH: print them on the last line)")
    args = ap.parse_args()

    from tamprl.domains.robosuite_pickplace.config import parse_objects

    for o in args.objects:
        try:
            parse_objects(o)
        except ValueError as exc:
            print(f"error: --objects: {exc}", file=sys.stderr)
            sys.exit(2)
    from tamprl.cli import domain_options  # tamprl plan's KEY=VALUE reading (values as YAML)

    try:
        extra = domain_options(argparse.Namespace(), args.domain)
    except ValueError as exc:
        print(f"error: --domain {exc}", file=sys.stderr)
        sys.exit(2)
    if args.problems < 1 or args.workers < 1:
        print("error: --problems and --workers must be >= 1", file=sys.stderr)
        sys.exit(2)

    all_rows: list[dict] = []
    summaries = []
    pool = None
    if args.workers == 1:
        _init(args.planner, args.qp_solver, extra)
        imap = map
    else:
        pool = get_context("spawn").Pool(args.workers, initializer=_init, initargs=(args.planner, args.qp_solver, extra))
        imap = pool.imap_unordered
    wall0 = time.perf_counter()
    try:
        for objects in args.objects:
            jobs = [(objects, args.seed + i) for i in range(args.problems)]
            rows = list(tqdm(imap(_run, jobs), total=len(jobs), desc=objects, leave=False))
            rows.sort(key=lambda r: r["seed"])
            all_rows += rows
            summaries.append(summarize(objects, rows))
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    wall = time.perf_counter() - wall0

    print(f"# TAMP RoboSuite pick-place (Sawyer){''.join(f', {kv}' for kv in args.domain)}, planner={args.planner}, seeds {args.seed}..{args.seed + args.problems - 1}, "
          f"{args.workers} process(es) of one core, at {_commit()}, {wall:.0f} s wall")
    hdr = (f"{'objects':>12}{'n':>5}{'solved%':>9}{'exec%':>7}{'12cm%':>7}{'solve s':>9}{'p90':>7}"
           f"{'+exec s':>9}{'p90':>7}{'its/act':>9}{'SCO s/act':>11}{'p90':>7}{'QPs/act':>9}{'replans':>9}{'max':>5}"
           f"{'ctrl steps':>12}")
    print(hdr)
    for s in summaries:
        print(f"{s['objects']:>12}{s['problems']:>5}{s['solved_pct']:>9.1f}{s['executed_pct']:>7.1f}{s['within_12cm_pct']:>7.1f}"
              f"{s['median_solve_s']:>9.2f}{s['p90_solve_s']:>7.2f}{s['median_total_s']:>9.2f}{s['p90_total_s']:>7.2f}"
              f"{s['sco_its_per_action']:>9.1f}{s['sco_s_per_action']:>11.3f}{s['p90_sco_s_per_action']:>7.3f}"
              f"{s['qp_solves_per_action']:>9.1f}"
              f"{s['replans_mean']:>9.2f}{s['replans_max']:>5d}{s['control_steps']:>12.0f}")
    print("# median seconds per problem (each column its own median, so they need not add up); "
          "share = % of all solve+exec time, other = sampling the problem and the solver's bookkeeping")
    hdr = (f"{'objects':>12}{'task plan':>11}{'SCO':>8}{'build':>8}{'FK/pose':>9}{'collision':>11}{'QP':>8}"
           f"{'rest':>8}{'execute':>9}   share task/build/pose/coll/QP/rest/exec/other %")
    print(hdr)
    for s in summaries:
        sh = s["mean_share_pct"]
        share = "/".join(f"{sh[k]:.0f}" for k in ("task_plan_s", "sco_build_s", "sco_pose_s", "sco_collision_s",
                                                  "sco_qp_s", "sco_rest_s", "execute_s", "other"))
        print(f"{s['objects']:>12}{s['median_task_plan_s']:>11.3f}{s['median_refine_s']:>8.3f}{s['median_sco_build_s']:>8.3f}"
              f"{s['median_sco_pose_s']:>9.3f}{s['median_sco_collision_s']:>11.3f}{s['median_sco_qp_s']:>8.3f}"
              f"{s['median_sco_rest_s']:>8.3f}{s['median_execute_s']:>9.3f}   {share}")
    print("# targets (issue 31); ratio = measured / target")
    print(f"{'objects':>12}  {'metric':<32}{'target':>8}{'measured':>10}{'ratio':>8}  pass")
    for s in summaries:
        for metric, text, t, v, passed in targets(s):
            print(f"{s['objects']:>12}  {metric:<32}{text:>8}{v:>10.3g}{v / t:>7.2f}x  {'yes' if passed else 'NO'}")
    for s in summaries:
        if s["errors"]:
            print(f"# {s['objects']}: {s['errors']} problem(s) raised")
        for seed, why in s["failures"]:
            print(f"# {s['objects']}, seed {seed}: {why[:300]}")
    if args.json is not None:
        doc = {"config": {"problems": args.problems, "objects": args.objects, "seed": args.seed, "planner": args.planner,
                          "qp_solver": args.qp_solver, "workers": args.workers, "commit": _commit(), "wall_s": wall},
               "sets": summaries, "problems": all_rows}
        text = json.dumps(doc)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w") as f:
                f.write(text + "\n")
            print(f"# wrote {args.json}")


if __name__ == "__main__":
    main()
