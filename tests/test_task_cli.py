"""`python -m tamprl.task.cli DOMAIN PROBLEM [--planner ...]`: output and exit codes."""

import subprocess
import sys

import pytest

from strips_checker import check_plan
from task_instances import SOLVABLE, UNSOLVABLE


def _write(tmp_path, name, pair):
    d, p = tmp_path / f"{name}-domain.pddl", tmp_path / f"{name}-problem.pddl"
    d.write_text(pair[0])
    p.write_text(pair[1])
    return str(d), str(p)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tamprl.task.cli", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("planner", ["ff", "fast-downward"])
def test_solved(tmp_path, planner):
    pair = SOLVABLE["logistics-3x4"]
    r = _cli(*_write(tmp_path, "log", pair), "--planner", planner)
    assert r.returncode == 0, r.stderr
    plan = r.stdout.splitlines()
    assert plan and all(s.startswith("(") and s.endswith(")") for s in plan)
    check_plan(*pair, plan)
    assert "planning time:" in r.stderr and " ms" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("planner", ["ff", "fast-downward"])
def test_unsolvable_exit_3(tmp_path, planner):
    r = _cli(*_write(tmp_path, "u", UNSOLVABLE["gripper-twice2"]), "--planner", planner)
    assert r.returncode == 3, r.stderr
    assert r.stdout == ""


def test_malformed_exit_2(tmp_path):
    d, p = _write(tmp_path, "bad", SOLVABLE["bw5-s0"])
    with open(d, "a") as f:
        f.write(")")
    r = _cli(d, p)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and d in lines[0] and "unbalanced" in lines[0], r.stderr
    d2, p2 = _write(tmp_path, "bad2", SOLVABLE["bw5-s0"])
    with open(p2, "w") as f:
        f.write(SOLVABLE["bw5-s0"][1].replace("(:init ", "(:init (on b0 nothere) "))
    r = _cli(d2, p2, "--planner", "fast-downward")  # Fast Downward's own parser refuses it
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert p2 in lines[0] and "input error" in lines[0] and "nothere" in lines[0], r.stderr


def test_missing_file_and_unknown_planner_exit_2(tmp_path):
    d, p = _write(tmp_path, "ok", SOLVABLE["bw3-s0"])
    r = _cli(d, str(tmp_path / "missing.pddl"))
    assert r.returncode == 2 and "missing.pddl" in r.stderr and "Traceback" not in r.stderr
    r = _cli(d, p, "--planner", "graphplan")
    assert r.returncode == 2 and "unknown planner 'graphplan'" in r.stderr
    r = _cli(d)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_in_process_entry_point(tmp_path, capsys):
    from tamprl.task.cli import task_plan_main

    d, p = _write(tmp_path, "g", SOLVABLE["gripper2-s0"])
    assert task_plan_main([d, p]) == 0
    out = capsys.readouterr()
    check_plan(*SOLVABLE["gripper2-s0"], out.out.splitlines())
    assert task_plan_main([d, p, "--planner", "nope"]) == 2


def test_fast_downward_reads_what_the_parser_refuses(tmp_path):
    """A universally quantified goal: outside tamprl's fragment, inside Fast Downward's."""
    dom, prob = SOLVABLE["bw5-s0"]
    quantified = (dom.replace(":typing)", ":typing :universal-preconditions)"),
                  prob.split("(:goal")[0] + "(:goal (forall (?b - block) (ontable ?b))))\n")
    d, p = _write(tmp_path, "forall", quantified)
    r = _cli(d, p)
    assert r.returncode == 2 and "universal-preconditions" in r.stderr
    r = _cli(d, p, "--planner", "fast-downward")
    assert r.returncode == 0, r.stderr
    blocks = [f"b{i}" for i in range(5)]
    explicit = prob.split("(:goal")[0] + f"(:goal (and {' '.join(f'(ontable {b})' for b in blocks)})))\n"
    check_plan(dom, explicit, r.stdout.splitlines())


@pytest.mark.parametrize("n_objects", [2, 3])
def test_default_tie_break_gives_short_pickplace_plans(tmp_path, n_objects):
    """The 2D domain's own PDDL: 3 actions per object, as Fast Downward (with "first", FF
    moved can0 to targ0 and then to its target: 9 actions for 2 objects)."""
    from tamprl.domains.pickplace2d.symbolic import domain_pddl, problem_pddl

    pair = (domain_pddl(n_objects), problem_pddl(n_objects, seed=0))
    d, p = _write(tmp_path, "pp", pair)
    r = _cli(d, p)
    assert r.returncode == 0, r.stderr
    plan = r.stdout.splitlines()
    check_plan(*pair, plan)
    assert len(plan) == 3 * n_objects
    assert _cli(d, p, "--achievers", "cover").stdout.splitlines() == plan
