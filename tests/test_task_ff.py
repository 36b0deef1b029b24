"""FF plans are valid (independent checker), close to Fast Downward's, and engines agree."""

import dataclasses

import pytest

from strips_checker import PlanInvalid, check_plan
from tamprl.task import generators as gen
from tamprl.task.fast_downward import FastDownwardPlanner
from tamprl.task.ff import HAVE_C_CORE, FFPlanner
from tamprl.task.grounded import GroundOperator, GroundTask, Plan, Unsolvable
from tamprl.task.grounding import GroundingStats, ground
from tamprl.task.pddl_parser import parse_domain, parse_problem
from tamprl.task.planners import UnknownPlannerError, get_planner, plan_pddl
from task_instances import SOLVABLE, UNSOLVABLE

ENGINES = ["c", "python"] if HAVE_C_CORE else ["python"]


def _task(dtext, ptext, stats=None):
    d = parse_domain(dtext)
    return ground(d, parse_problem(ptext, d), stats)


_FF_CACHE: dict = {}


def _ff(name):
    if name not in _FF_CACHE:
        _FF_CACHE[name] = FFPlanner().plan(_task(*SOLVABLE[name]))
    return _FF_CACHE[name]


def test_c_core_is_built():
    # `pip install -e .` builds it; the pure-Python engine is only the fallback
    assert HAVE_C_CORE


@pytest.mark.parametrize("name", sorted(SOLVABLE))
def test_ff_plan_is_valid(name):
    plan = _ff(name)
    assert isinstance(plan, Plan), plan
    check_plan(*SOLVABLE[name], plan.actions)


@pytest.mark.parametrize("mode", ["gbfs", "ehc"])
@pytest.mark.parametrize("name", ["bw8-s0", "gripper4-s1", "logistics-3x4"])
def test_ff_modes_give_valid_plans(name, mode):
    plan = FFPlanner(mode=mode).plan(_task(*SOLVABLE[name]))
    assert isinstance(plan, Plan) and plan.search == mode
    check_plan(*SOLVABLE[name], plan.actions)


@pytest.mark.skipif(not HAVE_C_CORE, reason="C core not built")
@pytest.mark.parametrize("achievers", ["cover", "first"])
@pytest.mark.parametrize("mode", ["ehc+gbfs", "gbfs"])
@pytest.mark.parametrize(
    "name", ["bw5-s0", "bw8-s1", "bw10-s0", "gripper6-s1", "logistics-3x4", "logistics-2x2"]
)
def test_python_engine_matches_c(name, mode, achievers):
    task = _task(*SOLVABLE[name])
    assert FFPlanner("python", mode, achievers).plan(task) == FFPlanner("c", mode, achievers).plan(task)


@pytest.mark.parametrize("n_objects", [1, 2, 3, 4, 5])
def test_pickplace_plans_have_no_detours(n_objects):
    """One grasp, transfer and place per object: what a policy should imitate. The default
    planner gives them ("cover" achievers); "first" took detours."""
    from tamprl.domains.pickplace2d.symbolic import domain_pddl, problem_pddl

    detours = 0
    for seed in range(4):
        task = _task(domain_pddl(n_objects), problem_pddl(n_objects, seed=seed))
        plan = get_planner("ff").plan(task)
        assert len(plan.actions) == 3 * n_objects, plan.actions
        assert plan == FFPlanner().plan(task) == FFPlanner(achievers="cover").plan(task)
        detours += len(FFPlanner(achievers="first").plan(task)) > 3 * n_objects
    assert n_objects == 1 or detours > 0


def test_default_achiever_rule_is_cover():
    assert FFPlanner().cover and get_planner("ff").cover
    assert not FFPlanner(achievers="first").cover


def test_unknown_achiever_rule():
    with pytest.raises(ValueError, match="achiever"):
        FFPlanner(achievers="best")


