"""π_lo: an attention module maps (observation, abstract action) to a continuous
parameterization; one control network per action schema maps it, with the
observation, to a control, gated by the chosen schema (paper 3.2)."""

from __future__ import annotations

from typing import Callable

import torch
from tensordict.nn import TensorDictModuleBase
from torch import nn

from tamprl.data import keys
from tamprl.policies.mlp import InputScale, mlp


class AttentionModule(TensorDictModuleBase):
    """Hard-coded frame transform for state observations (a learned module for pixels
    takes this slot later): ``fn(observation, task, task_params, goal) -> attention``
    (the goal carries where the targets are)."""

    def __init__(self, fn: Callable[..., torch.Tensor]):
        super().__init__()
        self.fn = fn
        self.in_keys = [keys.OBSERVATION, keys.TASK, keys.TASK_PARAMS, keys.GOAL]
        self.out_keys = [keys.ATTENTION]

    def forward(self, td):
        td.set(keys.ATTENTION, self.fn(td.get(keys.OBSERVATION), td.get(keys.TASK), td.get(keys.TASK_PARAMS),
                                       td.get(keys.GOAL)))
        return td


class MotionPolicy(TensorDictModuleBase):
    """One control MLP per schema (or per schema and object). On a batch every net runs
    and the chosen one's output is kept (cheaper than gathering per-sample weights for
    these small nets); a single row runs only its own net."""

    def __init__(self, in_keys, in_dims, attention_dim: int, action_dim: int, n_types: int,
                 hidden: tuple[int, ...] = (64, 64), input_scales=None, observation_entries=None,
                 entry_scales=None, objects: int = 1, object_slot: int = 0):
        """``in_keys``, ``in_dims``: the entries π_lo reads besides the attention, and
        their sizes. ``input_scales``: their per-entry scales (see :class:`InputScale`);
        the attention features enter as they are. ``observation_entries``: read only
        these entries of the observation, unscaled, and nothing else (the 2D domain's
        ``motion_inputs: relative``): no position is left, so a target moved where
        training never went looks like one it has seen. ``entry_scales``: those entries'
        scales (robosuite's ``motion_inputs: robot``); None leaves them unscaled.
        ``objects`` > 1: a net per schema and object, the object read from the action's
        parameter slot ``object_slot`` (net ``task * objects + object``)."""
        super().__init__()
        self.relative = observation_entries is not None
        self.own_keys = [keys.OBSERVATION] if self.relative else list(in_keys)
        self.objects, self.object_slot = int(objects), int(object_slot)
        self.in_keys = [*self.own_keys, keys.ATTENTION, keys.TASK] + ([keys.TASK_PARAMS] if self.objects > 1 else [])
        self.scale = InputScale(input_scales)
        self.out_keys = [keys.ACTION]
        width = sum(in_dims)
        if self.relative:
            self.register_buffer("observation_entries", torch.as_tensor(observation_entries, dtype=torch.long))
            width = len(observation_entries)
        # derived from the domain, so not in the state dict
        self.register_buffer("entry_scales", None if entry_scales is None else
                             torch.as_tensor(entry_scales, dtype=torch.float32), persistent=False)
        self.nets = nn.ModuleList(mlp(width + attention_dim, action_dim, hidden) for _ in range(n_types * self.objects))

    def controls(self, td) -> torch.Tensor:
        if self.relative:
            own = td.get(keys.OBSERVATION)[..., self.observation_entries]
            if self.entry_scales is not None:
                own = own * self.entry_scales
        else:
            own = self.scale(*(td.get(k) for k in self.own_keys))
        x = torch.cat([own, td.get(keys.ATTENTION)], dim=-1)
        task = td.get(keys.TASK).long()
        if self.objects > 1:  # an unused slot (-1) takes the first object's net
            obj = td.get(keys.TASK_PARAMS)[..., self.object_slot].long().clamp(0, self.objects - 1)
            task = task.clamp(0, len(self.nets) // self.objects - 1) * self.objects + obj
        task = task.clamp(0, len(self.nets) - 1)
        if task.numel() == 1:  # one env stepping (rollouts, warm starts): only its schema's net
            return self.nets[int(task)](x)
        out = torch.stack([net(x) for net in self.nets], dim=-2)  # (..., n_types, action_dim)
        return torch.gather(out, -2, task[..., None, None].expand(*task.shape, 1, out.shape[-1])).squeeze(-2)

    def forward(self, td):
        td.set(keys.ACTION, torch.tanh(self.controls(td)))
        return td
