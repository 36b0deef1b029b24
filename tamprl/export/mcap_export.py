"""`tamprl export-mcap`: a run's event log as one MCAP file.

One JSON-encoded channel per event channel, each carrying its JSON Schema from
:data:`tamprl.data.run_log.SCHEMAS`, so Foxglove (and any MCAP reader) can plot plans,
trajectories, rollouts and metrics on one timeline without knowing tamprl.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from tamprl.data.run_log import CHANNELS, SCHEMAS, encode_event, read_events, to_jsonable

TOPICS = {channel: f"/tamprl/{channel}" for channel in CHANNELS}


def history_metrics(run_dir: str | Path) -> list[dict]:
    """``history.json`` rows (one per training round) as metrics events. The file has
    wall-clock seconds since the run started, not unix times: anchor the last round at
    the file's mtime (written right after it) and space the others by ``wall_s``."""
    path = Path(run_dir) / "history.json"
    rows = json.loads(path.read_text())  # Python's json reads the NaN the trainer writes
    if not isinstance(rows, list):
        raise ValueError(f"{path}: expected a list of per-round objects, got {type(rows).__name__}")
    rows = [r for r in rows if isinstance(r, dict)]
    if not rows:
        return []
    mtime = path.stat().st_mtime
    last_wall = float(rows[-1].get("wall_s") or 0.0)
    events = []
    for i, row in enumerate(rows):
        wall = float(row.get("wall_s") or 0.0)
        values = {k: v for k, v in row.items()
                  if k != "round" and isinstance(v, (int, float)) and not isinstance(v, bool)}
        events.append({"time": mtime - (last_wall - wall), "node": "trainer",
                       "values": to_jsonable(values), "step": int(row.get("round", i + 1))})
    return events


def collect_events(run_dir: str | Path) -> dict[str, list[dict]]:
    """Every channel's events; metrics fall back to ``history.json`` when the run has
    no metrics log (runs made by the round-based trainer)."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise FileNotFoundError(f"{run_dir}: no such run directory")
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir}: not a directory")
    files = {c: run_dir / "events" / f"{c}.jsonl" for c in CHANNELS}
    history = run_dir / "history.json"
    if not any(p.exists() for p in files.values()) and not history.exists():
        raise ValueError(
            f"{run_dir}: nothing to export (neither events/<channel>.jsonl for "
            f"{', '.join(CHANNELS)} nor history.json)"
        )
    events = {c: [e for e in read_events(run_dir, c) if isinstance(e.get("time"), (int, float))]
              for c in CHANNELS}
    if not files["metrics"].exists() and history.exists():
        events["metrics"] = history_metrics(run_dir)
    return events


def export_mcap(run_dir: str | Path, out_path: str | Path) -> dict[str, int]:
    """Write ``run_dir``'s events to ``out_path`` (atomically: a reader never sees a half
    file) and return the number of messages per channel."""
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import Writer

    events = collect_events(run_dir)
    out_path = Path(out_path)
    if not out_path.parent.is_dir():
        raise FileNotFoundError(f"{out_path}: output folder {out_path.parent} does not exist")
    queue = sorted(((e["time"], c, e) for c in CHANNELS for e in events[c]), key=lambda t: t[0])
    tmp = out_path.with_name(out_path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            writer = Writer(f)
            writer.start(profile="", library="tamprl")
            channel_ids = {}
            for c in CHANNELS:
                schema_id = writer.register_schema(
                    name=SCHEMAS[c]["title"], encoding=SchemaEncoding.JSONSchema,
                    data=json.dumps(SCHEMAS[c]).encode(),
                )
                channel_ids[c] = writer.register_channel(
                    topic=TOPICS[c], message_encoding=MessageEncoding.JSON, schema_id=schema_id
                )
            sequence = dict.fromkeys(CHANNELS, 0)
            for t, c, event in queue:
                ns = max(0, int(round(t * 1e9)))
                writer.add_message(channel_ids[c], log_time=ns, publish_time=ns,
                                   data=encode_event(event).rstrip(b"\n"), sequence=sequence[c])
                sequence[c] += 1
            writer.finish()
        os.replace(tmp, out_path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return {c: len(events[c]) for c in CHANNELS}
