"""Failure analysis of a learned 2D policy (tools/failures_2d.py, tamprl.domains.pickplace2d.failures).

The categories and flags are checked exactly on hand-built episode traces. On real
rollouts of shipped checkpoints which seeded episode fails, and how, is the outcome of
a chaotic rollout that differs between CPUs; those tests check what holds on any CPU:
every failure gets a known category, flags and replan outcome, consistent with the
episode it describes, the counts add up, and the printed table says what the JSON says.
"""

import json
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.execute import TRANSFER_DONE_TOL
from tamprl.domains.pickplace2d.failures import (CATEGORIES, DITHER_SWITCHES, FLAGS, REPLAN_OUTCOMES, STUCK_STEPS,
                                                 TRANSFER_DETAILS, classify, replan)
from tamprl.domains.pickplace2d.features import SCHEMA_INDEX
from tamprl.domains.pickplace2d.symbolic import target_names
from tamprl.domains.pickplace2d.world import sample_problem
from tamprl.evaluation import EpisodeTrace

TOOL = [sys.executable, "tools/failures_2d.py"]
CKPT = "assets/checkpoints/pickplace2d/{}.pt"
GRASP, TRANSFER, PLACE = (SCHEMA_INDEX[s] for s in ("moveto-and-grasp", "transfer", "place-and-retreat"))


# -- the categories on hand-built traces (deterministic) --

def _obs(robot, objects, held=None, heading=0.0):
    """An observation vector of the 2D env: robot x, y, cos, sin, gripper | objects | held one-hot."""
    objects = np.asarray(objects, dtype=np.float32)
    n = len(objects)
    o = np.zeros(5 + 3 * n, dtype=np.float32)
    o[:2], o[2:4], o[4] = robot, (np.cos(heading), np.sin(heading)), held is not None
    o[5:5 + 2 * n] = objects.ravel()
    if held is not None:
        o[5 + 2 * n + held] = 1.0
    return o


def _trace(choices, observations):
    """choices: (schema, obj, targ) per step; observations: one more than choices."""
    c = np.asarray(choices, dtype=np.int64)
    assert len(observations) == len(c) + 1
    return EpisodeTrace(c[:, 0], c[:, 1:], np.stack(observations))


@pytest.fixture(scope="module")
def problem():
    p = sample_problem(2, 1_000_000)
    assert set(p.goal) == {"can0", "can1"}
    return p


def _target(problem, obj: int) -> tuple[int, np.ndarray]:
    """The index and position of object ``obj``'s goal target."""
    t = target_names().index(problem.goal[f"can{obj}"])
    return t, problem.world.targets[t]


def test_a_robot_stuck_on_a_grasp_that_pushed_an_object_and_stood_still(problem):
    objs = problem.world.obj_pos.copy()
    robot = problem.world.robot[:2].copy()
    obs = []
    for k in range(101):
        moved = objs.copy()
        moved[1] += np.array([0.05, 0.0]) * np.clip(k - 20, 0, 20)  # can1 pushed 1.0 over steps 20-40
        obs.append(_obs(robot + np.array([0.05, 0.0]) * min(k, 40), moved))  # the robot stands still after 40
    out = classify(_trace([(GRASP, 0, -1)] * 100, obs), problem, 2)
    assert out["category"] == "stuck in moveto-and-grasp"
    assert out["flags"] == ["pushed", "stood still at the end"]
    assert out["switches_at_end"] == 0 and out["detail"] is None and out["gap_to_target"] is None
    assert out["last_runs"] == [("moveto-and-grasp", [0, -1], 100)]
    assert (out["placed_at_end"], out["goal_objects"]) == (0, 2)


def test_flipping_between_actions_is_dithering(problem):
    objs = problem.world.obj_pos.copy()
    robot = problem.world.robot[:2].copy()
    choices = [(GRASP, k % 2, -1) for k in range(80)]
    obs = [_obs(robot + np.array([0.0, 0.02]) * k, objs) for k in range(81)]  # moving all along
    out = classify(_trace(choices, obs), problem, 2)
    assert out["category"] == "dithering" and out["switches_at_end"] == 59 >= DITHER_SWITCHES
    assert out["flags"] == [] and out["detail"] is None
    assert [r[2] for r in out["last_runs"]] == [1, 1, 1, 1]


