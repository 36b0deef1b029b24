"""Action schemas: parameters, pre/mid/post conditions and a horizon (paper section 2)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tamprl.core.predicate import ConstraintBlock, Predicate
from tamprl.core.types import Param


# Interpolation points checked inside each segment of a "mid" window: with steps of at
# most MAX_STEP per axis, no obstacle fits between two checked samples.
BETWEEN = (1.0 / 3.0, 2.0 / 3.0)


@dataclass(frozen=True)
class Condition:
    """A predicate applied to schema arguments over part of the horizon.

    ``when`` is "pre" (first step), "post" (last step), "mid" (every step and
    interpolated points between steps), or a (start, stop) pair of step offsets where negative
    values count from the end, e.g. (-4, -3) for the single step T-4.
    ``args`` are schema parameter names or constants.
    """

    predicate: Predicate
    args: tuple[str, ...]
    when: str | tuple[int, int] = "mid"

    def window(self, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """Sample times and interpolation weights for this condition's window."""
        if self.when == "pre":
            return np.array([0]), np.array([0.0])
        if self.when == "post":
            return np.array([horizon - 1]), np.array([0.0])
        if self.when == "mid":
            start, stop, between = 0, horizon, True
        else:
            start, stop = (s % horizon if s < 0 else s for s in self.when)
            stop = stop if stop > start else horizon
            between = stop - start > 1
        steps = np.arange(start, stop)
        if not between:
            return steps, np.zeros(len(steps))
        segs = steps[:-1]
        times = np.concatenate([steps] + [segs] * len(BETWEEN))
        alphas = np.concatenate([np.zeros(len(steps))] + [np.full(len(segs), a) for a in BETWEEN])
        return times, alphas


@dataclass(frozen=True)
class ActionSchema:
    name: str
    params: tuple[Param, ...]
    horizon: int
    pre: tuple[Condition, ...] = ()
    mid: tuple[Condition, ...] = ()
    post: tuple[Condition, ...] = ()
    # Symbolic side (what the task planner sees) is emitted by the domain as PDDL.
    doc: str = field(default="", compare=False)

    def bind(self, args: tuple[str, ...]) -> dict[str, str]:
        if len(args) != len(self.params):
            raise ValueError(f"{self.name} takes {len(self.params)} arguments, got {args}")
        return {p.name: a for p, a in zip(self.params, args)}

    def constraint_blocks(self, world, args: tuple[str, ...]) -> list[ConstraintBlock]:
        """Ground every condition against ``world`` (the start state of this action)."""
        binding = self.bind(args)
        blocks = []
        for cond in (*self.pre, *self.mid, *self.post):
            bound = tuple(binding.get(a, a) for a in cond.args)
            times, alphas = cond.window(self.horizon)
            fn = cond.predicate.expr(world, bound)
            if fn is None:  # nothing to constrain (e.g. no other objects)
                continue
            blocks.append(ConstraintBlock(cond.predicate.name, bound, cond.predicate.kind, fn, times, alphas))
        return blocks
