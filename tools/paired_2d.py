"""Paired comparison of 2D checkpoints on the same held-out problems, from
``tools/failures_2d.py --json`` outputs: for each pair of arms, the seeds that fail
under both, under only one, the difference in success and its paired standard error.
Two policies on the same seeds share the hard problems, so the paired error is
smaller than two independent ones.

    python tools/failures_2d.py CKPT --episodes 100 --seed 2000000 --json > task_0.json
    ...
    python tools/paired_2d.py task=task_0.json,task_100.json tamp=tamp_0.json,tamp_100.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path


def read_arm(files: list[str]) -> tuple[set[int], int, list]:
    """Failed seeds, episodes and the (seed, episodes) blocks of one arm's outputs
    (the JSON is each file's last line; progress and tables come before it)."""
    failed: set[int] = set()
    episodes, blocks = 0, []
    for f in files:
        lines = Path(f).read_text().strip().splitlines()
        try:
            d = json.loads(lines[-1])
        except (IndexError, json.JSONDecodeError) as e:
            raise SystemExit(f"{f}: the last line is not failures_2d's JSON ({e}); run it with --json")
        failed |= {row["seed"] for row in d["failed"]}
        episodes += d["episodes"]
        blocks.append((d.get("seed"), d["episodes"]))
    return failed, episodes, sorted(blocks, key=lambda b: (b[0] is None, b[0] or 0))


def paired(fail_a: set[int], fail_b: set[int], n: int) -> dict:
    """A against B on the same n problems: success difference A - B in points and the
    standard error of the mean per-problem difference."""
    only_a, only_b = len(fail_a - fail_b), len(fail_b - fail_a)
    d = (only_b - only_a) / n
    se = math.sqrt(max((only_a + only_b) / n**2 - d**2 / n, 0.0))
    return {"both": len(fail_a & fail_b), "only_a": only_a, "only_b": only_b,
            "diff_pts": 100 * d, "se_pts": 100 * se}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("arms", nargs="+", metavar="NAME=FILE[,FILE...]")
    args = ap.parse_args()
    arms = {}
    for spec in args.arms:
        name, sep, files = spec.partition("=")
        if not sep or not files:
            sys.exit(f"arm {spec!r}: write NAME=FILE[,FILE...]")
        arms[name] = read_arm(files.split(","))
    (first, (_, n, blocks)), *rest = arms.items()
    for name, (_, m, b) in rest:
        if m != n or b != blocks:
            sys.exit(f"arm {name!r} covers {m} episodes in blocks {b}, arm {first!r} {n} in {blocks}: "
                     "a paired comparison needs the same problems")
    print(f"# paired on the same {n} held-out problems")
    print(f"{'arm':<24}{'successes':>10}{'success %':>11}")
    for name, (failed, _, _) in arms.items():
        print(f"{name:<24}{n - len(failed):>10}{100 * (n - len(failed)) / n:>10.2f}%")
    print(f"\n{'A':<16}{'B':<16}{'both fail':>10}{'only A':>8}{'only B':>8}{'A - B pts':>11}{'paired se':>11}{'|diff|/se':>10}")
    for (a, (fa, _, _)), (b, (fb, _, _)) in itertools.combinations(arms.items(), 2):
        p = paired(fa, fb, n)
        ratio = abs(p["diff_pts"]) / p["se_pts"] if p["se_pts"] else float("inf")
        print(f"{a:<16}{b:<16}{p['both']:>10}{p['only_a']:>8}{p['only_b']:>8}"
              f"{p['diff_pts']:>11.2f}{p['se_pts']:>11.2f}{ratio:>10.2f}")


if __name__ == "__main__":
    main()
