"""Flat imitation baseline: one network from observation + goal to control."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase

from tamprl.data import keys
from tamprl.policies.mlp import InputScale, mlp


class FlatPolicy(TensorDictModuleBase):
    def __init__(self, in_keys, in_dims, action_dim: int, hidden=(96, 96), input_scales=None):
        super().__init__()
        self.scale = InputScale(input_scales)
        self.in_keys = list(in_keys)
        self.out_keys = [keys.ACTION]
        self.net = mlp(sum(in_dims), action_dim, hidden)

    def forward(self, td):
        td.set(keys.ACTION, torch.tanh(self.net(self.scale(*(td.get(k) for k in self.in_keys)))))
        return td
