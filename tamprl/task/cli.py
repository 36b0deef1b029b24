"""``tamprl task-plan DOMAIN.pddl PROBLEM.pddl [--planner ff|fast-downward]``.

stdout: one ``(action arg ...)`` per line. stderr: ``planning time: X ms`` (ff: parse +
ground + search in process; fast-downward: the subprocess wall time). Exit status:
0 solved, 3 proven unsolvable, 2 bad input (missing file, malformed PDDL, bad arguments),
1 planner failure. Errors are one line on stderr, never a traceback.

Fast Downward reads the files itself: tamprl's parser, which supports a STRIPS fragment,
does not stand between it and PDDL that Fast Downward supports (conditional effects,
quantifiers, ...).
"""

from __future__ import annotations

import argparse
import sys
import time

EXIT_SOLVED, EXIT_FAILURE, EXIT_BAD_INPUT, EXIT_UNSOLVABLE = 0, 1, 2, 3
PROG = "tamprl task-plan"


class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise _ArgError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Plan on a PDDL domain/problem pair.")
    p.add_argument("domain", help="domain PDDL file")
    p.add_argument("problem", help="problem PDDL file")
    p.add_argument("--planner", default="ff", help="ff (default) or fast-downward")
    p.add_argument("--achievers", default=None, choices=("cover", "first"),
                   help="FF relaxed-plan tie-break: cover (the default) or first (FF as published); "
                        "see FFPlanner")
    return p


def _err(msg: str) -> None:
    print(f"{PROG}: error: {msg}", file=sys.stderr)


def task_plan_main(argv: list[str]) -> int:
    try:
        args = _parser().parse_args(argv)
    except _ArgError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    except SystemExit as e:  # --help
        return int(e.code or 0)
    try:
        return _run(args)
    except KeyboardInterrupt:
        _err("interrupted")
        return EXIT_FAILURE
    except Exception as e:  # noqa: BLE001 - the CLI promises no tracebacks
        _err(f"{type(e).__name__}: {e}")
        return EXIT_FAILURE


def _run(args) -> int:
    from .fast_downward import FastDownwardError, FastDownwardPlanner
    from .grounded import Unsolvable
    from .grounding import ground
    from .pddl_parser import PDDLError, parse_domain, parse_problem, _read
    from .planners import UnknownPlannerError, get_planner

    options = {"achievers": args.achievers} if args.planner == "ff" and args.achievers else {}
    try:
        planner = get_planner(args.planner, **options)
    except UnknownPlannerError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    try:
        # both backends: a missing or binary file is a one-line error naming it
        dtext = _read(args.domain)
        ptext = _read(args.problem)
        if isinstance(planner, FastDownwardPlanner):
            t0 = time.perf_counter()
            try:
                result = planner.plan_files(args.domain, args.problem)
            except FastDownwardError as e:
                _err(str(e))
                return EXIT_BAD_INPUT if e.input_error else EXIT_FAILURE
            elapsed = planner.last_wall_s or (time.perf_counter() - t0)
        else:
            t0 = time.perf_counter()
            dom = parse_domain(dtext, args.domain)
            prob = parse_problem(ptext, dom, args.problem)
            result = planner.plan(ground(dom, prob))
            elapsed = time.perf_counter() - t0
    except PDDLError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    print(f"planning time: {elapsed * 1e3:.2f} ms", file=sys.stderr)
    if isinstance(result, Unsolvable):
        print(f"unsolvable: {result.reason}", file=sys.stderr)
        return EXIT_UNSOLVABLE
    sys.stdout.write("".join(a + "\n" for a in result.actions))
    return EXIT_SOLVED


if __name__ == "__main__":
    sys.exit(task_plan_main(sys.argv[1:]))
