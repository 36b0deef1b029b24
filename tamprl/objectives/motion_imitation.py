"""Mean squared error between π_lo's control and the expert's."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives.common import LossModule

from tamprl.data import keys


class MotionImitationLoss(LossModule):
    @dataclass
    class _AcceptedKeys:
        action: NestedKey = keys.ACTION

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_motion"]

    def __init__(self, motion_policy):
        super().__init__()
        self.motion_policy = motion_policy

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        expert = tensordict.get(self.tensor_keys.action)
        pred = torch.tanh(self.motion_policy.controls(tensordict))
        return TensorDict({"loss_motion": ((pred - expert) ** 2).mean()}, batch_size=[])
