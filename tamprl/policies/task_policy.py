"""π_hi: observation + goal -> a parameterized abstract action, factored into one
head for the action type and one per parameter slot (paper 3.2).

The parameter heads are conditioned on the action type: the trunk emits one set of
slot logits per type and the chosen type's set is read. With type-independent slot
heads, two objects broke π_hi: right after "place can0" the type head said
"moveto-and-grasp" while the object head still said can0 (the label of the place
rows next door), a combination the expert never shows, and the robot cycled between
the two forever. Conditioning costs a few output units and removes that mix.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase

from tamprl.data import keys
from tamprl.policies.mlp import InputScale, mlp


class TaskPolicy(TensorDictModuleBase):
    """Writes ``task`` (type index), ``task_params`` (one index per slot) and
    ``task_logits`` (the type logits, then each type's slot logits)."""

    def __init__(self, in_keys, in_dims, n_types: int, slot_sizes: tuple[int, ...],
                 slot_used: torch.Tensor, hidden: tuple[int, ...] = (96, 96),
                 goal_features=None, goal_features_dim: int = 0, input_scales=None, logit_prior=None,
                 slot_rule=None, object_layout=None):
        """``in_keys``, ``in_dims``: the entries π_hi reads and their sizes (the domain's
        ``policy_inputs``, sized from the env's specs).
        ``goal_features(observation, goal)``: optional domain features appended
        unscaled (e.g. each object's displacement to its target). ``input_scales``:
        one per-entry scale per input key (see :class:`InputScale`).
        ``logit_prior(observation, goal)``: optional fixed bias on the trunk's output
        (e.g. toward the held object's goal target); the trunk learns the residual.
        ``slot_rule(observation, goal, task, params) -> params``: optional rule that
        settles slots at act time whatever the logits say (a prior is only a bias: at
        targets moved outside training the trunk's logits outgrew it).
        ``object_layout`` (an :class:`~tamprl.policies.object_trunk.ObjectLayout`): the
        trunk is one network shared by the objects (``policy.task_net: objects``); the
        actions must take one parameter, the object."""
        super().__init__()
        self.goal_features = goal_features
        self.logit_prior = logit_prior
        self.slot_rule = slot_rule
        self.in_keys = list(in_keys)
        self.out_keys = [keys.TASK, keys.TASK_PARAMS, keys.TASK_LOGITS]
        self.n_types = n_types
        self.slot_sizes = tuple(slot_sizes)
        self.register_buffer("slot_used", slot_used.clone().bool())  # (n_types, n_slots)
        self.scale = InputScale(input_scales)
        n_in = sum(in_dims) + goal_features_dim
        if object_layout is None:
            self.trunk = mlp(n_in, n_types * (1 + sum(slot_sizes)), hidden)
        else:
            from tamprl.policies.object_trunk import ObjectTrunk

            if tuple(slot_sizes) != (object_layout.n_objects,):
                raise ValueError(f"policy.task_net 'objects' needs actions with one parameter, the object "
                                 f"({object_layout.n_objects} of them); this domain's slots are {tuple(slot_sizes)}")
            self.trunk = ObjectTrunk(object_layout, n_in, n_types, hidden)

    def logits(self, td) -> torch.Tensor:
        x = self.scale(*(td.get(k) for k in self.in_keys))
        if self.goal_features is not None:
            x = torch.cat([x, self.goal_features(td.get(keys.OBSERVATION), td.get(keys.GOAL))], dim=-1)
        out = self.trunk(x)
        if self.logit_prior is not None:
            out = out + self.logit_prior(td.get(keys.OBSERVATION), td.get(keys.GOAL))
        return out

    def heads(self, logits: torch.Tensor, task: torch.Tensor | None = None) -> list[torch.Tensor]:
        """[type logits, slot-0 logits, slot-1 logits, ...], the slot logits being those
        of ``task`` (default: the most likely type)."""
        type_logits, per_type = logits[..., : self.n_types], logits[..., self.n_types :]
        if task is None:
            task = type_logits.argmax(-1)
        per_type = per_type.unflatten(-1, (self.n_types, sum(self.slot_sizes)))
        idx = task.long().clamp(0, self.n_types - 1)[..., None, None].expand(*task.shape, 1, per_type.shape[-1])
        slots = torch.gather(per_type, -2, idx).squeeze(-2)
        return [type_logits, *torch.split(slots, self.slot_sizes, dim=-1)]

    def choose(self, td, logits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The action π_hi takes: the most likely type and its slots, then ``slot_rule``.
        Slots an action type does not use read -1 (the loss ignores them too)."""
        heads = self.heads(logits)
        task = heads[0].argmax(-1)
        params = torch.stack([h.argmax(-1) for h in heads[1:]], dim=-1)
        if self.slot_rule is not None:
            params = self.slot_rule(td.get(keys.OBSERVATION), td.get(keys.GOAL), task, params)
        return task, torch.where(self.slot_used[task], params, torch.full_like(params, -1))

    def forward(self, td):
        logits = self.logits(td)
        task, params = self.choose(td, logits)
        td.set(keys.TASK, task)
        td.set(keys.TASK_PARAMS, params)
        td.set(keys.TASK_LOGITS, logits)
        return td
