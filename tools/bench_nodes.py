"""Benchmark supervision throughput of the node runtimes: refined-and-executed plans
per minute with 1 and 2 motion nodes (Ray actors), training off so that only
planning, refinement and execution compete for the cores (no exploration nodes).

    python tools/bench_nodes.py --objects 2 --minutes 1.5 --motion-nodes 1,2 [--runtime ray|inline]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def run(runtime: str, objects: int, motion_nodes: int, minutes: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        args = [sys.executable, "-m", "tamprl.cli", "train", "recipes/pickplace2d/smoke-ray.yaml", "--out", str(out), "--quiet",
                f"runtime.kind={runtime}", f"domain.objects={objects}", f"runtime.motion_nodes={motion_nodes}",
                "runtime.train_steps_per_call=0", "feedback.motion=false", "feedback.task=false", "train.rounds=1",
                f"runtime.round_min={minutes}", "eval.episodes=1", "train.time_budget_min=30"]
        proc = subprocess.run(args, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(proc.stderr[-2000:])
        row = json.loads((out / "history.json").read_text())[-1]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", type=int, default=2)
    ap.add_argument("--minutes", type=float, default=1.5, help="measured wall-clock per configuration")
    ap.add_argument("--motion-nodes", default="1,2")
    ap.add_argument("--runtime", default="ray", choices=["ray", "inline"])
    args = ap.parse_args()
    print(f"# {args.runtime} runtime, {args.objects} objects, {args.minutes} min per row, training off")
    print(f"{'motion nodes':>12}{'plans':>7}{'plans/min':>11}{'vs 1 node':>11}{'transitions':>13}{'failures':>10}")
    base = None
    for m in [int(x) for x in args.motion_nodes.split(",")]:
        row = run(args.runtime, args.objects, m, args.minutes)
        rate = row["refined_plans"] / (row["wall_s"] / 60.0)
        base = base or rate
        print(f"{m:>12}{row['refined_plans']:>7}{rate:>11.1f}{rate / base:>10.2f}x{row['transitions']:>13}"
              f"{row['refine_failures']:>10}")


if __name__ == "__main__":
    main()
