"""Benchmark: FF (in process) vs Fast Downward (subprocess) on task-planning problems.

    python tools/bench_task_planner.py [--repeats N] [--quick] [--seed S] [--seeds N]
        [--tail-seeds N] [--unbounded-timeout SECONDS]

The reference is Fast Downward's lama-first (the ``up-fast-downward`` wheel); FF is the
default planner (``get_planner("ff")``: "cover" achievers, EHC with its budget).

Table 1: the 2D pick-place symbolic domain (tamprl.domains.pickplace2d.symbolic) at 1-5
objects, 4-op blocksworld at 5-25 blocks and zenotravel (tamprl.task.generators). FF
columns: parse (domain + problem), ground+search, total (= the CLI's "planning time"),
medians over repeats. FD columns: subprocess end-to-end wall time (median) and FD's own
search time. Then ratios (FD time / FF total time, FF length / FD length).

Table 2: blocksworld over seeds, FF's two achiever tie-breaks side by side with FD.

Table 3, the tail: blocksworld at 30, 37 and 49 blocks, where FF's unbounded enforced
hill-climbing ran for minutes on some seeds; per problem, which search found the plan,
the states EHC evaluated, and with --unbounded-timeout the time of FF without the EHC
budget (in a child process, killed after that many seconds).
"""

from __future__ import annotations

import argparse
import multiprocessing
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
            yield f"pickplace2d-{n}obj", symbolic.domain_pddl(n), symbolic.problem_pddl(n, seed=seed)
    for n in (5, 10, 20) if quick else (5, 10, 15, 20, 25):
        yield (f"blocksworld-{n}", *gen.blocksworld(n, seed))
    for cities, planes, people in ((3, 1, 4),) if quick else ((3, 1, 4), (6, 2, 10)):
        yield (f"zenotravel-{cities}c{people}p", *gen.zenotravel(cities, planes, people, seed))


def _ff_once(dtext, ptext, **options):
    from tamprl.task.grounding import ground
    from tamprl.task.pddl_parser import parse_domain, parse_problem
    from tamprl.task.planners import get_planner

    t0 = time.perf_counter()
    dom = parse_domain(dtext)
    prob = parse_problem(ptext, dom)
    t1 = time.perf_counter()
    task = ground(dom, prob)
    res = get_planner("ff", **options).plan(task)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, res, len(task.operators)


def _table_head(title: str, columns: str) -> None:
    print(title)
    print(columns)
    print("-" * len(columns))


def _fd_median(fd, d, p, repeats):
    from tamprl.task.grounded import Plan

    walls, searches, res = [], [], None
    for _ in range(repeats):
        res = fd.plan(d, p)
        walls.append(fd.last_wall_s)
        if isinstance(res, Plan) and "search_s" in res.stats:
            searches.append(res.stats["search_s"])
    length = len(res.actions) if isinstance(res, Plan) else None
    return statistics.median(walls) * 1e3, (statistics.median(searches) * 1e3 if searches else None), length


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="FF repeats (median); FD uses min(N, 3)")
    ap.add_argument("--quick", action="store_true", help="fewer sizes, fewer repeats")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=10, help="blocksworld seeds for table 2 (0 = skip)")
    ap.add_argument("--tail-seeds", type=int, default=5, help="seeds per size in table 3 (0 = skip)")
    ap.add_argument("--unbounded-timeout", type=float, default=0.0,
                    help="table 3: also time FF without the EHC budget, up to this many seconds (0 = skip)")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick and args.repeats == 7 else max(1, args.repeats)
    fd_repeats = min(repeats, 3)

    from tamprl.task.ff import HAVE_C_CORE
    from tamprl.task.grounded import Plan
    from tamprl.task.planners import get_planner

    fd = get_planner("fast-downward")
    hdr = (f"{'problem':20s} {'ops':>5s} | {'FF parse':>9s} {'gr+search':>10s} {'FF total':>9s} "
           f"{'len':>4s} {'search':>6s} | {'FD wall':>9s} {'FD search':>9s} {'len':>4s} | "
           f"{'FD/FF time':>10s} {'FF/FD len':>9s}")
    _table_head(f"FF engine: {'C core' if HAVE_C_CORE else 'pure Python'}; reference: Fast Downward "
                f"lama-first; times in ms, medians of {repeats} (FF) / {fd_repeats} (FD) runs; seed {args.seed}",
                hdr)
    for name, d, p in _instances(args.quick, args.seed):
        parse_t, gs_t = [], []
        res = None
        for _ in range(repeats):
            a, b, res, n_ops = _ff_once(d, p)
            parse_t.append(a)
            gs_t.append(b)
        ff_parse = statistics.median(parse_t) * 1e3
        ff_gs = statistics.median(gs_t) * 1e3
        ff_total = statistics.median([a + b for a, b in zip(parse_t, gs_t)]) * 1e3
        ff_len = len(res.actions) if isinstance(res, Plan) else None
        fd_wall, fd_search, fd_len = _fd_median(fd, d, p, fd_repeats)
        fd_search_s = f"{fd_search:9.2f}" if fd_search is not None else f"{'-':>9s}"
        len_ratio = f"{ff_len / fd_len:9.2f}" if ff_len and fd_len else f"{'-':>9s}"
        print(f"{name:20s} {n_ops:5d} | {ff_parse:9.2f} {ff_gs:10.2f} {ff_total:9.2f} "
              f"{ff_len if ff_len is not None else '-':>4} {getattr(res, 'search', '-'):>6s} | "
              f"{fd_wall:9.1f} {fd_search_s} {fd_len if fd_len is not None else '-':>4} | "
              f"{fd_wall / ff_total:10.1f} {len_ratio}")
        sys.stdout.flush()
    if args.seeds:
        _seed_table(args.seeds, (15, 20) if args.quick else (15, 20, 25), fd)
    if args.tail_seeds:
        _tail_table(args.tail_seeds, (30, 49) if args.quick else (30, 37, 49), fd,
                    min(repeats, 3), args.unbounded_timeout)
    return 0


