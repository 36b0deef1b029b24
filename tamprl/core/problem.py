"""TAMP problems: initial world state x0, logical state Phi0 and a goal."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Problem:
    domain: str
    x0: Any  # the domain's world state (poses of robot and objects)
    phi0: frozenset[str]  # true fluents, e.g. "(handempty)"
    goal: tuple[str, ...]  # conjunction of fluents, e.g. "(at can0 targ3)"
    objects: dict[str, list[str]] = field(default_factory=dict)  # type -> names
    seed: int | None = None
