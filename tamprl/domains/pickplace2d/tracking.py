"""The expert's controller for one refined step, read from observations."""

from __future__ import annotations

import numpy as np

from tamprl.domains.pickplace2d.env import ACTION_SCALE, decode_world
from tamprl.domains.pickplace2d.execute import ActionProgram

# Replan when the robot is this far from the reference pose it should have reached.
DEVIATION_LIMIT = 0.5


class StepTracker:
    """:class:`ActionProgram` behind the protocol's tracker: normalized actions from
    observation vectors, and whether the robot has left the step's reference."""

    def __init__(self, step, observation: np.ndarray, goal: np.ndarray, n_objects: int):
        self.n_objects = n_objects
        self.action = step.action
        # the targets of this problem's layout, read off the goal vector
        self.program = ActionProgram(step.action, step.traj, decode_world(observation, n_objects, goal).targets)

    @property
    def done(self) -> bool:
        return self.program.done

    @staticmethod
    def _pose(obs: np.ndarray) -> np.ndarray:
        return np.array([obs[0], obs[1], np.arctan2(obs[3], obs[2])])

    def off_track(self, obs: np.ndarray) -> bool:
        target = self.program.target
        return target is not None and np.hypot(*(target[:2] - self._pose(obs)[:2])) > DEVIATION_LIMIT

    def command(self, obs: np.ndarray) -> np.ndarray | None:
        n = self.n_objects
        cmd = self.program.command(self._pose(obs), obs[5 : 5 + 2 * n].reshape(n, 2))
        return None if cmd is None else np.clip(cmd / ACTION_SCALE, -1.0, 1.0)
