"""Benchmark ``ImitationTrainer.fit`` on a run's own buffers: TorchRL's sampling against tamprl's.

Resumes a run folder (its checkpoint and the buffers it saved) and times gradient
steps, alternating two ways of feeding them: the reference, each minibatch drawn with
``ReplayBuffer.sample`` and the weight average updated by
``AveragedModel.update_parameters``; and what ``ImitationTrainer`` does, minibatches
read from the buffers' memmap storage by ``tamprl.data.sampling.StorageSampler`` and
the average updated from tensor lists built once
(``tamprl.training.ema.WeightAverage.update``, the same arithmetic). The networks,
losses and optimizers are the same. The table gives medians over repeats of the time
a step and the ratio, the reference's over tamprl's.

    python tools/bench_fit.py RUN_DIR [--recipe RECIPE] [--steps 100] [--repeats 5]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402


def _ramped_ema(decay: float):
    """WeightAverage's arithmetic as an ``AveragedModel`` ``multi_avg_fn``: the decay
    min(decay, (1 + n) / (10 + n)), one fused lerp (the reference way's average)."""
    import torch

    @torch.no_grad()
    def update(averaged: list, current: list, n) -> None:
        d = min(decay, (1.0 + float(n)) / (10.0 + float(n)))
        torch._foreach_lerp_(averaged, current, 1.0 - d)

    return update


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="a training run's folder (checkpoint.pt and buffers/)")
    ap.add_argument("--recipe", default=None, help="default: the recipe in the run's checkpoint")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.recipes import load_recipe
    from tamprl.training.checkpoints import CHECKPOINT, load_policy
    from tamprl.training.ema import WeightAverage
    from tamprl.training.imitation import ImitationTrainer

    src = Path(args.run_dir)
    if not (src / CHECKPOINT).exists():
        raise SystemExit(f"{src}: no {CHECKPOINT} (pass a run folder that has one and its buffers/)")
    recipe = load_recipe(args.recipe) if args.recipe else load_policy(src / CHECKPOINT)[1]
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"  # resuming writes logs into the folder: the checkpoint copied, the buffers linked
        run.mkdir()
        shutil.copy2(src / CHECKPOINT, run / CHECKPOINT)
        (run / "buffers").symlink_to((src / "buffers").resolve())
        trainer = ImitationTrainer(recipe, run, progress=False, verbose=False)
        sizes = {name: len(b) for name, b in trainer.buffers.items()}
        tamprl_mixed, tamprl_ema = ImitationTrainer._mixed, WeightAverage.update

        def reference_mixed(self, parts, keys_):
            """ImitationTrainer._mixed as it was, through ReplayBuffer.sample."""
            live = [(self.buffers[n], w) for n, w in parts if w > 0 and len(self.buffers[n])]
            bs = self.recipe.train.batch_size
            total = sum(w for _, w in live)
            counts = [int(round(bs * w / total)) for _, w in live]
            counts[0] += bs - sum(counts)
            tds = []
            for (buf, _), k in zip(live, counts):
                if k > 0:
                    td = buf.sample(batch_size=k).select(*keys_, "negative", strict=False)
                    if "negative" not in td.keys():
                        td.set("negative", torch.zeros(k, dtype=torch.bool))
                    tds.append(td)
            return tds[0] if len(tds) == 1 else torch.cat(tds)

        def reference_ema(self):
            """The torch AveragedModel's own update (modules walked every step), on
            WeightAverage's ramped decay."""
            self.averaged.update_parameters(self.policy)

        if trainer.ema is not None:
            trainer.ema.averaged.multi_avg_fn = _ramped_ema(trainer.ema.decay)  # read by update_parameters only
        ways = {"ReplayBuffer.sample + AveragedModel": (reference_mixed, reference_ema),
                "StorageSampler + lists built once": (tamprl_mixed, tamprl_ema)}
        trainer.fit(20)  # warm up both paths' first-call costs
        times = {w: [] for w in ways}
        try:
            for _ in range(args.repeats):
                for w, (mixed, ema) in ways.items():
                    ImitationTrainer._mixed, WeightAverage.update = mixed, ema
                    t0 = time.perf_counter()
                    trainer.fit(args.steps)
                    times[w].append((time.perf_counter() - t0) / args.steps * 1e3)
        finally:
            ImitationTrainer._mixed, WeightAverage.update = tamprl_mixed, tamprl_ema
        trainer.close()
    med = {w: statistics.median(v) for w, v in times.items()}
    ref, ours = med.values()
    print(f"# ImitationTrainer.fit on {src} ({recipe.domain.objects} objects, batch {recipe.train.batch_size}), "
          f"{args.steps} steps x {args.repeats} repeats, one thread")
    print("# buffer rows: " + ", ".join(f"{k} {v:,}" for k, v in sizes.items()))
    print(f"{'minibatches and average':<38}{'ms/step':>9}{'vs reference':>14}")
    for w, m in med.items():
        print(f"{w:<38}{m:>9.2f}{ref / m:>13.2f}x")
    if args.json:
        print(json.dumps({"ms_per_step": med, "speedup": ref / ours, "rows": sizes}))


if __name__ == "__main__":
    main()
