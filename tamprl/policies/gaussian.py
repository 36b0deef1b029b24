"""The RL baselines' policy: a tanh-Gaussian over the control from observation, LIDAR
and goal (the flat network's inputs), as a TorchRL ProbabilisticActor, and its critic.

Evaluation and ``tamprl eval`` act with the mean (the actor's default interaction
type is deterministic); collectors sample, as they set the exploration type to random.
"""

from __future__ import annotations

import torch
from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator

from tamprl.data import keys
from tamprl.policies.mlp import mlp, scaled

class _Net(nn.Module):
    def __init__(self, n_in: int, n_out: int, hidden, head: nn.Module | None = None):
        super().__init__()
        self.net = mlp(n_in, n_out, tuple(hidden))
        self.head = head

    def forward(self, *inputs: torch.Tensor):
        out = self.net(scaled(*inputs))
        return out if self.head is None else self.head(out)


def gaussian_actor(in_keys, n_in: int, action_dim: int, hidden=(64, 64)) -> ProbabilisticActor:
    """``in_keys``: the entries it reads (the domain's flat inputs), ``n_in`` their total size."""
    body = _Net(n_in, 2 * action_dim, hidden, NormalParamExtractor())
    module = TensorDictModule(body, in_keys=list(in_keys), out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module, in_keys=["loc", "scale"], out_keys=[keys.ACTION], distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0}, return_log_prob=True,
        default_interaction_type=InteractionType.DETERMINISTIC,
    )


def value_net(in_keys, n_in: int, hidden=(64, 64)) -> ValueOperator:
    return ValueOperator(_Net(n_in, 1, hidden), in_keys=list(in_keys))
