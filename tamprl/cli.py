"""The ``tamprl`` command.

Exit codes: 0 success; 2 bad input (message names the file, key or value); 3 a task
planning problem proven unsolvable; 4 a TAMP problem left unsolved (the message says
why); 5 solved, but the execution in simulation missed the goal; 6 a training run
that ended with no supervision at all.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import os
import sys
import warnings
from pathlib import Path

from tamprl.seeds import EVAL_SEED_START

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSOLVABLE, EXIT_UNSOLVED, EXIT_EXECUTION_FAILED = 0, 2, 3, 4, 5
EXIT_NO_SUPERVISION = 6


class _RobosuiteImportNoise(logging.Filter):
    NOTES = ("No private macro file", "It is recommended to use a private macro", "To setup, run:",
             "Could not import robosuite_models", "Could not load the mink-based", "Loading controller configuration")

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(self.NOTES)


def _quiet_libraries() -> None:
    """The program's own choices, made where it starts (a library import makes none):
    MuJoCo's headless GL backend, and TorchRL's INFO lines off stdout (they are not
    this command's output)."""
    from tamprl.rendering import configure_headless_gl

    configure_headless_gl()
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")  # read by torchrl/_utils.py when it is imported
    os.environ.setdefault("TORCHRL_CONSOLE_STREAM", "stderr")  # its handler's stream; worker processes inherit both
    # robosuite's import-time notes (no private macro file, no robosuite_models, no mink
    # whole-body IK: none of which this project uses) and its controller INFO lines
    logging.getLogger("robosuite_logs").addFilter(_RobosuiteImportNoise())
    log = logging.getLogger("torchrl")  # and where torchrl is already imported
    log.setLevel(logging.WARNING)
    for handler in log.handlers:
        if isinstance(handler, logging.StreamHandler) and handler.stream is sys.stdout:
            handler.setStream(sys.stderr)


def domain_options(args, overrides: list[str]) -> dict:
    """The domain section's values from the flags and ``key=value`` arguments (values read as YAML)."""
    import yaml

    out = {}
    for flag, key in (("objects", "objects"), ("clearance", "clearance")):
        value = getattr(args, flag, None)
        if value is not None:
            out[key] = yaml.safe_load(str(value))
    for o in overrides:
        if "=" not in o:
            raise ValueError(f"{o!r}: domain settings look like key=value (e.g. objects=2)")
        key, _, value = o.partition("=")
        out[key.removeprefix("domain.")] = yaml.safe_load(value)
    return out


def _plan_main(argv: list[str]) -> int:
    from tamprl.domains import DEFAULT_DOMAIN, known_domains

    parser = argparse.ArgumentParser(
        prog="tamprl plan",
        description="Sample a seeded TAMP problem, solve it (FF + SCO, plan-refine-expand), execute it in simulation.",
    )
    parser.add_argument("--domain", default=DEFAULT_DOMAIN, help=f"one of: {', '.join(known_domains())}")
    parser.add_argument("--objects", default=None,
                        help="the domain's objects setting (a count, or names, as its recipe section takes them)")
    parser.add_argument("--seed", type=int, default=0, help="problem seed (>= 0)")
    parser.add_argument("--planner", default="ff", help="task planner: ff or fast-downward")
    parser.add_argument("--qp-solver", default=None, help="qpsolvers backend (default: see tools/bench_qp.py)")
    parser.add_argument("--clearance", type=float, default=None,
                        help="how far beyond touching paths keep off obstacles (the recipe's domain.clearance)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary as the last stdout line")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the problem and every refined trajectory")
    parser.add_argument("--video", metavar="FILE.mp4", help="render the executed plan offscreen to a video")
    parser.add_argument("settings", nargs="*", metavar="KEY=VALUE",
                        help="more of the domain's settings (its recipe section), e.g. targets=edges")
    args = parser.parse_args(argv)

    import qpsolvers

    from tamprl.recipes import RecipeError, domain_from_settings
    from tamprl.tamp.run import make_solver, plan_and_execute
    from tamprl.task.planners import UnknownPlannerError

    try:
        if args.seed < 0:
            raise ValueError(f"--seed {args.seed}: problem seeds are >= 0")
        if args.qp_solver is not None and args.qp_solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"--qp-solver {args.qp_solver!r} is not installed; available: {', '.join(qpsolvers.available_solvers)}"
            )
        domain = domain_from_settings(args.domain, domain_options(args, args.settings), plan=True)
        solver = make_solver(domain, args.planner, args.qp_solver)
    except (ValueError, RecipeError, UnknownPlannerError) as exc:
        print(f"tamprl plan: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # backends warn on inexact QP solves; SCO checks every step itself
        run = plan_and_execute(solver, args.seed)
    summary = run.summary()
    if args.plot:
        status = "executed to the goal" if summary["executed_success"] else (summary["reason"] or "unsolved")
        try:
            domain.plot_run(run, args.plot, title=f"{args.domain}, seed {args.seed}: {status} in {summary['total_s']:.2f}s")
        except NotImplementedError as exc:
            print(f"tamprl plan: --plot: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    if args.video:
        if run.execution is None:
            print(f"tamprl plan: --video: nothing was executed ({summary['reason']})", file=sys.stderr)
        else:
            try:
                frames = domain.video_run(run, args.video)
            except NotImplementedError as exc:
                print(f"tamprl plan: --video: {exc}", file=sys.stderr)
                return EXIT_BAD_INPUT
            except OSError as exc:
                print(f"tamprl plan: --video {args.video}: {exc}", file=sys.stderr)
                return EXIT_BAD_INPUT
            summary["video_frames"] = frames
    if not args.json:
        for a in summary["actions"]:
            print(a)
    print(
        f"solved={summary['solved']} executed={summary['executed_success']} actions={len(summary['actions'])} "
        f"replans={summary['task_replans']} sco_iterations={summary['sco_iterations']} "
        f"refine={summary['refine_s']:.2f}s total={summary['total_s']:.2f}s"
        + (f" plot={args.plot}" if args.plot else "") + (f" video={args.video}" if args.video else ""),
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
    parser.add_argument("recipe", help="recipe YAML (see recipes/)")
    parser.add_argument("--out", required=True, metavar="RUN_DIR", help="run folder (resumed if it holds a checkpoint)")
    parser.add_argument("overrides", nargs="*", help="key=value overrides, e.g. train.rounds=5 domain.objects=2")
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

    from tamprl.training import make_trainer
    from tamprl.training.checkpoints import CHECKPOINT, read_checkpoint

    if args.resume and not (Path(args.out) / CHECKPOINT).exists():
        print(f"tamprl train: --resume: {Path(args.out) / CHECKPOINT} does not exist", file=sys.stderr)
        return EXIT_BAD_INPUT
    progress = not args.quiet and sys.stderr.isatty()  # bars only where they redraw in place
    trainer = None  # on Ray the training actor builds the only trainer (buffers stay out of the driver)
    try:
        if recipe.runtime.kind == "ray" and recipe.train.algorithm != "ppo":
            from tamprl.data import buffers as B

            state = read_checkpoint(recipe, args.out) or {}
            B.check_run_buffers(Path(args.out) / "buffers", recipe.buffers.capacity)
            done, elapsed = state.get("round", 0), state.get("elapsed", 0.0)
        else:
            trainer = make_trainer(recipe, args.out, progress=progress)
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

    history = run(recipe, args.out, progress=progress, logger=_Fanout(logger) if isinstance(logger, list) else logger,
                  trainer=trainer)
    last = history[-1] if history else {}
    print(json.dumps({"run_dir": args.out, "rounds": len(history), **{k: last.get(k) for k in ("success_rate", "distance_reduced", "wall_s")}}))
    rows = trainer.supervision_rows if trainer is not None else sum(
        last.get(f"{n}_buffer", 0) for n in ("task", "motion", "explore_task", "explore_motion"))
    if not rows or not history:
        what = "learned from no supervision (no plan was refined and executed)" if not rows else \
            "ended no round (nothing was evaluated or checkpointed)"
        print(f"tamprl train: {args.out} {what}; the planners may still be starting or pending for CPUs, or "
              "the time budget is too short: see the round lines above", file=sys.stderr)
        return EXIT_NO_SUPERVISION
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
    parser.add_argument("--episodes", type=int, default=100, help="held-out problems (>= 1)")
    parser.add_argument("--seed", type=int, default=EVAL_SEED_START,
                        help=f"first held-out problem seed (>= 0; training never uses seeds from {EVAL_SEED_START} on)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--goal-sizes", default=None, metavar="K[,K...]",
                        help="goals naming only K of the objects (the domain's eval_goal_sizes setting)")
    parser.add_argument("--targets", default=None, metavar="LAYOUT",
                        help="target layout (the domain's targets setting, e.g. row, centre or edges)")
    parser.add_argument("--torch", action="store_true",
                        help="run the policy through its torch modules, not the domain's faster stand-in (the "
                             "reference: the same episodes)")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes that share the episodes (1..64; the same problems and outcomes)")
    parser.add_argument("settings", nargs="*", metavar="KEY=VALUE",
                        help="the domain's settings for the test (its recipe section), e.g. targets=edges")
    args = parser.parse_args(argv)
    from tamprl.eval_pool import EvalPool
    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import RecipeError, domain_for_test
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    if args.episodes < 1 or args.seed < 0 or not 1 <= args.workers <= 64:
        print(f"tamprl eval: --episodes must be >= 1, --seed >= 0 and --workers in 1..64, got {args.episodes}, "
              f"{args.seed} and {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        policy, recipe = load_policy(args.checkpoint)
        settings = list(args.settings)
        if args.goal_sizes is not None:
            settings.append(f"eval_goal_sizes=[{args.goal_sizes}]")
        if args.targets is not None:
            settings.append(f"targets={args.targets}")
        domain = domain_for_test(recipe, domain_options(args, settings))
    except (ValueError, FileNotFoundError, RecipeError) as exc:
        print(f"tamprl eval: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(EvalPool(args.workers)) if args.workers > 1 else None
        res = evaluate(policy, domain, args.episodes, args.seed, progress=not args.json and sys.stderr.isatty(),
                       fast=not args.torch, pool=pool, recipe=recipe)
    test = domain.config.for_evaluation()
    out = {"checkpoint": args.checkpoint, "domain": recipe.domain_name, "policy": recipe.policy.kind,
           "settings": dataclasses.asdict(test), **res.to_dict()}
    if args.json:  # strict JSON: no NaN (mean_length when nothing succeeded)
        print(json.dumps({k: (None if isinstance(v, float) and v != v else v) for k, v in out.items()}))
    else:
        others = "".join(f", {k} {100 * v:.1f}%" for k, v in res.measures.items())
        print(
            f"{args.checkpoint}: success {100 * res.success_rate:.1f}% over {res.episodes} episodes{others}, "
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
    except (FileNotFoundError, ValueError) as exc:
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
    from tamprl.training.checkpoints import export_policy, load_policy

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
    _quiet_libraries()
    try:
        return COMMANDS[argv[0]][0](argv[1:])
    except BrokenPipeError:  # stdout closed early (``tamprl inspect ... | head``): nothing left to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
