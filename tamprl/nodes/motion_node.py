"""Motion node (paper algorithm 2): refine a task plan action by action.

On success the refined plan is executed in the env by the expert (tracking control,
DART noise, clean labels) and its transitions extend the task and motion datasets. On
failure the violated constraints become fluents and the request goes back to Q_task
from the last state with an empty gripper, with the refined prefix (plan-refine-expand
across nodes). With motion feedback on, once the training node has published
``feedback_after`` weight versions, each refinement starts from a rollout of the
current π_lo and stays near it (paper 3.3).
"""

from __future__ import annotations

import warnings

import numpy as np

from tamprl.data import buffers as B
from tamprl.data.arrival import ArrivalHold
from tamprl.nodes.messages import TaskRequest
from tamprl.policies.cpu import small_net_cpu_mode
from tamprl.tamp.solver import TAMPStats

MAX_REPLANS = 8  # a request that failed this often is dropped (the sampler moves on)


class MotionNode:
    def __init__(self, recipe, q_task, q_motion, task_buffer, motion_buffer, seed: int, weights=None,
                 feedback: bool = False, feedback_after: int = 1, run_log=None, name: str = "motion-0",
                 explore_buffers=None):
        """``explore_buffers``: (task, motion) buffers for requests from the exploration
        node (default: the same as the base ones)."""
        from tamprl.tamp.expert import ExpertPolicy
        from tamprl.tamp.run import make_solver

        small_net_cpu_mode()
        self.recipe = recipe
        self.domain = recipe.make_domain()
        self.solver = make_solver(self.domain)
        self.q_task, self.q_motion = q_task, q_motion
        self.task_buffer, self.motion_buffer = task_buffer, motion_buffer
        self.explore_buffers = explore_buffers or (task_buffer, motion_buffer)
        self.rng = np.random.default_rng(seed)
        self.env = self.domain.make_env(seed=seed)
        self.expert = ExpertPolicy(self.solver, action_noise=recipe.collect.action_noise, seed=seed,
                                   run_log=None, node=name, noise_steps=recipe.collect.action_noise_steps,
                                   noise_schemas=tuple(recipe.collect.action_noise_schemas))
        self.hold = ArrivalHold.for_domain(self.domain, recipe.collect.arrival_rows)
        self.weights, self.feedback, self.feedback_after = weights, feedback, feedback_after
        self.run_log = run_log
        self.name = name
        self._policy = None
        self._warm = None
        self._version = 0
        self.stats = {"refined_plans": 0, "failed": 0, "transitions": 0, "idle": 0, "refine_s": 0.0,
                      "sco_iterations": 0, "actions": 0, "warm_actions": 0, "explore_transitions": 0}

    # -- motion feedback --
    def _warm_start(self):
        """The π_lo rollout warm start for the latest published weights, or None."""
        if not self.feedback or self.weights is None:
            return None
        version = self.weights.latest_version()
        if version < self.feedback_after:
            return None
        if version != self._version:
            from tamprl.policies.kinds import build_policy

            _, state = self.weights.get()
            if self._policy is None:
                self._policy = build_policy(self.recipe, self.domain)
            self._policy.load_state_dict(state)
            self._policy.eval()
            self._warm = self.domain.policy_warm_start(self._policy)
            self._version = version
        return self._warm

    def step(self) -> dict:
        msg = self.q_motion.pop()
        if msg is None:
            self.stats["idle"] += 1
            return {"idle": 1}
        req: TaskRequest = msg.request
        stats = TAMPStats()
        prefix: list = []  # (step, world before, extra before) of this plan's refined steps

        def log(step) -> None:
            self.stats["actions"] += 1
            self.stats["warm_actions"] += int(step.warm)
            if self.run_log is not None:
                self.run_log.log_trajectory(self.name, req.problem.seed, self.stats["refined_plans"], step.action,
                                            step.traj, step.iterations, step.time_s, step.warm)

        out = self.solver.refine_actions(req.world, req.extra, msg.plan, self.rng, stats, prefix,
                                         warm_start=self._warm_start(), on_step=log)
        self._account(stats)
        done = list(req.prefix) + [p[0] for p in prefix]
        if not out.ok:
            self.stats["failed"] += 1
            if out.new_fluents and req.replans < MAX_REPLANS:
                self.q_task.push(-(req.replans + 1), TaskRequest(req.problem, out.world, out.extra | out.new_fluents,
                                                                 done, req.replans + 1, req.origin))
            return {"failed": 1}
        self.stats["refined_plans"] += 1
        return {"refined": 1, "transitions": self._execute(req.problem, done, req.origin), "origin": req.origin}

    def _account(self, stats: TAMPStats) -> None:
        self.stats["refine_s"] += stats.refine_s
        self.stats["sco_iterations"] += stats.sco_iterations

    def _execute(self, problem, steps, origin: str = "base") -> int:
        """Run the refined plan in the env with the expert; push the labelled rows."""
        self.expert.follow(steps)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # backends warn on inexact QP solves; SCO checks every step itself
            roll = self.domain.expert_episode(self.env, self.expert, problem)
        task_td, motion_td = B.supervision(roll, self.domain.observation_keys, self.hold)
        if len(task_td):
            task_buf, motion_buf = self.explore_buffers if origin == "explore" else (self.task_buffer, self.motion_buffer)
            task_buf.extend(task_td)
            motion_buf.extend(motion_td)
        self.stats["explore_transitions" if origin == "explore" else "transitions"] += len(task_td)
        return len(task_td)
