"""Independent STRIPS plan validator for the task-planner tests.

Re-parses the PDDL with the ``pddl`` PyPI package (not tamprl's parser) and applies the
plan with STRIPS semantics: each action's preconditions (positive, negative, ``=`` and
``not =``) must hold and its arguments must match the parameter types; effects apply
delete-then-add; the goal (positive and negative literals) must hold at the end.
Shares no code with tamprl.task.
"""

from __future__ import annotations

import functools

from pddl.logic.base import And, Not
from pddl.logic.predicates import EqualTo, Predicate
from pddl.parser.domain import DomainParser
from pddl.parser.problem import ProblemParser


class PlanInvalid(AssertionError):
    pass


@functools.lru_cache(maxsize=64)
def parse_domain_text(text: str):
    return DomainParser()(text)


@functools.lru_cache(maxsize=256)
def parse_problem_text(text: str):
    return ProblemParser()(text)


def _literals(formula):
    """Flatten a conjunction into (positive: bool, atom-or-EqualTo) pairs."""
    if formula is None:
        return []
    if isinstance(formula, And):
        out = []
        for f in formula.operands:
            out.extend(_literals(f))
        return out
    if isinstance(formula, Not):
        return [(False, formula.argument)]
    return [(True, formula)]


def _term_name(t) -> str:
    return str(t.name)


def _ground(atom, sub: dict[str, str]) -> tuple:
    return (str(atom.name),) + tuple(
        sub.get(_term_name(t), _term_name(t)) if t.__class__.__name__ == "Variable" else _term_name(t)
        for t in atom.terms
    )


def _parse_step(step: str) -> tuple[str, list[str]]:
    s = step.strip()
    if not (s.startswith("(") and s.endswith(")")):
        raise PlanInvalid(f"malformed plan step {step!r}")
    parts = s[1:-1].split()
    return parts[0].lower(), [p.lower() for p in parts[1:]]


def check_plan(domain_text: str, problem_text: str, plan: list[str]) -> None:
    """Raise PlanInvalid (an AssertionError) unless ``plan`` solves the problem."""
    dom = parse_domain_text(domain_text)
    prob = parse_problem_text(problem_text)
    actions = {str(a.name): a for a in dom.actions}
    # object -> set of its type and all ancestors
    parents = {str(k): (str(v) if v is not None else None) for k, v in dom.types.items()}
    obj_types: dict[str, set[str]] = {}
    for c in list(dom.constants) + list(prob.objects):
        ts = set()
        for t in c.type_tags or {"object"}:
            t = str(t)
            while t is not None and t not in ts:
                ts.add(t)
                t = parents.get(t, "object" if t != "object" else None)
        ts.add("object")
        obj_types[str(c.name)] = ts
    state = {_ground(a, {}) for a in prob.init}
    for i, step in enumerate(plan):
        name, args = _parse_step(step)
        act = actions.get(name)
        if act is None:
            raise PlanInvalid(f"step {i}: unknown action {name}")
        params = list(act.parameters)
        if len(params) != len(args):
            raise PlanInvalid(f"step {i}: {step}: wrong number of arguments")
        sub = {}
        for v, a in zip(params, args):
            if a not in obj_types:
                raise PlanInvalid(f"step {i}: {step}: unknown object {a}")
            need = {str(t) for t in v.type_tags} or {"object"}
            if not need & obj_types[a]:
                raise PlanInvalid(f"step {i}: {step}: {a} is not of type {need}")
            sub[_term_name(v)] = a
        for positive, lit in _literals(act.precondition):
            if isinstance(lit, EqualTo):
                l_ = sub.get(_term_name(lit.left), _term_name(lit.left))
                r_ = sub.get(_term_name(lit.right), _term_name(lit.right))
                holds = l_ == r_
            elif isinstance(lit, Predicate):
                holds = _ground(lit, sub) in state
            else:
                raise PlanInvalid(f"unsupported precondition {lit}")
            if holds != positive:
                raise PlanInvalid(f"step {i}: {step}: precondition {'' if positive else 'not '}{lit} fails")
        adds, dels = set(), set()
        for positive, lit in _literals(act.effect):
            (adds if positive else dels).add(_ground(lit, sub))
        state = (state - dels) | adds
    for positive, lit in _literals(prob.goal):
        holds = _ground(lit, {}) in state
        if holds != positive:
            raise PlanInvalid(f"goal {'' if positive else 'not '}{lit} does not hold after the plan")
