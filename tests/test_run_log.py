"""Run event log and MCAP export: concurrent appends, torn last lines, schemas, CLI."""

import json
import multiprocessing
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from tamprl.data.run_log import CHANNELS, SCHEMAS, RunLog, read_events
from tamprl.export import TOPICS, export_mcap

N_PER_WRITER = 60


def _writer(run_dir, node):
    log = RunLog(run_dir)
    for i in range(N_PER_WRITER):
        log.log_plan(node, i, ["(move robot0 can0)", "(transfer can0 targ3)"], True, 0.01 * i)
        # long lines, to catch interleaving were writes not atomic
        log.log_trajectory(node, i, i, "(transfer can0 targ3)", np.random.rand(200, 3), 7, 0.5, i % 2 == 0)


def _fill(run_dir, t0=1_700_000_000.0):
    """A small run with every channel, logged out of time order across channels."""
    log = RunLog(run_dir)
    log.log_metrics(1, {"loss_task": np.float32(0.5), "loss_motion": 0.1, "success_rate": float("nan")}, time=t0 + 3)
    log.log_plan("task-0", 7, ["(move robot0 can0)", "(transfer can0 targ3)"], True, 0.02, time=t0 + 1)
    log.log_trajectory("motion-0", 7, 0, "(move robot0 can0)", np.zeros((5, 3)), np.int64(12), 0.3, False, time=t0 + 2)
    log.log_trajectory("motion-1", 7, 0, "(transfer can0 targ3)", [[0, 0, 0], [1, 1, 0.5]], 4, 0.1, True, time=t0 + 2.5)
    log.log_rollout("trainer", 1_000_000, True, 42, np.ones((42, 2)), 3, time=t0 + 4)
    log.log_metrics(2, {"loss_task": 0.4}, time=t0 + 5)
    return {"plans": 1, "trajectories": 2, "rollouts": 1, "metrics": 2}


_TYPES = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}


def _check(value, schema, where="$"):
    """The subset of JSON Schema that SCHEMAS uses (type, required, properties, items,
    min/maxItems, additionalProperties): enough to hold the exporter to its schemas
    without adding the jsonschema package."""
    types = schema.get("type")
    if types is not None:
        types = [types] if isinstance(types, str) else types

        def ok(t):
            if t == "integer":
                return isinstance(value, int) and not isinstance(value, bool)
            if t == "number":
                return isinstance(value, (int, float)) and not isinstance(value, bool)
            return isinstance(value, _TYPES[t])

        assert any(ok(t) for t in types), f"{where}: {value!r} is not {types}"
    if isinstance(value, dict):
        for key in schema.get("required", []):
            assert key in value, f"{where}: missing {key!r}"
        props = schema.get("properties", {})
        for key, v in value.items():
            if key in props:
                _check(v, props[key], f"{where}.{key}")
            elif isinstance(schema.get("additionalProperties"), dict):
                _check(v, schema["additionalProperties"], f"{where}.{key}")
    if isinstance(value, list):
        assert schema.get("minItems", 0) <= len(value) <= schema.get("maxItems", len(value)), where
        for i, v in enumerate(value):
            if "items" in schema:
                _check(v, schema["items"], f"{where}[{i}]")


def _read_mcap(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(schema, channel, message) for schema, channel, message in reader.iter_messages(log_time_order=False)]
    return summary, msgs


def test_two_processes_append_to_one_log(tmp_path):
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_writer, args=(str(tmp_path), f"motion-{k}")) for k in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(30)
        assert p.exitcode == 0
    for channel in ("plans", "trajectories"):
        raw = (tmp_path / "events" / f"{channel}.jsonl").read_text().splitlines()
        assert len(raw) == 2 * N_PER_WRITER and all(json.loads(line) for line in raw)  # no torn or merged lines
        events = list(read_events(tmp_path, channel))
        assert len(events) == 2 * N_PER_WRITER
        for node in ("motion-0", "motion-1"):
            seeds = [e["problem_seed"] for e in events if e["node"] == node]
            assert seeds == list(range(N_PER_WRITER))  # each writer's order kept
        for e in events:
            _check(e, SCHEMAS[channel])
    traj = next(read_events(tmp_path, "trajectories"))["traj"]
    assert len(traj) == 200 and all(len(p) == 3 and isinstance(p[0], float) for p in traj)


def test_truncated_last_line_is_skipped(tmp_path):
    log = RunLog(tmp_path, fsync=True)
    for step in range(3):
        log.log_metrics(step, {"loss": 1.0 / (step + 1)})
    path = tmp_path / "events" / "metrics.jsonl"
    with open(path, "ab") as f:  # what a writer killed mid-line leaves
        f.write(b'{"time": 1.0, "node": "trainer", "values": {"lo')
    events = list(read_events(tmp_path, "metrics"))
    assert [e["step"] for e in events] == [0, 1, 2]
    assert events[0]["node"] == "trainer" and time.time() - 60 < events[0]["time"] <= time.time()
    assert list(read_events(tmp_path, "rollouts")) == []  # no file yet: nothing, no error
    with pytest.raises(ValueError, match="unknown channel"):
        list(read_events(tmp_path, "nosuch"))


