"""Resampling a path to a given number of timesteps, by arc length."""

from __future__ import annotations

import numpy as np


def resample(path: np.ndarray, n: int, weights: np.ndarray | None = None) -> np.ndarray:
    """(K, d) -> (n, d) points evenly spaced along the path, whose length is measured
    with per-dimension ``weights`` (|dx| weighted, summed); a path that does not move
    repeats its first point. A rollout has one point per control step and lingers where
    it slows down; SCO wants its horizon's worth of points spread along the motion."""
    path = np.asarray(path, dtype=np.float64)
    w = np.ones(path.shape[1]) if weights is None else np.asarray(weights, dtype=np.float64)
    if len(path) < 2:
        return np.repeat(path[:1], n, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(path, axis=0)) @ w)])
    if s[-1] < 1e-9:
        return np.repeat(path[:1], n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, path[:, j]) for j in range(path.shape[1])], axis=1)
