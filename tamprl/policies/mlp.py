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
