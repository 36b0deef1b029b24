"""How the small policy MLPs run on CPU, set once per process."""

from __future__ import annotations

import torch


def small_net_cpu_mode() -> None:
    """One intra-op thread and denormals flushed to zero.

    One thread: these MLPs gain nothing from intra-op threads, and the other cores are
    the simulator's and the planner's. Flushing denormals: weight decay drives the
    weights of dead ReLU units toward zero, through the float32 denormal range, where
    x86 arithmetic is ~100x slower. A trained 5-object π_lo had 8% of its weights
    denormal and its training step ran 5x slower than with them flushed (24 vs 9 ms,
    tools/bench_training.py). Flushing changes nothing above 1.2e-38.
    """
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
