"""The paper's networks: ReLU MLPs with Xavier initialization (appendix B)."""

from __future__ import annotations

import torch
from torch import nn

# Positions are in world units (about +-10); LIDAR ranges up to 10.
POSITION_SCALE = 0.1


def mlp(n_in: int, n_out: int, hidden: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    last = n_in
    for h in hidden:
        layers += [nn.Linear(last, h), nn.ReLU()]
        last = h
    layers.append(nn.Linear(last, n_out))
    net = nn.Sequential(*layers)
    for m in net:
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
    return net


def scaled(*tensors: torch.Tensor) -> torch.Tensor:
    return torch.cat([t * POSITION_SCALE for t in tensors], dim=-1)


class InputScale(nn.Module):
    """Concatenates inputs, each multiplied by its per-entry scale. With no scales,
    every entry is multiplied by POSITION_SCALE (``policy.input_scale: uniform``, what
    checkpoints from before per-entry scaling were trained with). Per-entry scales
    shrink positions and ranges only: a held flag or a target one-hot shrunk to 0.1
    is a signal the first layer must learn large weights for, against weight decay
    (offline, per-entry scaling halved π_hi's errors on a transfer's object at 5
    objects; see the README for the closed-loop result)."""

    def __init__(self, scales: list[torch.Tensor] | None = None):
        super().__init__()
        self.n = 0 if scales is None else len(scales)
        for i, sc in enumerate(scales or []):
            self.register_buffer(f"scale{i}", torch.as_tensor(sc, dtype=torch.float32), persistent=False)

    def forward(self, *tensors: torch.Tensor) -> torch.Tensor:
        if not self.n:
            return scaled(*tensors)
        return torch.cat([t * getattr(self, f"scale{i}") for i, t in enumerate(tensors)], dim=-1)
