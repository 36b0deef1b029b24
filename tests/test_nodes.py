"""Task, motion and training nodes; the inline and Ray runtimes (real FF, SCO, MuJoCo, Ray)."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from conftest import domain_2d, make_recipe
from tamprl.data import buffers as B
from tamprl.nodes import MotionNode, PriorityQueue, TaskNode, TaskRequest, WeightStore
from tamprl.recipes import load_recipe


SMOKE_CAPACITY = 50_000  # the smoke recipes' buffers.capacity

def test_priority_queue_order_and_bound():
    q = PriorityQueue(maxsize=3)
    assert q.pop() is None
    assert q.push(1, "b") and q.push(0, "a") and q.push(1, "c")
    assert not q.push(0, "dropped") and q.size() == 3
    assert [q.pop(), q.pop(), q.pop()] == ["a", "b", "c"]


def test_task_and_motion_nodes_fill_the_datasets():
    recipe = make_recipe(objects=2)
    q_task, q_motion = PriorityQueue(), PriorityQueue()
    task_rb, motion_rb = B.make_buffer(20_000), B.make_buffer(20_000)
    task = TaskNode(recipe.make_domain(), q_task, q_motion, seed=0, sample_prob=0.0)
    motion = MotionNode(recipe, q_task, q_motion, task_rb, motion_rb, seed=0)
    assert motion.step() == {"idle": 1}
    assert task.step() == {"planned": 1} and q_motion.size() == 1
    out = motion.step()
    assert out["refined"] == 1 and out["transitions"] > 50
    assert len(task_rb) == len(motion_rb) == out["transitions"]
    assert set(task_rb[: len(task_rb)]["task"].unique().tolist()) == {0, 1, 2}


def test_refinement_failure_goes_back_to_the_task_queue_with_fluents():
    """can0 inside a ring of four objects: its grasp cannot be refined; the request
    returns to Q_task with (obstructs ...) fluents, and the next plan moves a ring
    object first; that plan refines and executes."""
    import numpy as np

    from tamprl.domains.pickplace2d.world import PickPlaceProblem, World

    c = np.array([0.0, -3.0])
    ring = [c + np.array([np.cos(a), np.sin(a)]) for a in np.pi / 4 + np.arange(4) * np.pi / 2]
    world = World(np.array([0.0, -8.0, np.pi / 2]), np.array([c] + ring))
    problem = PickPlaceProblem(world, {"can0": "targ3"}, 0)
    q_task, q_motion = PriorityQueue(), PriorityQueue()
    task = TaskNode(domain_2d(objects=5), q_task, q_motion, seed=0, sample_prob=0.0)
    motion = MotionNode(make_recipe(objects=5), q_task, q_motion, B.make_buffer(10_000), B.make_buffer(10_000), seed=0)
    q_task.push(0, TaskRequest(problem, world.copy()))
    task.step()
    assert q_motion.size() == 1 and motion.step() == {"failed": 1}
    back = q_task.pop()
    assert back.replans == 1 and any(f.startswith("(obstructs ") for f in back.extra)
    q_task.push(0, back)
    for _ in range(6):  # plan, refine; more fluents may be learned on the way
        task.step()
        out = motion.step()
        if out.get("refined"):
            break
    assert out.get("refined") == 1 and out["transitions"] > 0


def test_motion_feedback_uses_the_published_weights():
    from tamprl.training.checkpoints import load_policy

    policy, recipe = load_policy("assets/checkpoints/pickplace2d/2obj-nofeedback.pt")
    weights = WeightStore()
    q_task, q_motion = PriorityQueue(), PriorityQueue()
    motion = MotionNode(recipe, q_task, q_motion, B.make_buffer(5000), B.make_buffer(5000), seed=1, weights=weights,
                        feedback=True, feedback_after=1)
    TaskNode(recipe.make_domain(), q_task, q_motion, seed=1, sample_prob=0.0).step()
    msg = q_motion.pop()
    q_motion.push(0, msg)
    assert motion._warm_start() is None  # nothing published yet: cold
    weights.publish(policy.state_dict())
    out = motion.step()
    assert out.get("refined") == 1 and motion.stats["warm_actions"] == motion.stats["actions"] == len(msg.plan)


# Ray lowers its workers' priority to nice 15 (its worker_niceness). Beside any other
# work at the default priority (a test suite on the same cores, a busy loop) the
# actors then get a few percent of a core: the training actor took 3 minutes to start
# beside two busy loops, and rounds of 0.4 to 1.6 minutes (wall time) delivered no
# plan at all. The test runs keep Ray's workers at the driver's priority.
TRAIN_ENV = {**os.environ, "RAY_worker_niceness": "0"}


def _loaded(minutes: float) -> float:
    """A round's wall-clock minutes scaled by how loaded the machine is (the 1-minute
    load average per core, from 1 to 4 times): a round is wall time, the work in it CPU time."""
    per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    return round(minutes * min(max(per_core, 1.0), 4.0), 2)


def _train(recipe, run, *extra, timeout=400):
    args = [sys.executable, "-m", "tamprl.cli", "train", recipe, "--out", str(run), "--quiet", *extra]
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=TRAIN_ENV)


@pytest.mark.slow
def test_inline_runtime_trains_and_resumes(tmp_path):
    run = tmp_path / "run"
    over = ["train.rounds=1", f"runtime.round_min={_loaded(0.2)}", "eval.episodes=2"]
    out = _train("recipes/pickplace2d/smoke-inline.yaml", run, *over)
    assert out.returncode == 0, out.stderr
    hist = json.loads((run / "history.json").read_text())
    assert hist[0]["refined_plans"] > 0 and hist[0]["motion_buffer"] == hist[0]["transitions"]
    assert hist[0]["weights_version"] >= 1
    out = _train("recipes/pickplace2d/smoke-inline.yaml", run, "--resume", "train.rounds=2",
                 f"runtime.round_min={_loaded(0.2)}", "eval.episodes=2")
    assert out.returncode == 0, out.stderr
    hist = json.loads((run / "history.json").read_text())
    assert len(hist) == 2 and hist[1]["motion_buffer"] > hist[0]["motion_buffer"]
    out = _train("recipes/pickplace2d/smoke-inline.yaml", tmp_path / "none", "--resume")
    assert out.returncode == 2 and "does not exist" in out.stderr


POLISH_BATCH = 32  # one refined 1-object plan holds a batch


def _train_one_collecting_round(recipe, root, over, round_min: float, tries: int = 3):
    """``tamprl train`` with one collecting round of ``round_min`` minutes, the round
    doubled (in a fresh run directory) while it delivered less than a batch to polish on.

    A round's clock is wall time, and Ray's actors start inside it: beside two busy
    loops on 2 cores, even at the driver's priority (``TRAIN_ENV``), starting the task,
    motion and exploration actors took all of a 0.4-minute round. A run that delivers
    no plan exits 6 (no supervision); with fewer rows than a batch the polish is
    skipped. Neither says anything about the polish, so the round (from a length scaled
    by the load) is doubled until it delivers what the test is about; on an idle
    machine the first try does. Returns (run dir, result)."""
    for attempt in range(tries):
        run = root / f"run{attempt}"
        minutes = min(round_min * 2 ** attempt, 3.0)
        out = _train(recipe, run, *over, f"runtime.round_min={minutes:.2f}", timeout=300 + 120 * minutes)
        if out.returncode == 6:  # nothing at all: the planners were still starting
            assert "learned from no supervision" in out.stderr, out.stderr[-2000:]
            continue
        assert out.returncode == 0, out.stderr[-2000:]
        last = json.loads((run / "history.json").read_text())[-1]
        if last["polish_steps"] > 0:
            return run, out
        # skipped: fewer rows than a batch (and only then)
        assert min(last["task_buffer"], last["motion_buffer"]) < POLISH_BATCH, last
    pytest.fail(f"{recipe}: {tries} collecting rounds from {round_min} min up delivered less than a batch")


@pytest.mark.slow
@pytest.mark.parametrize("recipe", [
    "recipes/pickplace2d/smoke-inline.yaml",
    pytest.param("recipes/pickplace2d/smoke-ray.yaml", marks=pytest.mark.ray),
], ids=["smoke-inline", "smoke-ray"])
def test_polish_trains_alone_at_the_end_and_keeps_the_policy_before(tmp_path, recipe):
    """train.polish_min: after the collecting rounds, training alone with decaying rates
    ends the run in one more row; nothing collected is lost, the learning rates are the
    recipe's again in the checkpoint, and a resume does not polish twice."""
    from tamprl.training.checkpoints import BEFORE_POLISH, CHECKPOINT, load_policy

    if "ray" in recipe:
        pytest.importorskip("ray")
    over = ["train.rounds=1", "eval.episodes=2", "train.polish_min=0.1", f"train.batch_size={POLISH_BATCH}",
            "train.time_budget_min=10"]
    run, out = _train_one_collecting_round(recipe, tmp_path, over, _loaded(0.4 if "ray" in recipe else 0.2))
    hist = json.loads((run / "history.json").read_text())
    assert [r["round"] for r in hist] == [1, 2] and "polish_steps" not in hist[0]
    last = hist[-1]
    assert last["polish_steps"] > 0 and last["polish_steps"] % 100 == 0 and last["polish_s"] >= 6.0
    assert last["train_steps"] >= hist[0]["train_steps"] + last["polish_steps"]
    assert last["wall_s"] >= hist[0]["wall_s"] + last["polish_s"] - 1.0
    saved = min(last["transitions"], SMOKE_CAPACITY)  # a fast machine may fill the ring
    assert len(B.load_buffer(run / "buffers" / "motion", SMOKE_CAPACITY)) == saved == last["motion_buffer"]
    before, _ = load_policy(run / BEFORE_POLISH)
    after, recipe_ = load_policy(run / CHECKPOINT)
    assert any(not torch.equal(a, b) for a, b in zip(before.state_dict().values(), after.state_dict().values()))
    state = torch.load(run / CHECKPOINT, weights_only=False)
    assert state["motion_opt"]["param_groups"][0]["lr"] == recipe_.train.motion_lr
    assert state["task_opt"]["param_groups"][0]["lr"] == recipe_.train.task_lr
    if "inline" in recipe:  # a resumed polished run does not polish again
        out = _train(recipe, run, "--resume", *over)
        assert out.returncode == 0, out.stderr[-2000:]
        assert json.loads((run / "history.json").read_text()) == hist
        # the offline tool polishes the finished run again without writing to it
        before_bytes = (run / CHECKPOINT).read_bytes()
        out = subprocess.run([sys.executable, "tools/polish_offline.py", str(run), "--steps", "150", "--episodes", "2",
                              "--json"], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        res = json.loads(out.stdout.strip().splitlines()[-1])
        assert res["steps"] == 150 and res["episodes"] == 2
        assert (run / CHECKPOINT).read_bytes() == before_bytes
        assert json.loads((run / "history.json").read_text()) == hist


def _age_s(pid: str) -> float:
    out = subprocess.run(["ps", "-o", "etimes=", "-p", pid], capture_output=True, text=True).stdout.strip()
    return float(out) if out else float("inf")


def _cmdline(pid: str) -> str:
    return subprocess.run(["ps", "-o", "args=", "-p", pid], capture_output=True, text=True).stdout.strip()


def _run_actors(title: str, since: float) -> list[str]:
    """This run's Ray actor processes titled ``title`` (Ray titles a process after the
    method it runs): those started after ``since`` (another Ray may be winding down)."""
    out = subprocess.run(["pgrep", "-f", f"ray::{title}"], capture_output=True, text=True).stdout.split()
    return [pid for pid in out if _age_s(pid) < time.time() - since]


# The kills, in order: (process title, seconds it must have lived, excluding titles).
# A motion actor as it refines; the training actor as it trains; the training actor in a
# round's end (the evaluation and checkpoint), which the driver does not wait for.
KILLS = (("MotionActor", 3.0, ()), ("TrainingActor", 3.0, ("end_round",)), ("TrainingActor.end_round", 0.5, ()))


@pytest.mark.slow
@pytest.mark.ray
def test_ray_runtime_survives_killed_nodes(tmp_path):
    """SIGKILL a motion actor, then the training actor that holds the buffers while it
    trains, then again in a round's end, all in one run: the run completes, the round the
    last kill cut short is evaluated and checkpointed once, and the saved buffers hold
    every transition the motion nodes reported. Then the run resumes for one more round."""
    pytest.importorskip("ray")
    run = tmp_path / "run"
    minutes = _loaded(0.2)  # a round; the budget leaves room for 4 and a resumed 5th
    args = [sys.executable, "-m", "tamprl.cli", "train", "recipes/pickplace2d/smoke-ray.yaml", "--out", str(run), "--quiet",
            "train.rounds=4", f"runtime.round_min={minutes}", "eval.episodes=30",  # a round's end long enough to hit
            "runtime.motion_nodes=2", "train.time_budget_min=30"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=TRAIN_ENV)
    t_start = time.time()
    deadline = time.time() + 150 + 4 * 60 * minutes
    done, seen = [], None
    while time.time() < deadline and proc.poll() is None and len(done) < len(KILLS):
        title, lived, exclude = KILLS[len(done)]
        time.sleep(0.2 if lived < 1 else 0.5)
        ps = [pid for pid in _run_actors(title, t_start)
              if not any(x in _cmdline(pid) for x in exclude)]
        if not ps:
            continue
        seen = seen or time.time()
        if time.time() - seen < lived:  # let the actor work a little first
            continue
        try:
            os.kill(int(ps[0]), signal.SIGKILL)
            done.append(title)
            seen = None
        except ProcessLookupError:
            pass
    out, err = proc.communicate(timeout=300 + 5 * 60 * minutes)
    assert [k[0] for k in KILLS] == done, f"killed only {done}"
    assert proc.returncode == 0, err[-2000:]
    hist = json.loads((run / "history.json").read_text())
    assert [r["round"] for r in hist] == [1, 2, 3, 4]  # the round a kill cut short was evaluated once
    assert hist[-1]["refined_plans"] > 0 and hist[-1]["motion_nodes"] == 2
    assert hist[-1]["restarts"] >= 2  # the motion actor's, and the training actor's (its two kills may be one restart)
    # every reported transition is saved, up to the recipe's capacity (a fast machine fills it and the ring wraps)
    saved = min(hist[-1]["transitions"], SMOKE_CAPACITY)
    assert len(B.load_buffer(run / "buffers" / "motion", SMOKE_CAPACITY)) == saved
    # a restarted training actor counts on from what the driver saw (no step or version count goes back)
    for key in ("train_steps", "weights_version", "refined_plans"):
        seq = [r[key] for r in hist]
        assert seq == sorted(seq), (key, seq)
    # a Ray run resumes: buffers reloaded, totals count on from the last round
    out = _train("recipes/pickplace2d/smoke-ray.yaml", run, "--resume", "train.rounds=5",
                 f"runtime.round_min={_loaded(0.25)}", "eval.episodes=2", "runtime.motion_nodes=2",
                 "train.time_budget_min=30", timeout=300 + 4 * 60 * _loaded(0.25))
    assert out.returncode == 0, out.stderr[-2000:]
    assert "resuming" in out.stderr
    more = json.loads((run / "history.json").read_text())
    assert len(more) == 5 and more[4]["refined_plans"] > hist[-1]["refined_plans"]
    assert more[4]["train_steps"] >= hist[-1]["train_steps"]
    assert len(B.load_buffer(run / "buffers" / "motion", SMOKE_CAPACITY)) == min(more[4]["transitions"], SMOKE_CAPACITY)


def test_recipe_runtime_errors(tmp_path):
    from tamprl.recipes import RecipeError

    bad = tmp_path / "r.yaml"
    bad.write_text("runtime:\n  kind: spark\n")
    with pytest.raises(RecipeError, match="runtime.kind"):
        load_recipe(bad)
    bad.write_text("feedback:\n  task: true\n")  # task feedback needs the node runtime
    with pytest.raises(RecipeError, match="feedback.task"):
        load_recipe(bad)
    bad.write_text("policy:\n  kind: flat\nfeedback:\n  motion: true\n")  # feedback rolls π_lo / reads π_hi
    with pytest.raises(RecipeError, match="policy.kind"):
        load_recipe(bad)
    bad.write_text("train:\n  mix: [0.5, 0.5]\n")
    with pytest.raises(RecipeError, match="train.mix"):
        load_recipe(bad)
    bad.write_text("train:\n  time_budget_min: 10\n  polish_min: 10\n")  # nothing left to collect in
    with pytest.raises(RecipeError, match=r"r\.yaml: train\.polish_min .*got 10"):
        load_recipe(bad)
    bad.write_text("train:\n  polish_lr_end: 2\n")
    with pytest.raises(RecipeError, match="train.polish_lr_end"):
        load_recipe(bad)


def test_recipes_extend_a_parent_and_override_section_by_section(tmp_path):
    from tamprl.recipes import RecipeError

    tamp = load_recipe("recipes/pickplace2d/2obj.yaml")
    assert tamp.feedback.motion and tamp.feedback.task and tamp.domain.objects == 2 and tamp.runtime.kind == "ray"
    assert tamp.runtime.sample_prob == 0.5 and tamp.runtime.train_steps_per_plan == 30  # merged, not replaced
    assert not load_recipe("recipes/pickplace2d/2obj-nofeedback-nodes.yaml").feedback.motion
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(RecipeError, match="cycle"):
        load_recipe(tmp_path / "a.yaml")
    (tmp_path / "c.yaml").write_text("extends: nowhere.yaml\n")
    with pytest.raises(RecipeError, match="nowhere.yaml"):
        load_recipe(tmp_path / "c.yaml")


def test_exploration_counts_carry_over_restarts_and_resumes():
    """The exploration throttle compares episodes with plans; plans resume from the last
    round, so episodes must too, and a restarted explorer's zeroed counters must not
    reopen the throttle."""
    from tamprl.runtime.totals import RestartingCounts, explore_base

    row = {"explore_episodes": 536, "explore_negatives": 2717, "explore_transitions": 110762, "refined_plans": 1074}
    base = explore_base(row)
    assert base == {"episodes": 536, "negatives": 2717}  # the driver counts transitions itself
    counts = RestartingCounts(base)
    counts.update({"episodes": 3, "negatives": 10})
    counts.update({"episodes": 5, "negatives": 12})
    assert counts.totals() == {"episodes": 541, "negatives": 2729}
    counts.update({"episodes": 1, "negatives": 0})  # the actor restarted
    assert counts.totals() == {"episodes": 542, "negatives": 2729}
    assert RestartingCounts().totals() == {}
