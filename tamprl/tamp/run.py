"""Solve one sampled problem and execute it in simulation: what `tamprl plan` and
`tools/bench_tamp.py` both run."""

from __future__ import annotations

import time
from dataclasses import dataclass

from tamprl.motion.config import SCOConfig
from tamprl.tamp.solver import TAMPConfig, TAMPSolution, TAMPSolver


@dataclass
class PlanRun:
    problem: object
    solution: TAMPSolution
    execution: object  # domain Execution, or None when unsolved
    total_s: float

    def summary(self) -> dict:
        sol, ex, st = self.solution, self.execution, self.solution.stats
        return {
            "solved": sol.solved,
            "executed_success": bool(ex is not None and ex.success),
            "actions": sol.actions,
            "task_replans": st.task_replans,
            "task_plan_s": round(st.task_plan_s, 4),
            "refine_s": round(st.refine_s, 4),
            "execute_s": round(self.total_s - st.refine_s - st.task_plan_s, 4),
            "total_s": round(self.total_s, 4),
            "sco_iterations": st.sco_iterations,
            "sco_iterations_per_action": round(st.sco_iterations / max(1, len(sol.actions)), 2),
            "refinements": st.refinements,
            "control_steps": ex.control_steps if ex is not None else 0,
            "reason": sol.reason or (ex.message if ex is not None else ""),
            "seed": getattr(self.problem, "seed", None),
            # a domain's further success measures (e.g. robosuite's authors' 0.12 m test)
            **(getattr(ex, "measures", {}) if ex is not None else {}),
        }


def make_solver(domain, planner: str = "ff", qp_solver: str | None = None, warm_start=None) -> TAMPSolver:
    """The TAMP solver for a domain (a :class:`~tamprl.domains.Domain`), with the
    domain's options for the task planner."""
    from tamprl.task.planners import get_planner

    sco = SCOConfig() if qp_solver is None else SCOConfig(qp_solver=qp_solver)
    options = domain.planner_options.get(planner, {})
    return TAMPSolver(domain, get_planner(planner, **options), TAMPConfig(sco=sco), warm_start=warm_start)


def plan_and_execute(solver: TAMPSolver, seed: int) -> PlanRun:
    """Sample the domain's problem ``seed``, solve it (seeded), execute it in the
    simulator; the goal is judged from the simulator."""
    start = time.perf_counter()
    return solve_and_execute(solver, solver.domain.sample_problem(seed), seed, start)


def solve_and_execute(solver: TAMPSolver, problem, seed: int, start: float | None = None) -> PlanRun:
    """Solve a given problem (seeded) and execute the plan (a failure analysis's
    replan from where an episode ended)."""
    start = time.perf_counter() if start is None else start
    solution = solver.solve(problem, seed=seed)
    execution = solver.domain.execute_plan(problem, solution.steps) if solution.solved else None
    return PlanRun(problem, solution, execution, time.perf_counter() - start)
