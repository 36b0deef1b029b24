"""Benchmark ``Trainer.fit`` on a run's own buffers: TorchRL's sampling against tamprl's.

Resumes a run folder (its checkpoint and the buffers it saved) and times gradient
steps, alternating two ways of feeding them: the reference, each minibatch drawn with
``ReplayBuffer.sample`` and the weight average updated by
``AveragedModel.update_parameters``; and what ``Trainer`` does, minibatches read from
the buffers' memmap storage by ``tamprl.data.sampling.StorageSampler`` and the average
updated from tensor lists built once (``Trainer._update_ema``, the same arithmetic).
The networks, losses and optimizers are the same. The table gives medians over
repeats of the time a step and the ratio, the reference's over tamprl's.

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
    from tamprl.train import CHECKPOINT, Trainer, load_policy

    src = Path(args.run_dir)
    if not (src / CHECKPOINT).exists():
        raise SystemExit(f"{src}: no {CHECKPOINT} (pass a run folder that has one and its buffers/)")
    recipe = load_recipe(args.recipe) if args.recipe else load_policy(src / CHECKPOINT)[1]
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"  # resuming writes logs into the folder: the checkpoint copied, the buffers linked
        run.mkdir()
        shutil.copy2(src / CHECKPOINT, run / CHECKPOINT)
        (run / "buffers").symlink_to((src / "buffers").resolve())
        trainer = Trainer(recipe, run, progress=False, verbose=False)
        sizes = {name: len(b) for name, b in trainer.buffers.items()}
        tamprl_mixed, tamprl_ema = Trainer._mixed, Trainer._update_ema

        def reference_mixed(self, parts, keys_):
            """Trainer._mixed as it was, through ReplayBuffer.sample."""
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
            self.ema.update_parameters(self.policy)

        ways = {"ReplayBuffer.sample + AveragedModel": (reference_mixed, reference_ema),
                "StorageSampler + lists built once": (tamprl_mixed, tamprl_ema)}
        trainer.fit(20)  # warm up both paths' first-call costs
        times = {w: [] for w in ways}
        try:
            for _ in range(args.repeats):
                for w, (mixed, ema) in ways.items():
                    Trainer._mixed, Trainer._update_ema = mixed, ema
                    if trainer.ema is None:
                        Trainer._update_ema = tamprl_ema
                    t0 = time.perf_counter()
                    trainer.fit(args.steps)
                    times[w].append((time.perf_counter() - t0) / args.steps * 1e3)
        finally:
            Trainer._mixed, Trainer._update_ema = tamprl_mixed, tamprl_ema
        trainer.close()
    med = {w: statistics.median(v) for w, v in times.items()}
    ref, ours = med.values()
    print(f"# Trainer.fit on {src} ({recipe.objects} objects, batch {recipe.train.batch_size}), "
          f"{args.steps} steps x {args.repeats} repeats, one thread")
    print("# buffer rows: " + ", ".join(f"{k} {v:,}" for k, v in sizes.items()))
    print(f"{'minibatches and average':<38}{'ms/step':>9}{'vs reference':>14}")
    for w, m in med.items():
        print(f"{w:<38}{m:>9.2f}{ref / m:>13.2f}x")
    if args.json:
        print(json.dumps({"ms_per_step": med, "speedup": ref / ours, "rows": sizes}))


if __name__ == "__main__":
    main()
