"""Imitation training on small real problems: the memmap buffers (plain TorchRL reads
them), the training step's sampler and batch mix, the weight average, a run that
trains, resumes, evaluates, exports and is inspected, a run killed mid-round, the
command line, and the offline tools that reuse a run's buffers."""

import copy
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from tensordict import TensorDict

from conftest import make_recipe
from learning_helpers import open_with_plain_torchrl, small_nets, tamprl_cli, tiny_recipe  # noqa: F401
from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.evaluation import evaluate
from tamprl.recipes import load_recipe
from tamprl.training.checkpoints import load_policy
from tamprl.training.imitation import ImitationTrainer

SMOKE = "recipes/pickplace2d/smoke.yaml"


def test_buffer_round_trip_with_plain_torchrl(tmp_path):
    """A saved buffer holds its filled rows only; plain TorchRL opens it; an overwrite
    goes through the swap, and a kill between the two renames leaves the previous copy
    found."""
    rb = B.make_buffer(100, 8)
    rb.extend(TensorDict({keys.OBSERVATION: torch.arange(30.0).reshape(10, 3)}, [10]))
    B.save_buffer(rb, tmp_path / "task")
    B.save_buffer(rb, tmp_path / "task")  # overwrite goes through the swap
    plain = open_with_plain_torchrl(tmp_path / "task")
    assert len(plain) == 10 and torch.equal(plain[:10][keys.OBSERVATION], rb[:10][keys.OBSERVATION])
    assert plain.storage.max_size == 10 and B.saved_capacity(tmp_path / "task") == 100  # the rows, not the capacity
    assert not (tmp_path / "task.tmp").exists() and not (tmp_path / "task.old").exists()
    # killed between the two renames: the previous copy is still found
    (tmp_path / "task").rename(tmp_path / "task.old")
    assert len(B.load_buffer(tmp_path / "task", 100)) == 10


def test_storage_sampler_draws_stored_rows_and_follows_a_reloaded_storage(tmp_path):
    """The training step's sampler reads rows of the TorchRL buffer as they are stored
    (uniformly, with replacement), only the keys asked for, and a storage loaded anew."""
    from tamprl.data.sampling import StorageSampler

    buf = B.make_buffer(1000)
    n = 300
    buf.extend(TensorDict({keys.OBSERVATION: torch.arange(n, dtype=torch.float32)[:, None].repeat(1, 8),
                           keys.TASK: torch.arange(n) % 3, keys.LIDAR: torch.zeros(n, 39)}, [n]))
    sampler = StorageSampler(buf, (keys.OBSERVATION, keys.TASK, "negative"))
    torch.manual_seed(0)
    batch = sampler.sample(20_000)
    assert set(batch.keys()) == {keys.OBSERVATION, keys.TASK}  # no lidar; no "negative" stored
    row = batch[keys.OBSERVATION][:, 0].long()
    assert torch.equal(batch[keys.OBSERVATION], row[:, None].float().repeat(1, 8)) and torch.equal(batch[keys.TASK], row % 3)
    counts = torch.bincount(row, minlength=n)
    assert counts.min() > 0 and int(row.max()) < n and counts.float().std() / counts.float().mean() < 0.2
    B.save_buffer(buf, tmp_path / "b")
    buf2 = B.load_buffer(tmp_path / "b", 1000)
    sampler2 = StorageSampler(buf2, (keys.OBSERVATION,))
    assert sampler2.sample(10)[keys.OBSERVATION].shape == (10, 8)
    # a storage loaded in place of the one the views were made on
    buf2.storage._storage = B.load_buffer(tmp_path / "b", 1000).storage._storage
    more = TensorDict({keys.OBSERVATION: torch.full((5, 8), -1.0), keys.TASK: torch.zeros(5, dtype=torch.int64),
                       keys.LIDAR: torch.zeros(5, 39)}, [5])
    buf2.extend(more)
    assert len(buf2) == n + 5 and (sampler2.sample(20_000)[keys.OBSERVATION] == -1).any()


