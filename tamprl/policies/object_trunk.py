"""π_hi's trunk as one network shared by the objects (``policy.task_net: objects``).

A flat MLP reads every object's block in a fixed order, so its choice for one object
turns on where the others stand. Trained on ~1,000 cereal+milk episodes, π_hi kept
naming ``moveto cereal`` with the hand at rest 0.4 cm from the cereal's approach
point: the nearest expert rows differed mostly in the *milk's* block. Here each
(type, object) logit comes from the same network reading the robot, that object's
block and goal flag, and a mean over the other objects' embeddings (for the choices
that do depend on them: which object first, what stands in the way). The output has
:class:`TaskPolicy`'s layout, so its loss and heads are unchanged: the type logits are
the log-sum-exp of the pairs over objects, so type and slot cross-entropies add up to
the pairs' joint cross-entropy.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from tamprl.policies.mlp import mlp

CONTEXT_DIM = 32  # the other objects' mean embedding


@dataclass(frozen=True)
class ObjectLayout:
    """Where π_hi's scaled input (its task keys concatenated, then task features) holds
    the robot's entries, the per-object blocks and the per-object goal flags."""

    shared: tuple[int, ...]  # the robot's entries
    start: int  # the first object's block
    per_object: int  # entries per block
    n_objects: int
    goal_start: int  # the first object's goal flag (one per object, in the blocks' order)

    def check(self, n_inputs: int) -> None:
        last = max(max(self.shared, default=0), self.start + self.per_object * self.n_objects - 1,
                   self.goal_start + self.n_objects - 1)
        if last >= n_inputs:
            raise ValueError(f"the object layout reaches entry {last}, but π_hi reads {n_inputs} inputs")


class ObjectTrunk(nn.Module):
    """Scaled π_hi inputs -> ``n_types * (1 + n_objects)`` logits: the type logits, then
    each type's object logits."""

    def __init__(self, layout: ObjectLayout, n_inputs: int, n_types: int, hidden: tuple[int, ...]):
        super().__init__()
        layout.check(n_inputs)
        self.layout, self.n_types = layout, n_types
        self.register_buffer("shared_idx", torch.tensor(layout.shared, dtype=torch.long), persistent=False)
        own = layout.per_object + 1
        self.embed = nn.Sequential(nn.Linear(own, CONTEXT_DIM), nn.ReLU())
        self.net = mlp(len(layout.shared) + own + CONTEXT_DIM, n_types, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lay = self.layout
        n = lay.n_objects
        blocks = x[..., lay.start:lay.start + lay.per_object * n].unflatten(-1, (n, lay.per_object))
        goal = x[..., lay.goal_start:lay.goal_start + n, None]
        own = torch.cat([blocks, goal], dim=-1)  # (..., n, per + 1)
        emb = self.embed(own)
        others = (emb.sum(-2, keepdim=True) - emb) / max(n - 1, 1)  # the mean over the other objects
        shared = x.index_select(-1, self.shared_idx)[..., None, :].expand(*own.shape[:-1], -1)
        pairs = self.net(torch.cat([shared, own, others], dim=-1))  # (..., n, types)
        types = torch.logsumexp(pairs, dim=-2)
        return torch.cat([types, pairs.transpose(-1, -2).flatten(-2)], dim=-1)
