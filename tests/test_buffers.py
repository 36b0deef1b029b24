"""Saved replay buffers: plain TorchRL reads them, they take the disk their rows take, they
resume into any capacity that holds them, and a damaged one is refused without a byte of
it changing."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import TensorDictReplayBuffer

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.data.inspect import inspect_buffer

README_PATH = "runs/smoke/buffers/motion"  # the path PLAIN_TORCHRL_SNIPPET opens
TASK_KEYS, MOTION_KEYS = B.dataset_keys((keys.OBSERVATION, keys.LIDAR, keys.GOAL))  # the 2D domain's
NEG_KEYS = (*TASK_KEYS, "negative")
VOCABULARY = ["moveto-and-grasp", "transfer", "place-and-retreat"]


def rows(first: int, n: int, names=MOTION_KEYS) -> TensorDict:
    """Rows ``first`` to ``first + n`` with the datasets' real keys; ``observation[:, 0]`` is the row's number."""
    i = torch.arange(first, first + n)
    f = i.float()[:, None]
    every = {
        keys.OBSERVATION: f + torch.arange(8.0), keys.LIDAR: f / 7 + torch.arange(39.0),
        keys.GOAL: -f + torch.arange(10.0),
        keys.TASK: i % 3, keys.TASK_PARAMS: torch.stack([i % 5, -(i % 2)], -1), keys.PLAN_ID: i // 10,
        keys.ATTENTION: f / 3 + torch.arange(5.0), keys.ACTION: torch.sin(f + torch.arange(4.0)),
        keys.PIXELS: (i[:, None, None, None] + torch.zeros(6, 6, 3, dtype=torch.int64)).to(torch.uint8),
        "negative": i % 2 == 0,
    }
    return TensorDict({k: every[k] for k in names}, [n])


def filled(capacity: int, total: int, names=MOTION_KEYS, chunk: int = 13) -> TensorDictReplayBuffer:
    """A buffer that saw ``total`` rows, a round of ``chunk`` at a time (it wraps past ``capacity``)."""
    buf = B.make_buffer(capacity, 8)
    for first in range(0, total, chunk):
        buf.extend(rows(first, min(chunk, total - first), names))
    return buf


def ids(data) -> list[int]:
    return data[keys.OBSERVATION][:, 0].long().tolist()


def assert_same_rows(got, want: TensorDict) -> None:
    assert got.batch_size == want.batch_size
    for key in want.keys():
        assert torch.equal(got[key], want[key]), key


def files_state(folder: Path) -> dict:
    """Every file's bytes and modification time."""
    return {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in sorted(folder.rglob("*")) if f.is_file()}


# every buffer a run writes, by name: its keys, capacity, and rows seen (fewer, as many, more than capacity)
CASES = {
    "task": (TASK_KEYS, 100, 37),
    "motion": ((*MOTION_KEYS, keys.PIXELS), 64, 20),
    "explore_task": (TASK_KEYS, 50, 130),
    "explore_motion": (MOTION_KEYS, 39, 39),
    "neg": (NEG_KEYS, 30, 1),
}


def test_the_readme_snippet_reads_every_buffer_a_save_writes(tmp_path):
    assert B.PLAIN_TORCHRL_SNIPPET.count(README_PATH) == 1
    assert set(CASES) == set(B.BUFFER_NAMES)
    for name, (names, capacity, total) in CASES.items():
        B.save_buffer(filled(capacity, total, names), tmp_path / name, vocabulary=VOCABULARY)
        namespace = {}
        exec(B.PLAIN_TORCHRL_SNIPPET.replace(README_PATH, str(tmp_path / name)), namespace)
        rb = namespace["rb"]
        assert isinstance(rb, TensorDictReplayBuffer) and len(rb) == min(capacity, total), name
        kept = min(capacity, total)
        assert_same_rows(rb[:kept], rows(total - kept, kept, names))  # the newest rows, oldest first


def test_disk_holds_the_rows_not_the_capacity(tmp_path):
    B.save_buffer(filled(100_000, 50), tmp_path / "motion")
    record = json.loads((tmp_path / "motion" / B.RECORD).read_text())
    row_bytes = sum(torch.Size(s["shape"]).numel() * getattr(torch, s["dtype"]).itemsize
                    for s in record["keys"].values())
    stored = sum(f.stat().st_size for f in (tmp_path / "motion" / "storage").rglob("*.memmap"))
    assert (record["rows"], record["capacity"]) == (50, 100_000) and stored == 50 * row_bytes
    assert B.saved_capacity(tmp_path / "motion") == 100_000


def test_a_saved_buffer_resumes_into_any_capacity_that_holds_it(tmp_path):
    B.save_buffer(filled(50, 130), tmp_path / "b")  # full and wrapped: rows 80..129
    bigger = B.load_buffer(tmp_path / "b", 80, 16)
    assert len(bigger) == 50 and bigger.storage.max_size == 80 and bigger.batch_size == 16
    bigger.extend(rows(130, 40))  # grows to its capacity, then drops the oldest
    assert len(bigger) == 80 and sorted(ids(bigger[:80])) == list(range(90, 170))
    same = B.load_buffer(tmp_path / "b")  # the capacity it was saved with
    same.extend(rows(130, 10))
    assert same.storage.max_size == 50 and sorted(ids(same[:50])) == list(range(90, 140))
    with pytest.raises(ValueError, match=re.escape(f"{tmp_path / 'b'}: holds 50 rows, more than the capacity 30")):
        B.load_buffer(tmp_path / "b", 30)
    B.save_buffer(bigger, tmp_path / "b")  # a resumed buffer saves and loads again
    again, = B.saved_rows(tmp_path / "b")[1]
    assert ids(again) == list(range(90, 170))


