"""`tamprl inspect`: what a saved buffer holds, read back with TorchRL's own API."""

from __future__ import annotations

from pathlib import Path

import torch

from tamprl.data import buffers as B
from tamprl.data import keys


def inspect_buffer(path: str | Path, rows: int = 3) -> str:
    from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

    path = Path(path)
    if not (path / "buffer_metadata.json").exists():
        raise FileNotFoundError(f"{path}: not a saved replay buffer (no buffer_metadata.json)")
    capacity = B.saved_capacity(path)
    buffer = TensorDictReplayBuffer(storage=LazyMemmapStorage(capacity))
    buffer.loads(path)
    n = len(buffer)
    lines = [f"{path}: {n} rows (capacity {capacity})"]
    if n == 0:
        return "\n".join(lines)
    data = buffer[:n]
    lines.append("keys:")
    for key in sorted(data.keys(True, True), key=str):
        t = data.get(key)
        lines.append(f"  {str(key):<24} shape {tuple(t.shape[1:])!s:<10} {str(t.dtype).replace('torch.', '')}")
    if keys.TASK in data.keys():
        from tamprl.domains.pickplace2d.features import SCHEMA_NAMES

        counts = torch.bincount(data[keys.TASK].reshape(-1), minlength=len(SCHEMA_NAMES))
        lines.append("rows per abstract action: " + ", ".join(f"{s} {int(c)}" for s, c in zip(SCHEMA_NAMES, counts)))
    if "negative" in data.keys():  # D_neg: rejected proposals, not plans
        lines.append(f"negative examples (actions the execution monitor rejected): {int(data['negative'].sum())}")
    elif keys.PLAN_ID in data.keys():
        ids = data[keys.PLAN_ID].reshape(-1)
        _, per_plan = torch.unique(ids, return_counts=True)
        lines.append(
            f"plans: {len(per_plan)}, steps per plan: median {int(per_plan.median())}, "
            f"min {int(per_plan.min())}, max {int(per_plan.max())}"
        )
    lines.append(f"first {min(rows, n)} rows:")
    for i in range(min(rows, n)):
        row = data[i]
        parts = []
        for key in (keys.TASK, keys.TASK_PARAMS, keys.ACTION, keys.ATTENTION):
            if key in row.keys():
                v = row[key]
                parts.append(f"{key}={[round(float(x), 3) for x in v.reshape(-1)][:6]}")
        lines.append("  " + "  ".join(parts))
    return "\n".join(lines)
