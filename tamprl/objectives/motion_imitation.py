"""π_lo imitation: mean squared error on the velocity controls, binary cross-entropy on
the open/close decision.

The gripper closes only on the last few steps of a grasp; regressed with MSE, that
rare +1 among many -1 averages into "mostly open" and the policy pushes the object
instead of grasping it. As a classification the decision keeps its sharp boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives.common import LossModule

from tamprl.data import keys


class MotionImitationLoss(LossModule):
    """``grip_index``: which control is the gripper command (None: all MSE).
    ``attention``: the policy's attention module. Given, it recomputes the batch's
    attention instead of using the one the expert stored, so a recipe can change
    π_lo's features (``policy.obstacles``) on buffers collected without them."""

    @dataclass
    class _AcceptedKeys:
        action: NestedKey = keys.ACTION

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_motion", "loss_velocity", "loss_grip"]

    def __init__(self, motion_policy, grip_index: int | None = -1, grip_weight: float = 0.1,
                 close_weight: float = 5.0, attention=None):
        super().__init__()
        self.motion_policy = motion_policy
        self.attention = attention
        self.grip_index = grip_index
        self.grip_weight = grip_weight
        # A grasp closes on ~5 of its ~60 steps; without up-weighting, a policy standing
        # at the grasp pose hovers just below the decision boundary and never closes.
        self.register_buffer("close_weight", torch.tensor(float(close_weight)))

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        expert = tensordict.get(self.tensor_keys.action)
        if self.attention is not None:
            tensordict = self.attention(tensordict.copy())  # shallow: the batch keeps the stored one
        raw = self.motion_policy.controls(tensordict)
        if self.grip_index is None:
            loss = ((torch.tanh(raw) - expert) ** 2).mean()
            return TensorDict({"loss_motion": loss, "loss_velocity": loss.detach(), "loss_grip": torch.zeros(())}, [])
        g = self.grip_index % raw.shape[-1]
        vel = [i for i in range(raw.shape[-1]) if i != g]
        loss_v = ((torch.tanh(raw[..., vel]) - expert[..., vel]) ** 2).mean()
        # tanh(x) = 2 sigmoid(2x) - 1: the policy's grip output is the probability of closing
        loss_g = F.binary_cross_entropy_with_logits(
            2.0 * raw[..., g], (expert[..., g] > 0).float(), pos_weight=self.close_weight
        )
        loss = loss_v + self.grip_weight * loss_g
        return TensorDict({"loss_motion": loss, "loss_velocity": loss_v.detach(), "loss_grip": loss_g.detach()}, [])
