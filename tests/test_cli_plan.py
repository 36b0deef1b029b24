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


def test_plan_is_deterministic():
    a = json.loads(run("plan", "--objects", "2", "--seed", "5", "--json").stdout.splitlines()[-1])
    b = json.loads(run("plan", "--objects", "2", "--seed", "5", "--json").stdout.splitlines()[-1])
    assert a["actions"] == b["actions"] and a["sco_iterations"] == b["sco_iterations"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (("--objects", "9"), "1 to 5 objects"),
        (("--objects", "0"), "1 to 5 objects"),
        (("--domain", "kitchen"), "unknown domain 'kitchen'"),
        (("--planner", "graphplan"), "unknown planner 'graphplan'"),
        (("--qp-solver", "nosuch"), "--qp-solver 'nosuch' is not installed"),
        (("--clearance", "0.4"), "--clearance 0.4: must be in [0, 0.3)"),
    ],
)
def test_bad_input_exits_2_with_message(args, needle):
    out = run("plan", *args)
    assert out.returncode == 2
    assert needle in out.stderr
    assert "Traceback" not in out.stderr


def test_unknown_command():
    out = run("fly")
    assert out.returncode == 2 and "unknown command 'fly'" in out.stderr