def test_buffers_saved_by_plain_dumps_still_open(tmp_path):
    """What save_buffer wrote before its record: TorchRL's ``dumps`` of the whole storage."""
    filled(100, 37).dumps(tmp_path / "partial")
    filled(50, 130).dumps(tmp_path / "wrapped")
    partial, wrapped = B.load_buffer(tmp_path / "partial"), B.load_buffer(tmp_path / "wrapped", 60)
    assert len(partial) == 37 and partial.storage.max_size == 100
    assert_same_rows(partial[:37], rows(0, 37))
    assert len(wrapped) == 50 and ids(wrapped[:50]) == list(range(80, 130))  # oldest first
    wrapped.extend(rows(130, 20))
    assert sorted(ids(wrapped[:60])) == list(range(90, 150))
    assert inspect_buffer(tmp_path / "partial").startswith(f"{tmp_path / 'partial'}: 37 rows (capacity 100)")


def _damage(folder: Path, how: str) -> Path:
    file = folder / "storage" / "lidar.memmap"
    if how == "truncated":
        os.truncate(file, 1000)
    elif how == "overwritten":
        with open(file, "r+b") as f:
            f.seek(5000)
            f.write(b"\0" * 64)
    else:
        file = folder / "storage" / "observation.memmap"
        file.unlink()
    return file


@pytest.mark.parametrize("how", ["truncated", "overwritten", "missing"])
@pytest.mark.parametrize("saver", ["save_buffer", "plain dumps"])
def test_a_damaged_buffer_is_refused_and_nothing_is_written(tmp_path, how, saver):
    folder = tmp_path / "motion"
    buf = filled(200, 150)
    B.save_buffer(buf, folder) if saver == "save_buffer" else buf.dumps(folder)
    good = files_state(folder)
    inspect_buffer(folder)
    B.load_buffer(folder, 300)
    B.saved_capacity(folder)
    assert files_state(folder) == good
    if saver == "plain dumps" and how == "overwritten":
        return  # no record of the bytes to hold them against
    file = _damage(folder, how)
    damaged = files_state(folder)
    for opening in (inspect_buffer, B.load_buffer, lambda p: B.load_buffer(p, 300), B.verify_buffer):
        with pytest.raises(B.DamagedBuffer, match=re.escape(str(file))):
            opening(folder)
    assert files_state(folder) == damaged  # not grown back, not rewritten
    assert issubclass(B.DamagedBuffer, ValueError)


@pytest.mark.parametrize("saver", ["save_buffer", "plain dumps"])
def test_unreadable_metadata_is_refused_naming_the_file(tmp_path, saver):
    metadata = ["storage/meta.json", "storage/storage_metadata.json", "writer/metadata.json", "buffer_metadata.json"]
    if saver == "save_buffer":
        metadata.append(B.RECORD)
    for i, (name, content) in enumerate((name, content) for name in metadata for content in ("", "{}", "[1, 2")):
        folder = tmp_path / f"b{i}"
        buf = filled(40, 30, TASK_KEYS)
        B.save_buffer(buf, folder) if saver == "save_buffer" else buf.dumps(folder)
        (folder / name).write_text(content)
        with pytest.raises(B.DamagedBuffer, match=re.escape(str(folder / name))):
            inspect_buffer(folder)
    with pytest.raises(FileNotFoundError, match="not a saved replay buffer"):
        inspect_buffer(tmp_path)


def test_inspect_names_abstract_actions_from_the_saved_vocabulary(tmp_path):
    buf = filled(100, 37, TASK_KEYS)
    B.save_buffer(buf, tmp_path / "named", vocabulary=VOCABULARY)
    B.save_buffer(buf, tmp_path / "plain")
    named = inspect_buffer(tmp_path / "named")
    assert "rows per abstract action: moveto-and-grasp 13, transfer 12, place-and-retreat 12\n" in named
    assert "rows per abstract action: 0 13, 1 12, 2 12\n" in inspect_buffer(tmp_path / "plain")
    assert "plans: 4, steps per plan: median 10, min 7, max 10" in inspect_buffer(tmp_path / "plain")
    # generic code: inspecting imports no domain
    probe = ("import sys; from tamprl.data.inspect import inspect_buffer; inspect_buffer(sys.argv[1]); "
             "print([m for m in sys.modules if m.startswith('tamprl.domains')])")
    out = subprocess.run([sys.executable, "-c", probe, str(tmp_path / "named")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.slow
def test_tamprl_inspect_prints_the_summary_alone_on_stdout_and_exits_2_on_a_damaged_buffer(tmp_path):
    for name in ("good", "damaged"):
        B.save_buffer(filled(100, 37), tmp_path / name)
    file = _damage(tmp_path / "damaged", "truncated")
    good, damaged = (subprocess.Popen([sys.executable, "-m", "tamprl.cli", "inspect", str(tmp_path / name)],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                     for name in ("good", "damaged"))  # side by side: each pays the imports
    (out, err), (_, damaged_err) = good.communicate(timeout=120), damaged.communicate(timeout=120)
    assert good.returncode == 0, err
    assert out.splitlines()[0] == f"{tmp_path / 'good'}: 37 rows (capacity 100)" and "\x1b" not in out
    assert damaged.returncode == 2 and str(file) in damaged_err and "Traceback" not in damaged_err


def test_the_readme_shows_the_snippet_these_tests_run():
    """The README's "Opening a run's buffers with TorchRL alone" is this text, so what a
    user copies is what the round-trip tests execute."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert B.PLAIN_TORCHRL_SNIPPET.strip() in readme
