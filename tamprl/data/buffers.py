"""The supervision datasets: TorchRL replay buffers on memmap storage.

``D_task`` holds what π_hi learns from (observation, goal, abstract-action labels),
``D_motion`` what π_lo learns from (observation, abstract action, attention, control).
Each is saved with the ``dumps`` of a buffer holding just its filled rows, oldest first:
the disk holds the data, not the capacity, and plain TorchRL reads it back without
knowing the capacity (``PLAIN_TORCHRL_SNIPPET``). A record written last (``RECORD``)
keeps the row count, the capacity, each key's shape and dtype, and every file's size
and sha256; opening a buffer checks them and refuses a damaged one (``DamagedBuffer``)
instead of training on zeros. Nothing that opens a buffer writes to its files: rows are
read through private (copy-on-write) maps.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

from tamprl.data import keys
from tamprl.data.arrival import ArrivalHold, arrival_rows

# D_task and D_motion from the base problems; the same from problems the exploration
# node sent back (task feedback); D_neg, abstract actions the execution monitor rejected.
BUFFER_NAMES = ("task", "motion", "explore_task", "explore_motion", "neg")


def dataset_keys(observation_keys: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The task and the motion dataset's keys: what the policies read (the domain's
    ``observation_keys``), and their labels."""
    return ((*observation_keys, keys.TASK, keys.TASK_PARAMS, keys.PLAN_ID),
            (*observation_keys, keys.TASK, keys.TASK_PARAMS, keys.ATTENTION, keys.ACTION))


OPTIONAL_KEYS = (keys.PIXELS,)  # kept in both datasets when the env produces them

# How to open a saved buffer with TorchRL and tensordict alone (the README quotes it).
PLAIN_TORCHRL_SNIPPET = """\
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

rows = TensorDict.load_memmap("runs/smoke/buffers/motion/storage")  # the saved rows, oldest first
rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(len(rows)))  # or more, to keep adding rows
rb.extend(rows)
"""

RECORD = "tamprl_buffer.json"  # written last by save_buffer; buffers saved before it existed lack it
RECORD_FORMAT = 1
_TENSORDICT_META = ("shape", "device", "_type", "names")  # meta.json entries that are not keys


class DamagedBuffer(ValueError):
    """A saved buffer whose files disagree with its metadata (truncated, overwritten,
    half-copied) or whose metadata cannot be read."""


@dataclass(frozen=True)
class SavedBuffer:
    """What the metadata of a saved buffer, checked against its files, says it holds."""

    path: Path
    rows: int
    capacity: int  # of the buffer it was saved from
    vocabulary: tuple[str, ...] | None  # names of the ``task`` values, index = value
    oldest: int  # storage row of the oldest row: 0, but for a full buffer saved without RECORD


def make_buffer(capacity: int, batch_size: int = 256) -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(storage=LazyMemmapStorage(capacity), batch_size=batch_size)


def supervision(frames: TensorDictBase, observation_keys: tuple[str, ...],
                hold: ArrivalHold | None = None) -> tuple[TensorDictBase, TensorDictBase]:
    """Rows the expert vouched for, split into the task and the motion dataset's keys;
    with ``hold`` (``collect.arrival_rows``), the motion rows end with the batch's arrival
    rows (``data/arrival.py``)."""
    task_keys, motion_keys = dataset_keys(observation_keys)
    frames = frames.reshape(-1)
    ok = frames[keys.EXPERT_OK].reshape(-1)
    good = frames[ok]
    extra = [k for k in OPTIONAL_KEYS if k in good.keys()]
    motion = good.select(*motion_keys, *extra).clone()
    if keys.EXPERT_ACTION in good.keys(True):
        motion.set(keys.ACTION, good.get(keys.EXPERT_ACTION).clone())  # the label, not the perturbed control
    if hold is not None:
        held = arrival_rows(frames, (*motion_keys, *extra), hold)
        if held is not None:
            motion = torch.cat([motion, held])
    return good.select(*task_keys, *extra).clone(), motion


