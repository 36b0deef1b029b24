"""tamprl's PDDL reader agrees with the `pddl` package and rejects malformed input."""

import pytest

from strips_checker import parse_domain_text, parse_problem_text
from tamprl.task import generators as gen
from tamprl.task.pddl_parser import PDDLError, parse_domain, parse_problem
from task_instances import SOLVABLE, UNSOLVABLE

DOMAINS = {
    "blocksworld": gen.blocksworld(4),
    "gripper": gen.gripper(3, 1),
    "logistics": gen.logistics(3, 4, 2, 3, seed=0),
    "unsolvable-gripper": UNSOLVABLE["gripper-twice2"],
}


def _types(tags):
    return tuple(sorted(str(t) for t in tags)) or ("object",)


def _ref_literals(f):
    from pddl.logic.base import And, Not
    from pddl.logic.predicates import EqualTo

    if isinstance(f, And):
        return [x for o in f.operands for x in _ref_literals(o)]
    if isinstance(f, Not):
        return [("not",) + _ref_literals(f.argument)[0]]
    if isinstance(f, EqualTo):
        return [("=", _term(f.left), _term(f.right))]
    return [(str(f.name),) + tuple(_term(t) for t in f.terms)]


def _term(t):
    return ("?" if t.__class__.__name__ == "Variable" else "") + str(t.name)


def _our_pre(a):
    lits = [(p,) + args for p, args in a.pre_pos]
    lits += [("not", p) + args for p, args in a.pre_neg]
    lits += [("=", x, y) for x, y in a.pre_eq]
    lits += [("not", "=", x, y) for x, y in a.pre_neq]
    return sorted(lits)


def _our_eff(a):
    return sorted([(p,) + args for p, args in a.add] + [("not", p) + args for p, args in a.delete])


@pytest.mark.parametrize("name", sorted(DOMAINS))
def test_agrees_with_pddl_package(name):
    dtext, ptext = DOMAINS[name]
    ours = parse_domain(dtext)
    ref = parse_domain_text(dtext)
    assert ours.name == str(ref.name)
    assert {str(r)[1:] if str(r).startswith(":") else str(r) for r in ref.requirements} >= {
        r[1:] for r in ours.requirements if r != ":strips"
    } - {"strips"}
    ref_types = {str(k): (str(v) if v else None) for k, v in ref.types.items()}
    ours_types = {k: v for k, v in ours.types.items() if k != "object"}
    assert {k: (v if v != "object" else None) for k, v in ours_types.items()} == {
        k: (v if v != "object" else None) for k, v in ref_types.items()
    }
    assert ours.constants == {str(c.name): _types(c.type_tags)[0] for c in ref.constants}
    assert ours.predicates == {
        str(p.name): tuple(_types(t.type_tags)[0] for t in p.terms) for p in ref.predicates
    }
    ref_actions = {str(a.name): a for a in ref.actions}
    assert [a.name for a in ours.actions] and {a.name for a in ours.actions} == set(ref_actions)
    for a in ours.actions:
        r = ref_actions[a.name]
        assert [(v, t) for v, t in a.parameters] == [
            ("?" + str(v.name), _types(v.type_tags)[0]) for v in r.parameters
        ]
        assert _our_pre(a) == sorted(_ref_literals(r.precondition))
        assert _our_eff(a) == sorted(_ref_literals(r.effect))

    prob = parse_problem(ptext, ours)
    rp = parse_problem_text(ptext)
    assert prob.name == str(rp.name) and prob.domain_name == str(rp.domain_name)
    assert prob.objects == {str(o.name): _types(o.type_tags)[0] for o in rp.objects}
    assert prob.init == {(str(a.name), tuple(str(t.name) for t in a.terms)) for a in rp.init}
    goal = sorted([(p,) + args for p, args in prob.goal_pos] + [("not", p) + args for p, args in prob.goal_neg])
    assert sorted(set(goal)) == sorted(set(_ref_literals(rp.goal)))


@pytest.mark.parametrize("name", sorted(SOLVABLE))
def test_problems_agree_on_init_and_goal(name):
    dtext, ptext = SOLVABLE[name]
    prob = parse_problem(ptext, parse_domain(dtext))
    rp = parse_problem_text(ptext)
    assert prob.init == {(str(a.name), tuple(str(t.name) for t in a.terms)) for a in rp.init}
    goal = sorted([(p,) + args for p, args in prob.goal_pos] + [("not", p) + args for p, args in prob.goal_neg])
    assert sorted(set(goal)) == sorted(set(_ref_literals(rp.goal)))


BW, BWP = gen.blocksworld(3)


@pytest.mark.parametrize(
    "text, fragment, line",
    [
        (BW + ")", "unbalanced parentheses", 23),
        (BW[:-3], "never closed", None),
        (BW.replace(":precondition (holding ?x)", ":precondition (holdin ?x)"),
         "unknown predicate 'holdin'", 13),
        (BW.replace("(on ?x ?y) (clear ?x) (handempty))", "(on ?x) (clear ?x) (handempty))"),
         "takes 2 argument(s), got 1", 21),
        (BW.replace(":parameters (?x - block ?y - block)\n    :precondition (and (holding",
                    ":parameters (?x - brick ?y - block)\n    :precondition (and (holding"),
         "undeclared type 'brick'", None),
        (BW.replace(":typing)", ":typing :conditional-effects)"), "unsupported requirement :conditional-effects", 3),
        (BW.replace(":precondition (holding ?x)", ":precondition (forall (?z - block) (clear ?z))"),
         "forall", 13),
        (BW.replace("(clear ?x) (ontable ?x) (handempty))", "(clear ?q) (ontable ?x) (handempty))"),
         "unknown variable ?q", None),
    ],
)
def test_malformed_domain(text, fragment, line):
    with pytest.raises(PDDLError) as ei:
        parse_domain(text, "dom.pddl")
    msg = str(ei.value)
    assert msg.startswith("dom.pddl") and fragment in msg, msg
    if line is not None:
        assert ei.value.line == line, msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    "text, fragment",
    [
        (BWP.replace("(:init ", "(:init (clear b7) "), "undeclared object 'b7'"),
        (BWP.replace("(:init ", "(:init (flying b0) "), "unknown predicate 'flying'"),
        (BWP.replace("(:init ", "(:init (clear b0 b1) "), "takes 1 argument(s), got 2"),
        (BWP.replace("- block)", "- brick)"), "undeclared type 'brick'"),
        (BWP.replace("(:domain blocksworld)", "(:domain gripper)"), "domain 'gripper'"),
        (BWP.replace("(:goal (and", "(:goal (or"), "disjunctive"),
        (BWP[:-2], "never closed"),
    ],
)
def test_malformed_problem(text, fragment):
    with pytest.raises(PDDLError) as ei:
        parse_problem(text, parse_domain(BW), "prob.pddl")
    msg = str(ei.value)
    assert msg.startswith("prob.pddl") and fragment in msg, msg


def test_case_and_comments_are_ignored():
    d = parse_domain(BW.upper().replace("(DEFINE", "; a comment (with parens\n(DEFINE"))
    assert [a.name for a in d.actions] == ["pick-up", "put-down", "stack", "unstack"]
