"""Fluents with two faces: a symbolic atom for the task planner and a geometric
constraint for the motion planner.

The geometric face is evaluated vectorized over many sample poses at once (all the
timesteps of a window, plus interpolated points between them), returning values and
their Jacobian, so SCO never loops over timesteps in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Literal

import numpy as np

# expr(world, args) -> fn(poses (S, d)) -> (values (S, m), jacobian (S, m, d), labels (m,))
# Inequalities are satisfied when value <= 0, equalities when value == 0. ``labels``
# name the predicate instance each column belongs to (e.g. the obstacle), so a failed
# refinement can say what was violated. ``m`` must not depend on the poses: SCO reuses a
# problem's Jacobian layout across its iterations (motion/qp_layout.py).
ConstraintFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, list[tuple[str, ...]]]]


@dataclass(frozen=True)
class Predicate:
    name: str
    param_types: tuple[str, ...]
    kind: Literal["eq", "ineq"]
    expr: Callable[[Any, tuple[str, ...]], ConstraintFn]

    def atom(self, *args: str) -> str:
        return "(" + " ".join((self.name, *args)) + ")"


@dataclass
class ConstraintBlock:
    """A bound predicate evaluated at sample points of a trajectory.

    Sample ``k`` is the pose ``(1 - alphas[k]) * q[times[k]] + alphas[k] * q[times[k] + 1]``:
    interpolated samples catch collisions between coarse timesteps.
    """

    predicate: str
    args: tuple[str, ...]
    kind: Literal["eq", "ineq"]
    fn: ConstraintFn
    times: np.ndarray
    alphas: np.ndarray

    def sample_poses(self, traj: np.ndarray) -> np.ndarray:
        a = self.alphas[:, None]
        nxt = np.minimum(self.times + 1, len(traj) - 1)
        return (1.0 - a) * traj[self.times] + a * traj[nxt]

    def forgiving_start(self, start: np.ndarray) -> ConstraintBlock:
        """This block with what a fixed ``start`` pose already violates forgiven on the
        first segment (in full at t = 0, fading to nothing at t = 1).

        Why: no trajectory can mend a violation at a fixed start, so without this SCO
        fails on every state where the robot already touches an object, and those are
        the states a policy that ran into something needs supervision from (the
        planner's way out is the relabelling). Blocks the start satisfies, equalities,
        and windows that begin after t = 0 are returned unchanged."""
        if self.kind != "ineq":
            return self
        fade = np.clip(1.0 - (self.times + self.alphas), 0.0, 1.0)  # (S,)
        if not fade.any():
            return self
        v0 = np.maximum(self.fn(np.asarray(start, dtype=np.float64)[None])[0][0], 0.0)  # (m,)
        if not v0.any():
            return self
        allowance = fade[:, None] * v0[None, :]
        fn = self.fn

        def forgiven(poses):
            vals, jac, labels = fn(poses)
            return vals - allowance, jac, labels

        return replace(self, fn=forgiven)


@dataclass(frozen=True)
class Violation:
    """One violated predicate instance in a failed refinement."""

    predicate: str
    args: tuple[str, ...]
    timesteps: tuple[int, ...]
    amount: float  # largest violation (distance units)

    def __str__(self) -> str:
        return f"({' '.join((self.predicate, *self.args))}) at t={list(self.timesteps)} by {self.amount:.3g}"
