"""π_lo for one state in NumPy: the hot path of motion feedback's warm-start rollouts.

A warm start rolls π_lo out step by step, one state at a time, before every refined
action. In torch each step is some 60 tiny tensor ops (the attention features, the
obstacle slots, three Linear layers) whose dispatch costs more than the arithmetic:
profiled over 60 actions of 5-object problems, the attention features took 26% of the
rollout and π_lo's MLP 12%, beside 38% in ``mj_step``. Torch is the wrong tool for one
row of five numbers, so this file mirrors :func:`features.attention` and
:class:`MotionPolicy` for a single state in NumPy (``tools/bench_feedback.py`` gives the
gain). ``tests/test_feedback.py`` checks it against the torch modules it mirrors.
"""

from __future__ import annotations

import numpy as np
from torch import nn

from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.env import obs_dim

_TOUCH = geo.GRIPPER_RADIUS + geo.OBJ_RADIUS


def target_position(goal: np.ndarray, targ_i: int, n_objects: int) -> np.ndarray:
    """(2,): :func:`features.target_position` for one goal vector."""
    g = goal.reshape(n_objects, geo.N_TARGETS + 2)
    mask = g[:, targ_i]
    if mask.sum() > 0.5:
        return (mask[:, None] * g[:, geo.N_TARGETS:]).sum(0)
    return geo.TARGETS[targ_i].astype(np.float32)


class NumpyMotionStep:
    """``controls(observation, lidar)`` -> π_lo's action (4,) for the action fixed by
    :meth:`start`, from a snapshot of the policy's weights taken at construction (a
    warm start is built per published weight version, the exploration node builds one
    per episode)."""

    def __init__(self, policy, n_objects: int):
        motion = policy.motion_policy
        self.n_objects = n_objects
        self.relative = motion.relative
        self.entries = motion.observation_entries.numpy() if self.relative else None
        if motion.scale.n:
            self.obs_scale = motion.scale.scale0.numpy().copy()
            self.lidar_scale = motion.scale.scale1.numpy().copy()
        else:
            self.obs_scale = self.lidar_scale = np.float32(0.1)  # InputScale without scales
        self.nets = [[(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                      for m in net if isinstance(m, nn.Linear)] for net in motion.nets]
        own_inputs = len(self.entries) if self.relative else obs_dim(n_objects) + geo.LIDAR_BEAMS
        width = self.nets[0][0][0].shape[0] - own_inputs
        self.obstacles, rest = divmod(width - features.ATTENTION_DIM, 3)
        if rest or self.obstacles < 0:
            raise ValueError(f"π_lo's input width {width + own_inputs} fits no attention of "
                             f"{features.ATTENTION_DIM} + 3 k features with {n_objects} objects")

    def start(self, task: int, params, goal: np.ndarray) -> None:
        """Fix the abstract action (schema index, (obj, targ) slots) and the goal."""
        n = self.n_objects
        self.task = int(np.clip(task, 0, len(self.nets) - 1))
        self.grasp = task == features.SCHEMA_INDEX["moveto-and-grasp"]
        self.obj_i = int(np.clip(params[0], 0, n - 1))
        targ_i = int(np.clip(params[1], 0, geo.N_TARGETS - 1))
        self.targ = target_position(np.asarray(goal, dtype=np.float32), targ_i, n)

    def attention(self, obs: np.ndarray) -> np.ndarray:
        """:func:`features.attention` with ``obstacles`` slots, for one observation."""
        n = self.n_objects
        robot, c, s = obs[:2], obs[2], obs[3]
        objs = obs[5:5 + 2 * n].reshape(n, 2)
        disp = objs[self.obj_i] - robot if self.grasp else self.targ - objs[self.obj_i]
        dx, dy = c * disp[0] + s * disp[1], -s * disp[0] + c * disp[1]
        dist = np.sqrt(dx * dx + dy * dy + np.float32(1e-8))
        out = [np.array([dx, dy, dist, dx / dist, dy / dist], dtype=np.float32)]
        k = self.obstacles
        if k:
            rel = objs - (robot + np.float32(geo.GRASP_OFFSET) * np.array([c, s], dtype=np.float32))
            ox, oy = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
            od = np.sqrt(ox * ox + oy * oy + np.float32(1e-8))
            p = np.exp(-np.maximum(od - np.float32(_TOUCH), 0) / np.float32(features.OBSTACLE_DECAY))
            p[self.obj_i] = 0.0
            feats = np.stack([p * ox / od, p * oy / od, p], -1)
            if n < k:  # absent obstacles are far away
                feats = np.vstack([feats, np.zeros((k - n, 3), dtype=np.float32)])
            order = np.argsort(-feats[:, 2], kind="stable")[:k]  # nearest first
            out.append(feats[order].ravel())
        return np.concatenate(out).astype(np.float32, copy=False)

    def controls(self, obs: np.ndarray, lidar: np.ndarray) -> np.ndarray:
        """tanh of the chosen schema's net on (scaled own inputs, attention), float64."""
        own = obs[self.entries] if self.relative else np.concatenate(
            [obs * self.obs_scale, lidar.astype(np.float32) * self.lidar_scale])
        self.last_attention = self.attention(obs)  # what the torch policy writes under keys.ATTENTION
        x = np.concatenate([own, self.last_attention]).astype(np.float32, copy=False)
        layers = self.nets[self.task]
        for w, b in layers[:-1]:
            x = np.maximum(x @ w + b, 0)
        w, b = layers[-1]
        return np.tanh((x @ w + b).astype(np.float64))
