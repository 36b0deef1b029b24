"""The NumPy mirrors of π_hi and π_lo (task_numpy, motion_numpy) behind the protocol's
dictionaries of inputs: what evaluation and the exploration node step with, one
state at a time, where torch dispatch would cost more than the arithmetic."""

from __future__ import annotations

import numpy as np

from tamprl.data import keys
from tamprl.domains.pickplace2d.motion_numpy import NumpyMotionStep
from tamprl.domains.pickplace2d.task_numpy import NumpyTaskStep


class NumpySteps:
    """π_hi's logits and choice, and π_lo's controls for a started action."""

    def __init__(self, policy, n_objects: int):
        self.task = NumpyTaskStep(policy.task_policy, n_objects)
        self.motion = NumpyMotionStep(policy, n_objects)

    def logits(self, inputs: dict) -> np.ndarray:
        return self.task.logits(inputs[keys.OBSERVATION], inputs[keys.GOAL])

    def choose(self, inputs: dict, logits: np.ndarray) -> tuple[int, list[int]]:
        return self.task.choose(inputs[keys.OBSERVATION], inputs[keys.GOAL], logits)

    def start(self, task: int, params, inputs: dict) -> None:
        self.motion.start(task, params, inputs[keys.GOAL])

    def controls(self, inputs: dict) -> np.ndarray:
        return self.motion.controls(inputs[keys.OBSERVATION], inputs[keys.LIDAR])
