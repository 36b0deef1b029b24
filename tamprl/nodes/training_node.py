"""Training node: trains π_hi and π_lo continuously from the datasets and publishes
versioned weights (the evaluated moving average) for the motion nodes."""

from __future__ import annotations


class TrainingNode:
    def __init__(self, trainer, weights, steps_per_call: int = 50, publish_every: int = 200,
                 max_steps_per_plan: float = 0.0):
        """``trainer``: a :class:`tamprl.train.Trainer` whose buffers the motion nodes fill.
        ``max_steps_per_plan`` > 0 caps training at that many gradient steps per plan
        the motion nodes have delivered (``plans_seen``, set by the runtime): where
        training and planning share cores, unthrottled training starves the planners."""
        self.trainer = trainer
        self.weights = weights
        self.steps_per_call = steps_per_call
        self.publish_every = publish_every
        self.steps = 0
        self._since_publish = 0
        self.last_losses: dict = {}
        self.max_steps_per_plan = max_steps_per_plan
        self.plans_seen = 0

    def step(self) -> dict:
        t = self.trainer
        if self.steps_per_call <= 0 or not t.has_a_batch:
            return {"waiting": 1}
        if self.max_steps_per_plan > 0 and self.steps >= self.max_steps_per_plan * self.plans_seen:
            return {"waiting": 1}
        self.last_losses = t.fit(self.steps_per_call)
        self.steps += self.steps_per_call
        self._since_publish += self.steps_per_call
        out = {"trained": self.steps_per_call, **self.last_losses}
        if self._since_publish >= self.publish_every:
            self._since_publish = 0
            out["published"] = self.weights.publish(t.eval_policy.state_dict())
        return out
