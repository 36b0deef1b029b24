"""Bad input and damaged files get exit code 2 and a message naming the file, key or
value; nothing is lost and nothing is rewritten; stdout carries only the command's
output. (Defects found on a fresh clone on another machine.)"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tamprl.cli import main

SHIPPED = "assets/checkpoints/pickplace2d/1obj.pt"
SMOKE = "recipes/pickplace2d/smoke.yaml"


def _cli(capsys, *args) -> tuple[int, str, str]:
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("args,needle", [
    (("--seed", "-5"), "--seed >= 0 and --workers in 1..64, got 100, -5 and 1"),
    (("--workers", "0"), "--workers in 1..64, got 100, 1000000 and 0"),
    (("--episodes", "0"), "--episodes must be >= 1"),
    (("--episodes", "-2"), "--episodes must be >= 1"),
    (("--targets", "corners"), "domain.targets must be one of row"),
    (("--goal-sizes", "9"), "domain.eval_goal_sizes must lie in 1..objects (1)"),
])
def test_eval_refuses_bad_flags(capsys, args, needle):
    rc, out, err = _cli(capsys, "eval", SHIPPED, *args)
    assert rc == 2 and needle in err and "Traceback" not in err and out == ""


@pytest.mark.parametrize("override,needle", [
    ("train.roundz=3", "command-line override 'train.roundz=3': unknown key train.roundz"),
    ("train.rounds=-1", "command-line override 'train.rounds=-1': train.rounds must be at least 1, got -1"),
    ("eval.episodes=0", "eval.episodes must be at least 1"),
    ("eval.seed=5", "eval.seed must be >= 1000000"),
    ("domain.objects=7", "command-line override 'domain.objects=7': domain.objects must be 1 to 5"),
    ("collect.workers=2", "runtime.kind 'inline'"),
])
def test_train_overrides_are_blamed_and_checked(capsys, tmp_path, override, needle):
    recipe = "recipes/pickplace2d/smoke-inline.yaml" if override.startswith("collect.") else SMOKE
    rc, _, err = _cli(capsys, "train", recipe, "--out", str(tmp_path / "run"), override)
    assert rc == 2 and needle in err, err
    assert "smoke" not in err.split(":")[0], err  # the override is named, not the file
    assert not (tmp_path / "run").exists()


def test_a_recipe_key_the_runtime_ignores_is_an_error(tmp_path):
    from tamprl.recipes import RecipeError, load_recipe

    bad = tmp_path / "bad.yaml"
    bad.write_text("extends: " + str(Path("recipes/pickplace2d/smoke-ray.yaml").resolve()) + "\ncollect:\n  workers: 4\n")
    with pytest.raises(RecipeError, match=r"bad.yaml: collect.workers: not read under runtime.kind 'ray'"):
        load_recipe(bad)


def test_round_line_flags_a_round_that_refined_nothing():
    from conftest import make_recipe
    from tamprl.training.reporting import round_line

    row = {"round": 1, "wall_s": 30.0, "success_rate": 0.0}
    assert "WARNING" not in round_line({**row, "refined_plans_round": 3}, make_recipe(), 3)
    assert "no plan refined" in round_line({**row, "refined_plans_round": 0}, make_recipe(), 0)


@pytest.mark.slow
def test_a_run_that_learned_nothing_exits_non_zero(capsys, tmp_path):
    """A node-runtime run whose budget ends before any plan is refined (a loaded machine,
    actors still starting) exits 6, not 0 with a success rate."""
    rc, _, err = _cli(capsys, "train", "recipes/pickplace2d/smoke-inline.yaml", "--out", str(tmp_path / "run"),
                      "--quiet", "train.time_budget_min=0.0001")
    assert rc == 6, err[-2000:]
    # the first node steps may still refine a plan inside the budget: either way no round ended
    assert "no supervision" in err or "ended no round" in err


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """One round of the smoke recipe, through the command, its output kept."""
    run = tmp_path_factory.mktemp("cli") / "smoke"
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", "train", SMOKE, "--out", str(run), "train.rounds=1"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return run, out


@pytest.mark.slow
def test_training_output_is_clean_and_small(smoke_run):
    run, out = smoke_run
    assert "Converting a tensor with requires_grad" not in out.stderr
    assert "\r" not in out.stderr  # no progress bars redrawn into a file or pipe
    assert "[INFO]" not in out.stdout and "\x1b[" not in out.stdout
    assert json.loads(out.stdout.strip().splitlines()[-1])["rounds"] == 1
    size = sum(f.stat().st_size for f in run.rglob("*") if f.is_file())
    assert size < 5_000_000, f"{size} bytes: buffers are sized to their rows, not their capacity"


@pytest.mark.slow
def test_inspect_prints_only_its_summary(smoke_run):
    run, _ = smoke_run
    out = subprocess.run([sys.executable, "-m", "tamprl.cli", "inspect", str(run / "buffers" / "motion")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.startswith(str(run / "buffers" / "motion") + ": ")
    assert "[INFO]" not in out.stdout and "\x1b[" not in out.stdout
    assert "rows per abstract action: moveto-and-grasp" in out.stdout


@pytest.mark.slow
@pytest.mark.parametrize("override,needle", [
    ("policy.kind=flat", "trained with policy.kind 'hierarchical', the recipe says 'flat'"),
    ("domain.obstacles=2", "trained with domain.obstacles 0, the recipe says 2"),
    ("buffers.capacity=300", "more than the capacity 300"),
])
def test_resuming_with_other_settings_is_refused(capsys, smoke_run, tmp_path, override, needle):
    run, _ = smoke_run
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    rc, _, err = _cli(capsys, "train", SMOKE, "--out", str(copy), override)
    assert rc == 2 and needle in err and "Traceback" not in err, err
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before  # nothing lost or rewritten


@pytest.mark.slow
def test_damaged_buffers_and_checkpoints_are_refused_by_name(capsys, smoke_run, tmp_path):
    run, _ = smoke_run
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    lidar = copy / "buffers" / "motion" / "storage" / "lidar.memmap"
    with open(lidar, "r+b") as f:
        f.truncate(1000)
    rc, _, err = _cli(capsys, "inspect", str(copy / "buffers" / "motion"))
    assert rc == 2 and "lidar.memmap" in err
    rc, _, err = _cli(capsys, "train", SMOKE, "--out", str(copy), "--resume", "train.rounds=2")
    assert rc == 2 and "lidar.memmap" in err
    assert lidar.stat().st_size == 1000  # the reader grew nothing back
    meta = copy / "buffers" / "task" / "storage" / "meta.json"
    meta.write_text("")
    rc, _, err = _cli(capsys, "inspect", str(copy / "buffers" / "task"))
    assert rc == 2 and "meta.json" in err and "Traceback" not in err
    ck = copy / "checkpoint.pt"
    ck.write_bytes(ck.read_bytes()[: os.path.getsize(ck) // 2])
    for args in (("eval", str(ck), "--episodes", "1"), ("train", SMOKE, "--out", str(copy), "--resume")):
        rc, _, err = _cli(capsys, *args)
        assert rc == 2 and "checkpoint.pt: damaged checkpoint" in err, err