def _seed_table(n_seeds: int, sizes, fd) -> None:
    """Medians over seeds: one seed says little on blocksworld, where EHC plateaus vary."""
    from tamprl.task import generators as gen
    from tamprl.task.grounded import Plan

    _table_head(f"\nblocksworld over seeds 0..{n_seeds - 1}: medians in ms (best of 2 runs per seed), "
                "total plan lengths; FF achiever tie-break 'cover' (the default) and 'first'",
                f"{'blocks':>6s} | {'cover gr+s':>10s} {'cover total':>11s} {'len':>5s} | {'first gr+s':>10s} "
                f"{'first total':>11s} {'len':>5s} | {'FD wall':>8s} {'FD len':>6s} | {'FD/cover':>8s} "
                f"{'cover/FD len':>12s}")
    for n in sizes:
        row = {}
        for rule in ("cover", "first"):
            gs, tot, lens = [], [], 0
            for s in range(n_seeds):
                d, p = gen.blocksworld(n, s)
                runs = [_ff_once(d, p, achievers=rule) for _ in range(2)]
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
              f"{fdw:8.1f} {fd_len:6d} | {fdw / c[1]:8.1f} {c[2] / max(fd_len, 1):12.2f}")
        sys.stdout.flush()


def _unbounded_seconds(d, p) -> float:
    """Child process: FF without the EHC budget (FF as published), end to end."""
    a, b, _res, _ = _ff_once(d, p, ehc_budget=None)
    return a + b


def _time_unbounded(d, p, timeout: float) -> str:
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        job = pool.apply_async(_unbounded_seconds, (d, p))
        try:
            return f"{job.get(timeout=timeout):.2f}"
        except multiprocessing.TimeoutError:
            return f">{timeout:.0f}"


def _tail_table(n_seeds: int, sizes, fd, repeats: int, unbounded_timeout: float) -> None:
    """The heavy tail of large blocksworld: where EHC's budget hands over to best-first."""
    from tamprl.task import generators as gen
    from tamprl.task.grounded import Plan

    _table_head(f"\nthe tail: blocksworld seeds 0..{n_seeds - 1}; times in s, medians of {repeats} (FF) / "
                f"{min(repeats, 3)} (FD) runs; 'EHC evals': states EHC evaluated before it solved the task "
                "or handed over ('budget'); 'unbounded': FF without the EHC budget, one run",
                f"{'blocks':>6s} {'seed':>4s} {'ops':>5s} | {'FF total':>8s} {'search':>6s} {'EHC evals':>9s} "
                f"{'ehc end':>7s} {'len':>4s} | {'unbounded':>9s} | {'FD wall':>7s} {'len':>4s} | "
                f"{'FD/FF time':>10s} {'FF/FD len':>9s}")
    for n in sizes:
        for s in range(n_seeds):
            d, p = gen.blocksworld(n, s)
            runs = [_ff_once(d, p) for _ in range(repeats)]
            total = statistics.median([a + b for a, b, _, _ in runs])
            res, n_ops = runs[-1][2], runs[-1][3]
            ok = isinstance(res, Plan)
            unbounded = _time_unbounded(d, p, unbounded_timeout) if unbounded_timeout > 0 else "-"
            fd_wall, _, fd_len = _fd_median(fd, d, p, min(repeats, 3))
            search, evals, end, ff_len = ((res.search, res.stats["ehc_evaluated"], res.stats["ehc_end"] or "-",
                                           len(res.actions)) if ok else ("-", "-", "-", None))
            len_ratio = f"{ff_len / fd_len:9.2f}" if ff_len and fd_len else f"{'-':>9s}"
            print(f"{n:6d} {s:4d} {n_ops:5d} | {total:8.2f} {search:>6s} {evals:>9} {end:>7s} "
                  f"{ff_len if ok else '-':>4} | {unbounded:>9s} | {fd_wall / 1e3:7.2f} "
                  f"{fd_len if fd_len is not None else '-':>4} | {fd_wall / 1e3 / total:10.2f} {len_ratio}")
            sys.stdout.flush()


if __name__ == "__main__":
    sys.exit(main())
