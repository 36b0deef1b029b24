"""Retrain π_lo offline on a run's saved motion buffers, keep its π_hi, and compare π_lo
settings in closed loop on held-out problems: a question about π_lo's inputs (here
``domain.obstacles``) answered on the same data, without a training run per setting.

    python tools/fit_motion_offline.py RUN_DIR --obstacles 0,2 [--steps 40000] \
        [--episodes 300] [--seed 2000000] [--train-seed 0] [--save-dir DIR] [--from-run] [--motion-hidden 256,256]

Each setting trains a fresh π_lo with the run's recipe (Adam, learning rate, weight
decay, batch, the weight average, the base/exploration mix of ``train.mix``) from the
same seed, for the same number of steps (``--from-run``: from the run's own π_lo
instead, to ask whether more gradient steps on the same data help). π_hi is the run's
checkpoint's. Then the whole policy runs bare, like ``tamprl eval`` on the same seeds
(full goals, row targets). Settings run one
after another; run two copies with one setting each to use both cores.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="a run directory with checkpoint.pt and buffers/")
    ap.add_argument("--obstacles", default="0,2", help="domain.obstacles settings to compare, comma separated")
    ap.add_argument("--steps", type=int, default=40_000)
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--train-seed", type=int, default=0)
    ap.add_argument("--save-dir", default="", help="write each setting's policy here as a checkpoint")
    ap.add_argument("--motion-hidden", default="", help="π_lo's hidden layer sizes (default: the run's recipe)")
    ap.add_argument("--from-run", action="store_true",
                    help="start from the run's π_lo (the setting must be the run's domain.obstacles)")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.data import buffers as B
    from tamprl.evaluation import evaluate
    from tamprl.recipes import RecipeError, domain_for_test
    from tamprl.training.checkpoints import CHECKPOINT, load_policy
    from tamprl.training.imitation import ImitationTrainer

    run = Path(args.run_dir)
    run_policy, run_recipe = load_policy(run / CHECKPOINT)  # π_hi comes from here
    settings = [int(s) for s in args.obstacles.split(",") if s.strip()]
    hidden = [int(h) for h in args.motion_hidden.split(",") if h.strip()]
    own = (run_recipe.domain.obstacles, list(run_recipe.policy.motion_hidden))
    if args.from_run and any((k, hidden or own[1]) != own for k in settings):
        raise SystemExit(f"--from-run: {run / CHECKPOINT} has domain.obstacles {own[0]} and policy.motion_hidden "
                         f"{own[1]}, got --obstacles {args.obstacles} --motion-hidden {args.motion_hidden or '(run)'}")
    rows = []
    for k in settings:
        recipe = copy.deepcopy(run_recipe)
        recipe.domain.obstacles = k
        if hidden:
            recipe.policy.motion_hidden = hidden
        recipe.seed = args.train_seed
        try:  # tamprl eval's test (full goals, row targets) with this setting; it also checks the setting
            test = domain_for_test(recipe, {})
        except RecipeError as exc:
            raise SystemExit(f"--obstacles {k}: {exc}") from None
        with tempfile.TemporaryDirectory() as tmp:
            trainer = ImitationTrainer(recipe, tmp, progress=True, verbose=False)
            for policy in (trainer.policy, trainer.eval_policy):
                policy.task_policy.load_state_dict(run_policy.task_policy.state_dict())
                if args.from_run:
                    policy.motion_policy.load_state_dict(run_policy.motion_policy.state_dict())
            for name in ("motion", "explore_motion"):
                if B.saved(run / "buffers" / name):
                    trainer.buffers[name] = B.load_buffer(run / "buffers" / name, recipe.buffers.capacity,
                                                          recipe.train.batch_size)
            t0 = time.perf_counter()
            loss = trainer.fit(args.steps, train_task=False)["loss_motion"]
            fit_s = time.perf_counter() - t0
            with torch.no_grad():
                res = evaluate(trainer.eval_policy, test, args.episodes, args.seed, progress=True)
            if args.save_dir:
                trainer.save_eval_policy(Path(args.save_dir) / f"obstacles{k}.pt")
        rows.append((k, loss, res, fit_s))
        print(f"obstacles {k}: success {100 * res.success_rate:.1f}%, distance reduced {res.distance_reduced:.1f}%, "
              f"fit {fit_s:.0f} s", flush=True)
    start = "the run's π_lo" if args.from_run else "scratch"
    start += f", π_lo hidden {recipe.policy.motion_hidden}"
    print(f"# {run}: π_hi from its checkpoint, π_lo trained {args.steps} steps from {start} on its motion buffers; "
          f"{args.episodes} held-out episodes from seed {args.seed}")
    print(f"{'obstacles':>10}{'mean loss':>11}{'success':>9}{'dist. red.':>12}{'mean len':>10}{'fit s':>7}")
    for k, loss, res, fit_s in rows:
        print(f"{k:>10}{loss:>11.4f}{100 * res.success_rate:>8.1f}%{res.distance_reduced:>11.1f}%"
              f"{res.mean_length:>10.1f}{fit_s:>7.0f}")


if __name__ == "__main__":
    main()
