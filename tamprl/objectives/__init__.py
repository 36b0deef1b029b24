"""Imitation losses as TorchRL LossModules."""

from tamprl.objectives.motion_imitation import MotionImitationLoss
from tamprl.objectives.task_imitation import TaskImitationLoss

__all__ = ["MotionImitationLoss", "TaskImitationLoss"]