def _ramped_average(decay: float):
    """AveragedModel's ``multi_avg_fn`` for the ramped decay min(decay, (1 + n) / (10 + n))."""

    @torch.no_grad()
    def update(averaged: list, current: list, n) -> None:
        d = min(decay, (1.0 + float(n)) / (10.0 + float(n)))
        for a, c in zip(averaged, current):
            a.lerp_(c, 1.0 - d)

    return update


def test_fit_updates_the_average_as_averaged_model_does(tmp_path, small_nets):
    """The trainer's WeightAverage (tensor lists built once, one fused lerp) against
    torch's AveragedModel updating itself with the same ramped decay (one built here,
    and a copy of the trainer's own); the shipped weights are the average, not a copy
    of the iterate."""
    from torch.optim.swa_utils import AveragedModel

    from tamprl.training.ema import WeightAverage

    recipe = load_recipe(SMOKE, ["train.batch_size=64", "train.ema_decay=0.99"])
    trainer = ImitationTrainer(recipe, tmp_path / "run", progress=False, verbose=False)
    assert isinstance(trainer.ema, WeightAverage) and trainer.eval_policy is trainer.ema.module
    reference = AveragedModel(trainer.policy, multi_avg_fn=_ramped_average(0.99))
    own = copy.deepcopy(trainer.ema.averaged)  # the trainer's AveragedModel updating itself
    for _ in range(30):
        with torch.no_grad():
            for p in trainer.policy.parameters():
                p.add_(torch.randn_like(p) * 0.1)
        trainer.ema.update()
        reference.update_parameters(trainer.policy)
        own.update_parameters(trainer.policy)
    assert int(trainer.ema.averaged.n_averaged) == int(reference.n_averaged) == int(own.n_averaged) == 30
    ours = trainer.ema.state_dict()
    for theirs in (reference.state_dict(), own.state_dict()):
        assert set(ours) == set(theirs)
        assert all(torch.equal(ours[k], theirs[k]) for k in theirs)
    name, param = next(iter(trainer.policy.named_parameters()))
    assert not torch.equal(ours["module." + name], param)  # an average, not a copy
    assert torch.equal(trainer.eval_policy.state_dict()[name], ours["module." + name])


def test_the_learner_leads_episodes_from_policy_lead_from_on(tmp_path, small_nets):
    """collect.policy_lead_from: the learner's weights reach the collectors (RUN/learner-
    policy.pt) only for the rounds from that one on; a file left from before is removed
    when an earlier round collects."""
    from tamprl.tamp.handoff import LEARNER_FILE

    recipe = load_recipe(SMOKE, ["collect.policy_lead=1.0", "collect.policy_lead_from=3", "eval.episodes=1",
                                 "eval.every=10", "train.rounds=5"])
    trainer = ImitationTrainer(recipe, tmp_path / "run", progress=False, verbose=False)
    learner = tmp_path / "run" / LEARNER_FILE
    learner.write_bytes(b"stale")
    try:
        trainer.collect()  # round 1 collects: no learner yet, and the stale file is gone
        assert not learner.exists()
        trainer.end_round({}, elapsed=0.0)  # round 1 done; round 2 is still the expert's
        assert not learner.exists()
        trainer.end_round({}, elapsed=0.0)  # round 2 done; round 3's episodes may start with the learner
        assert learner.exists() and load_policy(learner)[0] is not None
    finally:
        trainer.close()
    with pytest.raises(Exception, match="collect.policy_lead_from must be at least 2"):
        load_recipe(SMOKE, ["collect.policy_lead_from=1"])


def test_mixed_batches_follow_the_shares_and_flag_negatives(tmp_path):
    """train.mix: base / exploration / negatives; an empty buffer's share goes to the rest."""
    recipe = load_recipe(SMOKE, ["train.batch_size=100", "train.mix=[0.5, 0.3, 0.2]"])
    trainer = ImitationTrainer(recipe, tmp_path / "run", progress=False, verbose=False)

    def rows(n, task, negative=None):
        td = TensorDict({keys.OBSERVATION: torch.zeros(n, 8), keys.LIDAR: torch.zeros(n, 39), keys.GOAL: torch.zeros(n, 10),
                         keys.TASK: torch.full((n,), task), keys.TASK_PARAMS: torch.zeros(n, 2, dtype=torch.int64),
                         keys.PLAN_ID: torch.zeros(n, dtype=torch.int64)}, [n])
        if negative is not None:
            td.set("negative", torch.full((n,), negative))
        return td

    trainer.buffers["task"].extend(rows(50, 0))
    only = trainer._task_batch()  # a single source gives the whole batch
    assert len(only) == 100 and not only["negative"].any() and set(only[keys.TASK].tolist()) == {0}
    trainer.buffers["explore_task"].extend(rows(50, 1))
    trainer.buffers["neg"].extend(rows(50, 2, negative=True))
    batch = trainer._task_batch()
    counts = torch.bincount(batch[keys.TASK], minlength=3).tolist()
    assert counts == [50, 30, 20] and batch["negative"].sum() == 20
    assert bool((batch["negative"] == (batch[keys.TASK] == 2)).all())


