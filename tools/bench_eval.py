"""Benchmark evaluation's rollouts: the hierarchical policy in NumPy against torch.

Evaluates a checkpoint on the same seeded held-out problems three times per repeat:
through the policy's torch modules in ``env.rollout`` (the reference), as the NumPy
snapshot (``tamprl.domains.pickplace2d.policy_numpy``) stepping the env by
the domain's ``advance`` while recording each failed episode's trace (what a failure analysis,
``tools/failures_2d.py``, gets), and the same without traces (what ``evaluate`` runs
by default). MuJoCo is the same in all. The table gives medians over repeats, the
success rate each way (they agree: the snapshot computes the same function) and the
ratio, torch's time a step over each mode's.

    python tools/bench_eval.py --checkpoint assets/checkpoints/pickplace2d/5obj-noprox-task.pt --episodes 10 --repeats 3
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2_000_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.domains.pickplace2d.env import STEPS_PER_OBJECT
    from tamprl.evaluation import evaluate
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    torch.set_num_threads(1)
    policy, recipe = load_policy(args.checkpoint)
    n = recipe.domain.objects
    domain = domain_for_test(recipe, {})  # full goals, row targets: tamprl eval's test
    # (fast, traced): a failure callback makes evaluate record each failed episode's trace
    modes = {"torch": (False, True), "numpy+trace": (True, True), "numpy": (True, False)}
    rows = {m: [] for m in modes}
    for _ in range(args.repeats):
        for m, (fast, traced) in modes.items():
            steps = []

            def count(trace, problem, steps=steps):  # failed episodes' lengths; successes come from the result
                steps.append(len(trace))

            t = time.perf_counter()
            res = evaluate(policy, domain, args.episodes, args.seed, on_failure=count if traced else None, fast=fast)
            wall = time.perf_counter() - t
            ok = round(res.success_rate * args.episodes)
            failed = sum(steps) if traced else (args.episodes - ok) * STEPS_PER_OBJECT * n  # a failure runs to the step limit
            total = failed + (ok * res.mean_length if ok else 0)
            rows[m].append((wall, round(total), res.success_rate))
    med = {m: (statistics.median(w for w, _, _ in r), statistics.median(s for _, s, _ in r), r[0][2])
           for m, r in rows.items()}
    per_step = {m: 1000 * w / max(s, 1) for m, (w, s, _) in med.items()}
    print(f"# evaluation, {n} objects, {args.episodes} episodes from seed {args.seed} x {args.repeats} repeats, "
          f"checkpoint {args.checkpoint}")
    print(f"{'policy':<14}{'episodes':>9}{'steps':>8}{'success':>9}{'s':>8}{'ms/episode':>12}{'ms/step':>9}{'vs torch':>10}")
    for m in modes:
        w, s, succ = med[m]
        print(f"{m:<14}{args.episodes:>9}{s:>8}{100 * succ:>8.1f}%{w:>8.2f}{1000 * w / args.episodes:>12.1f}"
              f"{per_step[m]:>9.3f}{per_step['torch'] / per_step[m]:>9.2f}x")
    if args.json:
        print(json.dumps({"objects": n, "episodes": args.episodes, "repeats": args.repeats, "ms_per_step": per_step,
                          "steps": {m: med[m][1] for m in modes}, "success_rate": {m: med[m][2] for m in modes},
                          "speedup_per_step": {m: per_step["torch"] / per_step[m] for m in modes}}))


if __name__ == "__main__":
    main()
