"""tools/results_2d.py --reuse: a new checkpoint costs its own episodes, not the table's."""

import pytest
import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _table(out: Path, *checkpoints: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "tools/results_2d.py"), *checkpoints, "--episodes", "2", "--out", str(out),
           "--reuse"]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)


@pytest.mark.slow
@pytest.mark.results
def test_reuse_keeps_unchanged_cells_and_drops_changed_checkpoints(tmp_path):
    mine = tmp_path / "nofeedback.pt"
    shutil.copy(ROOT / "assets/checkpoints/pickplace2d/1obj-nofeedback.pt", mine)
    out = tmp_path / "results"
    _table(out, str(mine))
    first = json.loads(out.with_suffix(".json").read_text())
    assert [(r["label"], r["episodes"]) for r in first] == [("no-feedback", 2)]

    # only the new ones are evaluated, one under a label of its own
    _table(out, "assets/checkpoints/pickplace2d/1obj.pt", "mine=assets/checkpoints/pickplace2d/1obj-ppo.pt")
    rows = json.loads(out.with_suffix(".json").read_text())
    assert sorted(r["label"] for r in rows) == ["mine", "no-feedback", "tamp-feedback"]
    assert next(r for r in rows if r["label"] == "no-feedback") == first[0]
    md = out.with_suffix(".md").read_text()
    assert "| no-feedback | " + f"{100 * first[0]['success_rate']:.1f}%" in md
    # the paper's conditions in order, then other labels, then the paper-only HIRO: the same every run
    order = [line.split(" | ")[0][2:] for line in md.splitlines() if line.startswith("| ") and "---" not in line]
    assert order[1:] == ["PPO", "flat-IL", "no-feedback", "tamp-feedback", "mine", "HIRO"]

    with open(mine, "ab") as f:  # the file changed: its cell is stale
        f.write(b"\0")
    log = _table(out, "assets/checkpoints/pickplace2d/1obj.pt").stdout
    assert "dropped" in log and "changed since" in log
    assert sorted(r["label"] for r in json.loads(out.with_suffix(".json").read_text())) == ["mine", "tamp-feedback"]


@pytest.mark.slow
def test_plot_runs_reads_run_dirs_histories_and_checkpoints(tmp_path):
    """A shipped checkpoint plots without its run directory; a bad path says what to give."""
    run = tmp_path / "run"
    run.mkdir()
    hist = [{"round": 1, "wall_s": 60.0, "refined_plans": 10, "success_rate": 0.2},
            {"round": 2, "wall_s": 120.0, "refined_plans": 25, "success_rate": 0.6}]
    (run / "history.json").write_text(json.dumps(hist))
    out = tmp_path / "plot.png"
    cmd = [sys.executable, str(ROOT / "tools/plot_runs.py"), f"{run}=dir", f"{run / 'history.json'}=file",
           "assets/checkpoints/pickplace2d/5obj-noprox-task.pt=task feedback", "--x", "both", "--out", str(out)]
    subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    bad = subprocess.run([sys.executable, str(ROOT / "tools/plot_runs.py"), str(tmp_path / "nothing"), "--out",
                          str(out)], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode != 0 and "give a run directory, a history .json or a checkpoint .pt" in bad.stderr


@pytest.mark.slow
@pytest.mark.results
def test_results_robosuite_reports_both_measures_beside_the_paper(tmp_path):
    out = tmp_path / "rs"
    cmd = [sys.executable, str(ROOT / "tools/results_robosuite.py"), "assets/checkpoints/robosuite/can.pt",
           "--episodes", "2", "--out", str(out)]
    subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)
    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert row["objects"] == "can" and row["episodes"] == 2 and 0 <= row["within_12cm_rate"] <= 1
    assert row["curve"] and row["curve_plans"]  # from the checkpoint's training history
    md = out.with_suffix(".md").read_text()
    assert "| tamp-feedback | all | full | - (88%; >= 92%)" in md  # a cell not trained yet keeps the paper's figure
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
