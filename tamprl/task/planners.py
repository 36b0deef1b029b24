"""Registry of task planner backends: ``get_planner("ff" | "fast-downward")``.

Backends differ in what they search: ``ff`` plans on a :class:`GroundTask` (in process),
``fast-downward`` on PDDL text (subprocess). ``plan_pddl`` hides the difference.
"""

from __future__ import annotations

from typing import Callable

from .fast_downward import FastDownwardPlanner
from .ff import FFPlanner
from .grounded import Plan, Unsolvable
from .grounding import ground
from .pddl_parser import parse_domain, parse_problem

__all__ = ["PLANNERS", "UnknownPlannerError", "get_planner", "plan_pddl"]

PLANNERS: dict[str, Callable[..., object]] = {
    "ff": FFPlanner,
    "fast-downward": FastDownwardPlanner,
}


class UnknownPlannerError(ValueError):
    pass


def get_planner(name: str, **kwargs):
    try:
        cls = PLANNERS[name]
    except KeyError:
        raise UnknownPlannerError(
            f"unknown planner {name!r} (choose from: {', '.join(PLANNERS)})"
        ) from None
    return cls(**kwargs)


def plan_pddl(planner, domain_pddl: str, problem_pddl: str) -> Plan | Unsolvable:
    """Plan on PDDL text with any backend (FF parses and grounds first)."""
    if isinstance(planner, FastDownwardPlanner):
        return planner.plan(domain_pddl, problem_pddl)
    dom = parse_domain(domain_pddl)
    return planner.plan(ground(dom, parse_problem(problem_pddl, dom)))
