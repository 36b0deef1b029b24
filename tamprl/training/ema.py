"""The evaluated and shipped weights: an exponential moving average of the iterate.

The last iterate of imitation training swings from round to round, the average less.
The decay ramps up as min(decay, (1 + n) / (10 + n)) over the first updates (as
TensorFlow's ExponentialMovingAverage with num_updates): with a fixed 0.999 a short
run would still carry half its random initialization after 700 steps.
"""

from __future__ import annotations

import torch
from torch.optim.swa_utils import AveragedModel


class WeightAverage:
    """``module`` is the averaged copy (a TorchRL-style ``AveragedModel``, so its
    state_dict is the one checkpoints have always held). :meth:`update` builds its
    tensor lists once: ``AveragedModel.update_parameters`` walked modules,
    parameters and buffers at every step, 2.4 ms of a 5-object step (cProfile of
    ``fit``), for one fused lerp."""

    def __init__(self, policy: torch.nn.Module, decay: float):
        self.decay = decay
        self.policy = policy
        # the same ramp for AveragedModel's own update_parameters (a reference in tests and benchmarks)
        self.averaged = AveragedModel(policy, multi_avg_fn=self._ramped_lerp)
        self._tensors = None

    def ramped(self, n: int) -> float:
        return min(self.decay, (1.0 + n) / (10.0 + n))

    @torch.no_grad()
    def _ramped_lerp(self, averaged: list, current: list, n) -> None:
        torch._foreach_lerp_(averaged, current, 1.0 - self.ramped(float(n)))

    @property
    def module(self) -> torch.nn.Module:
        return self.averaged.module

    def state_dict(self) -> dict:
        return self.averaged.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.averaged.load_state_dict(state)
        self._tensors = None

    @torch.no_grad()
    def update(self) -> None:
        """A copy at the first update, then the ramped decay on ``n_averaged``; buffers copied."""
        if self._tensors is None:
            self._tensors = ([p.detach() for p in self.module.parameters()],
                             [p.detach() for p in self.policy.parameters()],
                             list(self.module.buffers()), list(self.policy.buffers()))
        averaged, current, avg_buffers, buffers = self._tensors
        n = int(self.averaged.n_averaged)
        if n == 0:
            torch._foreach_copy_(averaged, current)
        else:
            torch._foreach_lerp_(averaged, current, 1.0 - self.ramped(n))  # one fused update for all tensors
        if buffers:
            torch._foreach_copy_(avg_buffers, buffers)
        self.averaged.n_averaged += 1
