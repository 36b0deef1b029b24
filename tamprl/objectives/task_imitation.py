"""Cross-entropy over each factored head of π_hi, with negative examples.

Rows flagged ``negative`` carry an abstract action the execution monitor rejected
(task feedback, appendix A): their likelihood is pushed down with
-log(1 - p(action)) instead of up.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives.common import LossModule

from tamprl.data import keys
from tamprl.policies.task_policy import TaskPolicy


class TaskImitationLoss(LossModule):
    @dataclass
    class _AcceptedKeys:
        task: NestedKey = keys.TASK
        task_params: NestedKey = keys.TASK_PARAMS
        negative: NestedKey = "negative"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_task", "accuracy_task"]

    def __init__(self, task_policy: TaskPolicy, negative_weight: float = 1.0):
        super().__init__()
        self.task_policy = task_policy
        self.negative_weight = negative_weight

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        task = tensordict.get(self.tensor_keys.task).long()
        # the slot heads of the labelled type (teacher forcing)
        heads = self.task_policy.heads(self.task_policy.logits(tensordict), task)
        params = tensordict.get(self.tensor_keys.task_params).long()
        neg = tensordict.get(self.tensor_keys.negative, None)
        neg = torch.zeros_like(task, dtype=torch.bool) if neg is None else neg.reshape(task.shape).bool()
        # log p(action) = log p(type) + sum over used slots of log p(slot value)
        logp = torch.log_softmax(heads[0], -1).gather(-1, task[..., None]).squeeze(-1)
        correct = heads[0].argmax(-1) == task
        for s, head in enumerate(heads[1:]):
            target = params[..., s]
            used = target >= 0
            lp = torch.log_softmax(head, -1).gather(-1, target.clamp(min=0)[..., None]).squeeze(-1)
            logp = logp + torch.where(used, lp, torch.zeros_like(lp))
            correct &= ~used | (head.argmax(-1) == target)
        pos_loss = -logp
        # -log(1 - p) computed stably from log p
        neg_loss = -torch.log1p(-logp.exp().clamp(max=1 - 1e-6))
        loss = torch.where(neg, self.negative_weight * neg_loss, pos_loss).mean()
        pos = ~neg
        acc = correct[pos].float().mean() if pos.any() else torch.tensor(float("nan"))
        return TensorDict({"loss_task": loss, "accuracy_task": acc.detach()}, batch_size=[])
