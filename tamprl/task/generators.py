"""Seeded generators of PDDL benchmark text: blocksworld, gripper, logistics, zenotravel,
unsolvable.

Each generator returns ``(domain_text, problem_text)``. The same arguments always give the
same text (``random.Random(seed)``), so tests and benchmarks are reproducible. The domains
exercise the parts of the PDDL fragment the task planner supports: typing with a type
hierarchy (logistics), ``either`` types (zenotravel), domain constants and negative
preconditions (gripper), equality (logistics, gripper), plain STRIPS (blocksworld).
"""

from __future__ import annotations

import random

__all__ = [
    "blocksworld",
    "blocksworld_domain",
    "gripper",
    "logistics",
    "unsolvable_blocksworld",
    "unsolvable_gripper",
    "zenotravel",
]

BLOCKSWORLD_DOMAIN = """\
; 4-operator blocksworld (pick-up, put-down, stack, unstack)
(define (domain blocksworld)
  (:requirements :strips :typing)
  (:types block)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block) (clear ?x - block)
               (handempty) (holding ?x - block))
  (:action pick-up
    :parameters (?x - block)
    :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
  (:action put-down
    :parameters (?x - block)
    :precondition (holding ?x)
    :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x)))
  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y)))
  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?y) (not (clear ?x)) (not (handempty)) (not (on ?x ?y)))))
"""


def blocksworld_domain() -> str:
    return BLOCKSWORLD_DOMAIN


def _random_towers(blocks: list[str], rng: random.Random) -> list[list[str]]:
    order = blocks[:]
    rng.shuffle(order)
    towers: list[list[str]] = []
    for b in order:
        # put on the table with probability 1/(#towers+1), else on a random tower
        k = rng.randrange(len(towers) + 1)
        if k == len(towers):
            towers.append([b])
        else:
            towers[k].append(b)
    return towers


def _tower_facts(towers: list[list[str]]) -> list[str]:
    facts = []
    for t in towers:
        facts.append(f"(ontable {t[0]})")
        for lo, hi in zip(t, t[1:]):
            facts.append(f"(on {hi} {lo})")
        facts.append(f"(clear {t[-1]})")
    return facts