def test_a_stuck_transfer_says_whose_fault_it_is(problem):
    """At the target with no switch to place (π_hi's fault), or stopped short (π_lo's);
    a transfer that runs toward a target the goal does not name for its object is flagged."""
    t, at = _target(problem, 0)
    wrong = (t + 1) % geo.N_TARGETS
    for targ, end, detail, flags in (
        (wrong, problem.world.targets[wrong] + np.array([0.05, 0.0]), TRANSFER_DETAILS[0],
         ["stood still at the end", "carried an object to a wrong target"]),
        (t, at + np.array([0.0, -1.0]), TRANSFER_DETAILS[1], ["stood still at the end"]),
    ):
        objs = problem.world.obj_pos.copy()
        objs[0] = end
        grasp = end - np.array([geo.GRASP_OFFSET, 0.0])
        obs = [_obs(grasp, objs, held=0) for _ in range(81)]
        out = classify(_trace([(TRANSFER, 0, targ)] * 80, obs), problem, 2)
        assert out["category"] == "stuck in transfer" and out["detail"] == detail
        assert out["flags"] == flags
        assert abs(out["gap_to_target"] - np.linalg.norm(end - problem.world.targets[targ])) < 1e-5
        assert (out["gap_to_target"] < TRANSFER_DONE_TOL) == (detail == TRANSFER_DETAILS[0])


def test_picking_a_placed_object_up_again_is_flagged_and_a_short_run_is_slow(problem):
    t, at = _target(problem, 0)
    objs = problem.world.obj_pos.copy()
    objs[0] = at  # placed on its target
    robot = at - np.array([geo.GRASP_OFFSET + 0.3, 0.0])
    choices = [(PLACE, 0, t)] * 10 + [(GRASP, 0, -1)] * 30
    obs = [_obs(robot + np.array([0.0, 0.03]) * k, objs, held=0 if k > 10 else None) for k in range(41)]
    out = classify(_trace(choices, obs), problem, 2)
    assert out["category"] == "slow" and out["switches_at_end"] == 1
    assert out["flags"] == ["regrasped a placed object"]
    assert out["placed_at_end"] == 1
    assert out["last_runs"] == [("place-and-retreat", [0, t], 10), ("moveto-and-grasp", [0, -1], 30)]


def test_replan_from_a_start_state_solves_and_executes(solver_2d):
    """The replan reads the end state off the trace's last observation: from a
    problem's own start state it is the problem itself, which the solver solves (the
    same deterministic plan as tamprl plan)."""
    problem = sample_problem(1, 3)
    w = problem.world
    obs = _obs(w.robot[:2], w.obj_pos, heading=w.robot[2])
    trace = _trace([(GRASP, 0, -1)], [obs, obs])
    assert replan(trace, problem, 1, solver_2d) == "solved and executed"


# -- the tool on real rollouts of shipped checkpoints --

