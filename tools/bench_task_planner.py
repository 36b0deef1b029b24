"""Benchmark: FF (in process) vs Fast Downward (subprocess) on task-planning problems.

    python tools/bench_task_planner.py [--repeats N] [--quick] [--seed S]

Rows: the 2D pick-place symbolic domain (tamprl.domains.pickplace2d.symbolic) at 1-5
objects, and 4-op blocksworld at 5, 10, 15, 20, 25 blocks (tamprl.task.generators).
FF columns: parse (domain + problem), ground+search, total (= the CLI's "planning
time"), medians over repeats. FD columns: subprocess end-to-end wall time (median) and
FD's own reported search time. Then plan lengths and ratios (FD time / FF total time,
FF length / FD length).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time


def _instances(quick: bool, seed: int):
    from tamprl.task import generators as gen

    try:
        from tamprl.domains.pickplace2d import symbolic
    except ImportError as e:  # the domain is optional for this tool
        print(f"(skipping pickplace2d: {e})", file=sys.stderr)
        symbolic = None
    if symbolic is not None:
        for n in (1, 3, 5) if quick else (1, 2, 3, 4, 5):
            yield f"pickplace2d-{n}obj", symbolic.domain_pddl(n), symbolic.problem_pddl(n, seed=seed), "cover"
    for n in (5, 10, 20) if quick else (5, 10, 15, 20, 25):
        d, p = gen.blocksworld(n, seed)
        yield f"blocksworld-{n}", d, p, "first"


def _ff_once(dtext, ptext, achievers: str = "cover"):
    from tamprl.task.ff import FFPlanner
    from tamprl.task.grounding import ground
    from tamprl.task.pddl_parser import parse_domain, parse_problem

    t0 = time.perf_counter()
    dom = parse_domain(dtext)
    prob = parse_problem(ptext, dom)
    t1 = time.perf_counter()
    task = ground(dom, prob)
    res = FFPlanner(achievers=achievers).plan(task)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, res, len(task.operators)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="FF repeats (median); FD uses min(N, 3)")
    ap.add_argument("--quick", action="store_true", help="fewer sizes, fewer repeats")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=10, help="blocksworld seeds for the per-seed table (0 = skip)")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick and args.repeats == 7 else max(1, args.repeats)
    fd_repeats = min(repeats, 3)

    from tamprl.task.ff import HAVE_C_CORE
    from tamprl.task.grounded import Plan
    from tamprl.task.planners import get_planner

    fd = get_planner("fast-downward")
    hdr = (f"{'problem':18s} {'ops':>5s} | {'FF parse':>9s} {'gr+search':>10s} {'FF total':>9s} "
           f"{'len':>4s} {'search':>6s} | {'FD wall':>9s} {'FD search':>9s} {'len':>4s} | "
           f"{'FD/FF time':>10s} {'FF/FD len':>9s}")
    print(f"FF engine: {'C core' if HAVE_C_CORE else 'pure Python'}; times in ms, medians of "
          f"{repeats} (FF) / {fd_repeats} (FD) runs; seed {args.seed}")
    print(hdr)
    print("-" * len(hdr))
    for name, d, p, achievers in _instances(args.quick, args.seed):
        parse_t, gs_t = [], []
        res = None
        for _ in range(repeats):
            a, b, res, n_ops = _ff_once(d, p, achievers)
            parse_t.append(a)
            gs_t.append(b)
        ff_parse = statistics.median(parse_t) * 1e3
        ff_gs = statistics.median(gs_t) * 1e3
        ff_total = statistics.median([a + b for a, b in zip(parse_t, gs_t)]) * 1e3
        ff_len = len(res.actions) if isinstance(res, Plan) else None
        walls, searches = [], []
        fd_res = None
        for _ in range(fd_repeats):
            fd_res = fd.plan(d, p)
            walls.append(fd.last_wall_s)
            if isinstance(fd_res, Plan) and "search_s" in fd_res.stats:
                searches.append(fd_res.stats["search_s"])
        fd_wall = statistics.median(walls) * 1e3
        fd_search = f"{statistics.median(searches) * 1e3:9.2f}" if searches else f"{'-':>9s}"
        fd_len = len(fd_res.actions) if isinstance(fd_res, Plan) else None
        len_ratio = f"{ff_len / fd_len:9.2f}" if ff_len and fd_len else f"{'-':>9s}"
        print(f"{name:18s} {n_ops:5d} | {ff_parse:9.2f} {ff_gs:10.2f} {ff_total:9.2f} "
              f"{ff_len if ff_len is not None else '-':>4} {getattr(res, 'search', '-'):>6s} | "
              f"{fd_wall:9.1f} {fd_search} {fd_len if fd_len is not None else '-':>4} | "
              f"{fd_wall / ff_total:10.1f} {len_ratio}")
        sys.stdout.flush()
    if args.seeds:
        _seed_table(args.seeds, (15, 20) if args.quick else (15, 20, 25), fd)
    return 0


def _seed_table(n_seeds: int, sizes, fd) -> None:
    """Medians over seeds: one seed says little on blocksworld, where EHC plateaus vary."""
    from tamprl.task import generators as gen
    from tamprl.task.grounded import Plan

    print(f"\nblocksworld over seeds 0..{n_seeds - 1}: medians in ms (best of 2 runs per seed); "
          "FF achiever tie-break 'cover' and 'first' (the default)")
    hdr = (f"{'blocks':>6s} | {'cover gr+s':>10s} {'cover total':>11s} {'len':>5s} | {'first gr+s':>10s} "
           f"{'first total':>11s} {'len':>5s} | {'FD wall':>8s} {'FD len':>6s} | {'FD/first':>8s} {'first/FD len':>12s}")
    print(hdr)
    print("-" * len(hdr))
    for n in sizes:
        row = {}
        for rule in ("cover", "first"):
            gs, tot, lens = [], [], 0
            for s in range(n_seeds):
                d, p = gen.blocksworld(n, s)
                runs = [_ff_once(d, p, rule) for _ in range(2)]
                a, b, res, _ = min(runs, key=lambda r: r[0] + r[1])
                gs.append(b * 1e3)
                tot.append((a + b) * 1e3)
                lens += len(res.actions) if isinstance(res, Plan) else 0
            row[rule] = (statistics.median(gs), statistics.median(tot), lens)
        walls, fd_len = [], 0
        for s in range(n_seeds):
            r = fd.plan(*gen.blocksworld(n, s))
            walls.append(fd.last_wall_s * 1e3)
            fd_len += len(r.actions) if isinstance(r, Plan) else 0
        c, f = row["cover"], row["first"]
        fdw = statistics.median(walls)
        print(f"{n:6d} | {c[0]:10.2f} {c[1]:11.2f} {c[2]:5d} | {f[0]:10.2f} {f[1]:11.2f} {f[2]:5d} | "
              f"{fdw:8.1f} {fd_len:6d} | {fdw / f[1]:8.1f} {f[2] / max(fd_len, 1):12.2f}")
        sys.stdout.flush()


if __name__ == "__main__":
    sys.exit(main())
