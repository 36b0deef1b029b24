"""Benchmark the exploration node's monitored rollouts: π_lo in NumPy against torch.

Runs the same monitored episodes (sampled problems, the node's own seed) twice from a
checkpoint: with π_lo in NumPy for one state (``tamprl.domains.pickplace2d.motion_numpy``,
what the node runs) and through the torch modules (the reference). π_hi, the monitor and
MuJoCo are the same in both. The table gives per-episode medians over repeats; the
ratio is torch over NumPy.

    python tools/bench_exploration.py --checkpoint assets/checkpoints/pickplace2d-5obj-task.pt --episodes 10 --repeats 3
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
    from tamprl.train import load_policy

    policy, recipe = load_policy(args.checkpoint)
    recipe.feedback.task_after = 0
    weights = WeightStore()
    weights.publish(policy.state_dict())

    def run(numpy_motion: bool) -> tuple[float, int]:
        """Seconds and control steps for the episodes, from the same node seed."""
        node = ExplorationNode(recipe, PriorityQueue(), B.make_buffer(100_000), weights, seed=0)
        node.numpy_motion = numpy_motion
        steps, t = 0, time.perf_counter()
        for _ in range(args.episodes):
            node.step()
            steps += node.env.episode_steps
        return time.perf_counter() - t, steps

    rows = {True: [], False: []}
    for _ in range(args.repeats):
        for mode in (False, True):
            rows[mode].append(run(mode))
    med = {m: (statistics.median(s for s, _ in r), statistics.median(n for _, n in r)) for m, r in rows.items()}
    print(f"# exploration node, {recipe.objects} objects, {args.episodes} episodes x {args.repeats} repeats, "
          f"checkpoint {args.checkpoint}")
    print(f"{'π_lo':<8}{'episodes':>9}{'steps':>8}{'s':>8}{'ms/episode':>12}{'ms/step':>9}")
    for m, name in ((False, "torch"), (True, "numpy")):
        s, n = med[m]
        print(f"{name:<8}{args.episodes:>9}{n:>8}{s:>8.2f}{1000 * s / args.episodes:>12.1f}{1000 * s / max(n, 1):>9.3f}")
    ratio = (med[False][0] / med[False][1]) / (med[True][0] / med[True][1])
    print(f"numpy gain per step: {ratio:.2f}x")
    if args.json:
        print(json.dumps({"objects": recipe.objects, "episodes": args.episodes, "repeats": args.repeats,
                          "torch_ms_per_step": 1000 * med[False][0] / med[False][1],
                          "numpy_ms_per_step": 1000 * med[True][0] / med[True][1], "speedup_per_step": ratio}))


if __name__ == "__main__":
    main()