def test_ground_attaches_csr_and_planner_ignores_stale_cache():
    # ground() precomputes the C core's arrays; a task whose operators were changed after
    # grounding must not use them
    task = _task(*SOLVABLE["bw5-s0"])
    assert "_ff_csr" in task.__dict__
    plan = FFPlanner().plan(task)
    edited = dataclasses.replace(task, operators=list(task.operators))
    edited.__dict__["_ff_csr"] = task.__dict__["_ff_csr"]
    assert FFPlanner().plan(edited) == plan  # same operator objects: cache used, same plan
    edited.operators[0] = dataclasses.replace(edited.operators[0], name="(renamed)")
    assert isinstance(FFPlanner().plan(edited), Plan)  # rebuilt from the operators
    if HAVE_C_CORE:
        assert FFPlanner("c").plan(edited) == FFPlanner("python").plan(edited)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", sorted(UNSOLVABLE))
def test_unsolvable(name, engine):
    res = FFPlanner(engine).plan(_task(*UNSOLVABLE[name]))
    assert isinstance(res, Unsolvable), res
    assert "exhausted" in res.reason


def test_relaxed_unreachable_goal_is_unsolvable_at_once():
    d, p = gen.blocksworld(3)
    p = p.replace("(:goal (and", "(:goal (and (holding b0) (holding b1)")  # only 1 hand...
    res = FFPlanner().plan(_task(d, p))
    assert isinstance(res, Unsolvable)
    d, p = gen.logistics(2, 2, seed=0)
    p = p.replace("(:goal (and", "(:goal (and (in-city apt0 city1)")  # static and false
    res = FFPlanner().plan(_task(d, p))
    assert isinstance(res, Unsolvable) and "dead end" in res.reason


def test_goal_already_true_gives_empty_plan():
    d, p = gen.blocksworld(3)
    p = p.replace("(:goal (and", "(:goal (and (handempty)").split("(:goal")[0] + "(:goal (handempty)))"
    plan = FFPlanner().plan(_task(d, p))
    assert plan == Plan([], 0, 1, "ehc")


def test_negative_goals_are_honoured():
    name = "gripper4-s1"  # odd seeds add (not (busy left)) (not (busy right))
    assert "(not (busy left))" in SOLVABLE[name][1]
    check_plan(*SOLVABLE[name], _ff(name).actions)


def test_handbuilt_ground_task():
    # the TAMP loop builds GroundTasks directly: facts p0..p3, a chain of 3 operators
    ops = [
        GroundOperator("(a)", frozenset({0}), frozenset({3}), frozenset({1}), frozenset({0})),
        GroundOperator("(b)", frozenset({1}), frozenset(), frozenset({2}), frozenset()),
        GroundOperator("(c)", frozenset({0}), frozenset(), frozenset({3}), frozenset()),
    ]
    task = GroundTask(["p0", "p1", "p2", "p3"], frozenset({0}), frozenset({2}), ops)
    for engine in ENGINES:
        assert FFPlanner(engine).plan(task).actions == ["(a)", "(b)"]
    blocked = dataclasses.replace(task, init=frozenset({0, 3}))
    for engine in ENGINES:
        assert isinstance(FFPlanner(engine).plan(blocked), Unsolvable)


def test_grounding_prunes_statics_and_unreachable():
    st = GroundingStats()
    task = _task(*SOLVABLE["logistics-3x4"], st)
    names = [o.name for o in task.operators]
    # drive-truck only inside a city (static in-city checked while binding), from != to
    assert all(n.split()[1][5] == n.split()[-1][-2] for n in names if n.startswith("(drive-truck"))
    assert not any(n.split()[2] == n.split()[3] for n in names if n.startswith("(drive-truck"))
    # in-city is static: not a fact of the grounded task
    assert not any(f.startswith("(in-city") for f in task.facts)
    # relaxed reachability: trucks can never load at another city's places
    assert st.reachable_ops < st.generated
    assert len(names) == len(set(names))
    assert all(n == n.lower() and n.startswith("(") for n in names)


def test_planner_registry():
    assert isinstance(get_planner("ff"), FFPlanner)
    assert isinstance(get_planner("fast-downward"), FastDownwardPlanner)
    with pytest.raises(UnknownPlannerError, match="unknown planner 'lama'.*ff, fast-downward"):
        get_planner("lama")


