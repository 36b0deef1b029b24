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
from pathlib import Path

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
    parser.add_argument("--clearance", type=float, default=None,
                        help="how far beyond touching paths keep off obstacles (a recipe's planner.clearance; default 0.05)")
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
        from tamprl.domains.pickplace2d.geometry import MAX_CLEARANCE

        if args.clearance is not None and not 0.0 <= args.clearance < MAX_CLEARANCE:
            raise ValueError(f"--clearance {args.clearance}: must be in [0, {MAX_CLEARANCE}) (at {MAX_CLEARANCE} a "
                             "place beside a filled neighbour target no longer refines)")
        options = {} if args.clearance is None else {"clearance": args.clearance}
        solver = make_solver(args.domain, args.planner, args.qp_solver, **options)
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


def _train_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="tamprl train",
        description="Collect TAMP supervision, train π_hi and π_lo, evaluate on held-out problems.",
    )
    parser.add_argument("recipe", help="recipe YAML, e.g. recipes/pickplace2d/smoke.yaml")
    parser.add_argument("--out", required=True, metavar="RUN_DIR", help="run folder (resumed if it holds a checkpoint)")
    parser.add_argument("overrides", nargs="*", help="key=value overrides, e.g. train.rounds=5")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--resume", action="store_true",
                        help="continue RUN_DIR from its checkpoint and buffers (an error if it has none)")
    args = parser.parse_intermixed_args(argv)
    from tamprl.recipes import RecipeError, load_recipe

    try:
        recipe = load_recipe(args.recipe, args.overrides)
    except RecipeError as exc:
        print(f"tamprl train: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from torchrl.record.loggers.csv import CSVLogger

    from tamprl.train import CHECKPOINT, Trainer, read_checkpoint

    if args.resume and not (Path(args.out) / CHECKPOINT).exists():
        print(f"tamprl train: --resume: {Path(args.out) / CHECKPOINT} does not exist", file=sys.stderr)
        return EXIT_BAD_INPUT
    trainer = None  # on Ray the training actor builds the only Trainer (buffers stay out of the driver)
    try:
        if recipe.train.algorithm == "ppo":
            from tamprl.baselines.ppo import PPOTrainer

            trainer = PPOTrainer(recipe, args.out, progress=not args.quiet)
            done, elapsed = trainer.round, trainer.elapsed
        elif recipe.runtime.kind == "ray":
            state = read_checkpoint(recipe, args.out) or {}
            done, elapsed = state.get("round", 0), state.get("elapsed", 0.0)
        else:
            trainer = Trainer(recipe, args.out, progress=not args.quiet)
            done, elapsed = trainer.round, trainer.elapsed
    except (ValueError, FileNotFoundError) as exc:
        print(f"tamprl train: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if done:
        print(f"resuming {args.out} at round {done} ({elapsed / 60:.1f} min so far)", file=sys.stderr)
    logger = CSVLogger(exp_name="logs", log_dir=args.out)
    try:
        from torchrl.record.loggers.tensorboard import TensorboardLogger

        import tensorboard  # noqa: F401

        logger = [logger, TensorboardLogger(exp_name="tb", log_dir=args.out)]
    except ImportError:
        pass
    from tamprl.runtime import run

    history = run(recipe, args.out, progress=not args.quiet, logger=_Fanout(logger) if isinstance(logger, list) else logger,
                  trainer=trainer)
    last = history[-1] if history else {}
    print(json.dumps({"run_dir": args.out, "rounds": len(history), **{k: last.get(k) for k in ("success_rate", "distance_reduced", "wall_s")}}))
    return EXIT_OK


class _Fanout:
    def __init__(self, loggers):
        self.loggers = loggers

    def log_scalar(self, name, value, step=None):
        for lg in self.loggers:
            lg.log_scalar(name, value, step=step)


def _eval_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="tamprl eval", description="Roll a learned policy out (no planner).")
    parser.add_argument("checkpoint")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1_000_000, help="first held-out problem seed")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--goal-sizes", default="", metavar="K[,K...]",
                        help="goals naming only K of the objects (generalization to goal sizes held out of training)")
    parser.add_argument("--targets", default="row", metavar="LAYOUT",
                        help="target layout: row (the default training one), centre, or edges (the moved-targets "
                             "generalization test)")
    parser.add_argument("--torch", action="store_true",
                        help="run the policy through its torch modules, not the faster NumPy snapshot (the "
                             "reference: the same episodes)")
    args = parser.parse_args(argv)
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.train import evaluate, load_policy

    small_net_cpu_mode()
    try:
        policy, recipe = load_policy(args.checkpoint)
    except (ValueError, FileNotFoundError) as exc:
        print(f"tamprl eval: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from tamprl.domains.pickplace2d.world import parse_goal_sizes

    try:
        sizes = parse_goal_sizes(args.goal_sizes, recipe.objects)
    except ValueError as exc:
        print(f"tamprl eval: --goal-sizes {exc} ({args.checkpoint} has {recipe.objects} objects)", file=sys.stderr)
        return EXIT_BAD_INPUT
    from tamprl.domains.pickplace2d.geometry import TARGET_LAYOUTS

    if args.targets not in TARGET_LAYOUTS:
        print(f"tamprl eval: --targets {args.targets!r}: known layouts are {', '.join(TARGET_LAYOUTS)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    res = evaluate(policy, recipe.objects, args.episodes, args.seed, progress=not args.json, goal_sizes=sizes,
                   targets=args.targets, numpy=not args.torch)
    out = {"checkpoint": args.checkpoint, "objects": recipe.objects, "policy": recipe.policy.kind,
           "goal_sizes": list(sizes) or None, "targets": args.targets, **res.to_dict()}
    if args.json:  # strict JSON: no NaN (mean_length when nothing succeeded)
        print(json.dumps({k: (None if isinstance(v, float) and v != v else v) for k, v in out.items()}))
    else:
        print(
            f"{args.checkpoint}: success {100 * res.success_rate:.1f}% over {res.episodes} episodes, "
            f"distance reduced {res.distance_reduced:.1f}%, mean length {res.mean_length:.1f}"
        )
    return EXIT_OK


def _inspect_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="tamprl inspect", description="Summarize a saved replay buffer.")
    parser.add_argument("buffer", help="RUN_DIR/buffers/<name>")
    parser.add_argument("--rows", type=int, default=3)
    args = parser.parse_args(argv)
    from tamprl.data.inspect import inspect_buffer

    try:
        print(inspect_buffer(args.buffer, args.rows))
    except FileNotFoundError as exc:
        print(f"tamprl inspect: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _export_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="tamprl export-policy",
        description="Write a small copy of a training checkpoint (recipe, weights, history; no optimizer) for shipping.",
    )
    parser.add_argument("checkpoint")
    parser.add_argument("out")
    args = parser.parse_args(argv)
    from tamprl.train import export_policy, load_policy

    try:
        load_policy(args.checkpoint)  # refuses what is not a checkpoint, with the file's name
    except (ValueError, FileNotFoundError) as exc:
        print(f"tamprl export-policy: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = export_policy(args.checkpoint, args.out)
    print(f"{out}: {out.stat().st_size / 1024:.0f} KB")
    return EXIT_OK


def _export_mcap_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="tamprl export-mcap",
        description="Write a run's plans, trajectories, rollouts and metrics to MCAP (opens in Foxglove).",
    )
    parser.add_argument("run_dir", metavar="RUN_DIR")
    parser.add_argument("out", metavar="OUT.mcap")
    args = parser.parse_args(argv)
    from tamprl.export.mcap_export import export_mcap

    try:
        counts = export_mcap(args.run_dir, args.out)
    except (FileNotFoundError, ValueError) as exc:
        print(f"tamprl export-mcap: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{args.out}: " + " ".join(f"{channel}={n}" for channel, n in counts.items()))
    return EXIT_OK


COMMANDS = {
    "plan": (_plan_main, "solve and execute a sampled TAMP problem"),
    "task-plan": (_task_plan_main, "run the task planner on PDDL files"),
    "train": (_train_main, "collect supervision and train a policy from a recipe"),
    "eval": (_eval_main, "evaluate a trained checkpoint"),
    "inspect": (_inspect_main, "summarize a saved replay buffer"),
    "export-policy": (_export_main, "slim a checkpoint for shipping (evaluates, does not resume)"),
    "export-mcap": (_export_mcap_main, "write a run's plans, trajectories, rollouts and metrics to MCAP"),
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
