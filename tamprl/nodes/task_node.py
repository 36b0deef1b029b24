"""Task node (paper algorithm 1): plan abstractly, hand the plan to the motion nodes."""

from __future__ import annotations

import time

import numpy as np

from tamprl.nodes.messages import MotionRequest, TaskRequest
from tamprl.seeds import training_problem_seed
from tamprl.task.grounded import Unsolvable


class TaskNode:
    """Pops a request from Q_task, or samples a fresh problem when the queue is empty
    or, with probability ``sample_prob``, anyway (so failures cannot starve the
    problem distribution); plans with FF; pushes the plan to Q_motion."""

    def __init__(self, domain, q_task, q_motion, seed: int, sample_prob: float = 0.1,
                 run_log=None, name: str = "task-0", max_pending: int | None = None):
        """``domain``: a :class:`~tamprl.domains.Domain` (its problem distribution and
        symbolic task); ``max_pending``: plan only while Q_motion holds fewer requests
        (keeps it fed, not flooded)."""
        from tamprl.task.planners import get_planner

        self.domain = domain
        self.planner = get_planner("ff", **domain.planner_options.get("ff", {}))
        self.q_task, self.q_motion = q_task, q_motion
        self.rng = np.random.default_rng(seed)
        self.sample_prob = sample_prob
        self.run_log = run_log
        self.name = name
        self.max_pending = max_pending
        self.stats = {"plans": 0, "sampled": 0, "from_queue": 0, "unsolvable": 0, "dropped": 0}

    def _sample(self) -> TaskRequest:
        problem = self.domain.sample_problem(training_problem_seed(self.rng))
        self.stats["sampled"] += 1
        return TaskRequest(problem, self.domain.initial_world(problem))

    def step(self) -> dict:
        if self.max_pending is not None and self.q_motion.size() >= self.max_pending:
            return {"waiting": 1}
        req = None
        if self.q_task.size() and self.rng.random() >= self.sample_prob:
            req = self.q_task.pop()
            if req is not None:
                self.stats["from_queue"] += 1
        req = req or self._sample()
        t0 = time.perf_counter()
        plan = self.planner.plan(self.domain.ground_task(req.world, req.extra, req.problem.goal_facts()))
        dt = time.perf_counter() - t0
        if isinstance(plan, Unsolvable):
            self.stats["unsolvable"] += 1
            return {"unsolvable": 1}
        self.stats["plans"] += 1
        if self.run_log is not None:
            self.run_log.log_plan(self.name, req.problem.seed, plan.actions, True, dt)
        # replans first: they carry what the motion nodes learned
        if not self.q_motion.push(-req.replans, MotionRequest(req, list(plan.actions))):
            self.stats["dropped"] += 1
        return {"planned": 1}
