"""What travels between nodes (picklable, so it crosses Ray actors)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class TaskRequest:
    """Q_task entry: plan for ``problem`` from ``world`` (reached by ``prefix``, the
    refined steps so far) knowing the fluents ``extra`` learned from failures."""

    problem: object  # PickPlaceProblem (world, goal, seed)
    world: object  # the state to plan from
    extra: frozenset = frozenset()
    prefix: list = field(default_factory=list)  # RefinedAction, already refined
    replans: int = 0
    # "base": from the problem distribution (or its replans); "explore": a state the
    # exploration node sent back. Their rows go to separate buffers (``train.mix``).
    origin: str = "base"
    reason: str = ""  # an exploration request's: what the monitor saw (precondition, stalled, ...)


@dataclass
class MotionRequest:
    """Q_motion entry: refine ``plan`` from the request's world."""

    request: TaskRequest
    plan: list  # action strings
