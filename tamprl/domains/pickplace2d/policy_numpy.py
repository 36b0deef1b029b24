"""π_lo ∘ π_hi in NumPy as a TorchRL policy: evaluation's rollouts, one state a step.

Evaluation steps one environment, so the hierarchical policy sees one state at a time
and torch dispatch outweighs the arithmetic: profiled over four 5-object episodes, the
torch policy took 42% of the rollout beside 19% in ``mj_step``. This module runs
:class:`~task_numpy.NumpyTaskStep` and :class:`~motion_numpy.NumpyMotionStep` behind the
same keys, so ``env.rollout`` and the failure analysis read it as they read the torch
policy (``tools/bench_eval.py`` gives the gain, ``tests/test_learning.py`` the agreement).
A batch goes to the torch policy it was built from.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase

from tamprl.data import keys
from tamprl.domains.pickplace2d.motion_numpy import NumpyMotionStep
from tamprl.domains.pickplace2d.task_numpy import NumpyTaskStep


class NumpyHierarchicalPolicy(TensorDictModuleBase):
    """A snapshot of a :class:`HierarchicalPolicy`'s weights (build one per evaluation:
    it does not follow later weight updates)."""

    def __init__(self, policy, n_objects: int):
        super().__init__()
        self.policy = policy
        self.in_keys = [keys.OBSERVATION, keys.LIDAR, keys.GOAL]
        self.out_keys = [keys.TASK, keys.TASK_PARAMS, keys.TASK_LOGITS, keys.ATTENTION, keys.ACTION]
        self.task = NumpyTaskStep(policy.task_policy, n_objects)
        self.motion = NumpyMotionStep(policy, n_objects)
        self._started = None  # (task, params, goal bytes) the motion step was started for

    def act(self, inputs: dict):
        """(action float32, task, params, logits) for one state (``inputs``: the env's
        entries as arrays): what ``forward`` writes, for loops that step the env in
        NumPy (``evaluate``'s, with the domain's ``advance``)."""
        obs, lidar, goal = inputs[keys.OBSERVATION], inputs[keys.LIDAR], inputs[keys.GOAL]
        logits = self.task.logits(obs, goal)
        task, params = self.task.choose(obs, goal, logits)
        started = (task, tuple(params), goal.tobytes())
        if started != self._started:  # the goal and the target stay fixed while the action does
            self.motion.start(task, params, goal)
            self._started = started
        return self.motion.controls(obs, lidar).astype(np.float32), task, params, logits

    @torch.no_grad()
    def forward(self, td):
        if td.batch_dims:
            return self.policy(td)
        action, task, params, logits = self.act({k: td.get(k).numpy() for k in self.in_keys})
        td.set(keys.TASK, torch.tensor(task))
        td.set(keys.TASK_PARAMS, torch.tensor(params))
        td.set(keys.TASK_LOGITS, torch.from_numpy(logits))
        td.set(keys.ATTENTION, torch.from_numpy(self.motion.last_attention.copy()))
        td.set(keys.ACTION, torch.from_numpy(action))
        return td
