"""Benchmark one training step (π_hi and π_lo imitation, one Adam step each) from a
trained policy's training state, as torch runs it by default and as tamprl does.

Weight decay drives dead units' weights through the denormal range, where x86
arithmetic is much slower; ``small_net_cpu_mode`` (tamprl/policies/cpu.py) flushes
them in every process, and the ImitationTrainer uses the fused Adam
(``tamprl.training.imitation.adam``). The reference is torch's default: denormals
kept, the per-parameter Adam. Batches are random rows with the dataset's shapes; the
training state is reloaded before each repeat (flushing zeroes denormal weights as
Adam touches them). Pass a run's checkpoint (RUN_DIR/checkpoint.pt) to time its
training iterate and Adam moments.

    python tools/bench_training.py [--checkpoint CKPT ...] [--steps 100] [--repeats 3]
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

DEFAULT = ["assets/checkpoints/pickplace2d/2obj-tamp-early.pt", "assets/checkpoints/pickplace2d/5obj-tamp-early.pt"]
SMALLEST_NORMAL = torch.finfo(torch.float32).tiny


def denormal_share(state: dict) -> tuple[int, int]:
    """(denormal entries, float entries) of a state dict."""
    den = tot = 0
    for v in state.values():
        if torch.is_tensor(v) and v.is_floating_point():
            tot += v.numel()
            den += int(((v != 0) & (v.abs() < SMALLEST_NORMAL)).sum())
    return den, tot


def random_batch(n_objects: int, batch: int, gen: torch.Generator):
    from tensordict import TensorDict

    from tamprl.data import keys
    from tamprl.domains.pickplace2d import features
    from tamprl.domains.pickplace2d import geometry as geo
    from tamprl.domains.pickplace2d.env import goal_dim, obs_dim

    n, t = n_objects, geo.N_TARGETS
    return TensorDict({
        keys.OBSERVATION: torch.randn(batch, obs_dim(n), generator=gen) * 3,
        keys.GOAL: torch.randn(batch, goal_dim(n), generator=gen) * 3,
        keys.LIDAR: torch.rand(batch, geo.LIDAR_BEAMS, generator=gen) * geo.LIDAR_RANGE,
        keys.TASK: torch.randint(0, len(features.SCHEMA_NAMES), (batch,), generator=gen),
        keys.TASK_PARAMS: torch.stack([torch.randint(0, n, (batch,), generator=gen),
                                       torch.randint(0, t, (batch,), generator=gen)], -1),
        keys.ATTENTION: torch.randn(batch, features.ATTENTION_DIM, generator=gen),
        keys.ACTION: torch.rand(batch, 4, generator=gen) * 2 - 1,
        "negative": torch.zeros(batch, dtype=torch.bool),
    }, [batch])


def training_state(checkpoint: str, fused: bool = False):
    """(policy, recipe, task_opt, motion_opt) as training resumes them: a run's
    checkpoint keeps the training iterate and Adam's moments (shipped checkpoints keep
    only the averaged weights; their optimizers start fresh)."""
    from tamprl.training.checkpoints import load_policy

    policy, recipe = load_policy(checkpoint)
    state = torch.load(checkpoint, weights_only=False)
    policy.load_state_dict(state.get("train_policy", state["policy"]))
    t = recipe.train
    task_opt = torch.optim.Adam(policy.task_policy.parameters(), lr=t.task_lr, weight_decay=t.task_l2)
    motion_opt = torch.optim.Adam(policy.motion_policy.parameters(), lr=t.motion_lr, weight_decay=t.motion_l2)
    if "motion_opt" in state:
        motion_opt.load_state_dict(state["motion_opt"])
        task_opt.load_state_dict(state["task_opt"])
    for opt in (task_opt, motion_opt):  # after loading: a state dict brings its own "fused" flag
        for group in opt.param_groups:
            group["fused"] = fused
    return policy, recipe, task_opt, motion_opt


def step_ms(checkpoint: str, flush: bool, fused: bool, steps: int, batch: int) -> float:
    """Mean milliseconds per training step from the checkpoint's training state."""
    from tamprl.objectives import MotionImitationLoss, TaskImitationLoss

    torch.set_flush_denormal(False)  # load the weights as saved
    policy, recipe, task_opt, motion_opt = training_state(checkpoint, fused)
    torch.set_flush_denormal(flush)
    # as ImitationTrainer: with obstacle slots (domain.obstacles) the loss recomputes the attention from the rows
    recompute = policy.attention if recipe.make_domain().policy_inputs().recompute_attention else None
    task_loss = TaskImitationLoss(policy.task_policy)
    motion_loss = MotionImitationLoss(policy.motion_policy, attention=recompute)
    td = random_batch(recipe.domain.objects, batch, torch.Generator().manual_seed(0))
    policy.train()
    t0 = time.perf_counter()
    for _ in range(steps):
        for loss, opt, key in ((task_loss, task_opt, "loss_task"), (motion_loss, motion_opt, "loss_motion")):
            out = loss(td)
            opt.zero_grad()
            out[key].backward()
            opt.step()
    return 1000 * (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", nargs="+", default=DEFAULT)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--batch", type=int, default=256)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    print(f"training step (π_hi + π_lo, batch {args.batch}, one thread), ms, median of {args.repeats} x {args.steps} "
          f"steps; reference: torch default (denormals kept, per-parameter Adam)")
    print(f"{'checkpoint':<36}{'objects':>8}{'denormal':>10}{'torch default':>14}{'flushed':>9}{'+ fused Adam':>13}"
          f"{'speed-up':>9}")
    for ck in args.checkpoint:
        torch.set_flush_denormal(False)
        policy, recipe, _, _ = training_state(ck)
        den, tot = denormal_share(policy.state_dict())
        ms = [statistics.median(step_ms(ck, flush, fused, args.steps, args.batch) for _ in range(args.repeats))
              for flush, fused in ((False, False), (True, False), (True, True))]
        name = ck if len(ck) <= 35 else "..." + ck[-32:]
        print(f"{name:<36}{recipe.domain.objects:>8}{100 * den / tot:>9.1f}%{ms[0]:>14.2f}{ms[1]:>9.2f}{ms[2]:>13.2f}"
              f"{ms[0] / ms[2]:>8.1f}x")


if __name__ == "__main__":
    main()
