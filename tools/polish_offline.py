"""A finished run's final phase, offline: ``train.polish_min`` asked of its saved buffers
before spending a training run on it. Training resumes from the run's own iterate, weight
average and optimizer state, for ``--steps`` gradient steps with the learning rates decaying
linearly to ``--lr-end`` of the recipe's (``--lr-end 1``: constant rates, the control), and
the averaged policy runs bare on held-out problems like ``tamprl eval``.

    python tools/polish_offline.py RUN_DIR [--steps 20000] [--lr-end 0.05] [--episodes 300] \\
        [--seed 2000000] [--save PATH]

The run directory is only read: the checkpoint is copied to a temporary directory and the
buffers are opened where they are. Run two copies (one --lr-end each) to use both cores.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="a run directory with checkpoint.pt and buffers/")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--lr-end", type=float, default=0.05, help="final learning rates, a fraction of the recipe's")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--save", default="", help="write the polished policy here as a checkpoint")
    ap.add_argument("--json", action="store_true", help="one JSON line instead of the table")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.evaluation import evaluate
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import CHECKPOINT, load_policy
    from tamprl.training.imitation import ImitationTrainer

    run = Path(args.run_dir)
    if not (run / CHECKPOINT).exists() or not (run / "buffers").is_dir():
        raise SystemExit(f"{run}: needs {CHECKPOINT} and buffers/ (a run directory of tamprl train)")
    if args.steps < 1 or not 0.0 <= args.lr_end <= 1.0:
        raise SystemExit(f"--steps must be >= 1 and --lr-end in [0, 1], got {args.steps} and {args.lr_end}")
    _, recipe = load_policy(run / CHECKPOINT)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copy(run / CHECKPOINT, work / CHECKPOINT)
        os.symlink((run / "buffers").resolve(), work / "buffers")
        # resumes: weights, average, Adam, buffers
        trainer = ImitationTrainer(recipe, work, progress=True, verbose=False)
        t0 = time.perf_counter()
        steps, losses = trainer.fit_decaying(args.lr_end, steps=args.steps)
        fit_s = time.perf_counter() - t0
        with torch.no_grad():
            # tamprl eval's test: full goals, row targets
            res = evaluate(trainer.eval_policy, domain_for_test(recipe, {}), args.episodes, args.seed, progress=True)
        if args.save:
            trainer.save_eval_policy(args.save)
    out = {"run": str(run), "steps": steps, "lr_end": args.lr_end, "fit_s": round(fit_s, 1),
           "episodes": args.episodes, "seed": args.seed, "success": res.success_rate,
           "distance_reduced": res.distance_reduced, "mean_length": res.mean_length, **losses}
    if args.json:
        print(json.dumps(out))
        return
    print(f"# {run}: {steps} steps from the run's state, learning rates to {args.lr_end:g} of the recipe's; "
          f"{args.episodes} held-out episodes from seed {args.seed}")
    print(f"{'steps':>7}{'lr end':>8}{'task loss':>11}{'motion loss':>13}{'success':>9}{'dist. red.':>12}{'fit s':>7}")
    print(f"{steps:>7}{args.lr_end:>8g}{losses.get('loss_task', float('nan')):>11.4f}"
          f"{losses.get('loss_motion', float('nan')):>13.4f}{100 * res.success_rate:>8.1f}%"
          f"{res.distance_reduced:>11.1f}%{fit_s:>7.0f}")


if __name__ == "__main__":
    main()
