"""Policies as TensorDictModules: π_hi (factored task heads), π_lo (attention + one
control network per schema), their hierarchical composition, and a flat baseline."""

from tamprl.policies.flat import FlatPolicy
from tamprl.policies.hierarchical import HierarchicalPolicy
from tamprl.policies.motion_policy import MotionPolicy
from tamprl.policies.task_policy import TaskPolicy

__all__ = ["FlatPolicy", "HierarchicalPolicy", "MotionPolicy", "TaskPolicy"]
