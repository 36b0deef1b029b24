"""Benchmark held-out evaluation in worker processes (``tamprl/eval_pool.py``) against
one process (the reference, ``evaluate`` without a pool).

Each repeat evaluates the checkpoint on the same seeded problems both ways; the pool is
started once, before the repeats, as a training run starts it once (its start-up time
is reported apart). The table gives medians over repeats, the success rate each way
(the same problems) and the ratio, one process's time over the pool's.

    python tools/bench_eval_pool.py --checkpoint assets/checkpoints/robosuite/can.pt --episodes 20 --workers 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2_000_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")

    from tamprl.eval_pool import EvalPool
    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    policy, recipe = load_policy(args.checkpoint)
    domain = domain_for_test(recipe, {})
    t = time.perf_counter()
    pool = EvalPool(args.workers)
    evaluate(policy, domain, args.workers, args.seed, pool=pool, recipe=recipe)  # each worker's env and imports
    start_s = time.perf_counter() - t
    rows = {"one process": [], f"{args.workers} workers": []}
    try:
        for _ in range(args.repeats):
            for mode in rows:
                t = time.perf_counter()
                res = evaluate(policy, domain, args.episodes, args.seed,
                               pool=pool if mode != "one process" else None, recipe=recipe)
                rows[mode].append((time.perf_counter() - t, res.success_rate))
    finally:
        pool.close()
    med = {m: (statistics.median(w for w, _ in r), r[0][1]) for m, r in rows.items()}
    ref = med["one process"][0]
    if args.json:
        print(json.dumps({"checkpoint": args.checkpoint, "episodes": args.episodes, "workers": args.workers,
                          "pool_start_s": start_s, **{m: {"s": w, "success": s} for m, (w, s) in med.items()}}))
        return
    print(f"# {args.checkpoint}: {args.episodes} held-out episodes from seed {args.seed}, median of {args.repeats}; "
          f"the pool's start (once per run) {start_s:.1f} s")
    print(f"{'mode':>14} {'episodes':>9} {'median s':>9} {'s/episode':>10} {'success':>8} {'speed-up':>9}")
    for m, (w, s) in med.items():
        print(f"{m:>14} {args.episodes:>9} {w:>9.2f} {w / args.episodes:>10.3f} {100 * s:>7.1f}% {ref / w:>8.2f}x")


if __name__ == "__main__":
    main()
