"""The supervision datasets: TorchRL replay buffers on memmap storage.

``D_task`` holds what π_hi learns from (observation, goal, abstract-action labels),
``D_motion`` what π_lo learns from (observation, abstract action, attention, control).
Each is saved with the buffer's own ``dumps``, so plain TorchRL reads it back:
``TensorDictReplayBuffer(storage=LazyMemmapStorage(N)).loads(path)``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

from tamprl.data import keys

# D_task and D_motion from the base problems; the same from problems the exploration
# node sent back (task feedback); D_neg, abstract actions the execution monitor rejected.
BUFFER_NAMES = ("task", "motion", "explore_task", "explore_motion", "neg")
TASK_KEYS = (keys.OBSERVATION, keys.LIDAR, keys.GOAL, keys.TASK, keys.TASK_PARAMS, keys.PLAN_ID)
MOTION_KEYS = (keys.OBSERVATION, keys.LIDAR, keys.GOAL, keys.TASK, keys.TASK_PARAMS, keys.ATTENTION, keys.ACTION)
OPTIONAL_KEYS = (keys.PIXELS,)  # kept in both datasets when the env produces them


def make_buffer(capacity: int, batch_size: int = 256) -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(storage=LazyMemmapStorage(capacity), batch_size=batch_size)


def supervision(frames: TensorDictBase) -> tuple[TensorDictBase, TensorDictBase]:
    """Rows the expert vouched for, split into the task and the motion dataset's keys."""
    frames = frames.reshape(-1)
    ok = frames[keys.EXPERT_OK].reshape(-1)
    good = frames[ok]
    extra = [k for k in OPTIONAL_KEYS if k in good.keys()]
    motion = good.select(*MOTION_KEYS, *extra).clone()
    if keys.EXPERT_ACTION in good.keys(True):
        motion.set(keys.ACTION, good.get(keys.EXPERT_ACTION).clone())  # the label, not the perturbed control
    return good.select(*TASK_KEYS, *extra).clone(), motion


def save_buffer(buffer: TensorDictReplayBuffer, path: str | os.PathLike) -> None:
    """``buffer.dumps`` into a sibling folder, then swap it in: a kill mid-write leaves
    the previous copy intact."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    old = path.with_name(path.name + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    buffer.dumps(tmp)
    if path.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def saved(path: str | os.PathLike) -> bool:
    """Whether a buffer was saved at ``path`` (or survives as its ``.old`` copy)."""
    path = Path(path)
    return (path / "buffer_metadata.json").exists() or (path.with_name(path.name + ".old") / "buffer_metadata.json").exists()


def saved_capacity(path: str | os.PathLike) -> int:
    """The capacity a buffer was saved with: the first dimension of any stored field
    (the storage's own metadata). Loading needs it: TorchRL copies into a storage of
    the same size."""
    fields = json.loads((Path(path) / "storage" / "meta.json").read_text())
    return next(v["shape"][0] for v in fields.values() if isinstance(v, dict) and "shape" in v)


def load_buffer(path: str | os.PathLike, capacity: int | None = None, batch_size: int = 256) -> TensorDictReplayBuffer:
    """A saved buffer; ``capacity`` defaults to the one it was saved with."""
    path = Path(path)
    if not path.exists() and path.with_name(path.name + ".old").exists():
        path = path.with_name(path.name + ".old")  # killed between the two renames
    if not (path / "buffer_metadata.json").exists():
        raise FileNotFoundError(f"{path}: not a saved replay buffer (no buffer_metadata.json)")
    buffer = make_buffer(capacity or saved_capacity(path), batch_size)
    buffer.loads(path)
    return buffer