def save_buffer(buffer: TensorDictReplayBuffer, path: str | os.PathLike, *,
                vocabulary: list[str] | None = None) -> None:
    """The filled rows, oldest first, into a sibling folder that is then swapped in: a
    kill mid-write leaves the previous copy intact. ``vocabulary`` names the ``task``
    values (index = value) for ``tamprl inspect``."""
    path = Path(path)
    rows = len(buffer)
    if rows == 0:
        raise ValueError(f"{path}: not saved, the buffer is empty (TorchRL cannot save a storage that never saw a row)")
    capacity = buffer.storage.max_size
    oldest = buffer.write_count % capacity if rows == capacity else 0  # the round-robin writer's next row
    tmp = path.with_name(path.name + ".tmp")
    old = path.with_name(path.name + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    # written in place in tmp/storage: its dumps then only writes the metadata
    snapshot = TensorDictReplayBuffer(storage=LazyMemmapStorage(rows, scratch_dir=tmp / "storage"),
                                      batch_size=buffer.batch_size)
    for part in _oldest_first(buffer.storage.get(slice(0, rows)), rows, oldest):
        snapshot.extend(part)
    snapshot.dumps(tmp)
    first = snapshot.storage.get(slice(0, 1))
    key_specs = {".".join(k) if isinstance(k, tuple) else k:
                 {"shape": list(t.shape[1:]), "dtype": str(t.dtype).removeprefix("torch.")}
                 for k, t in first.items(True, True)}
    del snapshot, first
    files = {f.relative_to(tmp).as_posix(): {"bytes": f.stat().st_size, "sha256": _sha256(f)}
             for f in sorted(tmp.rglob("*")) if f.is_file()}
    record = {"format": RECORD_FORMAT, "rows": rows, "capacity": capacity, "order": "oldest first",
              "vocabulary": None if vocabulary is None else [str(v) for v in vocabulary],
              "keys": key_specs, "files": files}
    (tmp / RECORD).write_text(json.dumps(record, indent=1))
    if path.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def saved(path: str | os.PathLike) -> bool:
    """Whether a buffer was saved at ``path`` (or survives as its ``.old`` copy)."""
    path = Path(path)
    return any((p / "buffer_metadata.json").exists() for p in (path, path.with_name(path.name + ".old")))


def saved_capacity(path: str | os.PathLike) -> int:
    """The capacity of the buffer that was saved at ``path`` (more than the rows it holds
    until it filled up)."""
    path = Path(path)
    if (path / RECORD).exists():
        return _read_record(path / RECORD)["capacity"]
    return _batch_rows(_read_json(path / "storage" / "meta.json"), path / "storage" / "meta.json")


def verify_buffer(path: str | os.PathLike) -> SavedBuffer:
    """Checks a saved buffer's files against its metadata, writing nothing: each tensor
    file has the bytes its ``meta.json`` shape and dtype take and, where ``RECORD``
    exists, every file has the size and sha256 it was saved with. Buffers saved before
    ``RECORD`` existed get the first check only. Raises ``DamagedBuffer`` naming the file."""
    path = Path(path)
    if not (path / "buffer_metadata.json").is_file():
        raise FileNotFoundError(f"{path}: not a saved replay buffer (no buffer_metadata.json)")
    record = _read_record(path / RECORD) if (path / RECORD).exists() else None
    if record is not None:
        for name, entry in record["files"].items():
            _check_size(path / name, entry["bytes"], f"{RECORD} says")
    storage = path / "storage"
    for file, shape, dtype in _tensor_files(storage):
        _check_size(file, shape.numel() * dtype.itemsize, f"meta.json says {tuple(shape)} {dtype}, so")
    buffer_meta = _read_json(path / "buffer_metadata.json")
    if not isinstance(buffer_meta, dict) or "batch_size" not in buffer_meta:  # what TorchRL's loads reads
        raise DamagedBuffer(f"{path / 'buffer_metadata.json'}: no batch_size in {buffer_meta!r}")
    stored = _read_json(storage / "storage_metadata.json")
    batch_rows = _batch_rows(_read_json(storage / "meta.json"), storage / "meta.json")
    if not isinstance(stored, dict) or stored.get("is_pytree", False):
        raise DamagedBuffer(f"{storage / 'storage_metadata.json'}: not a TensorDict storage's metadata: {stored!r}")
    rows = stored.get("len")
    if not isinstance(rows, int) or not 0 <= rows <= batch_rows:
        raise DamagedBuffer(f"{storage / 'storage_metadata.json'}: len {rows!r}, for a storage of {batch_rows} rows")
    if record is None:
        cursor = _read_json(path / "writer" / "metadata.json")
        cursor = cursor.get("cursor") if isinstance(cursor, dict) else None
        if not isinstance(cursor, int) or not 0 <= cursor < batch_rows:
            raise DamagedBuffer(f"{path / 'writer' / 'metadata.json'}: cursor {cursor!r}, "
                                f"for a storage of {batch_rows} rows")
        return SavedBuffer(path, rows, batch_rows, None, cursor if rows == batch_rows else 0)
    if not rows == batch_rows == record["rows"]:
        raise DamagedBuffer(f"{path / RECORD}: rows {record['rows']}, but the storage holds {batch_rows} "
                            f"with len {rows} ({storage / 'storage_metadata.json'})")
    for name, entry in record["files"].items():
        if _sha256(path / name) != entry["sha256"]:
            raise DamagedBuffer(f"{path / name}: its bytes changed since it was saved (sha256 differs from {RECORD}'s)")
    vocabulary = record["vocabulary"]
    return SavedBuffer(path, rows, record["capacity"], None if vocabulary is None else tuple(vocabulary), 0)


def saved_rows(path: str | os.PathLike) -> tuple[SavedBuffer, list[TensorDictBase]]:
    """A verified saved buffer and its rows, oldest first: one part, or two for a full
    buffer saved without ``RECORD``. The tensors map the files privately: writing to
    them never reaches the disk, and a file shorter than its metadata cannot be mapped."""
    info = verify_buffer(path)
    data = _map_read_only(info.path / "storage")
    return info, _oldest_first(data, info.rows, info.oldest)


def load_buffer(path: str | os.PathLike, capacity: int | None = None, batch_size: int = 256) -> TensorDictReplayBuffer:
    """A saved buffer, verified, in a buffer of ``capacity`` rows (default: the capacity it
    was saved from) that keeps filling from where it stopped."""
    path = Path(path)
    if not path.exists() and path.with_name(path.name + ".old").exists():
        path = path.with_name(path.name + ".old")  # killed between the two renames
    info, parts = saved_rows(path)
    capacity = capacity or info.capacity
    if info.rows > capacity:
        raise ValueError(f"{path}: holds {info.rows} rows, more than the capacity {capacity} it is loaded into "
                         f"(load it into {info.rows} rows or more)")
    buffer = make_buffer(capacity, batch_size)
    for part in parts:
        if len(part):  # TorchRL refuses to extend by nothing
            buffer.extend(part)
    return buffer


def check_run_buffers(folder: str | os.PathLike, capacity: int) -> None:
    """Verifies a run's saved buffers (``RUN_DIR/buffers``) and that each fits
    ``capacity``, reading nothing into memory: what a runtime that loads them
    elsewhere (the Ray training actor) checks first, so a damaged or oversized one is
    refused by name before any actor starts."""
    for name in BUFFER_NAMES:
        path = Path(folder) / name
        if not path.exists() and path.with_name(path.name + ".old").exists():
            path = path.with_name(path.name + ".old")
        if not saved(path):
            continue
        info = verify_buffer(path)
        if info.rows > capacity:
            raise ValueError(f"{path}: holds {info.rows} rows, more than buffers.capacity {capacity} "
                             f"(set buffers.capacity={info.rows} or more)")


def _oldest_first(data: TensorDictBase, rows: int, oldest: int) -> list[TensorDictBase]:
    return [data[oldest:rows], data[:oldest]] if oldest else [data[:rows]]


def _sha256(file: Path) -> str:
    with open(file, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _read_json(file: Path):
    try:
        return json.loads(file.read_text())
    except FileNotFoundError:
        raise DamagedBuffer(f"{file}: missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DamagedBuffer(f"{file}: unreadable metadata ({exc})") from None


def _read_record(file: Path) -> dict:
    record = _read_json(file)
    ok = (isinstance(record, dict) and record.get("format") == RECORD_FORMAT
          and all(isinstance(record.get(k), int) and record[k] > 0 for k in ("rows", "capacity"))
          and isinstance(record.get("files"), dict)
          and all(isinstance(e, dict) and isinstance(e.get("bytes"), int) and isinstance(e.get("sha256"), str)
                  for e in record["files"].values())
          and (record.get("vocabulary") is None or isinstance(record["vocabulary"], list)))
    if not ok:
        raise DamagedBuffer(f"{file}: not a tamprl buffer record of format {RECORD_FORMAT}")
    return record


def _check_size(file: Path, expected: int, why: str) -> None:
    if not file.is_file():
        if expected == 0:
            return  # tensordict writes no file for a tensor without elements
        raise DamagedBuffer(f"{file}: missing ({why} {expected} bytes)")
    size = file.stat().st_size
    if size != expected:
        raise DamagedBuffer(f"{file}: holds {size} bytes, {why} {expected}")


def _batch_rows(meta, file: Path) -> int:
    shape = meta.get("shape") if isinstance(meta, dict) else None
    if not (isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and shape[0] >= 0):
        raise DamagedBuffer(f"{file}: batch shape {shape!r}, expected one dimension of rows")
    return shape[0]


def _tensor_files(folder: Path, prefix: tuple = ()) -> list[tuple[Path, torch.Size, torch.dtype]]:
    """(file, shape, dtype) of every tensor tensordict's ``meta.json`` files under ``folder`` name."""
    meta_file = folder / "meta.json"
    meta = _read_json(meta_file)
    if not isinstance(meta, dict):
        raise DamagedBuffer(f"{meta_file}: not a tensordict meta.json")
    out = []
    for key, entry in meta.items():
        if key in _TENSORDICT_META:
            continue
        if isinstance(entry, dict) and entry.get("type") == "TensorDict":
            out += _tensor_files(folder / key, (*prefix, key))
            continue
        shape, dtype = (entry.get("shape"), entry.get("dtype")) if isinstance(entry, dict) else (None, None)
        dtype = getattr(torch, dtype.removeprefix("torch."), None) if isinstance(dtype, str) else None
        if (not isinstance(dtype, torch.dtype) or entry.get("is_nested", False) or not isinstance(shape, list)
                or not all(isinstance(d, int) and d >= 0 for d in shape)):
            raise DamagedBuffer(f"{meta_file}: entry {key!r} is not a tensor tamprl reads: {entry!r}")
        out.append((folder / f"{key}.memmap", torch.Size(shape), dtype))
    return out


def _map_read_only(storage: Path) -> TensorDict:
    """The storage's TensorDict over private maps of its (verified) files."""
    data = TensorDict(batch_size=[_batch_rows(_read_json(storage / "meta.json"), storage / "meta.json")])
    for file, shape, dtype in _tensor_files(storage):
        key = file.relative_to(storage).with_suffix("").parts
        if shape.numel() == 0:
            tensor = torch.empty(shape, dtype=dtype)
        else:
            tensor = torch.from_file(str(file), shared=False, size=shape.numel(), dtype=dtype).view(shape)
        data.set(key if len(key) > 1 else key[0], tensor)
    return data
