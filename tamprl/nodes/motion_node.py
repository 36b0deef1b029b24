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

import time
import warnings

import numpy as np
import torch

from tamprl.data import buffers as B
from tamprl.nodes.messages import TaskRequest
from tamprl.policies.cpu import small_net_cpu_mode
from tamprl.tamp.expert_episode import expert_episode
from tamprl.tamp.solver import TAMPStats

MAX_REPLANS = 8  # a request that failed this often is dropped (the sampler moves on)


class MotionNode:
    def __init__(self, recipe, q_task, q_motion, task_buffer, motion_buffer, seed: int, weights=None,
                 feedback: bool = False, feedback_after: int = 1, run_log=None, name: str = "motion-0",
                 explore_buffers=None):
        """``explore_buffers``: (task, motion) buffers for requests from the exploration
        node (default: the same as the base ones)."""
        from tamprl.domains.pickplace2d.env import PickPlace2DEnv
        from tamprl.tamp.expert import ExpertPolicy
        from tamprl.tamp.run import make_solver

        small_net_cpu_mode()
        self.recipe = recipe
        self.solver = make_solver(recipe.domain, **recipe.domain_options())
        self.domain = self.solver.domain
        self.q_task, self.q_motion = q_task, q_motion
        self.task_buffer, self.motion_buffer = task_buffer, motion_buffer
        self.explore_buffers = explore_buffers or (task_buffer, motion_buffer)
        self.rng = np.random.default_rng(seed)
        self.env = PickPlace2DEnv(recipe.objects, seed=seed)
        self.expert = ExpertPolicy(self.solver, recipe.objects, action_noise=recipe.collect.action_noise, seed=seed,
                                   run_log=None, node=name)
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
            from tamprl.tamp.feedback import PolicyWarmStart
            from tamprl.train import build_policy

            _, state = self.weights.get()
            if self._policy is None:
                self._policy = build_policy(self.recipe)
            self._policy.load_state_dict(state)
            self._policy.eval()
            self._warm = PolicyWarmStart(self._policy, self.recipe.objects)
            self._version = version
        return self._warm

    def step(self) -> dict:
        msg = self.q_motion.pop()
        if msg is None:
            self.stats["idle"] += 1
            return {"idle": 1}
        req: TaskRequest = msg.request
        world, extra = req.world, req.extra
        done = list(req.prefix)
        stack = []  # (world, extra) before each newly refined step, to back up on failure
        warm = self._warm_start()
        stats = TAMPStats()
        for action in msg.plan:
            path = warm(world, action) if warm is not None else None
            step, violations = self.solver.refine(world, action, self.rng, stats, reference=path, init=path)
            if step is None:
                self.stats["failed"] += 1
                new = self.domain.failure_fluents(action, violations)
                while stack and not self.domain.is_stable(world):
                    world, extra = stack.pop()
                    done.pop()
                if new and req.replans < MAX_REPLANS:
                    self.q_task.push(-(req.replans + 1), TaskRequest(req.problem, world, extra | new, done,
                                                                     req.replans + 1, req.origin))
                self._account(stats)
                return {"failed": 1}
            stack.append((world, extra))
            done.append(step)
            self.stats["actions"] += 1
            self.stats["warm_actions"] += int(step.warm)
            if self.run_log is not None:
                self.run_log.log_trajectory(self.name, req.problem.seed, self.stats["refined_plans"], action,
                                            step.traj, step.iterations, step.time_s, step.warm)
            extra = self.domain.cleared_fluents(action, extra)
            world = self.domain.apply(world, action, step.traj)
        self._account(stats)
        self.stats["refined_plans"] += 1
        return {"refined": 1, "transitions": self._execute(req.problem, done, req.origin), "origin": req.origin}

    def _account(self, stats: TAMPStats) -> None:
        self.stats["refine_s"] += stats.refine_s
        self.stats["sco_iterations"] += stats.sco_iterations

    def _execute(self, problem, steps, origin: str = "base") -> int:
        """Run the refined plan in the env with the expert; push the labelled rows."""
        self.expert.follow(steps)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            roll = expert_episode(self.env, self.expert, problem)  # env.rollout's rows, 1.xx times faster
        task_td, motion_td = B.supervision(roll)
        if len(task_td):
            task_buf, motion_buf = self.explore_buffers if origin == "explore" else (self.task_buffer, self.motion_buffer)
            task_buf.extend(task_td)
            motion_buf.extend(motion_td)
        self.stats["explore_transitions" if origin == "explore" else "transitions"] += len(task_td)
        return len(task_td)