def test_numpy_and_nan_serialize(tmp_path):
    log = RunLog(tmp_path)
    e = log.log_metrics(np.int64(4), {"a": np.float64(0.25), "b": float("nan"), "c": np.int32(3)})
    (back,) = read_events(tmp_path, "metrics")
    assert back["values"] == {"a": 0.25, "b": None, "c": 3} and back["step"] == 4
    assert back["time"] == pytest.approx(e["time"])
    _check(back, SCHEMAS["metrics"])


def test_export_mcap_round_trip(tmp_path):
    run = tmp_path / "run"
    expected = _fill(run)
    with open(run / "events" / "plans.jsonl", "ab") as f:
        f.write(b'{"time": 17')  # torn last line
    out = tmp_path / "run.mcap"
    counts = export_mcap(run, out)
    assert counts == expected
    assert not (tmp_path / "run.mcap.tmp").exists()

    summary, msgs = _read_mcap(out)
    assert {c.topic for c in summary.channels.values()} == set(TOPICS.values())
    assert all(c.message_encoding == "json" for c in summary.channels.values())
    assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
    assert summary.statistics.message_count == sum(expected.values())

    times = [m.log_time for _, _, m in msgs]
    assert times == sorted(times) and len(set(times)) == len(times)  # written in time order
    per_topic = {}
    for schema, channel, message in msgs:
        channel_name = channel.topic.rsplit("/", 1)[1]
        per_topic[channel_name] = per_topic.get(channel_name, 0) + 1
        assert json.loads(schema.data) == SCHEMAS[channel_name]
        event = json.loads(message.data)  # strict JSON: no NaN
        _check(event, SCHEMAS[channel_name])
        assert message.log_time == message.publish_time == round(event["time"] * 1e9)
    assert per_topic == expected
    assert [json.loads(m.data)["step"] for _, c, m in msgs if c.topic == "/tamprl/metrics"] == [1, 2]


def test_export_falls_back_to_history_json(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    history = [
        {"round": 1, "wall_s": 30.0, "loss_task": 0.8, "loss_motion": 0.09, "success_rate": 0.0, "mean_length": float("nan")},
        {"round": 2, "wall_s": 65.0, "loss_task": 0.2, "loss_motion": 0.03, "success_rate": 0.5, "mean_length": 80.0},
        {"round": 3, "wall_s": 100.5, "loss_task": 0.1, "loss_motion": 0.02, "success_rate": 0.9, "mean_length": 60.0},
    ]
    (run / "history.json").write_text(json.dumps(history, indent=1))  # NaN, as the trainer writes it
    mtime = 1_700_000_500.0
    os.utime(run / "history.json", (mtime, mtime))
    RunLog(run).log_plan("task-0", 1, ["(move robot0 can0)"], True, 0.01, time=mtime - 50)

    counts = export_mcap(run, tmp_path / "h.mcap")
    assert counts == {"plans": 1, "trajectories": 0, "rollouts": 0, "metrics": 3}
    _, msgs = _read_mcap(tmp_path / "h.mcap")
    metrics = [(m.log_time, json.loads(m.data)) for _, c, m in msgs if c.topic == "/tamprl/metrics"]
    assert [e["step"] for _, e in metrics] == [1, 2, 3]
    assert [t / 1e9 for t, _ in metrics] == pytest.approx([mtime - 70.5, mtime - 35.5, mtime])
    assert metrics[0][1]["values"]["mean_length"] is None and metrics[2][1]["values"]["success_rate"] == 0.9
    assert "round" not in metrics[0][1]["values"]
    for _, e in metrics:
        _check(e, SCHEMAS["metrics"])
    assert [c.topic for _, c, _ in msgs] == ["/tamprl/metrics", "/tamprl/plans", "/tamprl/metrics", "/tamprl/metrics"]


def test_export_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="nosuch"):
        export_mcap(tmp_path / "nosuch", tmp_path / "x.mcap")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="history.json"):
        export_mcap(tmp_path / "empty", tmp_path / "x.mcap")
    _fill(tmp_path / "run")
    with pytest.raises(FileNotFoundError, match="no-dir"):
        export_mcap(tmp_path / "run", tmp_path / "no-dir" / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tamprl.cli", "export-mcap", *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def test_cli_export_mcap(tmp_path):
    expected = _fill(tmp_path / "run")
    out = tmp_path / "run.mcap"
    res = _cli(tmp_path / "run", out)
    assert res.returncode == 0, res.stderr
    line = res.stdout.strip()
    assert str(out) in line and all(f"{c}={n}" in line for c, n in expected.items())
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"

    missing = tmp_path / "missing-run"
    res = _cli(missing, tmp_path / "m.mcap")
    assert res.returncode == 2
    assert res.stderr.startswith("tamprl export-mcap: ") and str(missing) in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "m.mcap").exists()


def test_channels_and_schemas_agree():
    assert set(SCHEMAS) == set(CHANNELS) == set(TOPICS)
    for channel, schema in SCHEMAS.items():
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        assert {"time", "node"} <= set(schema["required"]) and set(schema["required"]) <= set(schema["properties"])
