"""``(either t1 t2 ...)`` types: parsed, grounded over every member's objects, planned on."""

import pytest

from strips_checker import check_plan, parse_domain_text
from tamprl.task import generators as gen
from tamprl.task.ff import FFPlanner
from tamprl.task.fast_downward import FastDownwardPlanner
from tamprl.task.grounding import ground
from tamprl.task.pddl_parser import PDDLError, parse_domain, parse_problem, type_members

# either in an action's parameters and in predicates; car and truck below vehicle
TAGGING = """\
(define (domain tagging)
  (:requirements :strips :typing)
  (:types car truck - vehicle vehicle person city)
  (:constants hq - city)
  (:predicates (tagged ?x - (either vehicle person)) (at ?x - (either vehicle person) ?c - city))
  (:action tag
    :parameters (?x - (either vehicle person) ?c - city)
    :precondition (at ?x ?c)
    :effect (tagged ?x)))
"""
TAGGING_PROBLEM = """\
(define (problem tag3) (:domain tagging)
  (:objects car0 - car truck0 - truck alice - person paris - city)
  (:init (at car0 paris) (at alice paris) (at truck0 hq) (at paris hq))
  (:goal (and (tagged car0) (tagged alice) (tagged truck0))))
"""


def _task(dtext, ptext):
    d = parse_domain(dtext)
    return ground(d, parse_problem(ptext, d))


def test_either_types_are_parsed():
    d = parse_domain(TAGGING)
    assert d.predicates == {"tagged": (("vehicle", "person"),), "at": (("vehicle", "person"), "city")}
    assert d.actions[0].parameters == (("?x", ("vehicle", "person")), ("?c", "city"))
    ref_x = list(parse_domain_text(TAGGING).actions)[0].parameters[0]  # the `pddl` package
    assert set(type_members(d.actions[0].parameters[0][1])) == {str(t) for t in ref_x.type_tags}
    assert type_members("city") == ("city",)


def test_either_parameter_takes_objects_of_any_member_and_their_subtypes():
    task = _task(TAGGING, TAGGING_PROBLEM)
    # car0 and truck0 through vehicle's subtypes, alice as a person; never the city paris,
    # although (at paris hq) is in the initial state
    assert sorted(o.name for o in task.operators) == [
        "(tag alice paris)", "(tag car0 paris)", "(tag truck0 hq)"]
    plan = FFPlanner().plan(task)
    check_plan(TAGGING, TAGGING_PROBLEM, plan.actions)


def test_either_objects_and_constants_belong_to_every_member():
    # not in the `pddl` package or Fast Downward: an object of (either a b) is an a and a b
    dom = TAGGING.replace("(:constants hq - city)", "(:constants hq - (either city person))")
    prob = TAGGING_PROBLEM.replace("paris - city)", "paris - city drone - (either car city))").replace(
        "(at paris hq)", "(at drone hq) (at hq paris)")
    d = parse_domain(dom)
    p = parse_problem(prob, d)
    assert d.constants == {"hq": ("city", "person")} and p.objects["drone"] == ("car", "city")
    names = sorted(o.name for o in ground(d, p).operators)
    assert names == ["(tag alice paris)", "(tag car0 paris)", "(tag drone hq)", "(tag hq paris)",
                     "(tag truck0 hq)"]


@pytest.mark.parametrize("args", [(3, 1, 3, 0), (4, 2, 6, 1), (5, 2, 8, 2)])
def test_zenotravel_is_planned(args):
    """IPC 2002 zenotravel (STRIPS): (at ?x - (either person aircraft) ?c - city)."""
    pair = gen.zenotravel(*args)
    plan = FFPlanner().plan(_task(*pair))
    check_plan(*pair, plan.actions)
    fd = FastDownwardPlanner().plan(*pair)
    assert len(plan) <= 1.2 * len(fd)


@pytest.mark.parametrize(
    "old, new, fragment",
    [
        ("(either vehicle person) ?c", "(either) ?c", "(either ...) takes one or more type names"),
        ("(either vehicle person) ?c", "(either vehicle (person)) ?c", "(either ...) takes one or more"),
        ("(either vehicle person) ?c", "(either vehicle robot) ?c", "undeclared type 'robot'"),
        ("car truck - vehicle", "car truck - (either vehicle person)", "supertype is not supported"),
        ("(either vehicle person) ?c", "(vehicle person) ?c", "'-' without a type name"),
    ],
)
def test_bad_either_types(old, new, fragment):
    assert old in TAGGING
    with pytest.raises(PDDLError) as ei:
        parse_domain(TAGGING.replace(old, new, 1), "tag.pddl")
    assert str(ei.value).startswith("tag.pddl: line ") and fragment in str(ei.value), str(ei.value)


def test_object_of_an_either_type_with_an_undeclared_member():
    d = parse_domain(TAGGING)
    with pytest.raises(PDDLError, match=r"prob.pddl: line 2: object drone: undeclared type 'robot'"):
        parse_problem(TAGGING_PROBLEM.replace("paris - city)", "paris - city drone - (either car robot))"),
                      d, "prob.pddl")


def test_either_of_one_member_is_that_type():
    d = parse_domain(TAGGING.replace("(either vehicle person) ?c", "(either vehicle vehicle) ?c"))
    assert d.predicates["at"] == ("vehicle", "city")
