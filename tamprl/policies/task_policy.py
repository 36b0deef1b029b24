"""π_hi: observation + goal -> a parameterized abstract action, factored into one
head for the action type and one per parameter slot (paper 3.2)."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase

from tamprl.data import keys
from tamprl.policies.mlp import mlp, scaled


class TaskPolicy(TensorDictModuleBase):
    """Writes ``task`` (type index), ``task_params`` (one index per slot) and
    ``task_logits`` (all heads concatenated: type, then each slot)."""

    def __init__(self, obs_dim: int, goal_dim: int, n_types: int, slot_sizes: tuple[int, ...],
                 slot_used: torch.Tensor, hidden: tuple[int, ...] = (96, 96), lidar_dim: int = 0,
                 goal_features=None, goal_features_dim: int = 0):
        """``goal_features(observation, goal)``: optional domain features appended
        unscaled (e.g. each object's displacement to its target)."""
        super().__init__()
        self.goal_features = goal_features
        self.in_keys = [keys.OBSERVATION, keys.GOAL] + ([keys.LIDAR] if lidar_dim else [])
        self.out_keys = [keys.TASK, keys.TASK_PARAMS, keys.TASK_LOGITS]
        self.n_types = n_types
        self.slot_sizes = tuple(slot_sizes)
        self.register_buffer("slot_used", slot_used.clone().bool())  # (n_types, n_slots)
        self.trunk = mlp(obs_dim + goal_dim + lidar_dim + goal_features_dim, n_types + sum(slot_sizes), hidden)

    def logits(self, td) -> torch.Tensor:
        x = scaled(*(td.get(k) for k in self.in_keys))
        if self.goal_features is not None:
            x = torch.cat([x, self.goal_features(td.get(keys.OBSERVATION), td.get(keys.GOAL))], dim=-1)
        return self.trunk(x)

    def split(self, logits: torch.Tensor) -> list[torch.Tensor]:
        return list(torch.split(logits, (self.n_types, *self.slot_sizes), dim=-1))

    def forward(self, td):
        logits = self.logits(td)
        heads = self.split(logits)
        task = heads[0].argmax(-1)
        params = torch.stack([h.argmax(-1) for h in heads[1:]], dim=-1)
        # slots an action type does not use read -1 (the loss ignores them too)
        params = torch.where(self.slot_used[task], params, torch.full_like(params, -1))
        td.set(keys.TASK, task)
        td.set(keys.TASK_PARAMS, params)
        td.set(keys.TASK_LOGITS, logits)
        return td
