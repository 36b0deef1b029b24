"""The symbolic view of RoboSuite pick-place, as PDDL: the paper's four schemas
``moveto``, ``grasp``, ``moveholding`` and ``putdown``, each over one object (16 ground
actions at four objects). Every object has its own compartment of the right bin, so the
target is a property of the object, not a parameter.

As in 2D, the objects are domain constants, so "nothing obstructs this object" is plain
STRIPS over constants, and an expansion fluent such as ``(obstructs milk cereal)`` (the
milk carton is in the way of reaching, grasping or carrying the cereal box) is one more
initial fact; every action on the cereal then waits until the milk has been grasped.
"""

from __future__ import annotations

from functools import lru_cache

DOMAIN_NAME = "robosuite-pickplace"
SCHEMA_NAMES = ("moveto", "grasp", "moveholding", "putdown")


@lru_cache(maxsize=None)
def domain_pddl(objects: tuple[str, ...]) -> str:
    objs = " ".join(objects)
    not_obstructed = " ".join(f"(not (obstructs {x} ?o))" for x in objects)
    not_near = " ".join(f"(not (near {x}))" for x in objects)
    clear_obstructions = " ".join(f"(not (obstructs ?o {x}))" for x in objects)
    return f"""(define (domain {DOMAIN_NAME})
  (:requirements :strips :typing :negative-preconditions)
  (:types obj)
  (:constants {objs} - obj)
  (:predicates (handempty) (near ?o - obj) (holding ?o - obj) (over-target ?o - obj)
               (at-target ?o - obj) (obstructs ?x - obj ?o - obj))
  (:action moveto
    :parameters (?o - obj)
    :precondition (and (handempty) (not (near ?o)) (not (at-target ?o)) {not_obstructed})
    :effect (and {not_near} (near ?o)))
  (:action grasp
    :parameters (?o - obj)
    :precondition (and (handempty) (near ?o) {not_obstructed})
    :effect (and (holding ?o) (not (handempty)) (not (near ?o)) {clear_obstructions}))
  (:action moveholding
    :parameters (?o - obj)
    :precondition (and (holding ?o) (not (over-target ?o)) {not_obstructed})
    :effect (and (over-target ?o)))
  (:action putdown
    :parameters (?o - obj)
    :precondition (and (holding ?o) (over-target ?o))
    :effect (and (at-target ?o) (handempty) (not (holding ?o)) (not (over-target ?o))))
)
"""


def goal_facts(goal: tuple[str, ...]) -> list[str]:
    return [f"(at-target {o})" for o in goal]


def problem_pddl(objects: tuple[str, ...], goal: tuple[str, ...], init: list[str]) -> str:
    return f"""(define (problem {DOMAIN_NAME}-{len(objects)}obj)
  (:domain {DOMAIN_NAME})
  (:init {" ".join(init)})
  (:goal (and {" ".join(goal_facts(goal))}))
)
"""
