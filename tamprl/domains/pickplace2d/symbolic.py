"""The symbolic view of the 2D pick-place world, as PDDL.

Objects and targets are domain constants so that "no object at this target" and
"nothing obstructs this object" stay plain STRIPS (negative preconditions over
constants); an expansion fluent such as ``(obstructs can2 can0)`` is then just one more
initial fact, which both FF and Fast Downward understand without a new domain.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from tamprl.domains.pickplace2d import geometry as geo

DOMAIN_NAME = "pickplace2d"


def object_names(n_objects: int) -> list[str]:
    return [f"can{i}" for i in range(n_objects)]


def target_names() -> list[str]:
    return [f"targ{j}" for j in range(geo.N_TARGETS)]


def check_object_count(n_objects: int) -> None:
    if not isinstance(n_objects, (int, np.integer)) or not 1 <= n_objects <= geo.MAX_OBJECTS:
        raise ValueError(
            f"pickplace2d supports 1 to {geo.MAX_OBJECTS} objects (8 targets); got objects={n_objects!r}"
        )


@lru_cache(maxsize=None)
def domain_pddl(n_objects: int) -> str:
    check_object_count(n_objects)
    objs, targs = object_names(n_objects), target_names()
    not_obstructed = " ".join(f"(not (obstructs {x} ?o))" for x in objs)
    target_empty = " ".join(f"(not (at {x} ?t))" for x in objs)
    leave_targets = " ".join(f"(not (at ?o {t}))" for t in targs)
    clear_obstructions = " ".join(f"(not (obstructs ?o {x}))" for x in objs)
    # One transfer per grasp: a held object already over a target is placed, not
    # carried on (without this FF wanders through spare targets on its way).
    not_over = " ".join(f"(not (over ?o {t}))" for t in targs)
    return f"""(define (domain {DOMAIN_NAME})
  (:requirements :strips :typing :negative-preconditions)
  (:types obj targ)
  (:constants {" ".join(objs)} - obj {" ".join(targs)} - targ)
  (:predicates (handempty) (holding ?o - obj) (at ?o - obj ?t - targ)
               (over ?o - obj ?t - targ) (obstructs ?x - obj ?o - obj))
  (:action moveto-and-grasp
    :parameters (?o - obj)
    :precondition (and (handempty) {not_obstructed})
    :effect (and (holding ?o) (not (handempty)) {leave_targets} {clear_obstructions}))
  (:action transfer
    :parameters (?o - obj ?t - targ)
    :precondition (and (holding ?o) {not_over} {not_obstructed} {target_empty})
    :effect (and (over ?o ?t)))
  (:action place-and-retreat
    :parameters (?o - obj ?t - targ)
    :precondition (and (holding ?o) (over ?o ?t) {target_empty})
    :effect (and (at ?o ?t) (handempty) (not (holding ?o)) (not (over ?o ?t))))
)
"""


def goal_facts(goal: dict[str, str]) -> list[str]:
    return [f"(at {o} {t})" for o, t in sorted(goal.items())]


def problem_pddl(
    n_objects: int,
    goal: dict[str, str] | None = None,
    seed: int = 0,
    init: list[str] | None = None,
) -> str:
    """A problem over ``domain_pddl(n_objects)``; the goal defaults to a seeded assignment."""
    check_object_count(n_objects)
    if goal is None:
        rng = np.random.default_rng(seed)
        targs = target_names()
        picks = rng.choice(len(targs), size=n_objects, replace=False)
        goal = {o: targs[j] for o, j in zip(object_names(n_objects), picks)}
    init = ["(handempty)"] if init is None else init
    return f"""(define (problem {DOMAIN_NAME}-{n_objects}obj-s{seed})
  (:domain {DOMAIN_NAME})
  (:init {" ".join(init)})
  (:goal (and {" ".join(goal_facts(goal))}))
)
"""
