"""TAMP problems: initial world state x0, logical state Phi0 and a goal.

A domain's problem class provides these three; the plan-refine-expand loop reads
nothing else (the domain turns x0 into its own world representation).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Problem(Protocol):
    @property
    def x0(self) -> Any:
        """The initial world state (poses of robot and objects)."""

    @property
    def phi0(self) -> frozenset[str]:
        """Fluents true initially, e.g. "(handempty)"."""

    def goal_facts(self) -> tuple[str, ...]:
        """The goal: a conjunction of fluents, e.g. "(at can0 targ3)"."""
