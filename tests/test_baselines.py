"""The baselines: PPO (TorchRL's ClipPPOLoss on the same env with the dense reward) and flat imitation."""

import numpy as np
import pytest
import torch

from tamprl.data import keys
from tamprl.domains.pickplace2d.env import PickPlace2DEnv
from tamprl.recipes import load_recipe
from tamprl.train import evaluate, load_policy


def test_shaped_reward_pays_for_reaching_and_for_success():
    env = PickPlace2DEnv(1, reward="shaped")
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([3])))
    robot, obj = env.sim.state()["robot_pose"], env.sim.state()["obj_pos"][0]
    d = obj - robot[:2]
    # drive straight at the object (world frame velocities), gripper open
    toward = np.r_[d / np.linalg.norm(d), 0.0, -1.0].astype(np.float32)
    away = np.r_[-d / np.linalg.norm(d), 0.0, -1.0].astype(np.float32)
    r_toward = env.step(td.set(keys.ACTION, torch.from_numpy(toward)))["next", "reward"].item()
    r_away = env.step(td.set(keys.ACTION, torch.from_numpy(away)))["next", "reward"].item()
    assert r_toward > 0 > r_away
    plain = PickPlace2DEnv(1)
    td = plain.reset(plain.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([3])))
    assert plain.step(td.set(keys.ACTION, torch.from_numpy(toward)))["next", "reward"].item() == 0.0


def test_ppo_trains_checkpoints_and_resumes(tmp_path):
    from tamprl.baselines.ppo import PPOTrainer

    overrides = ["train.rounds=2", "ppo.frames_per_round=256", "ppo.epochs=2", "eval.episodes=2", "collect.workers=1"]
    recipe = load_recipe("recipes/pickplace2d/1obj-ppo.yaml", overrides)
    trainer = PPOTrainer(recipe, tmp_path / "run", progress=False, verbose=False)
    before = [p.detach().clone() for p in trainer.policy.parameters()]
    hist = trainer.run()
    assert [h["round"] for h in hist] == [1, 2] and hist[-1]["frames"] == 512
    assert any(not torch.equal(a, b) for a, b in zip(before, trainer.policy.parameters()))
    assert np.isfinite(hist[-1]["loss_critic"])
    policy, rec = load_policy(tmp_path / "run" / "checkpoint.pt")  # what tamprl eval reads
    assert rec.train.algorithm == "ppo"
    a, b = evaluate(policy, 1, 2, 5), evaluate(trainer.policy, 1, 2, 5)  # the same seeded rollouts
    assert (a.success_rate, a.distance_reduced) == (b.success_rate, b.distance_reduced)
    assert all(torch.equal(a, b) for a, b in zip(policy.state_dict().values(), trainer.policy.state_dict().values()))
    more = load_recipe("recipes/pickplace2d/1obj-ppo.yaml", overrides[1:] + ["train.rounds=3"])
    again = PPOTrainer(more, tmp_path / "run", progress=False, verbose=False)
    assert again.round == 2 and len(again.run()) == 3


@pytest.mark.parametrize("name,objects,seed,want_failed", [
    ("1obj-ppo", 1, 2_000_003, [2_000_003]),  # 49.7% on 300 held out
    ("2obj-ppo", 2, 2_000_000, [2_000_000, 2_000_001, 2_000_002]),  # 0.0% on 300
    ("5obj-ppo", 5, 2_000_000, [2_000_000, 2_000_001, 2_000_002]),  # 0.0% on 300
    ("1obj-flat", 1, 2_000_003, [2_000_003, 2_000_004]),  # 11.7% on 300
    ("2obj-flat", 2, 2_000_000, [2_000_000, 2_000_001, 2_000_002]),  # 0.0% on 300
    ("5obj-flat", 5, 2_000_000, [2_000_000, 2_000_001, 2_000_002]),  # 0.0% on 300
])
def test_shipped_baseline_checkpoints_evaluate(name, objects, seed, want_failed):
    """The shipped baselines of the 2D results table (README): PPO, and flat imitation
    (one MLP from observation, LIDAR and goal to control). Seeded, 3 held-out problems
    each: the failures are those of the held-out runs. Neither chooses abstract
    actions, so ``on_failure`` gets no trace."""
    policy, recipe = load_policy(f"assets/checkpoints/pickplace2d/{name}.pt")
    ppo = name.endswith("ppo")
    assert recipe.objects == objects and recipe.train.algorithm == ("ppo" if ppo else "imitation")
    assert recipe.policy.kind == ("gaussian" if ppo else "flat")
    failed = []
    res = evaluate(policy, objects, 3, seed=seed, on_failure=lambda trace, problem: failed.append((problem.seed, trace)))
    assert failed == [(s, None) for s in want_failed]
    assert abs(res.success_rate - (3 - len(want_failed)) / 3) < 1e-9
    if ppo:  # the dense reward moves objects toward their targets, at 5 objects too
        assert res.distance_reduced > 10