@pytest.mark.slow
def test_polish_with_empty_buffers_ends_the_run_without_training(tmp_path, capsys):
    """A Ray run on a loaded machine can reach its polish before one batch has arrived:
    the polish then says so and ends the run (evaluation, checkpoint) with 0 steps."""
    t = ImitationTrainer(tiny_recipe(polish_min=0.05), tmp_path / "run", progress=False, verbose=False)
    assert len(t.motion_buffer) == 0 and t.supervision_rows == 0
    row = t.polish({"plans": 0}, elapsed=0.0)
    assert row["polish_steps"] == 0 and t.polished and (tmp_path / "run" / "checkpoint.pt").exists()
    assert "polish skipped: the buffers hold 0 transitions" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="no data to train on"):
        t.fit(1)


@pytest.mark.slow
def test_train_resume_eval_inspect(tmp_path):
    run = tmp_path / "run"
    t = ImitationTrainer(tiny_recipe(), run, progress=False, verbose=False)
    hist = t.run()
    assert len(hist) == 1 and hist[0]["kept"] > 0 and hist[0]["motion_buffer"] == hist[0]["kept"]
    assert t.supervision_rows >= hist[0]["kept"]
    assert (run / "checkpoint.pt").exists() and (run / "success_vs_time.png").exists()
    plain = open_with_plain_torchrl(run / "buffers" / "motion")  # TorchRL alone reads the run's data
    assert len(plain) == hist[0]["kept"]
    # the run's event log: the experts' plans and trajectories, evaluation rollouts, metrics
    out = tamprl_cli("export-mcap", run, tmp_path / "run.mcap", timeout=120)
    assert out.returncode == 0, out.stderr
    counts = dict(kv.split("=") for kv in out.stdout.split()[1:])
    assert int(counts["plans"]) == hist[0]["plans"] and int(counts["trajectories"]) >= 3 * hist[0]["plans"] - 3
    assert int(counts["rollouts"]) == 2 and int(counts["metrics"]) == 1
    # the shipped weights are the moving average, not the last iterate
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    name = "module.2.nets.0.0.weight"
    assert torch.equal(state["policy"][name], t.ema.module.state_dict()[name])
    assert not torch.equal(state["policy"][name], state["train_policy"][name])
    assert state["recipe"]["domain"]["name"] == state["domain"] == "pickplace2d" and state["recipe"]["domain"]["objects"] == 1
    # resume: a second session continues at round 1 with the saved buffers
    r2 = tiny_recipe(rounds=2)
    t2 = ImitationTrainer(r2, run, progress=False, verbose=False)
    assert t2.round == 1 and len(t2.motion_buffer) == len(plain)
    assert int(t2.ema.averaged.n_averaged) == int(t.ema.averaged.n_averaged) > 0
    t2.run()
    assert t2.round == 2 and len(t2.motion_buffer) > len(plain)
    policy, recipe = load_policy(run / "checkpoint.pt")
    res = evaluate(policy, recipe.make_domain(), 2, seed=recipe.eval.seed)
    assert res.episodes == 2 and 0.0 <= res.success_rate <= 1.0
    out = tamprl_cli("eval", run / "checkpoint.pt", "--episodes", "2", "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    for k in ("success_rate", "distance_reduced", "mean_length", "episodes"):
        assert k in summary
    assert summary["domain"] == "pickplace2d" and summary["policy"] == "hierarchical" and summary["episodes"] == 2
    assert summary["settings"]["objects"] == 1 and summary["settings"]["targets"] == "row"
    out = tamprl_cli("export-policy", run / "checkpoint.pt", tmp_path / "small.pt", timeout=120)
    assert out.returncode == 0, out.stderr
    small = torch.load(tmp_path / "small.pt", weights_only=False)
    assert "motion_opt" not in small and set(small["policy"]) == set(policy.state_dict())
    assert load_policy(tmp_path / "small.pt")[1].domain.objects == recipe.domain.objects
    out = tamprl_cli("inspect", run / "buffers" / "task", timeout=120)
    assert out.returncode == 0 and "rows per abstract action" in out.stdout and "plans:" in out.stdout


def test_eval_rejects_what_is_not_a_checkpoint(tmp_path, capsys, small_nets):
    """``tamprl eval`` on a file that is no checkpoint, a missing one, or test settings
    the checkpoint's domain refuses: exit 2, a message naming the file or the setting,
    no traceback (in-process: ``tamprl.cli.main`` is what the command runs)."""
    from tamprl.cli import main

    junk = tmp_path / "junk.pt"
    junk.write_text("hello")
    for path in (junk, tmp_path / "missing.pt"):
        assert main(["eval", str(path)]) == 2
        err = capsys.readouterr().err
        assert path.name in err and "Traceback" not in err
    ck = "assets/checkpoints/pickplace2d/1obj.pt"
    for sizes, why in (("2", "domain.eval_goal_sizes must lie in 1..objects (1), got [2]"),
                       ("a,b", "domain.eval_goal_sizes[0] must be int, got 'a'")):
        assert main(["eval", ck, "--goal-sizes", sizes]) == 2
        err = capsys.readouterr().err
        assert why in err and "Traceback" not in err, err
    assert main(["eval", ck, "--episodes", "0"]) == 2
    assert "--episodes must be >= 1" in capsys.readouterr().err


def test_train_cli_refuses_a_bad_recipe(tmp_path, capsys):
    """Exit 2 and the file (or the override) and key named, before anything runs
    (in-process: ``tamprl.cli.main``)."""
    from tamprl.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("domain:\n  name: pickplace2d\n  objects: 1\ntrian:\n  rounds: 2\n")
    assert main(["train", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml: unknown key trian" in err and "Traceback" not in err
    assert main(["train", SMOKE, "--out", str(tmp_path / "run"), "train.rounds=0"]) == 2
    assert "command-line override 'train.rounds=0': train.rounds must be at least 1" in capsys.readouterr().err
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


@pytest.mark.slow
def test_train_cli_overrides_and_polish(tmp_path):
    run = tmp_path / "run"
    out = tamprl_cli("train", SMOKE, "--out", run, "train.rounds=1", "collect.episodes_per_round=1",
                     "train.steps_per_round=5", "eval.episodes=1", "train.polish_min=0.05", "--quiet")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1])["rounds"] == 2  # the round, then the polish
    assert (run / "logs").exists() and (run / "checkpoint.pt").exists() and (run / "policy-before-polish.pt").exists()
    polished = json.loads((run / "history.json").read_text())[-1]
    assert polished["polish_steps"] >= 100 and polished["round"] == 2


@pytest.mark.slow
def test_validation_every_other_round_in_worker_processes(tmp_path):
    """``eval.every=2`` with ``eval.workers=2``: rounds 1 and 3 (the first and the last)
    validate, in two worker processes; round 2 carries round 1's figures and says so."""
    run = tmp_path / "run"
    out = tamprl_cli("train", SMOKE, "--out", run, "train.rounds=3", "collect.episodes_per_round=1",
                     "train.steps_per_round=5", "eval.episodes=2", "eval.every=2", "eval.workers=2", "--quiet")
    assert out.returncode == 0, out.stderr
    history = json.loads((run / "history.json").read_text())
    assert [h["eval_round"] for h in history] == [1, 1, 3]
    assert all(h["eval_episodes"] == 2 and 0.0 <= h["success_rate"] <= 1.0 for h in history)
    assert history[1]["success_rate"] == history[0]["success_rate"]
    assert history[1]["distance_reduced"] == history[0]["distance_reduced"]


@pytest.mark.slow
def test_killed_run_resumes_from_its_last_checkpoint(tmp_path):
    """SIGKILL in the middle of round 2; the same command continues from round 1's
    checkpoint and buffers."""
    run = tmp_path / "run"
    args = [sys.executable, "-m", "tamprl.cli", "train", SMOKE, "--out", str(run), "train.rounds=3",
            "collect.episodes_per_round=2", "train.steps_per_round=400", "eval.episodes=1", "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    ck = run / "checkpoint.pt"
    deadline = time.time() + 240
    while not ck.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert ck.exists(), "no checkpoint after round 1"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    first = torch.load(ck, weights_only=False)
    assert first["round"] in (1, 2)
    kept = first["history"][0]["kept"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    final = torch.load(ck, weights_only=False)
    assert final["round"] == 3 and len(final["history"]) == 3
    assert final["history"][0]["kept"] == kept  # round 1 was not redone
    assert not (run / "buffers" / "motion.tmp").exists()
    # nothing lost (a kill between the buffer swap and the checkpoint write keeps the extra rows)
    assert len(B.load_buffer(run / "buffers" / "motion", 20000)) >= sum(h["kept"] for h in final["history"])


@pytest.mark.slow
def test_fit_task_offline_compares_input_scales(tmp_path):
    """tools/fit_task_offline.py on a task buffer of real expert plans (1 object, 12
    plans from a task and a motion node): one table row per setting."""
    from conftest import domain_2d
    from tamprl.nodes import MotionNode, PriorityQueue, TaskNode

    q_task, q_motion = PriorityQueue(), PriorityQueue()
    task_rb, motion_rb = B.make_buffer(20_000), B.make_buffer(20_000)
    task = TaskNode(domain_2d(objects=1), q_task, q_motion, seed=0, sample_prob=1.0)
    motion = MotionNode(make_recipe(objects=1), q_task, q_motion, task_rb, motion_rb, seed=0)
    for _ in range(12):
        task.step()
        motion.step()
    assert len(task_rb) > 0
    B.save_buffer(task_rb, tmp_path / "task")
    out = subprocess.run([sys.executable, "tools/fit_task_offline.py", str(tmp_path / "task"), "--objects", "1",
                          "--steps", "30"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines[-2:]] == ["uniform", "per-entry"]
    assert all(0.0 <= float(ln.split()[2].rstrip("%")) <= 100.0 for ln in lines[-2:])
    bad = subprocess.run([sys.executable, "tools/fit_task_offline.py", str(tmp_path / "task"), "--objects", "1",
                          "--input-scale", "log"], capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "known settings are per-entry, uniform" in bad.stderr


@pytest.mark.slow
def test_fit_motion_offline_compares_obstacle_settings(tmp_path):
    """tools/fit_motion_offline.py on a real 2-object run directory (one round of
    expert supervision): π_lo retrained per setting, π_hi kept, both evaluated."""
    ImitationTrainer(tiny_recipe(objects=2), tmp_path / "run", progress=False, verbose=False).run()
    out = subprocess.run([sys.executable, "tools/fit_motion_offline.py", str(tmp_path / "run"), "--obstacles", "0,1",
                          "--steps", "20", "--episodes", "2", "--save-dir", str(tmp_path / "pol")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = out.stdout.strip().splitlines()[-2:]
    assert [int(ln.split()[0]) for ln in rows] == [0, 1]
    policy, recipe = load_policy(tmp_path / "pol" / "obstacles1.pt")
    assert recipe.domain.obstacles == 1 and policy.motion_policy.nets[0][0].in_features == 11 + 39 + 8
    run_policy, _ = load_policy(tmp_path / "run" / "checkpoint.pt")
    same, _ = load_policy(tmp_path / "pol" / "obstacles0.pt")
    for name, w in run_policy.task_policy.state_dict().items():  # π_hi is the run's, untouched
        assert torch.equal(w, policy.task_policy.state_dict()[name]) and torch.equal(w, same.task_policy.state_dict()[name])
    assert not torch.equal(run_policy.motion_policy.nets[0][0].weight, same.motion_policy.nets[0][0].weight)
