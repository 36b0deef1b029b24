"""Plan-refine-expand (modular TAMP, Lozano-Perez & Kaelbling 2014 / paper section 2).

FF proposes an action sequence; SCO refines it action by action (with a few
randomized re-initializations). When an action cannot be refined, the violated
constraints become fluents (an object obstructing the path) added to Phi, and the task
planner replans from the refined prefix, cut back to the last state with an empty
gripper. Everything is seeded, so the same problem and seed give the same plan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tamprl.core.predicate import Violation
from tamprl.motion.config import SCOConfig
from tamprl.motion.sco import SCOSolver
from tamprl.task.fast_downward import FastDownwardPlanner
from tamprl.task.grounded import Unsolvable


@dataclass
class RefinedAction:
    action: str
    traj: np.ndarray  # (T, d) planned poses
    iterations: int
    time_s: float  # SCO time (without producing a warm start)
    attempts: int
    warm: bool = False  # started from a policy rollout (motion feedback)


@dataclass
class TAMPStats:
    task_replans: int = 0  # replans after the first task plan
    task_plan_s: float = 0.0
    refine_s: float = 0.0
    sco_iterations: int = 0
    refinements: int = 0  # SCO solves, including failed attempts
    failures: list[str] = field(default_factory=list)  # one line per failed refinement


@dataclass
class TAMPSolution:
    solved: bool
    steps: list[RefinedAction]
    stats: TAMPStats
    reason: str = ""  # why it is unsolved
    final_world: object = None
    # which stage gave up, for callers that sort failures (the reason is for people):
    # "task planner", "refinement", "time budget" or "replan budget"; "" when solved
    failure: str = ""

    @property
    def actions(self) -> list[str]:
        return [s.action for s in self.steps]


@dataclass
class Refinement:
    """Where refining a plan's actions in order left off (:meth:`TAMPSolver.refine_actions`)."""

    ok: bool
    world: object  # after the last refined action; on failure, backed up to a stable state
    extra: frozenset[str]  # the expansion fluents there
    failed_action: str = ""
    new_fluents: frozenset[str] = frozenset()  # what the failure taught (empty: nothing to replan with)
    timed_out: bool = False


@dataclass
class TAMPConfig:
    attempts: int = 4  # SCO initializations per action (first is deterministic)
    max_replans: int = 8
    time_budget_s: float = 60.0
    sco: SCOConfig = field(default_factory=SCOConfig)


