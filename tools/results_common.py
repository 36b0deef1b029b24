"""What the results tools (``results_2d.py``, ``results_robosuite.py``) share: ``--reuse``,
keeping an earlier table's rows for the cells not evaluated now, and the curves' axes."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Callable


def sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def reused(path: Path, fresh: list[dict], settings: dict, cell: Callable[[dict], tuple]) -> list[dict]:
    """The rows of an earlier ``path`` to keep beside ``fresh``: cells (``cell(row)``) not
    evaluated now, evaluated with ``settings``, whose checkpoint is still the file it was."""
    if not path.exists():
        print(f"--reuse: no {path} yet; the table has only the checkpoints given")
        return []
    try:
        old = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SystemExit(f"--reuse: {path} is not JSON ({e}); delete it or run without --reuse") from None
    taken = {cell(r) for r in fresh}
    kept = []
    for r in old:
        where = f"{path}: {r.get('label')} at {r.get('objects')} objects ({r.get('checkpoint')})"
        if cell(r) in taken:
            continue
        differs = [k for k, v in settings.items() if r.get(k) != v]
        if differs:
            print(f"--reuse: dropped {where}: {', '.join(f'{k} {r.get(k)!r} not {settings[k]!r}' for k in differs)}")
        elif not Path(r["checkpoint"]).exists() or sha256(r["checkpoint"]) != r.get("sha256"):
            print(f"--reuse: dropped {where}: the checkpoint file is missing or changed since")
        else:
            kept.append(r)
    return kept


def write_table(out: Path, table: str, rows: list[dict]) -> None:
    """OUT.md and OUT.json (the latter atomically: ``--reuse`` reads it back)."""
    import os

    print(table)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(table + "\n")
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(rows, indent=1))
    os.replace(tmp, out.with_suffix(".json"))


def finish_success_axes(ax, title: str, xlabel: str) -> None:
    """A validation-success panel's labels, range, grid and legend."""
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("validation success %")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, title="held-out success", title_fontsize=7)


def save_figure(fig, path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
