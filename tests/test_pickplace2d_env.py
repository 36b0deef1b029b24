"""The TorchRL env and the expert policy that runs the TAMP solver inside it."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.execute import RETREAT_DONE_TOL, TRANSFER_DONE_TOL
from tamprl.domains.pickplace2d.predicates import STANDOFF
from tamprl.domains.pickplace2d.env import PickPlace2DEnv, decode_goal, decode_world, encode_goal
from tamprl.domains.pickplace2d.world import sample_problem
from tamprl.tamp.expert import ExpertPolicy
from tamprl.tamp.run import make_solver
from conftest import domain_2d


def test_specs_and_seeding():
    check_env_specs(PickPlace2DEnv(2, seed=3))
    env = PickPlace2DEnv(2, seed=3)
    a = env.reset()
    b = PickPlace2DEnv(2, seed=3).reset()
    assert torch.equal(a[keys.OBSERVATION], b[keys.OBSERVATION]) and torch.equal(a[keys.GOAL], b[keys.GOAL])
    env.set_seed(4)
    assert not torch.equal(env.reset()[keys.OBSERVATION], a[keys.OBSERVATION])


def test_reset_to_a_given_problem_seed():
    env = PickPlace2DEnv(2, seed=0)
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([17])))
    prob = sample_problem(2, 17)
    assert np.allclose(td[keys.OBSERVATION][5:9].numpy(), prob.world.obj_pos.ravel(), atol=1e-6)
    assert decode_goal(td[keys.GOAL].numpy(), 2) == prob.goal


def test_observation_round_trip():
    env = PickPlace2DEnv(3, seed=1)
    td = env.reset()
    w = decode_world(td[keys.OBSERVATION].numpy(), 3)
    assert np.allclose(w.obj_pos, env.problem.world.obj_pos, atol=1e-5) and w.held is None
    assert np.allclose(encode_goal(env.problem.goal, 3), td[keys.GOAL].numpy())


def test_attention_is_the_object_in_the_robot_frame():
    obs = torch.tensor([[1.0, 2.0, 0.0, 1.0, 0.0, 1.0, 5.0]])  # robot at (1,2) facing +y, object at (1,5)
    att = features.attention(obs, torch.tensor([0]), torch.tensor([[0, -1]]), 1)
    assert torch.allclose(att[0, :3], torch.tensor([3.0, 0.0, 3.0]), atol=1e-4)


def test_obstacle_features_see_the_nearest_other_object_from_the_grasp_point():
    # robot at (0, 0) facing +y: grasp point (0, 0.61). can0 (own) right ahead, can1 just
    # left of the grasp point and touching its clearance disc, can2 far to the right.
    gap = geo.GRIPPER_RADIUS + geo.OBJ_RADIUS
    obs = torch.tensor([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, -gap, geo.GRASP_OFFSET, 6.0, geo.GRASP_OFFSET,
                         0.0, 0.0, 0.0]])
    f = features.obstacle_features(obs, torch.tensor([[0, -1]]), 3, 3).reshape(3, 3)
    # can1 first: touching (p = 1), straight to the robot's left (+y in its frame)
    assert torch.allclose(f[0], torch.tensor([0.0, 1.0, 1.0]), atol=1e-5)
    # can2 next: 6 to the right, clearance 6 - gap, direction -y in the robot frame
    p2 = float(np.exp(-(6.0 - gap) / features.OBSTACLE_DECAY))
    assert torch.allclose(f[1], torch.tensor([0.0, -p2, p2]), atol=1e-5)
    assert torch.equal(f[2], torch.zeros(3))  # the action's own object is never an obstacle
    # a moveto for can1 instead: can0 is the obstacle now, can1 is not
    g = features.obstacle_features(obs, torch.tensor([[1, -1]]), 3, 1)
    d0 = 2.0 - geo.GRASP_OFFSET
    assert torch.allclose(g[0], torch.tensor([1.0, 0.0, 1.0]) * float(np.exp(-(d0 - gap))), atol=1e-5)
    # one object, two slots: nothing to avoid, all zero; the attention grows by 3 per slot
    one = torch.tensor([[0.0, 0.0, 1.0, 0.0, 0.0, 3.0, 0.0, 0.0]])
    att = features.attention(one, torch.tensor([0]), torch.tensor([[0, -1]]), 1, obstacles=2)
    assert att.shape[-1] == features.attention_dim(2) == 11 and torch.equal(att[0, 5:], torch.zeros(6))


@pytest.mark.parametrize("n_objects", [1, 2])
def test_expert_solves_episodes_and_labels_them(n_objects):
    env = PickPlace2DEnv(n_objects, seed=5)
    expert = ExpertPolicy(make_solver(domain_2d(objects=n_objects)))
    roll = env.rollout(env.max_steps, expert, break_when_any_done=True)
    assert bool(roll["next", keys.SUCCESS][-1])
    assert roll[keys.EXPERT_OK].all()
    # the labels follow the plan's schema order: grasp, transfer, place per object
    # (the episode ends as soon as the last object is over its target)
    tasks = roll[keys.TASK].tolist()
    runs = [t for i, t in enumerate(tasks) if i == 0 or t != tasks[i - 1]]
    assert runs == [0, 1, 2] * (n_objects - 1) + [0, 1]
    assert (roll[keys.TASK_PARAMS][roll[keys.TASK] == 0][:, 1] == features.IGNORE).all()
    assert roll[keys.ACTION].abs().max() <= 1.0
    assert roll[keys.ATTENTION].shape[-1] == features.ATTENTION_DIM
    # a transfer ends on its postcondition: no "transfer" row has the carried object
    # within TRANSFER_DONE_TOL of its target (those are "place" rows)
    transfer = roll[keys.TASK] == 1
    obs, params = roll[keys.OBSERVATION][transfer], roll[keys.TASK_PARAMS][transfer]
    objs = obs[:, 5 : 5 + 2 * n_objects].reshape(-1, n_objects, 2)
    carried = objs[torch.arange(len(obs)), params[:, 0]]
    dist = (carried - torch.as_tensor(geo.TARGETS, dtype=torch.float32)[params[:, 1]]).norm(dim=-1)
    assert dist.min() >= TRANSFER_DONE_TOL
    # and a place-and-retreat ends once the gripper has backed off (no "place" row beyond that)
    place = roll[keys.TASK] == 2
    if place.any():
        obs, params = roll[keys.OBSERVATION][place], roll[keys.TASK_PARAMS][place]
        objs = obs[:, 5 : 5 + 2 * n_objects].reshape(-1, n_objects, 2)
        grasp = obs[:, :2] + geo.GRASP_OFFSET * obs[:, 2:4]
        backed_off = (grasp - objs[torch.arange(len(obs)), params[:, 0]]).norm(dim=-1)
        assert backed_off.max() <= STANDOFF - RETREAT_DONE_TOL


def test_expert_with_perturbed_execution_still_succeeds_and_labels_clean_controls():
    from tamprl.data.buffers import supervision

    env = PickPlace2DEnv(1, seed=2)
    expert = ExpertPolicy(make_solver(domain_2d(objects=1)), action_noise=0.2, seed=0)
    roll = env.rollout(env.max_steps, expert, break_when_any_done=True)
    assert bool(roll["next", keys.SUCCESS][-1])
    executed, label = roll[keys.ACTION], roll[keys.EXPERT_ACTION]
    assert not torch.allclose(executed[:, :3], label[:, :3])
    assert torch.equal(executed[:, 3], label[:, 3])  # the gripper command is never perturbed
    _, motion = supervision(roll, (keys.OBSERVATION, keys.LIDAR, keys.GOAL))
    assert torch.equal(motion[keys.ACTION], label)
