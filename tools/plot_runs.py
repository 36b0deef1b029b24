"""Validation success against wall-clock time for several runs, in one PNG.

    python tools/plot_runs.py RUN_DIR[=LABEL] ... --out docs/img/compare.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="RUN_DIR or RUN_DIR=label")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for spec in args.runs:
        path, _, label = spec.partition("=")
        hist_file = Path(path) / "history.json"
        if not hist_file.exists():
            raise SystemExit(f"{hist_file}: not found (is {path} a run directory?)")
        hist = json.loads(hist_file.read_text())
        ax.plot([h["wall_s"] / 60 for h in hist], [100 * h["success_rate"] for h in hist], "o-", ms=3,
                label=label or path)
    ax.set_xlabel("wall-clock minutes")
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