def _run_tool(*args, timeout=300):
    """(the JSON line as a dict, stdout) of a successful tools/failures_2d.py --json run."""
    out = subprocess.run([*TOOL, *args, "--json"], capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stdout


def _table(stdout: str) -> dict[str, int]:
    """The printed table: row label -> its episode count."""
    rows = {}
    for line in stdout.splitlines():
        if len(line) > 46 and not line.startswith(("#", "{", "  seed", "failure ")):
            rows[line[:46].rstrip()] = int(line[46:].split()[0])
    return rows


def _check_consistent(res: dict, stdout: str, episodes: int, seed: int) -> list[dict]:
    """What holds of the tool's output on any CPU, whichever episodes fail: the failed
    episodes' count makes the success rate, each one's category agrees with the
    abstract-action runs it reports, the totals are the rows' counts, and the table says
    what the JSON says. Returns the failed rows."""
    failed = res["failed"]
    assert (res["episodes"], res["seed"]) == (episodes, seed)
    assert abs(res["success_rate"] - (episodes - len(failed)) / episodes) < 1e-9
    seeds = [f["seed"] for f in failed]
    assert seeds == sorted(set(seeds)) and all(seed <= s < seed + episodes for s in seeds)
    for f in failed:
        cat, last = f["category"], f["last_runs"][-1]
        assert cat in CATEGORIES and set(f["flags"]) <= set(FLAGS), f
        assert len(f["flags"]) == len(set(f["flags"])) and 0 <= f["placed_at_end"] <= f["goal_objects"], f
        assert (cat == "dithering") == (f["switches_at_end"] >= DITHER_SWITCHES), f
        if cat.startswith("stuck in "):
            assert last[0] == cat[len("stuck in "):] and last[2] >= STUCK_STEPS, f
        if cat == "slow":
            assert last[2] < STUCK_STEPS, f
        assert (f["detail"] is not None) == (cat == "stuck in transfer") == (f["gap_to_target"] is not None), f
        if f["detail"] is not None:
            assert f["detail"] in TRANSFER_DETAILS, f
            assert (f["detail"] == TRANSFER_DETAILS[0]) == (f["gap_to_target"] < TRANSFER_DONE_TOL), f
    assert res["categories"] == dict(Counter(f["category"] for f in failed))
    assert res["flags"] == dict(Counter(x for f in failed for x in f["flags"]))
    assert res["transfer_details"] == dict(Counter(f["detail"] for f in failed if f["detail"]))
    table = _table(stdout)
    assert all(table[c] == res["categories"].get(c, 0) for c in CATEGORIES), table
    assert all(table[f"(flag) {x}"] == res["flags"].get(x, 0) for x in FLAGS), table
    assert all(table[f"  transfer: {d}"] == res["transfer_details"].get(d, 0) for d in TRANSFER_DETAILS), table
    assert f"success {100 * res['success_rate']:.1f}% ({len(failed)} failed)" in stdout
    assert "% of failed" in stdout
    if res["replan"] is None:
        assert not any("replan" in f for f in failed) and not any(k.startswith("(replan") for k in table)
    else:
        assert all(f.get("replan") in REPLAN_OUTCOMES for f in failed), failed
        assert res["replan"] == dict(Counter(f["replan"] for f in failed))
        assert sum(res["replan"].values()) == len(failed)
        assert all(table[f"(replan from the end) {r}"] == res["replan"].get(r, 0) for r in REPLAN_OUTCOMES), table
    return failed


@pytest.mark.results
@pytest.mark.slow
def test_failures_tool_names_how_episodes_fail():
    # The shipped 2-object tamp-feedback policy (early) on seeds 2000075-2000077, of
    # which (on the CPU they were inspected on) 75 pushed both objects into the wall and
    # never grasped, 77 flipped between placing the first object and going for the second.
    res, stdout = _run_tool(CKPT.format("2obj-tamp-early"), "--episodes", "3", "--seed", "2000075")
    failed = _check_consistent(res, stdout, 3, 2000075)
    assert res["replan"] is None and res["targets"] == "row" and res["goal_sizes"] is None
    assert all(f["goal_objects"] == 2 for f in failed)
    assert len(failed) <= 3 and 0.0 <= res["distance_reduced"] <= 100.0


def test_failures_tool_refuses_a_flat_policy(tmp_path, monkeypatch):
    """The tool run in this process (its imports are loaded already: a subprocess spends
    seconds on them): it exits with the message, before any rollout."""
    import os
    import runpy

    import torch

    from conftest import make_recipe
    from tamprl.policies.kinds import build_policy

    r = make_recipe(objects=1, policy={"kind": "flat"})
    ck = tmp_path / "flat.pt"
    torch.save({"recipe": r.to_dict(), "policy": build_policy(r).state_dict()}, ck)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # the tool sets them if unset
        monkeypatch.setenv(var, os.environ.get(var, "1"))
    monkeypatch.setattr(sys, "argv", ["failures_2d.py", str(ck), "--episodes", "1"])
    with pytest.raises(SystemExit) as exit_:
        runpy.run_path("tools/failures_2d.py", run_name="__main__")
    assert exit_.value.code not in (0, None) and "only hierarchical checkpoints" in str(exit_.value.code)


@pytest.mark.results
@pytest.mark.slow
def test_failures_tool_says_whose_fault_a_stuck_transfer_is():
    # The shipped 2-object no-feedback policy has only seen targets above the objects:
    # with the targets at the edges its transfers stall (10 of 10 stuck in transfer on
    # seeds 2000000-2000009 where measured). Whether each stalls at the target (π_hi
    # not switching to place) or short of it (π_lo) differs between CPUs: the detail must
    # agree with the reported gap (the categories test above holds the rule exactly).
    res, stdout = _run_tool(CKPT.format("2obj-nofeedback"), "--episodes", "3", "--seed", "2000000",
                            "--targets", "edges")
    failed = _check_consistent(res, stdout, 3, 2000000)
    assert res["targets"] == "edges"
    assert len(failed) >= 2  # a majority fails at moved targets
    assert sum(res["transfer_details"].values()) == res["categories"].get("stuck in transfer", 0) >= 1
    assert sum(1 for f in failed if f["category"] == "stuck in transfer") >= 1


@pytest.mark.results
@pytest.mark.slow
def test_failures_tool_takes_held_out_goal_sizes():
    # The shipped full-goal 5-object policy, given goals that name 2 of the objects.
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    ckpt = CKPT.format("5obj-tamp-early")
    _, recipe = load_policy(ckpt)
    test = domain_for_test(recipe, {"eval_goal_sizes": [2]})
    assert all(len(test.sample_problem(s, evaluation=True).goal) == 2 for s in (2000000, 2000001))
    res, stdout = _run_tool(ckpt, "--episodes", "2", "--seed", "2000000", "--goal-sizes", "2")
    failed = _check_consistent(res, stdout, 2, 2000000)
    assert res["goal_sizes"] == [2] and all(f["goal_objects"] == 2 for f in failed)
    assert "goal sizes 2" in stdout
    out = subprocess.run([*TOOL, ckpt, "--episodes", "1", "--goal-sizes", "6"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode != 0 and "--goal-sizes 6: sizes must lie in 1..5" in out.stderr


@pytest.mark.results
@pytest.mark.slow
def test_failures_tool_replans_from_where_a_failed_episode_ended():
    """--replan asks the TAMP solver for a plan from each failed episode's end state and
    runs it in MuJoCo. Which outcome an end state gets depends on where a chaotic
    rollout ended (it differs between CPUs), so the test asks that every failure gets
    one of the known outcomes and the counts add up. The 2-object policy trained on the
    target row fails at the edges (0 of 10 solved where measured), so there are failures
    to replan from on any CPU."""
    res, stdout = _run_tool(CKPT.format("2obj"), "--episodes", "3", "--seed", "2000000", "--targets", "edges",
                            "--replan")
    failed = _check_consistent(res, stdout, 3, 2000000)
    assert len(failed) >= 2 and res["replan"] is not None
    assert "(replan from the end) solved and executed" in stdout
    for f in failed:  # the table's "replan:" note of each failure printed in full
        assert f"  seed {f['seed']}: {f['category']}" in stdout and f"replan: {f['replan']}" in stdout


PAIRED = [sys.executable, "tools/paired_2d.py"]


def _arm(path, failed_seeds, episodes=6, seed=2000023):
    """A failures_2d --json output (a table line, then the JSON) failing these seeds."""
    row = {"episodes": episodes, "seed": seed, "success_rate": 1 - len(failed_seeds) / episodes,
           "failed": [{"seed": s} for s in failed_seeds]}
    path.write_text("# table\n" + json.dumps(row) + "\n")
    return path


def test_paired_tool_compares_arms_on_the_same_seeds(tmp_path):
    motion = _arm(tmp_path / "motion.json", [2000028])
    none = _arm(tmp_path / "none.json", [2000025, 2000028])
    out = subprocess.run([*PAIRED, f"motion={motion}", f"none={none}"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    # 1 fails under both, 0 only under motion, 1 only under none: +1/6, paired se sqrt(5/216)
    assert out.stdout.split()[-8:] == ["motion", "none", "1", "0", "1", "16.67", "15.21", "1.10"]
    assert ["motion", "5", "83.33%"] in [line.split() for line in out.stdout.splitlines()]
    # another block of seeds is not the same problems
    moved = _arm(tmp_path / "moved.json", [2000125], seed=2000100)
    out = subprocess.run([*PAIRED, f"motion={motion}", f"none={moved}"], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "a paired comparison needs the same problems" in out.stderr


@pytest.mark.results
@pytest.mark.slow
def test_paired_tool_reads_the_failures_tool_output(tmp_path):
    # The matched 5-object arms without task feedback on seeds 2000023-2000028: the
    # paired counts are those of the two outputs' failed seeds, whichever they are.
    files, failed = {}, {}
    for arm in ("motion", "nofeedback"):
        res, stdout = _run_tool(CKPT.format(f"5obj-{arm}"), "--episodes", "6", "--seed", "2000023")
        failed[arm] = {f["seed"] for f in _check_consistent(res, stdout, 6, 2000023)}
        files[arm] = tmp_path / f"{arm}.json"
        files[arm].write_text(stdout)
    out = subprocess.run([*PAIRED, f"motion={files['motion']}", f"none={files['nofeedback']}"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    a, b = failed["motion"], failed["nofeedback"]
    counts = out.stdout.split()[-6:-3]
    assert counts == [str(len(a & b)), str(len(a - b)), str(len(b - a))], out.stdout
    assert float(out.stdout.split()[-3]) == pytest.approx(100 * (len(b - a) - len(a - b)) / 6, abs=0.01)
