"""The RoboSuite results (paper 4.2): evaluate checkpoints on held-out problems, print the
table beside the paper's numbers, and draw success against wall-clock time and against
refined plans.

    python tools/results_robosuite.py assets/checkpoints/robosuite/can.pt RUN_DIR/checkpoint.pt ... \
        [--episodes 200] [--seed 2000000] [--out docs/results_robosuite] [--reuse]

Each argument is a checkpoint (a run's ``checkpoint.pt`` or a shipped one), ``PATH`` or
``LABEL=PATH``; the default label is its recipe's condition (``no-feedback``,
``task-feedback``, ``motion-feedback``, ``tamp-feedback``, ``flat-IL``), with ``-noisy``
for ``domain.observation_noise``. A checkpoint whose recipe sets
``domain.eval_goal_sizes`` is tested on those goal sizes (the generalisation cells);
otherwise on full goals. Every cell reports robosuite's own ``_check_success()`` (the bin
test), the authors' 0.12 m test and the mean episode length over successes. Writes
``OUT.md``, ``OUT.json`` and ``OUT.png``. With ``--reuse`` the rows already in
``OUT.json`` are kept for cells not evaluated now, where the settings match and the
checkpoint file is unchanged (its SHA-256).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

from results_common import (  # noqa: E402  (tools/ is on sys.path when run)
    finish_success_axes, reused, save_figure, sha256, write_table)

# The paper's RoboSuite figures (4.2 and its figures 3-4), success %: (label, objects, test goal sizes).
PAPER = {
    ("tamp-feedback", "can", ""): 98,
    ("tamp-feedback", "cereal,milk", ""): 90,
    ("tamp-feedback", "all", ""): 88,
    ("tamp-feedback-noisy", "all", ""): 64,
    ("tamp-feedback", "all", "1,2 -> 3"): 48,
    ("tamp-feedback", "all", "1,2,4 -> 3"): 58,
    ("tamp-feedback", "all", "1,2,3 -> 4"): 60,
    ("no-feedback", "can", ""): 58,  # appendix, the 1-object ablation (hierarchical policies)
    ("motion-feedback", "can", ""): 97,
}
TARGETS = {("tamp-feedback", "can", ""): 99, ("tamp-feedback", "cereal,milk", ""): 95,
           ("tamp-feedback", "all", ""): 92, ("tamp-feedback-noisy", "all", ""): 75}
SETS = ["can", "cereal,milk", "all"]
ORDER = ["flat-IL", "no-feedback", "task-feedback", "motion-feedback", "tamp-feedback", "tamp-feedback-noisy"]


def condition(recipe) -> str:
    """The paper's name for what a recipe trains."""
    if recipe.policy.kind == "flat":
        return "flat-IL"
    f = recipe.feedback
    name = {(False, False): "no-feedback", (True, False): "motion-feedback", (False, True): "task-feedback",
            (True, True): "tamp-feedback"}[(bool(f.motion), bool(f.task))]
    return name + ("-noisy" if recipe.domain.observation_noise > 0 else "")


def object_set(recipe) -> str:
    """The set's name as the paper's cells spell it: can, cereal,milk, all."""
    from tamprl.domains.robosuite_pickplace.config import OBJECTS, parse_objects

    names = parse_objects(recipe.domain.objects)
    return "all" if set(names) == set(OBJECTS) else ",".join(sorted(names))


def goals(recipe) -> str:
    """'' for full goals, else 'trained -> tested' goal sizes."""
    d = recipe.domain
    if not d.eval_goal_sizes:
        return ""
    return f"{','.join(map(str, d.goal_sizes))} -> {','.join(map(str, d.eval_goal_sizes))}"


