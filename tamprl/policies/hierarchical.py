"""π_lo ∘ π_hi as one TorchRL policy: runs in ``env.rollout`` and collectors."""

from __future__ import annotations

from tensordict.nn import TensorDictSequential

from tamprl.policies.motion_policy import AttentionModule, MotionPolicy
from tamprl.policies.task_policy import TaskPolicy


class HierarchicalPolicy(TensorDictSequential):
    def __init__(self, task_policy: TaskPolicy, attention: AttentionModule, motion_policy: MotionPolicy):
        super().__init__(task_policy, attention, motion_policy)

    @property
    def task_policy(self) -> TaskPolicy:
        return self.module[0]

    @property
    def attention(self) -> AttentionModule:
        return self.module[1]

    @property
    def motion_policy(self) -> MotionPolicy:
        return self.module[2]
