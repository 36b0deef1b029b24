"""Why a RoboSuite checkpoint's held-out episodes fail: each failed episode's category
(π_hi flipping, stuck in one schema, slow), how many goal objects it had placed, and
flags (an object dropped, knocked over or taken from its target again; π_hi changing the
object it approaches), and the action during which each object lying at the end
tipped, as a table.

    python tools/failures_robosuite.py runs/rs-cm-v2/checkpoint.pt [--episodes 100] \
        [--seed 2000000] [--workers 2] [--show 8] [--json]

It rolls the bare policy like ``tamprl eval`` on the same seeds, so its success rate
matches ``tamprl eval CKPT --episodes N --seed S``. For a stuck ``moveto`` or ``grasp``
it also gives the hand's offset from the approach or grasp point at the end: a median
of a few millimetres says π_hi never switched; centimetres say π_lo never arrived.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402

import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--workers", type=int, default=1, help="evaluation processes (as tamprl eval --workers)")
    ap.add_argument("--show", type=int, default=8, help="failed episodes to print in full")
    ap.add_argument("--json", action="store_true", help="print every figure as JSON on the last line")
    args = ap.parse_args()
    if args.episodes < 1 or args.workers < 1:
        raise SystemExit("failures_robosuite: --episodes and --workers must be at least 1")
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.domains.robosuite_pickplace.failures import CATEGORIES, FLAGS, classify
    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    policy, recipe = load_policy(args.checkpoint)
    if recipe.domain_name != "robosuite-pickplace":
        raise SystemExit(f"{args.checkpoint}: domain.name is {recipe.domain_name!r}; this tool reads "
                         "robosuite-pickplace traces (tools/failures_2d.py reads the 2D domain's)")
    if recipe.policy.kind != "hierarchical":
        raise SystemExit(f"{args.checkpoint}: policy.kind is {recipe.policy.kind!r}; the categories read π_hi's "
                         "abstract actions, so only hierarchical checkpoints can be analysed")
    domain = domain_for_test(recipe, {})
    objects = domain.objects
    failed: list[dict] = []

    def on_failure(trace, problem):
        failed.append({"seed": int(problem.seed), **classify(trace, problem, objects, domain.arm)})

    pool = None
    if args.workers > 1:
        from tamprl.eval_pool import EvalPool

        pool = EvalPool(args.workers)
    try:
        with torch.no_grad():
            res = evaluate(policy, domain, args.episodes, args.seed, progress=not args.json, on_failure=on_failure,
                           pool=pool, recipe=recipe)
    finally:
        if pool is not None:
            pool.close()
    failed.sort(key=lambda f: f["seed"])
    n = args.episodes
    cats = Counter(f["category"] for f in failed)
    flags = Counter(x for f in failed for x in f["flags"])
    placed = Counter(f"{f['placed_at_end']} of {f['goal_objects']}" for f in failed)
    last = Counter(f["last_action"] for f in failed)
    print(f"# {args.checkpoint}: objects {','.join(objects)}, seeds {args.seed}..{args.seed + n - 1}, "
          f"success {100 * res.success_rate:.1f}% ({len(failed)} failed), distance reduced {res.distance_reduced:.1f}%")
    print(f"{'failure':<46}{'episodes':>9}{'% of all':>10}{'% of failed':>13}")
    for c in CATEGORIES:
        k = cats.get(c, 0)
        print(f"{c:<46}{k:>9}{100 * k / n:>9.1f}%{100 * k / max(len(failed), 1):>12.1f}%")
    for key, k in sorted(placed.items()):
        print(f"{'  placed at the end: ' + key:<46}{k:>9}")
    for flag in FLAGS:
        print(f"{'(flag) ' + flag:<46}{flags.get(flag, 0):>9}")
    knocks = Counter(f"{k['object']} during {k['during']}{'' if k['on_table'] else ' (off the table)'}"
                     for f in failed for k in f["knocked"])
    for key, k in knocks.most_common():
        print(f"{'  tipped: ' + key:<46}{k:>9}")
    print(f"{'last action':<30}{'episodes':>9}{'median steps':>14}{'hand xy cm':>12}{'hand z cm':>11}{'gap mm':>8}")
    for action, k in last.most_common():
        rows = [f for f in failed if f["last_action"] == action]
        med = {key: float(np.median([f[key] for f in rows])) for key in ("last_steps", "hand_offset_xy",
                                                                         "hand_offset_z", "finger_gap")}
        print(f"{action:<30}{k:>9}{med['last_steps']:>14.0f}{100 * med['hand_offset_xy']:>12.1f}"
              f"{100 * med['hand_offset_z']:>11.1f}{1000 * med['finger_gap']:>8.1f}")
    for f in failed[: args.show]:
        runs = ", ".join(f"{s} {o} x{k}" for s, o, k in f["last_runs"])
        print(f"  seed {f['seed']}: {f['category']}{' [' + ', '.join(f['flags']) + ']' if f['flags'] else ''}; "
              f"placed {f['placed_at_end']}/{f['goal_objects']}; hand {100 * f['hand_offset_xy']:.1f} cm off in xy, "
              f"{100 * f['hand_offset_z']:+.1f} in z; {f['actions']} actions, the last: {runs}")
    if args.json:
        print(json.dumps({"checkpoint": args.checkpoint, "episodes": n, "seed": args.seed,
                          "success_rate": res.success_rate, "distance_reduced": res.distance_reduced,
                          "mean_length": res.mean_length, "categories": dict(cats), "flags": dict(flags),
                          "placed_at_end": dict(placed), "failed": failed}))


if __name__ == "__main__":
    main()
