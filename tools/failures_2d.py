"""Why a 2D checkpoint's held-out episodes fail: each failed episode's category
(dithering between abstract actions, stuck in one schema, too slow) and flags (an
object pushed out of place, a placed object picked up again), as a table. A stuck
transfer is split by whose fault it is: π_hi not switching to place at the target,
or π_lo stopping short of it.

    python tools/failures_2d.py assets/checkpoints/pickplace2d/2obj.pt [--episodes 300] \
        [--seed 2000000] [--json] [--show 5] [--targets edges] [--goal-sizes 3] [--replan]

It rolls the bare policy (no planner, no monitor), like ``tamprl eval`` on the same
seeds, so its success rate matches ``tamprl eval CKPT --episodes N --seed S``.
``--replan`` also asks the recipe's TAMP solver for a plan from each failed episode's
end state: where it finds none, the teacher has no way out to show either.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--show", type=int, default=5, help="failed episodes to print in full")
    ap.add_argument("--json", action="store_true", help="print every figure as JSON on the last line")
    from tamprl.domains.pickplace2d.geometry import TARGET_LAYOUTS

    ap.add_argument("--targets", default="row", choices=TARGET_LAYOUTS,
                    help="target layout, as for tamprl eval (edges: the moved-targets test)")
    ap.add_argument("--goal-sizes", default="", metavar="K[,K...]",
                    help="goals naming only K of the objects, as for tamprl eval (the held-out goal-size test)")
    ap.add_argument("--replan", action="store_true",
                    help="plan from each failed episode's end state with the recipe's TAMP solver (a dead end for it too?)")
    ap.add_argument("--torch", action="store_true",
                    help="run the policy through its torch modules, not the NumPy snapshot (the same episodes)")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.domains.pickplace2d.failures import CATEGORIES, FLAGS, REPLAN_OUTCOMES, TRANSFER_DETAILS, classify, replan
    from tamprl.domains.pickplace2d.world import parse_goal_sizes
    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    policy, recipe = load_policy(args.checkpoint)
    n_objects = recipe.domain.objects
    try:
        sizes = parse_goal_sizes(args.goal_sizes, n_objects)
    except ValueError as exc:
        raise SystemExit(f"failures_2d: --goal-sizes {exc} ({args.checkpoint} has {n_objects} objects)") from None
    if recipe.policy.kind != "hierarchical":
        raise SystemExit(f"{args.checkpoint}: policy.kind is {recipe.policy.kind!r}; the categories read π_hi's "
                         "abstract actions, so only hierarchical checkpoints can be analysed")
    # tamprl eval's test (full goals, row targets: the recipe's own clearance) with --targets and --goal-sizes
    domain = domain_for_test(recipe, {"targets": args.targets, "eval_goal_sizes": list(sizes)})
    failed: list[dict] = []
    solver = None
    if args.replan:
        from tamprl.tamp.run import make_solver

        solver = make_solver(domain)

    def on_failure(trace, problem):
        row = {"seed": int(problem.seed), **classify(trace, problem, n_objects)}
        if solver is not None:
            row["replan"] = replan(trace, problem, n_objects, solver)
        failed.append(row)

    with torch.no_grad():
        res = evaluate(policy, domain, args.episodes, args.seed, progress=not args.json, on_failure=on_failure,
                       fast=not args.torch)
    cats = Counter(f["category"] for f in failed)
    flags = Counter(x for f in failed for x in f["flags"])
    n = args.episodes
    print(f"# {args.checkpoint}: {n_objects} object(s), targets {args.targets}, "
          f"goal sizes {','.join(map(str, sizes)) or 'all'}, "
          f"seeds {args.seed}..{args.seed + n - 1}, "
          f"success {100 * res.success_rate:.1f}% ({len(failed)} failed), distance reduced {res.distance_reduced:.1f}%")
    print(f"{'failure':<46}{'episodes':>9}{'% of all':>10}{'% of failed':>13}")
    for c in CATEGORIES:
        k = cats.get(c, 0)
        print(f"{c:<46}{k:>9}{100 * k / n:>9.1f}%{100 * k / max(len(failed), 1):>12.1f}%")
    details = Counter(f["detail"] for f in failed if f["detail"])
    for d in TRANSFER_DETAILS:
        print(f"{'  transfer: ' + d:<46}{details.get(d, 0):>9}")
    for flag in FLAGS:
        print(f"{'(flag) ' + flag:<46}{flags.get(flag, 0):>9}")
    replans = Counter(f["replan"] for f in failed if "replan" in f)
    if solver is not None:
        for r in REPLAN_OUTCOMES:
            print(f"{'(replan from the end) ' + r:<46}{replans.get(r, 0):>9}")
    for f in failed[: args.show]:
        runs = ", ".join(f"{name}{p} x{k}" for name, p, k in f["last_runs"])
        detail = f" ({f['detail']}, {f['gap_to_target']:.2f} away)" if f["detail"] else ""
        again = f"; replan: {f['replan']}" if "replan" in f else ""
        print(f"  seed {f['seed']}: {f['category']}{detail}{' [' + ', '.join(f['flags']) + ']' if f['flags'] else ''}; "
              f"placed {f['placed_at_end']}/{f['goal_objects']}; last actions: {runs}{again}")
    if args.json:
        print(json.dumps({"checkpoint": args.checkpoint, "episodes": n, "seed": args.seed, "targets": args.targets,
                          "goal_sizes": list(sizes) or None,
                          "success_rate": res.success_rate,
                          "distance_reduced": res.distance_reduced, "mean_length": res.mean_length,
                          "categories": dict(cats), "transfer_details": dict(details), "flags": dict(flags),
                          "replan": dict(replans) if solver is not None else None,
                          "failed": failed}))


if __name__ == "__main__":
    main()
