"""Typed parameters of action schemas and predicates."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamType:
    """A parameter type; ``parent`` gives the PDDL type hierarchy."""

    name: str
    parent: str | None = None


@dataclass(frozen=True)
class Param:
    name: str  # "?o"
    type: str  # "obj"
