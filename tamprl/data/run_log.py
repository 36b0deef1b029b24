"""Append-only event log of a run: ``RUN_DIR/events/<channel>.jsonl``.

Task, motion and training nodes may run in separate processes (or Ray actors on one
file system), so every event is a single ``write()`` to a file opened with ``O_APPEND``:
lines from different writers never interleave, and a killed writer leaves at most a
partial last line, which :func:`read_events` skips. The JSON Schemas in :data:`SCHEMAS`
are the one definition of each channel; the MCAP exporter embeds them.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
import warnings
from pathlib import Path
from typing import Any, Iterator

CHANNELS = ("plans", "trajectories", "rollouts", "metrics")

_DRAFT = "https://json-schema.org/draft/2020-12/schema"
_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}


_VECTOR = {"type": "array", "items": _NUM, "minItems": 1}


def _schema(name: str, description: str, properties: dict) -> dict:
    props = {
        "time": {"type": "number", "description": "unix time, seconds"},
        "node": {"type": "string", "description": "the node that logged it, e.g. task-0, motion-3, trainer"},
        **properties,
    }
    return {
        "$schema": _DRAFT,
        "$id": f"tamprl/{name}",
        "title": f"tamprl.{name}",
        "description": description,
        "type": "object",
        "properties": props,
        "required": list(props),
    }


SCHEMAS: dict[str, dict] = {
    "plans": _schema(
        "plans",
        "A task plan from a task node (FF).",
        {
            "problem_seed": _INT,
            "plan": {"type": "array", "items": _STR, "description": 'actions, e.g. "(transfer can0 targ3)"'},
            "solved": _BOOL,
            "plan_s": {"type": "number", "description": "planning time, seconds"},
        },
    ),
    "trajectories": _schema(
        "trajectories",
        "One action of a plan refined by a motion node (SCO).",
        {
            "problem_seed": _INT,
            "plan_id": _INT,
            "action": _STR,
            "traj": {"type": "array", "items": _VECTOR, "description": "the domain's configuration per waypoint "
                     "(2D: x, y, theta)"},
            "sco_iterations": _INT,
            "refine_s": {"type": "number", "description": "refinement time, seconds"},
            "feedback": {"type": "boolean", "description": "SCO warm-started from a policy rollout"},
        },
    ),
    "rollouts": _schema(
        "rollouts",
        "A policy rollout (evaluation or motion feedback).",
        {
            "problem_seed": _INT,
            "success": _BOOL,
            "length": _INT,
            "robot_xy": {"type": "array", "items": _VECTOR, "description": "the robot's point per step "
                         "(the domain's robot_point; 2D: x, y)"},
            "weights_version": _INT,
        },
    ),
    "metrics": _schema(
        "metrics",
        "Scalars at one step (losses, success rates, queue and buffer sizes); null stands for NaN.",
        {
            "values": {"type": "object", "additionalProperties": {"type": ["number", "null"]}},
            "step": _INT,
        },
    ),
}


def to_jsonable(obj: Any) -> Any:
    """Plain JSON values: numpy/torch arrays and scalars become lists and numbers
    (anything with ``tolist``), tuples lists, and NaN/inf null (strict JSON readers,
    Foxglove among them, refuse NaN)."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, (str, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return to_jsonable(obj.tolist())
    if hasattr(obj, "item"):
        return to_jsonable(obj.item())
    raise TypeError(f"cannot log {type(obj).__name__} as JSON: {obj!r}")


def encode_event(event: dict) -> bytes:
    return (json.dumps(to_jsonable(event), allow_nan=False, separators=(",", ":")) + "\n").encode()


class RunLog:
    """Appends events to ``RUN_DIR/events/``. Safe to share between processes: each
    write reopens the file in append mode, so no handle outlives a fork or a crash."""

    def __init__(self, run_dir: str | Path, fsync: bool = False):
        self.run_dir = Path(run_dir)
        self.events_dir = self.run_dir / "events"
        self.events_dir.mkdir(parents=True, exist_ok=True)
        self.fsync = fsync

    def path(self, channel: str) -> Path:
        if channel not in SCHEMAS:
            raise ValueError(f"unknown channel {channel!r}; channels: {', '.join(CHANNELS)}")
        return self.events_dir / f"{channel}.jsonl"

    def write(self, channel: str, event: dict) -> dict:
        """One line, one ``write()`` syscall on an ``O_APPEND`` descriptor (atomic between
        appenders for lines of this size); ``fsync`` only if asked, since it costs ms."""
        if event.get("time") is None:
            event = {**event, "time": _time.time()}  # keeps "time" first when the key is there
        data = encode_event(event)
        fd = os.open(self.path(channel), os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            view = memoryview(data)
            while view:  # a regular file takes it whole; loop only for a short write
                view = view[os.write(fd, view):]
            if self.fsync:
                os.fsync(fd)
        finally:
            os.close(fd)
        return event

    def log_plan(self, node: str, problem_seed: int, plan: list[str], solved: bool, plan_s: float,
                 time: float | None = None) -> dict:
        return self.write("plans", {
            "time": time, "node": str(node), "problem_seed": int(problem_seed),
            "plan": [str(a) for a in plan], "solved": bool(solved), "plan_s": float(plan_s),
        })

    def log_trajectory(self, node: str, problem_seed: int, plan_id: int, action: str, traj,
                       sco_iterations: int, refine_s: float, feedback: bool, time: float | None = None) -> dict:
        return self.write("trajectories", {
            "time": time, "node": str(node), "problem_seed": int(problem_seed), "plan_id": int(plan_id),
            "action": str(action), "traj": to_jsonable(traj), "sco_iterations": int(sco_iterations),
            "refine_s": float(refine_s), "feedback": bool(feedback),
        })

    def log_rollout(self, node: str, problem_seed: int, success: bool, length: int, robot_xy,
                    weights_version: int, time: float | None = None) -> dict:
        return self.write("rollouts", {
            "time": time, "node": str(node), "problem_seed": int(problem_seed), "success": bool(success),
            "length": int(length), "robot_xy": to_jsonable(robot_xy), "weights_version": int(weights_version),
        })

    def log_metrics(self, step: int, values: dict, node: str = "trainer", time: float | None = None) -> dict:
        return self.write("metrics", {"time": time, "node": str(node), "values": to_jsonable(values), "step": int(step)})


def read_events(run_dir: str | Path, channel: str) -> Iterator[dict]:
    """The events of one channel in file order. A truncated or invalid last line (a
    writer killed mid-write) is skipped silently; a bad line elsewhere is skipped with a
    warning. A missing file yields nothing."""
    path = Path(run_dir) / "events" / f"{channel}.jsonl"
    if channel not in SCHEMAS:
        raise ValueError(f"unknown channel {channel!r}; channels: {', '.join(CHANNELS)}")
    if not path.exists():
        return
    with open(path, "rb") as f:
        lines = f.read().split(b"\n")
    last = max((i for i, line in enumerate(lines) if line.strip()), default=-1)
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
            if not isinstance(event, dict):
                raise ValueError("not an object")
        except ValueError:
            if i != last:
                warnings.warn(f"{path}:{i + 1}: skipping a line that is not a JSON object", stacklevel=2)
            continue
        yield event
