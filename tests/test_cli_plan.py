"""`tamprl plan` contract: JSON last line, exit codes, plot, clear errors."""

import json
import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "tamprl.cli", *args], capture_output=True, text=True, timeout=300)


def test_plan_json_and_plot(tmp_path):
    png = tmp_path / "plan.png"
    out = run("plan", "--domain", "pickplace2d", "--objects", "2", "--seed", "3", "--json", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    for key in ("solved", "executed_success", "actions", "task_replans", "refine_s", "total_s", "sco_iterations"):
        assert key in summary
    assert summary["solved"] and summary["executed_success"]
    assert len(summary["actions"]) >= 6 and all(a.startswith("(") for a in summary["actions"])
    assert summary["sco_iterations"] > 0 and summary["total_s"] >= summary["refine_s"] > 0
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_plan_is_deterministic(capsys):
    from tamprl.cli import main

    runs = []
    for _ in range(2):
        assert main(["plan", "--objects", "2", "--seed", "5", "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out.splitlines()[-1]))
    a, b = runs
    assert a["actions"] == b["actions"] and a["sco_iterations"] == b["sco_iterations"]


def test_plan_plot_has_a_legend(tmp_path):
    """The line styles, the robot's start and the objects' start and end are named."""
    from conftest import domain_2d
    from tamprl.domains.pickplace2d.plot import plot_solution
    from tamprl.tamp.run import make_solver

    domain = domain_2d(objects=2)
    problem = domain.sample_problem(3)
    sol = make_solver(domain).solve(problem, seed=3)
    fig = plot_solution(problem, sol.steps, str(tmp_path / "p.png"))
    labels = {t.get_text() for t in fig.axes[0].get_legend().get_texts()}
    assert {"moveto-and-grasp", "transfer", "place-and-retreat", "robot start"} <= labels


@pytest.mark.parametrize(
    "args,needle",
    [
        (("--objects", "9"), "domain.objects must be 1 to 5"),
        (("--objects", "0"), "domain.objects must be 1 to 5"),
        (("--objects", "two"), "domain.objects must be int, got 'two'"),
        (("--seed", "-1"), "--seed -1: problem seeds are >= 0"),
        (("--objects", "2", "nosuch=1"), "unknown key domain.nosuch"),
        (("--domain", "kitchen"), "unknown domain 'kitchen'"),
        (("--planner", "graphplan"), "unknown planner 'graphplan'"),
        (("--qp-solver", "nosuch"), "--qp-solver 'nosuch' is not installed"),
        (("--clearance", "0.4"), "domain.clearance must be in [0, 0.3)"),
    ],
)
def test_bad_input_exits_2_with_message(args, needle, capsys):
    from tamprl.cli import main

    assert main(["plan", *args]) == 2  # in process: the command's own code path, without a Python start
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_unknown_command():
    out = run("fly")
    assert out.returncode == 2 and "unknown command 'fly'" in out.stderr
