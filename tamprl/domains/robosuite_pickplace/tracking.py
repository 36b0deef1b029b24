"""The expert's controller for one refined step, read from observations."""

from __future__ import annotations

import numpy as np

from tamprl.domains.robosuite_pickplace import sim as S
from tamprl.domains.robosuite_pickplace.execute import StepProgram, normalized

# Replan when a joint is this far (rad) from where the step's reference has got to.
DEVIATION_LIMIT = 0.25


class StepTracker:
    """:class:`StepProgram` behind the protocol's tracker."""

    def __init__(self, step, control_freq: int = S.CONTROL_FREQ, decel: float = 0.0):
        self.action = step.action
        self.program = StepProgram(step.traj, 1.0 / control_freq, decel)

    @property
    def done(self) -> bool:
        return self.program.done

    def off_track(self, obs: np.ndarray) -> bool:
        return float(np.max(np.abs(np.asarray(obs[:7]) - self.program.target))) > DEVIATION_LIMIT

    def command(self, obs: np.ndarray) -> np.ndarray | None:
        cmd = self.program.command(np.asarray(obs[:7], np.float64), np.asarray(obs[7:9], np.float64))
        return None if cmd is None else normalized(cmd).astype(np.float32)
