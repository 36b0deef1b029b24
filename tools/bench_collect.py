"""Benchmark supervision collection and training throughput.

Table 1: expert supervision transitions per second with 1 and 2 collector processes
(a TorchRL Collector / MultiSyncCollector running the TAMP expert in the MuJoCo env),
per worker next to the paper's rate (3.6e5
transitions from 1600 plans in 2 h on ~18 motion processes: ~2.8 per second per process).
Table 2: training steps per second (π_hi + π_lo, one step each) by batch size.

    python tools/bench_collect.py --objects 1,2,5 --episodes 10 --workers 1,2 [--pixels]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import torch  # noqa: E402

PAPER_TRANSITIONS_PER_S_PER_PROC = 3.6e5 / (2 * 3600 * 18)


def collect_rate(n_objects: int, episodes: int, seed: int, workers: int = 1, pixels: bool = False,
                 repeats: int = 3) -> tuple[float, int, float, float]:
    """(median transitions/s, transitions per repeat, median seconds, start-up seconds).
    The collector starts once (worker processes cost seconds) and is timed per repeat."""
    from tamprl.data import buffers as B
    from tamprl.data.collection import SupervisionCollector
    from tamprl.domains.pickplace2d.config import PickPlace2DConfig

    t0 = time.perf_counter()
    rates, kepts, secs = [], [], []
    config = PickPlace2DConfig(objects=n_objects)  # a recipe's domain section, defaults otherwise
    with SupervisionCollector("pickplace2d", config, seed, workers=workers, pixels=pixels) as c:
        startup = time.perf_counter() - t0
        for _ in range(repeats):
            task, motion = B.make_buffer(200_000), B.make_buffer(200_000)
            t = time.perf_counter()
            st = c.collect(episodes, task, motion, progress=False)
            dt = time.perf_counter() - t
            rates.append(st.kept / dt)
            kepts.append(st.kept)
            secs.append(dt)
    return statistics.median(rates), int(statistics.median(kepts)), statistics.median(secs), startup


def env_step_ms(n_objects: int, pixels: bool, steps: int = 100, repeats: int = 3) -> float:
    """Median over repeats of the mean milliseconds per env step (random actions)."""
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv

    env = PickPlace2DEnv(n_objects, seed=0, pixels=pixels)
    env.rollout(5)
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        out.append(1000 * (time.perf_counter() - t) / steps)
    env.close()
    return statistics.median(out)


def train_rate(batch_size: int, steps: int = 200) -> float:
    from tensordict import TensorDict

    from tamprl.data import keys
    from tamprl.domains.pickplace2d import features
    from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import recipe_from_dict

    policy = build_policy(recipe_from_dict({"domain": {"name": "pickplace2d", "objects": 2}}, "bench_collect"))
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
    ap.add_argument("--episodes", type=int, default=10, help="episodes per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", default="1,2", help="collector processes (MultiSyncCollector when > 1)")
    ap.add_argument("--pixels", action="store_true", help="also time env steps with 80x80 RGB frames (OSMesa)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    from tamprl.policies.cpu import small_net_cpu_mode

    small_net_cpu_mode()
    cores = os.cpu_count()
    print(f"Table 1: expert supervision (collector + TAMP expert + MuJoCo, state observations), "
          f"median of {args.repeats} repeats of {args.episodes} episodes; {cores} cores here")
    print(f"{'objects':>7}{'workers':>8}{'transitions':>13}{'seconds':>9}{'trans/s':>9}{'per worker':>11}"
          f"{'vs 1 worker':>12}{'vs paper/proc':>14}{'start s':>8}")
    for n in [int(x) for x in args.objects.split(",")]:
        base = None
        for w in [int(x) for x in args.workers.split(",")]:
            rate, kept, dt, start = collect_rate(n, args.episodes, args.seed, w, False, args.repeats)
            base = base or rate
            print(f"{n:>7}{w:>8}{kept:>13}{dt:>9.1f}{rate:>9.1f}{rate / w:>11.1f}{rate / base:>11.2f}x"
                  f"{rate / w / PAPER_TRANSITIONS_PER_S_PER_PROC:>13.0f}x{start:>8.1f}")
    if args.pixels:
        print("\nTable 3: env step with and without an 80x80 RGB frame (random actions), ms, median of 3 x 100 steps")
        print(f"{'objects':>7}{'state':>8}{'+pixels':>9}{'ratio':>8}")
        for n in [int(x) for x in args.objects.split(",")]:
            a, b = env_step_ms(n, False), env_step_ms(n, True)
            print(f"{n:>7}{a:>8.2f}{b:>9.2f}{b / a:>7.1f}x")
    print("\nTable 2: training steps per second (π_hi + π_lo), one thread, median of 3")
    print(f"{'batch':>7}{'steps/s':>10}{'samples/s':>11}")
    for bs in (64, 256, 1024):
        r = statistics.median(train_rate(bs) for _ in range(3))
        print(f"{bs:>7}{r:>10.1f}{r * bs:>11.0f}")


if __name__ == "__main__":
    main()
