"""The baselines: PPO (TorchRL's ClipPPOLoss on the same env with the dense reward) and flat imitation."""

import numpy as np
import pytest
import torch

from tamprl.data import keys
from tamprl.domains.pickplace2d.env import PickPlace2DEnv
from tamprl.evaluation import evaluate
from tamprl.recipes import domain_for_test, load_recipe
from tamprl.training.checkpoints import load_policy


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


@pytest.mark.slow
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
    # the same weights on the same seeded problems, in one process: the same rollouts
    domain = rec.make_domain()
    a, b = evaluate(policy, domain, 2, rec.eval.seed + 5), evaluate(trainer.policy, domain, 2, rec.eval.seed + 5)
    assert (a.success_rate, a.distance_reduced) == (b.success_rate, b.distance_reduced)
    assert all(torch.equal(a, b) for a, b in zip(policy.state_dict().values(), trainer.policy.state_dict().values()))
    more = load_recipe("recipes/pickplace2d/1obj-ppo.yaml", overrides[1:] + ["train.rounds=3"])
    again = PPOTrainer(more, tmp_path / "run", progress=False, verbose=False)
    assert again.round == 2 and len(again.run()) == 3


# name, objects, first seed, episodes, success bounds (low, high) on those episodes, and
# the least mean distance reduction (%): bounds far on the safe side of the 300-episode
# figures of the README, given beside each, and of what was measured on these seeds
# (these are chaotic rollouts: which seeded episode fails may differ between CPUs).
# 5-object PPO removes 8.9% of the distance on 300 episodes, but a mean over 3 of them
# ranged from 0.4% to 16% on seeds 2000000-2000014: too few episodes for a bound.
SHIPPED_BASELINES = [
    ("1obj-ppo", 1, 2_000_003, 12, (1 / 12, 1.0), 30.0),  # 49.7%, 88.9% on 300; 7 of 12 and 89% here
    ("2obj-ppo", 2, 2_000_000, 3, (0.0, 1 / 3), 0.0),  # 0.0%, 26.7%; 3-episode means 12% to 45%
    ("5obj-ppo", 5, 2_000_000, 3, (0.0, 1 / 3), None),  # 0.0%, 8.9%
    ("1obj-flat", 1, 2_000_003, 12, (0.0, 0.5), None),  # 11.7%; 1 of 12 here
    ("2obj-flat", 2, 2_000_000, 3, (0.0, 1 / 3), None),  # 0.0%
    ("5obj-flat", 5, 2_000_000, 3, (0.0, 1 / 3), None),  # 0.0%
]


QUICK = ("2obj-flat",)  # about a second; the others take 3 to 12 s (PPO's actor steps through TensorDicts)


@pytest.mark.results
@pytest.mark.parametrize("name,objects,seed,episodes,success,min_reduced", [
    pytest.param(*b, id=b[0], marks=() if b[0] in QUICK else pytest.mark.slow) for b in SHIPPED_BASELINES])
def test_shipped_baseline_checkpoints_evaluate(name, objects, seed, episodes, success, min_reduced):
    """The shipped baselines of the 2D results table (README): PPO, and flat imitation
    (one MLP from observation, LIDAR and goal to control), on seeded held-out problems
    under the standard test (full goals, the target row). Their success lies within
    bounds well outside what the table's rates make likely; the reported rate is the
    episodes ``on_failure`` did not see. Neither chooses abstract actions, so
    ``on_failure`` gets no trace."""
    policy, recipe = load_policy(f"assets/checkpoints/pickplace2d/{name}.pt")
    ppo = name.endswith("ppo")
    assert recipe.domain.objects == objects and recipe.train.algorithm == ("ppo" if ppo else "imitation")
    assert recipe.policy.kind == ("gaussian" if ppo else "flat")
    failed = []
    res = evaluate(policy, domain_for_test(recipe, {}), episodes, seed=seed,
                   on_failure=lambda trace, problem: failed.append((problem.seed, trace)))
    seeds = [s for s, _ in failed]
    assert all(trace is None for _, trace in failed)
    assert seeds == sorted(set(seeds)) and all(seed <= s < seed + episodes for s in seeds)
    assert res.episodes == episodes and abs(res.success_rate - (episodes - len(failed)) / episodes) < 1e-9
    assert success[0] - 1e-9 <= res.success_rate <= success[1] + 1e-9, res
    assert np.isnan(res.mean_length) == (len(failed) == episodes)
    if min_reduced is not None:  # PPO's dense reward moves the objects toward their targets
        assert res.distance_reduced > min_reduced, res