def blocksworld(n_blocks: int, seed: int = 0) -> tuple[str, str]:
    """Random initial and goal towers over ``n_blocks`` blocks b0..b{n-1}."""
    rng = random.Random(f"bw-{n_blocks}-{seed}")
    blocks = [f"b{i}" for i in range(n_blocks)]
    init = _tower_facts(_random_towers(blocks, rng)) + ["(handempty)"]
    goal_towers = _random_towers(blocks, rng)
    goal = [f for f in _tower_facts(goal_towers) if f.startswith("(on ")]
    if not goal:  # all blocks on the table: ask for that explicitly
        goal = [f"(ontable {b})" for b in blocks]
    problem = (
        f"(define (problem bw-{n_blocks}-{seed})\n  (:domain blocksworld)\n"
        f"  (:objects {' '.join(blocks)} - block)\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )
    return BLOCKSWORLD_DOMAIN, problem


def unsolvable_blocksworld(n_blocks: int = 4, seed: int = 0) -> tuple[str, str]:
    """A cyclic goal (b0 on b1, b1 on b2, ..., last on b0).

    Every goal fact is reachable under the delete relaxation, so the heuristic cannot prove
    it unsolvable: the planner must exhaust the real state space.
    """
    rng = random.Random(f"ubw-{n_blocks}-{seed}")
    blocks = [f"b{i}" for i in range(n_blocks)]
    init = _tower_facts(_random_towers(blocks, rng)) + ["(handempty)"]
    cyc = blocks[:3] if n_blocks >= 3 else blocks
    goal = [f"(on {a} {b})" for a, b in zip(cyc, cyc[1:] + cyc[:1])]
    problem = (
        f"(define (problem ubw-{n_blocks}-{seed})\n  (:domain blocksworld)\n"
        f"  (:objects {' '.join(blocks)} - block)\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )
    return BLOCKSWORLD_DOMAIN, problem


GRIPPER_DOMAIN = """\
; gripper with negative preconditions: a gripper is free when it is not busy
(define (domain gripper)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types room ball gripper)
  (:constants rooma roomb - room)
  (:predicates (at-robby ?r - room) (at ?b - ball ?r - room) (busy ?g - gripper)
               (carry ?b - ball ?g - gripper))
  (:action move
    :parameters (?from - room ?to - room)
    :precondition (and (at-robby ?from) (not (= ?from ?to)))
    :effect (and (at-robby ?to) (not (at-robby ?from))))
  (:action pick
    :parameters (?b - ball ?r - room ?g - gripper)
    :precondition (and (at ?b ?r) (at-robby ?r) (not (busy ?g)))
    :effect (and (carry ?b ?g) (busy ?g) (not (at ?b ?r))))
  (:action drop
    :parameters (?b - ball ?r - room ?g - gripper)
    :precondition (and (carry ?b ?g) (at-robby ?r))
    :effect (and (at ?b ?r) (not (busy ?g)) (not (carry ?b ?g)))))
"""


def gripper(n_balls: int, seed: int = 0) -> tuple[str, str]:
    """Balls start in random rooms and must end in random (other or same) rooms."""
    rng = random.Random(f"gr-{n_balls}-{seed}")
    balls = [f"ball{i}" for i in range(n_balls)]
    init = [f"(at-robby {rng.choice(['rooma', 'roomb'])})"]
    goal = []
    for b in balls:
        start = rng.choice(["rooma", "roomb"])
        init.append(f"(at {b} {start})")
        goal.append(f"(at {b} {'roomb' if start == 'rooma' else 'rooma'})")
    if seed % 2 == 1:  # odd seeds also ask for the grippers to be empty (negative goals)
        goal += ["(not (busy left))", "(not (busy right))"]
    problem = (
        f"(define (problem gripper-{n_balls}-{seed})\n  (:domain gripper)\n"
        f"  (:objects {' '.join(balls)} - ball left right - gripper)\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )
    return GRIPPER_DOMAIN, problem


def unsolvable_gripper(n_balls: int = 3, seed: int = 0) -> tuple[str, str]:
    """ball0 must be in both rooms at once: relaxed-reachable, really unsolvable."""
    dom, prob = gripper(n_balls, seed)
    prob = prob.replace("(:goal (and ", "(:goal (and (at ball0 rooma) (at ball0 roomb) ")
    return dom, prob


LOGISTICS_DOMAIN = """\
; typed logistics with a type hierarchy (truck, airplane < vehicle < physobj)
(define (domain logistics)
  (:requirements :strips :typing :equality)
  (:types truck airplane - vehicle
          package vehicle - physobj
          airport location - place
          city place physobj - object)
  (:predicates (in-city ?loc - place ?city - city)
               (at ?obj - physobj ?loc - place)
               (in ?pkg - package ?veh - vehicle))
  (:action load-truck
    :parameters (?pkg - package ?truck - truck ?loc - place)
    :precondition (and (at ?truck ?loc) (at ?pkg ?loc))
    :effect (and (not (at ?pkg ?loc)) (in ?pkg ?truck)))
  (:action load-airplane
    :parameters (?pkg - package ?airplane - airplane ?loc - airport)
    :precondition (and (at ?pkg ?loc) (at ?airplane ?loc))
    :effect (and (not (at ?pkg ?loc)) (in ?pkg ?airplane)))
  (:action unload-truck
    :parameters (?pkg - package ?truck - truck ?loc - place)
    :precondition (and (at ?truck ?loc) (in ?pkg ?truck))
    :effect (and (not (in ?pkg ?truck)) (at ?pkg ?loc)))
  (:action unload-airplane
    :parameters (?pkg - package ?airplane - airplane ?loc - airport)
    :precondition (and (in ?pkg ?airplane) (at ?airplane ?loc))
    :effect (and (not (in ?pkg ?airplane)) (at ?pkg ?loc)))
  (:action drive-truck
    :parameters (?truck - truck ?loc-from - place ?loc-to - place ?city - city)
    :precondition (and (at ?truck ?loc-from) (in-city ?loc-from ?city)
                       (in-city ?loc-to ?city) (not (= ?loc-from ?loc-to)))
    :effect (and (not (at ?truck ?loc-from)) (at ?truck ?loc-to)))
  (:action fly-airplane
    :parameters (?airplane - airplane ?loc-from - airport ?loc-to - airport)
    :precondition (and (at ?airplane ?loc-from) (not (= ?loc-from ?loc-to)))
    :effect (and (not (at ?airplane ?loc-from)) (at ?airplane ?loc-to))))
"""


def logistics(
    n_cities: int = 3,
    n_packages: int = 4,
    n_planes: int = 1,
    locations_per_city: int = 2,
    seed: int = 0,
) -> tuple[str, str]:
    """One truck and one airport per city; packages start and end at random places."""
    rng = random.Random(f"log-{n_cities}-{n_packages}-{n_planes}-{locations_per_city}-{seed}")
    cities = [f"city{i}" for i in range(n_cities)]
    airports = [f"apt{i}" for i in range(n_cities)]
    locs = [f"loc{i}-{j}" for i in range(n_cities) for j in range(locations_per_city - 1)]
    trucks = [f"truck{i}" for i in range(n_cities)]
    planes = [f"plane{i}" for i in range(n_planes)]
    pkgs = [f"pkg{i}" for i in range(n_packages)]
    init = []
    places_of = {c: [airports[i]] for i, c in enumerate(cities)}
    for loc in locs:
        places_of[cities[int(loc[3:].split("-")[0])]].append(loc)
    all_places = []
    for c in cities:
        for p in places_of[c]:
            init.append(f"(in-city {p} {c})")
            all_places.append(p)
    for i, t in enumerate(trucks):
        init.append(f"(at {t} {rng.choice(places_of[cities[i]])})")
    for p in planes:
        init.append(f"(at {p} {rng.choice(airports)})")
    goal = []
    for p in pkgs:
        a, b = rng.sample(all_places, 2)
        init.append(f"(at {p} {a})")
        goal.append(f"(at {p} {b})")
    objects = (
        f"{' '.join(cities)} - city {' '.join(airports)} - airport "
        + (f"{' '.join(locs)} - location " if locs else "")
        + f"{' '.join(trucks)} - truck {' '.join(planes)} - airplane {' '.join(pkgs)} - package"
    )
    problem = (
        f"(define (problem logistics-{n_cities}-{n_packages}-{seed})\n  (:domain logistics)\n"
        f"  (:objects {objects})\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )
    return LOGISTICS_DOMAIN, problem


ZENOTRAVEL_DOMAIN = """\
; zenotravel, STRIPS version of IPC 2002: people and aircraft share (at ?x - (either ...))
(define (domain zenotravel)
  (:requirements :typing)
  (:types aircraft person city flevel - object)
  (:predicates (at ?x - (either person aircraft) ?c - city)
               (in ?p - person ?a - aircraft)
               (fuel-level ?a - aircraft ?l - flevel)
               (next ?l1 ?l2 - flevel))
  (:action board
    :parameters (?p - person ?a - aircraft ?c - city)
    :precondition (and (at ?p ?c) (at ?a ?c))
    :effect (and (not (at ?p ?c)) (in ?p ?a)))
  (:action debark
    :parameters (?p - person ?a - aircraft ?c - city)
    :precondition (and (in ?p ?a) (at ?a ?c))
    :effect (and (not (in ?p ?a)) (at ?p ?c)))
  (:action fly
    :parameters (?a - aircraft ?c1 ?c2 - city ?l1 ?l2 - flevel)
    :precondition (and (at ?a ?c1) (fuel-level ?a ?l1) (next ?l2 ?l1))
    :effect (and (not (at ?a ?c1)) (at ?a ?c2) (not (fuel-level ?a ?l1)) (fuel-level ?a ?l2)))
  (:action zoom
    :parameters (?a - aircraft ?c1 ?c2 - city ?l1 ?l2 ?l3 - flevel)
    :precondition (and (at ?a ?c1) (fuel-level ?a ?l1) (next ?l2 ?l1) (next ?l3 ?l2))
    :effect (and (not (at ?a ?c1)) (at ?a ?c2) (not (fuel-level ?a ?l1)) (fuel-level ?a ?l3)))
  (:action refuel
    :parameters (?a - aircraft ?c - city ?l ?l1 - flevel)
    :precondition (and (fuel-level ?a ?l) (next ?l ?l1) (at ?a ?c))
    :effect (and (fuel-level ?a ?l1) (not (fuel-level ?a ?l)))))
"""


def zenotravel(n_cities: int = 3, n_planes: int = 1, n_people: int = 3, seed: int = 0) -> tuple[str, str]:
    """People and aircraft start in random cities; people (and the first aircraft) must end
    in random cities. Fuel levels fl0..fl6, as in the IPC problems."""
    rng = random.Random(f"zeno-{n_cities}-{n_planes}-{n_people}-{seed}")
    cities = [f"city{i}" for i in range(n_cities)]
    planes = [f"plane{i}" for i in range(n_planes)]
    people = [f"person{i}" for i in range(n_people)]
    levels = [f"fl{i}" for i in range(7)]
    init = [f"(next {a} {b})" for a, b in zip(levels, levels[1:])]
    for a in planes:
        init += [f"(at {a} {rng.choice(cities)})", f"(fuel-level {a} {rng.choice(levels)})"]
    goal = []
    for p in people:
        init.append(f"(at {p} {rng.choice(cities)})")
        goal.append(f"(at {p} {rng.choice(cities)})")
    if planes:
        goal.append(f"(at {planes[0]} {rng.choice(cities)})")
    problem = (
        f"(define (problem zenotravel-{n_cities}-{n_planes}-{n_people}-{seed})\n  (:domain zenotravel)\n"
        f"  (:objects {' '.join(planes)} - aircraft {' '.join(people)} - person "
        f"{' '.join(cities)} - city {' '.join(levels)} - flevel)\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )
    return ZENOTRAVEL_DOMAIN, problem
