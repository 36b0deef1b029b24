"""Fluents with two faces: a symbolic atom for the task planner and a geometric
constraint for the motion planner.

The geometric face is evaluated vectorized over many sample poses at once (all the
timesteps of a window, plus interpolated points between them), returning values and
their Jacobian, so SCO never loops over timesteps in Python.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Literal

import numpy as np

# expr(world, args) -> fn(poses (S, d)) -> (values (S, m), jacobian (S, m, d), labels (m,))
# Inequalities are satisfied when value <= 0, equalities when value == 0. ``labels``
# name the predicate instance each column belongs to (e.g. the obstacle), so a failed
# refinement can say what was violated.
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


@dataclass(frozen=True)
class Violation:
    """One violated predicate instance in a failed refinement."""

    predicate: str
    args: tuple[str, ...]
    timesteps: tuple[int, ...]
    amount: float  # largest violation (distance units)

    def __str__(self) -> str:
        return f"({' '.join((self.predicate, *self.args))}) at t={list(self.timesteps)} by {self.amount:.3g}"
