"""Grounded STRIPS tasks: the form every planner backend searches.

The TAMP loop builds these directly (new fluents, new initial states) instead of going
through PDDL text, because parsing PDDL costs tens of milliseconds per problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class GroundOperator:
    """One grounded action. Facts are indices into ``GroundTask.facts``."""

    name: str  # "(transfer can0 targ3)"
    pre_pos: frozenset[int]
    pre_neg: frozenset[int]
    add: frozenset[int]
    delete: frozenset[int]
    cost: int = 1


@dataclass
class GroundTask:
    """A grounded planning task: facts are strings like ``"(at can0 targ3)"``."""

    facts: list[str]
    init: frozenset[int]
    goal_pos: frozenset[int]
    operators: list[GroundOperator]
    goal_neg: frozenset[int] = field(default_factory=frozenset)
    name: str = "task"

    def fact_index(self) -> dict[str, int]:
        return {f: i for i, f in enumerate(self.facts)}

    def applicable(self, state: frozenset[int], op: GroundOperator) -> bool:
        return op.pre_pos <= state and not (op.pre_neg & state)

    def apply(self, state: frozenset[int], op: GroundOperator) -> frozenset[int]:
        return (state - op.delete) | op.add

    def is_goal(self, state: frozenset[int]) -> bool:
        return self.goal_pos <= state and not (self.goal_neg & state)


@dataclass(frozen=True)
class Plan:
    """A solved task: operator names in order, plus search statistics."""

    actions: list[str]
    expanded: int = 0
    evaluated: int = 0
    search: str = ""  # "ehc" or "gbfs" or "fast-downward"
    stats: dict = field(default_factory=dict, compare=False)  # backend extras (times, ...)

    def __len__(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class Unsolvable:
    """The planner proved no plan exists (exhausted the reachable state space)."""

    reason: str
