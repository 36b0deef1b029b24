"""Validation success against wall-clock time (or refined plans) for several runs, in one PNG.

    python tools/plot_runs.py RUN[=LABEL] ... --out docs/img/compare.png [--x time|plans|both]

RUN is a run directory, its ``history.json``, or a checkpoint (``.pt``, which carries
the history: ``assets/checkpoints/pickplace2d/5obj-noprox-task.pt="task feedback"``).

``plans`` (the node runtimes' refined plans) is the axis to compare runs that shared
the machine with other work: training is capped per delivered plan, so success per
plan does not depend on how busy the cores were.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tamprl.training.reporting import validated


def read_history(path: Path) -> tuple[Path, list[dict]]:
    """A run's rounds from its directory, a history JSON file, or a checkpoint (which
    carries the history: shipped checkpoints plot without their run directory)."""
    if path.is_dir():
        path = path / "history.json"
    if not path.exists():
        raise SystemExit(f"{path}: not found (give a run directory, a history .json or a checkpoint .pt)")
    if path.suffix == ".pt":
        import torch

        hist = torch.load(path, weights_only=False, map_location="cpu").get("history")
        if not hist:
            raise SystemExit(f"{path}: the checkpoint carries no training history")
        return path, hist
    return path, json.loads(path.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="RUN (a run directory, its history.json or a checkpoint .pt), "
                                             "or RUN=label")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    ap.add_argument("--x", choices=["time", "plans", "both"], default="time")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_kinds = ["time", "plans"] if args.x == "both" else [args.x]
    fig, axes = plt.subplots(1, len(axes_kinds), figsize=(6.5 * len(axes_kinds), 3.8), squeeze=False)
    runs = []  # (file, history, label), read once for both axes
    for spec in args.runs:
        path, _, label = spec.partition("=")
        hist_file, hist = read_history(Path(path))
        runs.append((hist_file, validated(hist), label or path))  # not the rounds that carry a validation
    # Past ten runs the default cycle repeats its colours: tab20's dark shades, then its light ones.
    colors = plt.get_cmap("tab20").colors
    colors = colors[0::2] + colors[1::2]
    for ax, kind in zip(axes[0], axes_kinds):
        for i, (hist_file, hist, label) in enumerate(runs):
            if kind == "plans" and any("refined_plans" not in h for h in hist):
                raise SystemExit(f"{hist_file}: no refined_plans (a rounds-runtime run); use --x time")
            x = [h["wall_s"] / 60 for h in hist] if kind == "time" else [h["refined_plans"] for h in hist]
            ax.plot(x, [100 * h["success_rate"] for h in hist], "o-", ms=3, label=label,
                    color=colors[i % len(colors)])
        ax.set_xlabel("wall-clock minutes" if kind == "time" else "refined plans (supervision delivered)")
        ax.set_ylabel("held-out success % (validation episodes)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        if args.title:
            ax.set_title(args.title, fontsize=9)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()
