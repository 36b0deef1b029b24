"""Benchmark the exploration node's monitored rollouts: the policy in NumPy against torch.

Runs the same monitored episodes (sampled problems, the node's own seed) twice from a
checkpoint: through the torch modules and ``env.step`` (the reference, ``node.fast =
False``), and as the node runs them (``node.fast = True``): π_hi and π_lo in NumPy for
one state (the domain's ``fast_steps``: ``tamprl.domains.pickplace2d.task_numpy`` and
``motion_numpy``) stepping the env by the domain's ``advance`` (no TensorDicts). The
monitor and MuJoCo are the same in both. The table gives medians over repeats; the
ratio is torch's time a step over each mode's.

    python tools/bench_exploration.py --checkpoint assets/checkpoints/pickplace2d/5obj-noprox-task.pt --episodes 10 --repeats 3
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
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    from tamprl.data import buffers as B
    from tamprl.nodes import ExplorationNode, PriorityQueue, WeightStore
    from tamprl.training.checkpoints import load_policy

    policy, recipe = load_policy(args.checkpoint)
    recipe.feedback.task_after = 0
    weights = WeightStore()
    weights.publish(policy.state_dict())

    modes = {"torch": False, "numpy + advance": True}  # the node's ``fast`` flag

    def run(fast: bool) -> tuple[float, int]:
        """Seconds and control steps for the episodes, from the same node seed."""
        node = ExplorationNode(recipe, PriorityQueue(), B.make_buffer(100_000), weights, seed=0)
        node.fast = fast
        steps, t = 0, time.perf_counter()
        for _ in range(args.episodes):
            node.step()
            steps += node.env.episode_steps
        return time.perf_counter() - t, steps

    rows = {m: [] for m in modes}
    for _ in range(args.repeats):
        for m, fast in modes.items():
            rows[m].append(run(fast))
    med = {m: (statistics.median(s for s, _ in r), statistics.median(n for _, n in r)) for m, r in rows.items()}
    per_step = {m: 1000 * s / max(n, 1) for m, (s, n) in med.items()}
    print(f"# exploration node, {recipe.domain.objects} objects, {args.episodes} episodes x {args.repeats} repeats, "
          f"checkpoint {args.checkpoint}")
    print(f"{'policy':<17}{'episodes':>9}{'steps':>8}{'s':>8}{'ms/episode':>12}{'ms/step':>9}{'vs torch':>10}")
    for m in modes:
        s, n = med[m]
        print(f"{m:<17}{args.episodes:>9}{n:>8}{s:>8.2f}{1000 * s / args.episodes:>12.1f}{per_step[m]:>9.3f}"
              f"{per_step['torch'] / per_step[m]:>9.2f}x")
    if args.json:
        print(json.dumps({"objects": recipe.domain.objects, "episodes": args.episodes, "repeats": args.repeats,
                          "ms_per_step": per_step, "steps": {m: med[m][1] for m in modes},
                          "speedup_per_step": {m: per_step["torch"] / per_step[m] for m in modes}}))


if __name__ == "__main__":
    main()
