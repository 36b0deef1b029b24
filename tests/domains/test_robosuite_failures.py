"""The RoboSuite failure categories (``robosuite_pickplace.failures``) on traces built
from a real scene's observation: an arm that never leaves home while π_hi says
``moveto``, π_hi flipping between two actions, an object at its target, and one lying
on its side (with the action it tipped in)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tamprl.data import keys
from tamprl.domains import make_domain
from tamprl.domains.robosuite_pickplace import features as F
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.failures import DITHER_WINDOW, STUCK_STEPS, classify
from tamprl.evaluation import EpisodeTrace

SEED = 2_000_000


@pytest.fixture(scope="module")
def scene_obs():
    domain = make_domain("robosuite-pickplace", {"objects": "cereal,milk"})
    env = domain.make_env(seed=0, evaluation=True)
    try:
        td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([SEED])))
        obs = td[keys.OBSERVATION].numpy().astype(np.float64)
    finally:
        env.rs.close()
    return domain, domain.sample_problem(SEED), obs


def _trace(obs: np.ndarray, task: list[int], obj: list[int]) -> EpisodeTrace:
    return EpisodeTrace(np.array(task), np.array(obj)[:, None], np.repeat(obs[None], len(task) + 1, axis=0))


def test_an_arm_that_stays_home_is_stuck_in_moveto_its_offset_the_way_to_the_approach(scene_obs):
    domain, problem, obs = scene_obs
    m = domain.objects.index("milk")
    f = classify(_trace(obs, [0] * (STUCK_STEPS + 5), [m] * (STUCK_STEPS + 5)), problem, domain.objects, domain.arm)
    assert f["category"] == "stuck in moveto" and f["last_action"] == "(moveto milk)"
    assert f["last_steps"] == STUCK_STEPS + 5 and f["placed_at_end"] == 0 and f["goal_objects"] == 2
    world = problem.world
    site, _ = domain.arm.site(world.robot[:7])
    approach = world.obj_pos[m] + np.array([0.0, 0.0, scene.GRASP_HEIGHT["milk"] + scene.APPROACH])
    assert f["hand_offset_xy"] == pytest.approx(np.linalg.norm(site[0, :2] - approach[:2]), abs=2e-3)
    assert f["hand_offset_xy"] > 0.05  # home is well away from any object
    assert f["flags"] == []  # nothing moved, nothing held


def test_flipping_between_objects_is_flipping_and_a_change_of_approach(scene_obs):
    domain, problem, obs = scene_obs
    steps = DITHER_WINDOW + 10
    f = classify(_trace(obs, [0] * steps, [k % 2 for k in range(steps)]), problem, domain.objects, domain.arm)
    assert f["category"] == "flipping"
    assert "changed the object to approach" in f["flags"]


def test_an_object_on_its_target_counts_as_placed(scene_obs):
    domain, problem, obs = scene_obs
    placed = obs.copy()
    c = domain.objects.index("cereal")
    placed[F.object_block(len(domain.objects), c)][9:12] = 0.0  # the cereal's displacement to its target
    f = classify(_trace(placed, [0] * 10, [c] * 10), problem, domain.objects, domain.arm)
    assert f["category"] == "slow" and f["placed_at_end"] == 1


def test_an_object_turned_off_its_vertical_is_knocked_over_and_one_turned_about_it_is_not(scene_obs):
    domain, problem, obs = scene_obs
    m, n = domain.objects.index("milk"), len(domain.objects)
    _, site_R = domain.arm.site(obs[F.ARM])
    site_R = np.asarray(site_R).reshape(3, 3)

    def turned(world_turn: np.ndarray) -> np.ndarray:
        out = obs.copy()
        block = out[F.object_block(n, m)]
        rel = np.stack([block[3:6], block[6:9], np.cross(block[3:6], block[6:9])], axis=1)
        rel = site_R.T @ world_turn @ site_R @ rel  # R_site^T (turn R_obj)
        block[3:6], block[6:9] = rel[:, 0], rel[:, 1]
        out[F.object_block(n, m)] = block
        return out

    c, s = np.cos(np.pi / 2), np.sin(np.pi / 2)
    lying = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # a quarter turn about x: on its side
    yawed = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # a quarter turn about z: still upright
    for turn, knocked in ((lying, True), (yawed, False)):
        trace = EpisodeTrace(np.zeros(10, int), np.full((10, 1), m),
                             np.concatenate([np.repeat(obs[None], 10, axis=0), turned(turn)[None]]))
        f = classify(trace, problem, domain.objects, domain.arm)
        assert ("knocked an object over" in f["flags"]) is knocked
        # it tipped in the last step, on the table, while π_hi said "moveto milk"
        assert f["knocked"] == ([{"object": "milk", "step": 9, "during": "(moveto milk)", "on_table": True}]
                                if knocked else [])
