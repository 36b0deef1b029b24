"""π_hi for one state in NumPy: the exploration node's choice at every control step.

The exploration node asks π_hi for an abstract action at every step of a monitored
rollout, one state at a time. Through torch that is the goal features, the input
scales, three Linear layers and the factored heads, some 40 tiny ops whose dispatch
outweighs the arithmetic: profiled over 5-object episodes with π_lo already in NumPy
(:mod:`motion_numpy`), π_hi's logits and choice took 23% of a step beside 27% in
``mj_step``. So this file mirrors :class:`TaskPolicy` (with
:class:`features.TaskFeatures`, :func:`features.target_prior` and
:func:`features.held_target_rule`) for one state; ``tools/bench_exploration.py``
gives the gain and ``tests/test_exploration.py`` holds it to the torch module.
"""

from __future__ import annotations

import numpy as np
from torch import nn

from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.env import goal_dim, obs_dim


class NumpyTaskStep:
    """``logits(observation, goal)`` and ``choose(observation, goal, logits)`` of π_hi,
    from a snapshot of its weights taken at construction (the exploration node builds
    one per episode, as it does its :class:`~motion_numpy.NumpyMotionStep`)."""

    def __init__(self, task_policy, n_objects: int):
        self.n_objects = n_objects
        self.n_types = task_policy.n_types
        self.slot_sizes = task_policy.slot_sizes
        self.slot_used = task_policy.slot_used.numpy().copy()
        scale = task_policy.scale
        if scale.n:
            self.obs_scale, self.goal_scale = scale.scale0.numpy().copy(), scale.scale1.numpy().copy()
        else:
            self.obs_scale = self.goal_scale = np.float32(0.1)  # InputScale without scales
        # the recipe's policy.target_prior sets both the bias and the act-time rule
        self.target_prior = task_policy.logit_prior is not None
        self.slot_rule = task_policy.slot_rule is not None
        # policy.held_proximity and policy.goal_proximity: more goal features (features.TaskFeatures)
        extra = task_policy.goal_features
        self.proximity, self.goal_proximity = extra.held_proximity, extra.goal_proximity
        self.relative = extra.relative  # policy.task_inputs: relative (features.relative_progress)
        if task_policy.trunk[0].in_features != obs_dim(n_objects) + goal_dim(n_objects) + extra.dim:
            raise ValueError(f"π_hi's first layer takes {task_policy.trunk[0].in_features} inputs, not the "
                             f"{obs_dim(n_objects) + goal_dim(n_objects) + extra.dim} of {n_objects} objects' features")
        self.layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                       for m in task_policy.trunk if isinstance(m, nn.Linear)]

    def _held_target(self, obs: np.ndarray, g: np.ndarray) -> np.ndarray:
        """:func:`features.held_target`: the held object's goal target, one-hot."""
        n = self.n_objects
        held = obs[5 + 2 * n: 5 + 3 * n]
        return held @ g[:, : geo.N_TARGETS]

    def _relative(self, obs: np.ndarray, disp: np.ndarray, dist: np.ndarray, has_goal: np.ndarray) -> np.ndarray:
        """:func:`features.relative_progress` from :meth:`logits`'s displacements."""
        n, length = self.n_objects, np.float32(features.RELATIVE_LENGTH)
        to_target = np.concatenate([disp / dist, dist / (dist + length)], -1) * has_goal
        rel = obs[5: 5 + 2 * n].reshape(n, 2) - obs[:2]
        c, s = obs[2], obs[3]
        dx, dy = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
        d = np.sqrt(dx * dx + dy * dy + np.float32(1e-8))
        to_object = np.stack([dx / d, dy / d, d / (d + length)], -1)
        return np.concatenate([to_target, to_object], -1).ravel()

    def logits(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """:meth:`TaskPolicy.logits` for one state: (n_types (1 + sum(slot_sizes)),)."""
        n = self.n_objects
        g = goal.reshape(n, geo.N_TARGETS + 2)
        objs = obs[5: 5 + 2 * n].reshape(n, 2)
        has_goal = g[:, : geo.N_TARGETS].sum(-1, keepdims=True)
        disp = (g[:, geo.N_TARGETS:] - objs) * has_goal
        dist = np.sqrt((disp * disp).sum(-1, keepdims=True) + np.float32(1e-8))
        held_targ = self._held_target(obs, g)
        progress = self._relative(obs, disp, dist, has_goal) if self.relative else np.concatenate([disp, dist], -1).ravel()
        parts = [obs * self.obs_scale, goal * self.goal_scale, progress, held_targ]
        ratio = np.minimum(dist[:, 0] / np.float32(features.PROXIMITY_TOL), np.float32(features.PROXIMITY_CAP))
        if self.proximity:  # features.held_proximity, from the same distances
            w = obs[5 + 2 * n: 5 + 3 * n] * (has_goal[:, 0] > 0.5)
            parts.append(np.array([w @ ratio + features.PROXIMITY_CAP * (1.0 - w.sum())], dtype=np.float32))
        if self.goal_proximity:  # features.goal_proximity
            parts.append((ratio * has_goal[:, 0]).astype(np.float32))
        x = np.concatenate(parts).astype(np.float32, copy=False)
        for w, b in self.layers[:-1]:
            x = np.maximum(x @ w + b, 0)
        w, b = self.layers[-1]
        out = x @ w + b
        if self.target_prior:  # features.target_prior: the held object's goal target, in every type that has one
            per_type = out[self.n_types:].reshape(self.n_types, -1)
            per_type[:, n:] += np.float32(features.TARGET_PRIOR) * self.slot_used[:, 1:2] * held_targ
        return out

    def heads(self, logits: np.ndarray, task: int) -> list[np.ndarray]:
        """:meth:`TaskPolicy.heads` for one state and a given type."""
        per_type = logits[self.n_types:].reshape(self.n_types, -1)[task]
        return [logits[: self.n_types], *np.split(per_type, np.cumsum(self.slot_sizes)[:-1])]

    def choose(self, obs: np.ndarray, goal: np.ndarray, logits: np.ndarray) -> tuple[int, list[int]]:
        """:meth:`TaskPolicy.choose`: the most likely type, its slots (-1 where unused)."""
        task = int(np.argmax(logits[: self.n_types]))
        params = [int(np.argmax(h)) for h in self.heads(logits, task)[1:]]
        if self.slot_rule and self.slot_used[task, 1]:  # features.held_target_rule
            held_targ = self._held_target(obs, goal.reshape(self.n_objects, geo.N_TARGETS + 2))
            if held_targ.sum() > 0.5:
                params[1] = int(np.argmax(held_targ))
        return task, [p if used else -1 for p, used in zip(params, self.slot_used[task])]
