"""The ``tamprl`` command.

Exit codes: 0 success; 2 bad input (message names the file, key or value); 3 a task
planning problem proven unsolvable; 4 a TAMP problem left unsolved (the message says
why); 5 solved, but the execution in simulation missed the goal.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSOLVABLE, EXIT_UNSOLVED, EXIT_EXECUTION_FAILED = 0, 2, 3, 4, 5


def _plan_main(argv: list[str]) -> int:
    from tamprl.domains import KNOWN_DOMAINS, UnknownDomain

    parser = argparse.ArgumentParser(
        prog="tamprl plan",
        description="Sample a seeded TAMP problem, solve it (FF + SCO, plan-refine-expand), execute it in MuJoCo.",
    )
    parser.add_argument("--domain", default="pickplace2d", help=f"one of: {', '.join(KNOWN_DOMAINS)}")
    parser.add_argument("--objects", type=int, default=5, help="number of objects (1-5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planner", default="ff", help="task planner: ff or fast-downward")
    parser.add_argument("--qp-solver", default=None, help="qpsolvers backend (default: see tools/bench_qp.py)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary as the last stdout line")
    parser.add_argument("--plot", metavar="FILE.png", help="draw walls, objects, targets and trajectories")
    args = parser.parse_args(argv)

    import qpsolvers

    from tamprl.domains.pickplace2d.symbolic import check_object_count
    from tamprl.tamp.run import make_solver, plan_and_execute
    from tamprl.task.planners import UnknownPlannerError

    try:
        check_object_count(args.objects)
        if args.qp_solver is not None and args.qp_solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"--qp-solver {args.qp_solver!r} is not installed; available: {', '.join(qpsolvers.available_solvers)}"
            )
        solver = make_solver(args.domain, args.planner, args.qp_solver)
    except (ValueError, UnknownDomain, UnknownPlannerError) as exc:
        print(f"tamprl plan: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # backends warn on inexact QP solves; SCO checks every step itself
        run = plan_and_execute(solver, args.objects, args.seed)
    summary = run.summary()
    if args.plot:
        from tamprl.domains.pickplace2d.plot import plot_solution

        final = run.execution.final_obj_pos if run.execution is not None else None
        status = "executed to the goal" if summary["executed_success"] else (summary["reason"] or "unsolved")
        plot_solution(
            run.problem,
            run.solution.steps,
            args.plot,
            final,
            title=f"{args.domain}, {args.objects} objects, seed {args.seed}: {status} in {summary['total_s']:.2f}s",
        )
    if not args.json:
        for a in summary["actions"]:
            print(a)
    print(
        f"solved={summary['solved']} executed={summary['executed_success']} actions={len(summary['actions'])} "
        f"replans={summary['task_replans']} sco_iterations={summary['sco_iterations']} "
        f"refine={summary['refine_s']:.2f}s total={summary['total_s']:.2f}s"
        + (f" plot={args.plot}" if args.plot else ""),
        file=sys.stderr,
    )
    if summary["reason"]:
        print(f"reason: {summary['reason']}", file=sys.stderr)
    if args.json:
        print(json.dumps(summary))
    if not summary["solved"]:
        return EXIT_UNSOLVED
    return EXIT_OK if summary["executed_success"] else EXIT_EXECUTION_FAILED


def _task_plan_main(argv: list[str]) -> int:
    from tamprl.task.cli import task_plan_main

    return task_plan_main(argv)


COMMANDS = {
    "plan": (_plan_main, "solve and execute a sampled TAMP problem"),
    "task-plan": (_task_plan_main, "run the task planner on PDDL files"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: tamprl COMMAND [ARGS]\n\ncommands:")
        for name, (_, doc) in COMMANDS.items():
            print(f"  {name:<10} {doc}")
        return EXIT_OK if argv else EXIT_BAD_INPUT
    if argv[0] not in COMMANDS:
        print(f"tamprl: unknown command {argv[0]!r}; commands: {', '.join(COMMANDS)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return COMMANDS[argv[0]][0](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