def curves(history: list[dict]) -> tuple[list, list]:
    """(wall-clock minutes, success) and (refined plans so far, success) per round."""
    plans, by_time, by_plans = 0, [], []
    for h in history:
        plans += h.get("refined_plans_round", 0)
        if "success_rate" not in h or h.get("eval_round", h.get("round")) != h.get("round"):
            continue  # no validation, or a carried one (eval.every)
        by_time.append((h["wall_s"] / 60.0, h["success_rate"]))
        by_plans.append((plans, h["success_rate"]))
    return by_time, by_plans


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoints", nargs="+", help="PATH or LABEL=PATH")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--out", default="docs/results_robosuite")
    ap.add_argument("--workers", type=int, default=2, help="evaluation processes (tamprl/eval_pool.py)")
    ap.add_argument("--reuse", action="store_true",
                    help="keep OUT.json's rows for cells not evaluated now (same settings, unchanged checkpoint)")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.eval_pool import EvalPool
    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import RecipeError, domain_for_test
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    settings = {"seed": args.seed, "episodes": args.episodes}
    rows = []
    pool = EvalPool(args.workers) if args.workers > 1 else None
    for spec in args.checkpoints:
        label, _, path = spec.rpartition("=") if "=" in spec else ("", "", spec)
        policy, recipe = load_policy(path)
        if recipe.domain_name != "robosuite-pickplace":
            raise SystemExit(f"results_robosuite: {path} is a {recipe.domain_name} checkpoint")
        label = label or condition(recipe)
        test = goals(recipe)
        try:
            domain = domain_for_test(recipe, {"eval_goal_sizes": list(recipe.domain.eval_goal_sizes)})
        except RecipeError as exc:
            raise SystemExit(f"results_robosuite: {path}: {exc}") from None
        t = time.perf_counter()
        ev = evaluate(policy, domain, args.episodes, args.seed, progress=True, pool=pool, recipe=recipe)
        state = torch.load(path, weights_only=False)
        by_time, by_plans = curves(state.get("history", []))
        rows.append({
            "label": label, "checkpoint": path, "objects": object_set(recipe), "goals": test, **ev.to_dict(),
            "train_min": round(state.get("elapsed", 0.0) / 60.0, 1), "refined_plans": by_plans[-1][0] if by_plans else 0,
            "curve": by_time, "curve_plans": by_plans, "eval_s": round(time.perf_counter() - t, 1), **settings,
            "sha256": sha256(path),
        })
        print(f"{label:<20} {rows[-1]['objects']:<12} {test or 'full goals':<12} robosuite {100 * ev.success_rate:5.1f}%  "
              f"0.12 m {100 * ev.measures.get('within_12cm', float('nan')):5.1f}%  ({path})", flush=True)

    if pool is not None:
        pool.close()
    out = Path(args.out)
    if args.reuse:
        rows = reused(out.with_suffix(".json"), rows, settings,
                      lambda r: (r.get("label"), r.get("objects"), r.get("goals"))) + rows
    lines = [f"Held-out problems: {args.episodes} per cell, seeds {args.seed}.. Success by robosuite's own "
             "`_check_success()` (the bin test) with the paper's figure in brackets and this project's target; "
             "then the authors' 0.12 m test and the mean length of successful episodes (control steps, 20 Hz).", "",
             "| method | objects | goals (train -> test) | robosuite check (paper; target) | within 0.12 m "
             "| mean length | train min | refined plans | checkpoint |",
             "|---|---|---|---|---|---|---|---|---|"]
    keyed = {(r["label"], r["objects"], r["goals"]): r for r in rows}
    cells = sorted(set(keyed) | set(PAPER), key=lambda k: (
        SETS.index(k[1]) if k[1] in SETS else len(SETS), k[2],
        ORDER.index(k[0]) if k[0] in ORDER else len(ORDER), k[0]))
    for key in cells:
        label, objs, test = key
        paper = PAPER.get(key)
        target = TARGETS.get(key)
        ref = "; ".join(x for x in (f"{paper:g}%" if paper is not None else "", f">= {target}%" if target else "") if x)
        r = keyed.get(key)
        if r is None:
            lines.append(f"| {label} | {objs} | {test or 'full'} | - ({ref or 'n/a'}) | - | - | - | - | not trained yet |")
            continue
        near = r.get("within_12cm_rate")
        lines.append(
            f"| {label} | {objs} | {test or 'full'} | **{100 * r['success_rate']:.1f}%** ({ref or 'n/a'}) | "
            f"{'-' if near is None else f'{100 * near:.1f}%'} | {r['mean_length']:.0f} | {r['train_min']:g} | "
            f"{r['refined_plans']} | `{r['checkpoint']}` |")
    write_table(out, "\n".join(lines), rows)
    _plot(rows, out.with_suffix(".png"))
    print(f"wrote {out.with_suffix('.md')}, {out.with_suffix('.json')}, {out.with_suffix('.png')}")


def _plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = [s for s in SETS if any(r["objects"] == s for r in rows)] or SETS[:1]
    fig, axes = plt.subplots(2, len(sets), figsize=(4.4 * len(sets), 6.4), squeeze=False)
    for j, objs in enumerate(sets):
        for i, (key, xlabel) in enumerate((("curve", "wall-clock minutes (2 cores)"),
                                           ("curve_plans", "refined plans (supervision trajectories)"))):
            ax = axes[i][j]
            for r in rows:
                if r["objects"] == objs and r[key]:
                    x, s = zip(*r[key])
                    name = r["label"] + (f" [{r['goals']}]" if r["goals"] else "")
                    ax.plot(x, [100 * v for v in s], "o-", ms=3, label=f"{name} ({100 * r['success_rate']:.1f}%)")
            finish_success_axes(ax, objs, xlabel)
    save_figure(fig, path)


if __name__ == "__main__":
    main()
