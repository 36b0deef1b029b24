"""`tamprl inspect`: what a saved buffer holds, read from its verified files without writing to them."""

from __future__ import annotations

from pathlib import Path

import torch

from tamprl.data import buffers as B
from tamprl.data import keys


def inspect_buffer(path: str | Path, rows: int = 3) -> str:
    """A summary of the buffer saved at ``path``; raises ``FileNotFoundError`` where none
    is, ``buffers.DamagedBuffer`` (a ``ValueError``) where its files or metadata are damaged."""
    info, parts = B.saved_rows(path)
    n = info.rows
    lines = [f"{info.path}: {n} rows (capacity {info.capacity})"]
    if n == 0:
        return "\n".join(lines)
    lines.append("keys:")
    for key, t in sorted(parts[0].items(True, True), key=lambda kv: str(kv[0])):
        lines.append(f"  {str(key):<24} shape {tuple(t.shape[1:])!s:<10} {str(t.dtype).replace('torch.', '')}")

    def column(key) -> torch.Tensor:
        return torch.cat([p.get(key) for p in parts]).reshape(-1)

    if keys.TASK in parts[0].keys():
        counts = torch.bincount(column(keys.TASK), minlength=len(info.vocabulary or ()))
        vocabulary = info.vocabulary or ()
        names = [vocabulary[i] if i < len(vocabulary) else str(i) for i in range(len(counts))]
        lines.append("rows per abstract action: " + ", ".join(f"{s} {int(c)}" for s, c in zip(names, counts)))
    if "negative" in parts[0].keys():  # D_neg: rejected proposals, not plans
        lines.append(f"negative examples (actions the execution monitor rejected): {int(column('negative').sum())}")
    elif keys.PLAN_ID in parts[0].keys():
        _, per_plan = torch.unique(column(keys.PLAN_ID), return_counts=True)
        lines.append(
            f"plans: {len(per_plan)}, steps per plan: median {int(per_plan.median())}, "
            f"min {int(per_plan.min())}, max {int(per_plan.max())}"
        )
    first = torch.cat([p[:rows] for p in parts])[:rows]
    lines.append(f"first {len(first)} rows:")
    for row in first:
        fields = [f"{key}={[round(float(x), 3) for x in row[key].reshape(-1)][:6]}"
                  for key in (keys.TASK, keys.TASK_PARAMS, keys.ACTION, keys.ATTENTION) if key in row.keys()]
        lines.append("  " + "  ".join(fields))
    return "\n".join(lines)
