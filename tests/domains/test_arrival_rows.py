"""Arrival rows (collect.arrival_rows): π_lo's labels for holding where an approach or a
carry arrived, from a real robosuite expert episode."""

from __future__ import annotations

import pytest
import torch

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.data.arrival import ArrivalHold
from tamprl.domains import make_domain
from tamprl.recipes import RecipeError, recipe_from_dict
from tamprl.tamp.expert import ExpertPolicy
from tamprl.tamp.run import make_solver

SEEDS = (1_000_000, 1_000_001)  # held-out can problems


@pytest.fixture(scope="module")
def can_rolls():
    domain = make_domain("robosuite-pickplace", {"objects": "can"})
    env = domain.make_env(seed=0)
    expert = ExpertPolicy(make_solver(domain), action_noise=0.05, seed=0)
    blank = env.reset().empty()
    rolls = []
    for seed in SEEDS:
        td = env.reset(blank.clone().set(keys.PROBLEM_SEED, torch.tensor([seed])))
        rolls.append(env.rollout(env.max_steps, expert, tensordict=td, auto_reset=False, break_when_any_done=True))
    env.rs.close()
    return domain, torch.cat(rolls)  # two episodes in order, as a collector's batch holds them


def _switches(domain, frames):
    """(i, arrived schema) where frame i ends an arrival schema's rows in its episode."""
    names = domain.vocabulary.schemas
    task, seed = frames[keys.TASK].reshape(-1), frames[keys.PROBLEM_SEED].reshape(-1)
    return [(i, names[int(task[i])]) for i in range(len(task) - 1)
            if names[int(task[i])] in domain.arrival_schemas and task[i + 1] != task[i] and seed[i + 1] == seed[i]]


def test_arrival_rows_hold_the_next_actions_first_state_under_the_arrived_action(can_rolls):
    domain, frames = can_rolls
    switches = _switches(domain, frames)
    successes = int(frames["next", keys.SUCCESS].reshape(-1).sum())
    assert successes >= 1 and len(switches) >= 2 * successes  # an approach and a carry per placed can
    hold = ArrivalHold.for_domain(domain, copies=3)
    task_td, plain = B.supervision(frames, domain.observation_keys)
    task_held, motion = B.supervision(frames, domain.observation_keys, hold)
    assert len(task_held) == len(task_td) == len(plain)  # π_hi's rows are the same
    extra = motion[len(plain):]
    assert len(extra) == 3 * len(switches)
    names = domain.vocabulary.schemas
    vel = domain.perturbed_controls
    for k, (i, schema) in enumerate(switches):
        row = extra[k]
        assert names[int(row[keys.TASK])] == schema
        assert torch.equal(row[keys.TASK_PARAMS], frames[i][keys.TASK_PARAMS])  # the arrived action's object
        assert torch.equal(row[keys.OBSERVATION], frames[i + 1][keys.OBSERVATION])  # where the next action starts
        assert torch.all(row[keys.ACTION][vel] == 0)
        gripper = frames[i][keys.EXPERT_ACTION][vel.stop:]
        assert torch.equal(row[keys.ACTION][vel.stop:], gripper)  # open on arrival at the can, closed over its bin
        # the attention is the expert's for the arrived action at that state (here: the next action's object block)
        assert torch.allclose(row[keys.ATTENTION], frames[i + 1][keys.ATTENTION], atol=1e-6)
        assert torch.equal(extra[k + len(switches)][keys.OBSERVATION], row[keys.OBSERVATION])  # the copies
    gripper_of = {s: float(frames[i][keys.EXPERT_ACTION][vel.stop]) for i, s in switches}
    assert gripper_of["moveto"] < 0 < gripper_of["moveholding"]


def test_a_junction_of_two_episodes_is_no_arrival(can_rolls):
    """One episode cut at its approach's last row, the other from its grasp's first: the
    junction looks like an arrival (moveto, then grasp of the same can) but is not one."""
    domain, frames = can_rolls
    names = domain.vocabulary.schemas
    seed, task = frames[keys.PROBLEM_SEED].reshape(-1), frames[keys.TASK].reshape(-1)
    a = [i for i, s in _switches(domain, frames) if s == "moveto" and seed[i] == SEEDS[0]][0]
    b = [i for i, s in _switches(domain, frames) if s == "moveto" and seed[i] == SEEDS[1]][0] + 1
    assert names[int(task[a])] == "moveto" and names[int(task[b])] == "grasp"
    assert torch.equal(frames[a][keys.TASK_PARAMS], frames[b][keys.TASK_PARAMS])
    joined = torch.cat([frames[: a + 1], frames[b:]])
    hold = ArrivalHold.for_domain(domain, copies=1)
    held = lambda f: len(B.supervision(f, domain.observation_keys, hold)[1]) - int(f[keys.EXPERT_OK].sum())  # noqa: E731
    assert held(frames[: a]) + 1 == held(frames[: a + 2])  # the cut-off arrival, had its next row stayed
    assert held(joined) == held(frames[: a + 1]) + held(frames[b:])


def test_compare_task_nets_fits_both_trunks_on_held_out_plans(can_rolls, tmp_path):
    """tools/compare_task_nets.py on the two real episodes' task rows and a recipe: one
    row per trunk, accuracies in [0, 100]%; an unknown trunk is refused by name."""
    import subprocess
    import sys

    domain, frames = can_rolls
    task_rows, _ = B.supervision(frames, domain.observation_keys)
    rb = B.make_buffer(10_000)
    rb.extend(task_rows)
    B.save_buffer(rb, tmp_path / "task")
    (tmp_path / "r.yaml").write_text("domain: {name: robosuite-pickplace, objects: can}\ntrain: {batch_size: 32}\n")
    cmd = [sys.executable, "tools/compare_task_nets.py", "--recipe", str(tmp_path / "r.yaml"), "--buffer",
           str(tmp_path / "task"), "--steps", "20", "--held-out", "0.5", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    import json

    rows = json.loads(out.stdout.strip().splitlines()[-1])
    assert [r["net"] for r in rows] == ["mlp", "objects"]
    assert all(0.0 <= r[k] <= 1.0 for r in rows for k in ("held_out_type", "held_out_action", "switch_action"))
    bad = subprocess.run(cmd[:-1] + ["--nets", "graph"], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "policy.task_net must be 'mlp' or 'objects'" in bad.stderr


def test_arrival_rows_recipe_errors(tmp_path):
    r = recipe_from_dict({"domain": {"name": "robosuite-pickplace", "objects": "can"},
                          "collect": {"arrival_rows": 2}}, "r.yaml")
    assert r.collect.arrival_rows == 2
    with pytest.raises(RecipeError, match=r"r\.yaml.*collect\.arrival_rows.*got 40"):
        recipe_from_dict({"domain": {"name": "robosuite-pickplace"}, "collect": {"arrival_rows": 40}}, "r.yaml")
    with pytest.raises(RecipeError, match=r"collect\.arrival_rows: pickplace2d names no arrival_schemas"):
        recipe_from_dict({"domain": {"name": "pickplace2d"}, "collect": {"arrival_rows": 1}}, "r.yaml")
    assert ArrivalHold.for_domain(make_domain("pickplace2d", {}), 0) is None
