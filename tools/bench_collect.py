"""Benchmark supervision collection and training throughput.

Table 1: expert supervision transitions per second on one core (a TorchRL Collector
running the TAMP expert in the MuJoCo env), next to the paper's rate (3.6e5
transitions from 1600 plans in 2 h on ~18 motion processes: ~2.8 per second per process).
Table 2: training steps per second (π_hi + π_lo, one step each) by batch size.

    python tools/bench_collect.py --objects 1,2,5 --episodes 10
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import torch  # noqa: E402

PAPER_TRANSITIONS_PER_S_PER_PROC = 3.6e5 / (2 * 3600 * 18)


def collect_rate(n_objects: int, episodes: int, seed: int) -> tuple[float, int, float]:
    from torchrl.collectors import Collector

    from tamprl.data import buffers as B
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    env = PickPlace2DEnv(n_objects, seed=seed)
    expert = ExpertPolicy(make_solver("pickplace2d"), n_objects)
    collector = Collector(env, expert, frames_per_batch=50, total_frames=-1, auto_register_policy_transforms=False)
    done = kept = 0
    t0 = time.perf_counter()
    for batch in collector:
        kept += len(B.supervision(batch)[0])
        done += int(batch["next", "done"].sum())
        if done >= episodes:
            break
    dt = time.perf_counter() - t0
    collector.shutdown()
    return kept / dt, kept, dt


def train_rate(batch_size: int, steps: int = 200) -> float:
    from tensordict import TensorDict

    from tamprl.data import keys
    from tamprl.domains.pickplace2d import features
    from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
    from tamprl.recipes import Recipe
    from tamprl.train import build_policy

    policy = build_policy(Recipe(objects=2))
    n = batch_size
    td = TensorDict(
        {
            keys.OBSERVATION: torch.randn(n, 11), keys.GOAL: torch.randn(n, 20), keys.LIDAR: torch.rand(n, 39),
            keys.TASK: torch.randint(0, 3, (n,)), keys.TASK_PARAMS: torch.randint(0, 2, (n, 2)),
            keys.ACTION: torch.rand(n, 4), keys.ATTENTION: torch.randn(n, features.ATTENTION_DIM),
        },
        [n],
    )
    tl, ml = TaskImitationLoss(policy.task_policy), MotionImitationLoss(policy.motion_policy)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    t0 = time.perf_counter()
    for _ in range(steps):
        loss = tl(td)["loss_task"] + ml(td)["loss_motion"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="1,2,5")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    print("Table 1: expert supervision on one core (Collector + TAMP expert + MuJoCo)")
    print(f"{'objects':>7}{'episodes':>10}{'transitions':>13}{'seconds':>9}{'trans/s':>9}{'vs paper':>10}")
    for n in [int(x) for x in args.objects.split(",")]:
        rate, kept, dt = collect_rate(n, args.episodes, args.seed)
        print(f"{n:>7}{args.episodes:>10}{kept:>13}{dt:>9.1f}{rate:>9.1f}{rate / PAPER_TRANSITIONS_PER_S_PER_PROC:>9.0f}x")
    print("\nTable 2: training steps per second (π_hi + π_lo), one thread")
    print(f"{'batch':>7}{'steps/s':>10}{'samples/s':>11}")
    for bs in (64, 256, 1024):
        r = train_rate(bs)
        print(f"{bs:>7}{r:>10.1f}{r * bs:>11.0f}")


if __name__ == "__main__":
    main()