# ---- comparison with Fast Downward (lama-first): plan length ratio over a set

FD_SET = ["bw5-s0", "bw8-s0", "bw8-s1", "bw10-s1", "bw12-s0", "bw15-s0", "bw20-s2",
          "gripper4-s0", "gripper6-s1", "logistics-3x4", "logistics-3x6"]


def test_ff_length_vs_fast_downward(capsys):
    fd = FastDownwardPlanner()
    rows = []
    for name in FD_SET:
        ff_plan = _ff(name)
        fd_plan = fd.plan(*SOLVABLE[name])
        assert isinstance(fd_plan, Plan)
        check_plan(*SOLVABLE[name], fd_plan.actions)
        rows.append((name, len(ff_plan), len(fd_plan)))
    ff_total = sum(r[1] for r in rows)
    fd_total = sum(r[2] for r in rows)
    with capsys.disabled():
        print("\nFF vs Fast Downward (lama-first) plan lengths:")
        for name, a, b in rows:
            print(f"  {name:16s} ff {a:3d}  fd {b:3d}  ratio {a / b:.2f}")
        print(f"  {'total':16s} ff {ff_total:3d}  fd {fd_total:3d}  ratio {ff_total / fd_total:.2f}")
    assert ff_total <= 1.2 * fd_total


def test_fast_downward_unsolvable_and_plan_pddl():
    fd = FastDownwardPlanner()
    assert isinstance(fd.plan(*UNSOLVABLE["gripper-twice2"]), Unsolvable)
    assert isinstance(plan_pddl(FFPlanner(), *UNSOLVABLE["gripper-twice2"]), Unsolvable)


def test_checker_rejects_bad_plans():
    d, p = SOLVABLE["bw5-s0"]
    plan = _ff("bw5-s0").actions
    with pytest.raises(PlanInvalid):
        check_plan(d, p, plan[:-1])
    with pytest.raises(PlanInvalid):
        check_plan(d, p, plan[1:])
    dg, pg = SOLVABLE["gripper2-s0"]
    with pytest.raises(PlanInvalid, match="not"):  # negative precondition / equality
        check_plan(dg, pg, ["(move rooma rooma)"])


@pytest.mark.skipif(not HAVE_C_CORE, reason="C core not built")
@pytest.mark.parametrize("name", ["bw5-s0", "bw12-s1", "gripper4-s1", "logistics-3x6", "bw-cycle4"])
def test_grounding_c_helper_matches_python(name, monkeypatch):
    # the C core does the integer part of grounding; the Python fallback must agree exactly
    import tamprl.task.grounding as grounding

    d, p = {**SOLVABLE, **UNSOLVABLE}[name]
    dom = parse_domain(d)
    prob = parse_problem(p, dom)
    a = grounding.ground(dom, prob)
    monkeypatch.setattr(grounding, "_ffcore", None)
    b = grounding.ground(dom, prob)
    assert a == b
    (_, ca), (_, cb) = a.__dict__["_ff_csr"], b.__dict__["_ff_csr"]
    for j in range(0, 8, 2):
        assert list(ca[j]) == list(cb[j])
        assert [sorted(ca[j + 1][x:y]) for x, y in zip(ca[j], ca[j][1:])] == \
            [sorted(cb[j + 1][x:y]) for x, y in zip(cb[j], cb[j][1:])]


def test_auto_engine_warns_when_the_c_core_is_missing(monkeypatch):
    """A source tree without a build (a git worktree) must not fall back silently."""
    import warnings

    import tamprl.task.ff as ff

    monkeypatch.delenv("TAMPRL_FF_ENGINE", raising=False)
    monkeypatch.setattr(ff, "HAVE_C_CORE", False)
    with pytest.warns(RuntimeWarning, match=r"_ffcore is not built.*pip install -e \."):
        planner = ff.FFPlanner()
    assert planner.engine == "python"
    monkeypatch.setenv("TAMPRL_FF_ENGINE", "python")  # chosen, not fallen back to: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ff.FFPlanner().engine == "python"
