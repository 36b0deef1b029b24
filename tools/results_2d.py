"""The 2D results (paper 4.1, table 1): evaluate checkpoints on held-out problems, print
the table beside the paper's numbers and draw success against wall-clock time.

    python tools/results_2d.py assets/checkpoints/pickplace2d/1obj.pt RUN_DIR/checkpoint.pt ... \
        [--episodes 200] [--seed 2000000] [--out docs/results_2d] [--goal-sizes 3] [--targets edges] [--reuse]

Each argument is a checkpoint (a run's ``checkpoint.pt`` or a shipped one); its label is
its recipe's condition (``no-feedback``, ``motion-feedback``, ``task-feedback``,
``tamp-feedback``, ``flat-IL``, ``PPO``) or ``LABEL=PATH``. Writes ``OUT.md`` (the
table), ``OUT.json`` (every figure) and ``OUT.png`` (success vs time from each
checkpoint's training history). Evaluation rolls the bare policy: no planner, no monitor.
With ``--reuse`` the rows already in ``OUT.json`` are kept for the cells not evaluated
now, where the settings match and the checkpoint file is unchanged (its SHA-256): one
new checkpoint costs its own episodes, not the whole table's.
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

# Paper table 1 (state observations): (success %, distance reduced %) per object count.
PAPER = {
    "PPO": {1: (12, 33), 2: (0, 10)},
    "HIRO": {1: (1, 13)},
    "flat-IL": {1: (21, 55), 2: (1.5, 51)},
    "no-feedback": {5: (80, 97)},
    "tamp-feedback": {1: (99.7, 99), 2: (98.7, 99), 5: (88, 97)},
}
ORDER = ["PPO", "flat-IL", "no-feedback", "task-feedback", "motion-feedback", "tamp-feedback"]


def condition(recipe) -> str:
    """The paper's name for what a recipe trains."""
    if recipe.train.algorithm == "ppo":
        return "PPO"
    if recipe.policy.kind == "flat":
        return "flat-IL"
    f = recipe.feedback
    return {(False, False): "no-feedback", (True, False): "motion-feedback", (False, True): "task-feedback",
            (True, True): "tamp-feedback"}[(bool(f.motion), bool(f.task))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoints", nargs="+", help="PATH or LABEL=PATH")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--out", default="docs/results_2d")
    ap.add_argument("--targets", default="row", help="target layout at test time: row (training) or edges")
    ap.add_argument("--goal-sizes", default="", metavar="K[,K...]",
                    help="evaluate on goals naming only K objects (generalization to held-out goal sizes)")
    ap.add_argument("--reuse", action="store_true",
                    help="keep OUT.json's rows for cells not evaluated now (same settings, unchanged checkpoint)")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import RecipeError, domain_for_test
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    sizes = tuple(int(k) for k in args.goal_sizes.split(",") if k.strip())
    settings = {"seed": args.seed, "targets": args.targets, "goal_sizes": list(sizes)}
    rows = []
    for spec in args.checkpoints:
        label, _, path = spec.rpartition("=") if "=" in spec else ("", "", spec)
        policy, recipe = load_policy(path)
        label = label or condition(recipe)
        # the standard test (full goals, row targets) with this run's --targets and --goal-sizes
        try:
            domain = domain_for_test(recipe, {"targets": args.targets, "eval_goal_sizes": list(sizes)})
        except RecipeError as exc:
            raise SystemExit(f"results_2d: {path}: {exc}") from None
        n = recipe.domain.objects
        t = time.perf_counter()
        ev = evaluate(policy, domain, args.episodes, args.seed, progress=True)
        state = torch.load(path, weights_only=False)
        history = state.get("history", [])
        rows.append({
            "label": label, "checkpoint": path, "objects": n, **ev.to_dict(),
            "train_min": round(state.get("elapsed", 0.0) / 60.0, 1),
            "curve": [(h["wall_s"] / 60.0, h["success_rate"]) for h in history
                      if "success_rate" in h and h.get("eval_round", h.get("round")) == h.get("round")],
            "eval_s": round(time.perf_counter() - t, 1), **settings, "sha256": sha256(path),
        })
        print(f"{label:<16} {n} obj  success {100 * ev.success_rate:5.1f}%  "
              f"distance reduced {ev.distance_reduced:5.1f}%  ({path})", flush=True)

    out = Path(args.out)
    if args.reuse:
        rows = reused(out.with_suffix(".json"), rows, {**settings, "episodes": args.episodes},
                      lambda r: (r.get("label"), r.get("objects"))) + rows
    counts = sorted({r["objects"] for r in rows})
    measured = {r["label"] for r in rows}
    # the paper's conditions in ORDER, then other labels by name, then rows of paper figures only:
    # a total order, so the table does not depend on set iteration (string hashing varies per process)
    labels = sorted(measured | {k for k in PAPER if any(n in PAPER[k] for n in counts)},
                    key=lambda x: (ORDER.index(x) if x in ORDER else len(ORDER), x not in measured, x))
    head = "| method | " + " | ".join(f"{n} obj: succ. (paper) | dist. (paper) | train min" for n in counts) + " |"
    goals = f"goals naming {args.goal_sizes} objects" if args.goal_sizes else "full goals"
    lines = [f"Held-out problems: {args.episodes} per cell, seeds {args.seed}.., {goals}, targets {args.targets}.", "",
             head, "|" + "---|" * (1 + 3 * len(counts))]
    for lab in labels:
        cells = []
        for n in counts:
            mine = next((r for r in rows if r["label"] == lab and r["objects"] == n), None)
            paper = PAPER.get(lab, {}).get(n)
            ps, pd = (f"{paper[0]:g}%", f"{paper[1]:g}%") if paper else ("n/a", "n/a")
            if mine:
                cells += [f"{100 * mine['success_rate']:.1f}% ({ps})", f"{mine['distance_reduced']:.1f}% ({pd})",
                          f"{mine['train_min']:g}"]
            else:
                cells += [f"- ({ps})", f"- ({pd})", "-"]
        lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    write_table(out, "\n".join(lines), rows)
    _plot(rows, counts, out.with_suffix(".png"))
    print(f"wrote {out.with_suffix('.md')}, {out.with_suffix('.json')}, {out.with_suffix('.png')}")


def _plot(rows, counts, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(counts), figsize=(4.2 * len(counts), 3.4), squeeze=False)
    for ax, n in zip(axes[0], counts):
        for r in rows:
            if r["objects"] == n and r["curve"]:
                t, s = zip(*r["curve"])
                ax.plot(t, [100 * v for v in s], "o-", ms=3, label=f"{r['label']} ({100 * r['success_rate']:.1f}%)")
        finish_success_axes(ax, f"{n} object{'s' if n > 1 else ''}", "wall-clock minutes (2 cores)")
    save_figure(fig, path)


if __name__ == "__main__":
    main()
