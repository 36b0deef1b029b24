"""EHC's budget: a plateau too large to search hands over to best-first search.

FF's enforced hill-climbing never gives up on a plateau; on 30- to 49-block blocksworld
that ran for minutes. The budget bounds it (in evaluated states), and the lazy best-first
search with preferred operators it hands over to solves those problems in thousands of
evaluations. Timings are in tools/bench_task_planner.py; these tests count states.
"""

import pytest

from strips_checker import check_plan
from tamprl.task import generators as gen
from tamprl.task.ff import EHC_WORK, HAVE_C_CORE, FFPlanner
from tamprl.task.grounded import Plan, Unsolvable
from tamprl.task.grounding import ground
from tamprl.task.pddl_parser import parse_domain, parse_problem

ENGINES = ["c", "python"] if HAVE_C_CORE else ["python"]

# 10-block blocksworld, seed 34: EHC evaluates ~4,500 states, nearly all in one plateau
PLATEAU = gen.blocksworld(10, 34)


def _task(dtext, ptext):
    d = parse_domain(dtext)
    return ground(d, parse_problem(ptext, d))


def test_plateau_instance_has_a_large_plateau():
    plan = FFPlanner(ehc_budget=None).plan(_task(*PLATEAU))
    assert plan.search == "ehc" and plan.stats["ehc_end"] == ""
    assert plan.stats["ehc_evaluated"] > 1000


@pytest.mark.parametrize("engine", ENGINES)
def test_budget_hands_over_to_best_first(engine):
    task = _task(*PLATEAU)
    plan = FFPlanner(engine, ehc_budget=100).plan(task)
    assert isinstance(plan, Plan) and plan.search == "gbfs"
    assert plan.stats["ehc_end"] == "budget"
    assert 100 <= plan.stats["ehc_evaluated"] <= 101  # + at most one goal-agenda stage start
    check_plan(*PLATEAU, plan.actions)


@pytest.mark.skipif(not HAVE_C_CORE, reason="C core not built")
@pytest.mark.parametrize("budget", [1, 37, 100, 1000])
def test_engines_give_up_at_the_same_state(budget):
    task = _task(*PLATEAU)
    c = FFPlanner("c", ehc_budget=budget).plan(task)
    py = FFPlanner("python", ehc_budget=budget).plan(task)
    assert c == py and c.stats == py.stats


@pytest.mark.parametrize("engine", ENGINES)
def test_ehc_alone_reports_the_budget_not_a_proof(engine):
    res = FFPlanner(engine, mode="ehc", ehc_budget=100).plan(_task(*PLATEAU))
    assert isinstance(res, Unsolvable)
    assert "gave up after 100 evaluated states" in res.reason and "not a proof" in res.reason


@pytest.mark.skipif(not HAVE_C_CORE, reason="C core not built")
def test_default_budget_bounds_a_real_heavy_tail():
    """25-block seed 2: unbounded EHC evaluates ~700,000 states (6 s) in one plateau."""
    pair = gen.blocksworld(25, 2)
    task = _task(*pair)
    plan = FFPlanner().plan(task)
    assert plan.search == "gbfs" and plan.stats["ehc_end"] == "budget"
    assert plan.stats["ehc_evaluated"] <= EHC_WORK // len(task.operators) + 1
    assert plan.evaluated < 2 * plan.stats["ehc_evaluated"]  # best-first search: the lesser part
    check_plan(*pair, plan.actions)


def test_default_budget_scales_with_the_operators():
    task = _task(*PLATEAU)
    assert FFPlanner().budget(task) == EHC_WORK // len(task.operators)
    assert FFPlanner(ehc_budget=None).budget(task) == -1
    assert FFPlanner(ehc_budget=7).budget(task) == 7


@pytest.mark.parametrize("bad", [-1, 2.5, "none", True])
def test_bad_budget_is_refused(bad):
    with pytest.raises(ValueError, match="ehc_budget"):
        FFPlanner(ehc_budget=bad)


@pytest.mark.parametrize("n_objects", [1, 2, 3, 4, 5])
def test_budget_leaves_pickplace_plans_alone(n_objects):
    """The TAMP loop's tasks are far below the budget: same plans as unbounded FF."""
    from tamprl.domains.pickplace2d.symbolic import domain_pddl, problem_pddl

    for seed in range(10):
        task = _task(domain_pddl(n_objects), problem_pddl(n_objects, seed=seed))
        plan = FFPlanner(achievers="cover").plan(task)
        assert plan == FFPlanner(achievers="cover", ehc_budget=None).plan(task)
        assert plan.search == "ehc" and plan.stats["ehc_end"] == ""


@pytest.mark.skipif(not HAVE_C_CORE, reason="C core not built")
@pytest.mark.parametrize("n", [20, 30])
def test_best_first_search_uses_preferred_operators(n):
    """Lazy GBFS with preferred operators: ~300 evaluations at 20 blocks, ~1,000 at 30, where
    eager GBFS over all successors needed ~1.5 million at 25."""
    pair = gen.blocksworld(n, 2)
    task = _task(*pair)
    plan = FFPlanner(mode="gbfs").plan(task)
    assert plan.search == "gbfs" and plan.evaluated < 5 * len(task.operators)
    check_plan(*pair, plan.actions)


@pytest.mark.parametrize("engine", ENGINES)
def test_best_first_search_breaks_ties_as_published(engine):
    """"cover" guides best-first search badly on blocksworld (12x more evaluations at 15
    blocks), so best-first search always takes the first achiever."""
    task = _task(*gen.blocksworld(8, 1))
    assert (FFPlanner(engine, mode="gbfs", achievers="cover").plan(task)
            == FFPlanner(engine, mode="gbfs", achievers="first").plan(task))
