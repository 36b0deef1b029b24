"""How the small policy MLPs run on CPU, set once per process."""

from __future__ import annotations

import warnings

import torch


def small_net_cpu_mode() -> None:
    """One intra-op thread and denormals flushed to zero.

    One thread: these MLPs gain nothing from intra-op threads, and the other cores are
    the simulator's and the planner's. Flushing denormals: weight decay drives the
    weights of dead ReLU units toward zero, through the float32 denormal range, where
    x86 arithmetic is slow. After 97 min of training, 8% of a 5-object π_lo's weights
    were denormal; one training step took 14.4 ms, 7.5 ms with them flushed
    (tools/bench_training.py). Flushing changes nothing above 1.2e-38.
    """
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    # numpy 1.x then warns, on its first float query, that the smallest subnormal is zero:
    # true and wanted here
    warnings.filterwarnings("ignore", message="The value of the smallest subnormal", category=UserWarning)