class TAMPSolver:
    """Solves a domain's problems; ``domain`` supplies grounding, SCO problems and the
    translation of violated constraints into fluents, so this loop names no domain."""

    def __init__(self, domain, planner, config: TAMPConfig | None = None, warm_start=None):
        """``warm_start(world, action)``: a path to start SCO from and to stay near (motion
        feedback: the domain's ``policy_warm_start``), or None for the cold initialization."""
        self.domain = domain
        self.planner = planner
        self.config = config or TAMPConfig()
        self.sco = SCOSolver(self.config.sco)
        self.warm_start = warm_start

    def refine(self, world, action: str, rng: np.random.Generator, stats: TAMPStats, reference=None, init=None):
        """Refine one action from ``world``; returns (RefinedAction | None, violations)."""
        start = time.perf_counter()
        violations: list[Violation] = []
        iterations = 0
        for attempt in range(self.config.attempts):
            problem = self.domain.motion_problem(world, action, rng, attempt)
            if attempt == 0 and init is not None:
                problem.init = self._keep_fixed(problem, self.domain.warm_init(world, action, init, len(problem.init)))
            if reference is not None:
                # The deviation cost compares against the same bent rollout SCO starts from.
                same = reference is init and attempt == 0
                problem.reference = (problem.init.copy() if same else self._keep_fixed(
                    problem, self.domain.warm_init(world, action, reference, len(problem.init))))
            result = self.sco.solve(problem)
            stats.refinements += 1
            iterations += result.iterations
            if result.success:
                elapsed = time.perf_counter() - start
                stats.refine_s += elapsed
                stats.sco_iterations += iterations
                return RefinedAction(action, result.traj, iterations, elapsed, attempt + 1, init is not None), []
            violations = result.violations
        stats.refine_s += time.perf_counter() - start
        stats.sco_iterations += iterations
        top = "; ".join(str(v) for v in violations[:3]) or result.message
        stats.failures.append(f"{action}: {top}")
        return None, violations

    @staticmethod
    def _keep_fixed(problem, warm: np.ndarray) -> np.ndarray:
        """A warm start with the problem's fixed entries kept: SCO holds those at their
        init value, so a rollout must not replace them (robosuite's gripper schedule:
        a rollout's open hand would otherwise be a grasp that never closes)."""
        if problem.fixed is None:
            return warm
        return np.where(problem.fixed, problem.init, warm)

    def refine_actions(self, world, extra: frozenset[str], actions, rng: np.random.Generator, stats: TAMPStats,
                       prefix: list, warm_start=None, deadline: float | None = None, on_step=None) -> Refinement:
        """Plan-refine-expand's inner loop, shared by :meth:`solve` and the motion node:
        refine ``actions`` in order from ``world``, appending ``(step, world before,
        extra before)`` to ``prefix``. A failed action's violations become fluents, and
        ``prefix`` is cut back to the last stable state (the replan's start)."""
        for action in actions:
            if deadline is not None and time.perf_counter() > deadline:
                return Refinement(False, world, extra, action, timed_out=True)
            warm = warm_start(world, action) if warm_start is not None else None
            step, violations = self.refine(world, action, rng, stats, reference=warm, init=warm)
            if step is None:
                new = self.domain.failure_fluents(action, violations)
                while prefix and not self.domain.is_stable(world):
                    _, world, extra = prefix.pop()
                return Refinement(False, world, extra, action, new)
            prefix.append((step, world, extra))
            if on_step is not None:
                on_step(step)
            extra = self.domain.cleared_fluents(action, extra)
            world = self.domain.apply(world, action, step.traj)
        return Refinement(True, world, extra)

    def task_plan(self, world, extra: frozenset[str], goal):
        """The task planner's plan (or :class:`Unsolvable`) for ``goal`` from ``world``."""
        if isinstance(self.planner, FastDownwardPlanner):
            return self.planner.plan(*self.domain.task_pddl(world, extra, goal))
        return self.planner.plan(self.domain.ground_task(world, extra, goal))

    def solve(self, problem, seed: int = 0) -> TAMPSolution:
        cfg = self.config
        rng = np.random.default_rng(seed)
        start = time.perf_counter()
        stats = TAMPStats()
        world = self.domain.initial_world(problem)
        goal = problem.goal_facts()
        extra: frozenset[str] = frozenset()  # fluents learned from failed refinements
        prefix: list[tuple[RefinedAction, object, frozenset[str]]] = []  # (step, world before, extra before)
        seen: set[tuple[frozenset[str], tuple[str, ...]]] = set()
        for replan in range(cfg.max_replans + 1):
            stats.task_replans = replan
            t0 = time.perf_counter()
            plan = self.task_plan(world, extra, goal)
            stats.task_plan_s += time.perf_counter() - t0
            if isinstance(plan, Unsolvable):
                return TAMPSolution(False, [p[0] for p in prefix], stats, f"task planner: {plan.reason}", world,
                                    "task planner")
            out = self.refine_actions(world, extra, plan.actions, rng, stats, prefix, self.warm_start,
                                      deadline=start + cfg.time_budget_s)
            world, extra = out.world, out.extra
            if out.timed_out:
                return TAMPSolution(False, [p[0] for p in prefix], stats, f"time budget {cfg.time_budget_s:g}s spent",
                                    world, "time budget")
            if out.ok:
                return TAMPSolution(True, [p[0] for p in prefix], stats, "", world)
            key = (extra | out.new_fluents, tuple(plan.actions))
            if not out.new_fluents or key in seen:
                return TAMPSolution(False, [p[0] for p in prefix], stats,
                                    f"could not refine {out.failed_action}: {stats.failures[-1]}", world, "refinement")
            seen.add(key)
            extra = extra | out.new_fluents
        return TAMPSolution(
            False, [p[0] for p in prefix], stats, f"replan budget {cfg.max_replans} spent", world, "replan budget"
        )
