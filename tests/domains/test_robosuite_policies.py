"""RoboSuite pick-place's learning side: the policies' input scales, grasp labels a policy
can see, the all-noisy observations, the motion-feedback rollout, and a shipped checkpoint
driving plain robosuite (``tamprl.load_policy`` + ``robosuite.make``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

import tamprl
from tamprl.data import keys
from tamprl.domains import make_domain
from tamprl.domains.robosuite_pickplace import execute as E
from tamprl.domains.robosuite_pickplace import features as F
from tamprl.domains.robosuite_pickplace import sim as S
from tamprl.domains.robosuite_pickplace.warm_start import WARM_SCHEMAS
from tamprl.tamp.expert import ExpertPolicy
from tamprl.tamp.run import make_solver
from tamprl.tamp.solver import TAMPStats

ROOT = Path(__file__).resolve().parents[2]
CAN = ROOT / "assets" / "checkpoints" / "robosuite" / "can.pt"
SEEDS = (1_000_000, 1_000_001, 1_000_002)  # held-out problems; a majority must succeed


@pytest.fixture(scope="module")
def can():
    return make_domain("robosuite-pickplace", {"objects": "can"})


@pytest.fixture(scope="module")
def can_env(can):
    env = can.make_env(seed=0, evaluation=True)
    yield env
    env.rs.close()


def test_input_scales_fit_the_observation_and_the_attention_is_scaled(can, can_env):
    inputs = can.policy_inputs()
    td = can_env.reset()
    obs, goal = td[keys.OBSERVATION], td[keys.GOAL]
    assert [len(s) for s in inputs.task_scales] == [obs.shape[-1], goal.shape[-1]]
    assert len(inputs.motion_scales[0]) == obs.shape[-1] == F.obs_dim(1)
    att = inputs.attention(obs, torch.tensor(0), torch.tensor([0]), goal)
    assert torch.allclose(att, obs[F.object_block(1, 0)] * torch.tensor(F.OBJECT_SCALES))
    assert inputs.recompute_attention  # buffers keep the observation, the scaled attention follows it


def test_symmetric_yaw_sees_an_object_turned_by_its_grasp_symmetry_as_the_same():
    """The milk turned by 90 degrees about z (the cereal by 180) needs the same wrist turn:
    with ``symmetric_yaw`` π_lo's attention says so; the can's yaw adds nothing."""
    domain = make_domain("robosuite-pickplace", {"objects": "cereal,milk", "symmetric_yaw": True, "object_kind": False})
    inputs = domain.policy_inputs()
    assert inputs.attention_dim == F.ATTENTION_DIM + F.SYMMETRIC_YAW_DIM
    objects = domain.objects  # ("milk", "cereal")
    site_rot = np.eye(3)
    turn = lambda a: np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])  # noqa: E731
    obs = lambda a, b: torch.from_numpy(F.encode(  # noqa: E731
        np.zeros(7), np.zeros(2), np.zeros(3), site_rot, np.array([[0.1, 0.0, 0.8], [0.0, 0.1, 0.8]]),
        np.array([turn(a), turn(b)]), np.zeros((2, 3))))
    goal = torch.ones(2)
    att = lambda o, i: inputs.attention(o, torch.tensor(0), torch.tensor([i]), goal)  # noqa: E731
    a, b = 0.3, -0.5
    for i, sym, other in ((0, np.pi / 2, 0.6), (1, np.pi, np.pi / 2)):
        base = att(obs(a, b), i)[-2:]
        turned = att(obs(a + sym, b + sym), i)[-2:]
        assert torch.allclose(base, turned, atol=1e-5)
        assert not torch.allclose(base, att(obs(a + other, b + other), i)[-2:], atol=1e-2)
    can = make_domain("robosuite-pickplace", {"objects": "can", "symmetric_yaw": True}).policy_inputs()
    o = torch.from_numpy(F.encode(np.zeros(7), np.zeros(2), np.zeros(3), site_rot, np.array([[0.1, 0.0, 0.8]]),
                                  np.array([turn(1.0)]), np.zeros((1, 3))))
    assert torch.allclose(can.attention(o, torch.tensor(0), torch.tensor([0]), torch.ones(1))[-2:], torch.tensor([1.0, 0.0]))


def test_the_grasp_turn_is_the_experts_turn_to_the_nearest_grasp_yaw():
    """``grasp_turn``: π_lo's attention ends with the wrist turn the expert's approach
    makes (``motion.nearest_grasp_yaw``, from the hand's yaw), for random hand and object
    yaws, also beside the 45 degrees where the milk's two nearest yaws swap; 0 for the can."""
    from tamprl.domains.robosuite_pickplace.arm import site_rotation
    from tamprl.domains.robosuite_pickplace.motion import nearest_grasp_yaw
    from tamprl.domains.robosuite_pickplace.world import World, mat_to_quat

    domain = make_domain("robosuite-pickplace", {"objects": "cereal,milk", "grasp_turn": True, "object_kind": False})
    inputs = domain.policy_inputs()
    assert inputs.attention_dim == F.ATTENTION_DIM + F.GRASP_TURN_DIM
    rz = lambda a: np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])  # noqa: E731
    pos = np.array([[0.1, 0.0, 0.85], [0.0, 0.15, 0.85]])
    rng = np.random.default_rng(0)
    cases = [(h, b) for h, b in rng.uniform(-np.pi, np.pi, (200, 2))]
    cases += [(0.0, np.pi / 4 + e) for e in (-0.02, 0.02)]  # the milk's swap: turns of -45 and +45 degrees
    for h, b in cases:
        rot = np.array([rz(b), rz(b + 0.7)])
        world = World(domain.objects, np.zeros(8), pos, np.array([mat_to_quat(r) for r in rot]))
        obs = torch.from_numpy(F.encode(np.zeros(7), np.zeros(2), np.zeros(3), site_rotation(h), pos, rot, np.zeros((2, 3))))
        for i in range(2):
            want = nearest_grasp_yaw(world, i, h) - h
            got = float(inputs.attention(obs, torch.tensor(0), torch.tensor([i]), torch.ones(2))[-1])
            assert abs(got - want) < 1e-4, (domain.objects[i], h, b, got, want)
    swap = [float(inputs.attention(torch.from_numpy(F.encode(
        np.zeros(7), np.zeros(2), np.zeros(3), site_rotation(0.0), pos, np.array([rz(b), rz(b)]), np.zeros((2, 3)))),
        torch.tensor(0), torch.tensor([0]), torch.ones(2))[-1]) for b in (np.pi / 4 - 0.02, np.pi / 4 + 0.02)]
    assert swap[0] == pytest.approx(np.pi / 4 - 0.02, abs=1e-4) and swap[1] == pytest.approx(-np.pi / 4 + 0.02, abs=1e-4)
    can = make_domain("robosuite-pickplace", {"objects": "can", "grasp_turn": True}).policy_inputs()
    o = torch.from_numpy(F.encode(np.zeros(7), np.zeros(2), np.zeros(3), site_rotation(0.3), pos[:1], np.array([rz(1.0)]),
                                  np.zeros((1, 3))))
    assert float(can.attention(o, torch.tensor(0), torch.tensor([0]), torch.ones(1))[-1]) == 0.0


def test_with_two_objects_the_attention_names_the_actions_object_kind():
    """One control network per schema serves the milk and the cereal, whose grasps differ:
    the attention ends with the action's object's kind; a one-object scene's does not."""
    domain = make_domain("robosuite-pickplace", {"objects": "cereal,milk"})
    inputs = domain.policy_inputs()
    assert inputs.attention_dim == F.ATTENTION_DIM + F.KIND_DIM
    obs = torch.from_numpy(F.encode(np.zeros(7), np.zeros(2), np.zeros(3), np.eye(3),
                                    np.array([[0.1, 0.0, 0.8], [0.0, 0.1, 0.8]]), np.array([np.eye(3)] * 2),
                                    np.zeros((2, 3))))
    for i, name in enumerate(domain.objects):  # ("milk", "cereal")
        att = inputs.attention(obs, torch.tensor(0), torch.tensor([i]), torch.ones(2))
        assert att.shape[-1] == inputs.attention_dim
        assert torch.allclose(att[:F.ATTENTION_DIM], obs[F.object_block(2, i)] * torch.tensor(F.OBJECT_SCALES))
        assert att[F.ATTENTION_DIM:].tolist() == [float(k == name) for k in ("milk", "bread", "cereal", "can")]
    assert make_domain("robosuite-pickplace", {"objects": "can"}).policy_inputs().attention_dim == F.ATTENTION_DIM
    off = make_domain("robosuite-pickplace", {"objects": "cereal,milk", "object_kind": False}).policy_inputs()
    assert off.attention_dim == F.ATTENTION_DIM


def test_robot_motion_inputs_make_an_action_blind_to_the_other_objects():
    """``motion_inputs: robot``: π_lo reads the arm's and fingers' entries (scaled) and the
    attention, so moving the other object changes no control, and moving the action's
    own object does; the networks' width says what they read."""
    from tensordict import TensorDict

    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import recipe_from_dict

    recipe = recipe_from_dict({"domain": {"name": "robosuite-pickplace", "objects": "cereal,milk",
                                          "motion_inputs": "robot"}}, "<test>")
    policy = build_policy(recipe)
    inputs = recipe.make_domain().policy_inputs()
    assert policy.motion_policy.nets[0][0].in_features == F.OBJECTS_START + inputs.attention_dim
    obs = torch.randn(F.obs_dim(2), generator=torch.Generator().manual_seed(0))
    controls = []
    for moved in (None, 1, 0):  # the action names object 0 (the milk)
        o = obs.clone()
        if moved is not None:
            o[F.object_block(2, moved)] += 0.5
        td = TensorDict({keys.OBSERVATION: o, keys.GOAL: torch.ones(2), keys.TASK: torch.tensor(0),
                         keys.TASK_PARAMS: torch.tensor([0])}, [])
        with torch.no_grad():
            controls.append(policy.motion_policy.controls(policy.attention(td)))  # before the tanh
    assert torch.equal(controls[0], controls[1]) and not torch.allclose(controls[0], controls[2])
    with pytest.raises(Exception, match="domain.motion_inputs must be one of full, robot"):
        make_domain("robosuite-pickplace", {"objects": "can", "motion_inputs": "objects"})


def test_an_object_trunk_treats_the_objects_alike_and_trains_like_the_mlp(tmp_path):
    """``policy.task_net: objects``: swapping the milk's and the cereal's blocks and goal
    flags swaps their logits of every type and leaves the type logits as they were; the
    same loss trains it (a few steps lower it on fixed rows); a domain whose actions take
    more than the object, or that gives no layout, is refused by name, and so is a resume
    with the other trunk."""
    from tensordict import TensorDict

    from tamprl.objectives.task_imitation import TaskImitationLoss
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import RecipeError, recipe_from_dict

    recipe = recipe_from_dict({"domain": {"name": "robosuite-pickplace", "objects": "cereal,milk"},
                               "policy": {"task_net": "objects", "task_hidden": [32, 32]}}, "<test>")
    torch.manual_seed(0)
    tp = build_policy(recipe).task_policy
    obs = torch.randn(64, F.obs_dim(2), generator=torch.Generator().manual_seed(1))
    goal = torch.randint(0, 2, (64, 2), generator=torch.Generator().manual_seed(2)).float()
    swapped = obs.clone()
    swapped[:, F.object_block(2, 0)], swapped[:, F.object_block(2, 1)] = obs[:, F.object_block(2, 1)], obs[:, F.object_block(2, 0)]
    with torch.no_grad():
        a = tp.logits(TensorDict({keys.OBSERVATION: obs, keys.GOAL: goal}, [64]))
        b = tp.logits(TensorDict({keys.OBSERVATION: swapped, keys.GOAL: goal.flip(-1)}, [64]))
    n = tp.n_types
    assert torch.allclose(a[:, :n], b[:, :n], atol=1e-5)
    assert torch.allclose(a[:, n:].unflatten(-1, (n, 2)), b[:, n:].unflatten(-1, (n, 2)).flip(-1), atol=1e-5)
    rows = TensorDict({keys.OBSERVATION: obs, keys.GOAL: goal, keys.TASK: torch.randint(0, n, (64,)),
                       keys.TASK_PARAMS: torch.randint(0, 2, (64, 1))}, [64])
    loss = TaskImitationLoss(tp)
    opt = torch.optim.Adam(tp.parameters(), lr=1e-2)
    first = float(loss(rows)["loss_task"].detach())
    for _ in range(50):
        out = loss(rows)
        opt.zero_grad()
        out["loss_task"].backward()
        opt.step()
    assert float(loss(rows)["loss_task"].detach()) < 0.7 * first
    with pytest.raises(ValueError, match="pickplace2d"):
        build_policy(recipe_from_dict({"domain": {"name": "pickplace2d"}, "policy": {"task_net": "objects"}}, "<test>"))
    from tamprl.training.checkpoints import read_checkpoint

    run = tmp_path / "run"
    run.mkdir()
    torch.save({"recipe": recipe.to_dict(), "policy": {}}, run / "checkpoint.pt")
    flat = recipe_from_dict({"domain": {"name": "robosuite-pickplace", "objects": "cereal,milk"},
                             "policy": {"task_hidden": [32, 32]}}, "<test>")
    with pytest.raises(ValueError, match="trained with policy.task_net 'objects', the recipe says 'mlp'"):
        read_checkpoint(flat, run)
    with pytest.raises(RecipeError, match="policy.task_net"):
        recipe_from_dict({"domain": {"name": "robosuite-pickplace"}, "policy": {"task_net": "graph"}}, "r.yaml")


def test_object_networks_give_each_object_its_own_control_network():
    """``object_networks``: a control network per schema and object. A row runs the net
    of its schema and of the object its action names, alone or in a batch, and the loss
    of a row trains that net only."""
    from tensordict import TensorDict

    from tamprl.objectives.motion_imitation import MotionImitationLoss
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import recipe_from_dict

    recipe = recipe_from_dict({"domain": {"name": "robosuite-pickplace", "objects": "cereal,milk",
                                          "motion_inputs": "robot", "object_networks": True}}, "<test>")
    policy = build_policy(recipe)
    motion = policy.motion_policy
    assert len(motion.nets) == 4 * 2  # moveto, grasp, moveholding, putdown; milk, cereal
    obs = 0.02 * torch.randn(4, F.obs_dim(2), generator=torch.Generator().manual_seed(0))  # controls off tanh's flat
    task, params = torch.tensor([1, 1, 2, 0]), torch.tensor([[0], [1], [1], [0]])
    td = policy.attention(TensorDict({keys.OBSERVATION: obs, keys.GOAL: torch.ones(4, 2), keys.TASK: task,
                                      keys.TASK_PARAMS: params}, [4]))
    with torch.no_grad():
        batch = motion.controls(td)
        for i, net in enumerate((2 * 1 + 0, 2 * 1 + 1, 2 * 2 + 1, 0)):
            x = torch.cat([obs[i, :F.OBJECTS_START] * motion.entry_scales, td[keys.ATTENTION][i]])
            assert torch.allclose(batch[i], motion.nets[net](x), rtol=1e-4, atol=1e-5)
            assert torch.allclose(motion.controls(td[i]), batch[i], rtol=1e-4, atol=1e-5)  # one row: its own net alone
    loss = MotionImitationLoss(motion)
    row = td[1:2].clone()
    row.set(keys.ACTION, torch.zeros(1, 8))
    loss(row)["loss_motion"].backward()
    touched = [i for i, net in enumerate(motion.nets) if any(p.grad is not None and p.grad.abs().sum() > 0
                                                              for p in net.parameters())]
    assert touched == [3]  # grasp (1) of the cereal (object 1)


def test_the_neighbour_input_is_the_nearest_other_objects_offset_from_the_actions_object():
    """``neighbour_input``: π_lo's attention ends with where the nearest other object
    stands from the action's object (hand frame, scaled like the offsets), so a control
    network blind to the rest of the scene still sees what it must keep off."""
    domain = make_domain("robosuite-pickplace", {"objects": "all", "neighbour_input": True,
                                                 "object_kind": False})
    inputs = domain.policy_inputs()
    assert inputs.attention_dim == F.ATTENTION_DIM + F.NEIGHBOUR_DIM
    n = len(domain.objects)
    pos = np.array([[0.1, 0.0, 0.8], [0.1, 0.12, 0.8], [0.3, 0.3, 0.8], [0.1, -0.05, 0.85]])
    obs = torch.from_numpy(F.encode(np.zeros(7), np.zeros(2), np.zeros(3), np.eye(3), pos,
                                    np.array([np.eye(3)] * n), np.zeros((n, 3))))
    for i, nearest in ((0, 3), (1, 0), (2, 1), (3, 0)):
        att = inputs.attention(obs, torch.tensor(0), torch.tensor([i]), torch.ones(n))
        assert torch.allclose(att[:F.ATTENTION_DIM], obs[F.object_block(n, i)] * torch.tensor(F.OBJECT_SCALES))
        want = torch.tensor(pos[nearest] - pos[i], dtype=att.dtype) * F.TRANSLATION_SCALE
        assert torch.allclose(att[F.ATTENTION_DIM:], want, atol=1e-5), (i, att[F.ATTENTION_DIM:], want)
    batch = inputs.attention(obs.expand(4, -1), torch.zeros(4), torch.arange(4)[:, None], torch.ones(4, n))
    assert batch.shape == (4, inputs.attention_dim)
    with pytest.raises(Exception, match="domain.neighbour_input needs two or more objects"):
        make_domain("robosuite-pickplace", {"objects": "can", "neighbour_input": True})


def test_task_features_say_which_object_is_at_the_hand_and_which_at_its_target():
    """``task_features``: π_hi reads, per object, exp(-distance / scale) to the hand and
    to its target, so a held carton and a placed box are one number each."""
    domain = make_domain("robosuite-pickplace", {"objects": "cereal,milk", "task_features": True})
    inputs = domain.policy_inputs()
    assert inputs.task_features_dim == F.proximity_dim(2) == 4
    targets = np.array([[0.0, 0.16, 0.88], [0.3, 0.3, 0.9]])
    # the milk in the closed hand (4 cm below the site), the cereal on its target 0.5 m away
    obs = torch.from_numpy(F.encode(np.zeros(7), np.zeros(2), np.zeros(3), np.eye(3),
                                    np.array([[0.0, 0.0, -0.04], targets[1]]), np.array([np.eye(3)] * 2), targets
                                    + np.array([[0.0, 0.4, 0.0], [0.0, 0.0, 0.0]])))
    hand_milk, target_milk, hand_cereal, target_cereal = inputs.task_features(obs, torch.ones(2)).tolist()
    assert hand_milk > 0.6 and hand_cereal < 0.01  # exp(-0.4) and exp(-10)
    assert target_cereal == pytest.approx(1.0) and target_milk < 1e-3
    plain = make_domain("robosuite-pickplace", {"objects": "cereal,milk"}).policy_inputs()
    assert plain.task_features is None and plain.task_features_dim == 0


def test_a_grasp_ends_when_the_fingers_rest_on_the_object(can, can_env):
    """The expert's rows: the grasp's label does not linger on a state that no longer
    changes (π_hi could not tell it from the next action's first state), and the
    observation's finger motion tells a closing grasp from a finished one."""
    solver = make_solver(can)
    td = can_env.reset(can_env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([3])))
    sol = solver.solve(can_env.problem, seed=3)
    assert sol.solved
    obs = td[keys.OBSERVATION].numpy()
    assert np.all(obs[F.FINGER_MOTION] == 0)  # an episode starts at rest
    rows, held, motion = [], [], []  # (schema, gripper command, fingers); holding?; finger motion
    for step in sol.steps:
        tracker = can.tracker(step, obs, td[keys.GOAL].numpy())
        while (cmd := tracker.command(obs)) is not None:
            rows.append((step.action.split()[0][1:], cmd[7], obs[F.FINGERS].copy()))
            motion.append(obs[F.FINGER_MOTION].copy())
            held.append(can.problem_from_observation(obs, td[keys.GOAL].numpy(), 3).world.held is not None)
            td = can_env.step(td.set(keys.ACTION, torch.from_numpy(cmd)))["next"]
            obs = td[keys.OBSERVATION].numpy()
    assert can_env.succeeded()
    closing = [f for name, g, f in rows if name == "grasp" and g > 0]
    assert 0 < len(closing) < E.GRIPPER_STEPS
    still = sum(np.max(np.abs(b - a)) < E.FINGERS_STILL for a, b in zip(closing, closing[1:]))
    assert still <= 1
    fingers = np.array([f for _, _, f in rows])
    assert np.allclose(np.array(motion)[1:], fingers[1:] - fingers[:-1], atol=1e-6)  # the last step's motion
    names = [name for name, _, _ in rows]
    lift = names.index("moveholding")  # the first row after the grasp: the fingers at rest
    assert np.max(np.abs(motion[lift])) < E.FINGERS_STILL
    assert max(np.max(np.abs(m)) for m in motion[lift - len(closing) + 1:lift]) > E.FINGERS_STILL
    # an open hand over the can holds nothing; the hand that carries it does
    assert not any(h for (name, g, _), h in zip(rows, held) if name in ("moveto", "grasp") and g <= 0)
    assert all(h for name, h in zip(names, held) if name == "moveholding")


def test_noisy_observations_the_expert_plans_from_the_true_state():
    """Each observation draws fresh noise, so the expert's own rollouts give the samples
    (a robosuite reset costs a second: no extra resets for the statistics)."""
    domain = make_domain("robosuite-pickplace", {"objects": "can", "observation_noise": 0.01})
    env = domain.make_env(seed=0)
    check_env_specs(env)
    ranges = F.initial_ranges(("can",))
    expert = ExpertPolicy(make_solver(domain))
    blank = env.reset().empty()
    successes, diffs = 0, []
    for seed in SEEDS[:2]:
        td = env.reset(blank.clone().set(keys.PROBLEM_SEED, torch.tensor([seed])))
        roll = env.rollout(env.max_steps, expert, tensordict=td, auto_reset=False, break_when_any_done=True)
        successes += bool(roll["next", keys.SUCCESS][-1])
        diffs.append((roll[keys.OBSERVATION] - roll[keys.STATE]).numpy())
    assert successes >= 1
    diffs = np.concatenate(diffs)
    assert len(diffs) >= 40
    sd = np.std(diffs, axis=0)
    varied = ranges > 1e-3
    assert np.all(sd[~varied] < 1e-5)  # an entry that hardly varies gets hardly any noise
    ratio = sd[varied] / (0.01 * ranges[varied])
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio  # a standard deviation from 40+ samples
    with pytest.raises(Exception, match="observation_noise"):
        make_domain("robosuite-pickplace", {"objects": "can", "observation_noise": 2.0})
    env.rs.close()


@pytest.mark.skipif(not CAN.exists(), reason="no shipped can checkpoint")
def test_motion_feedback_warm_start_cuts_sco_iterations():
    policy = tamprl.load_policy(CAN)
    domain = policy.domain
    solver = make_solver(domain)
    warm = domain.policy_warm_start(policy.module)
    cold_it, warm_it = [], []
    for seed in (0, 1):
        problem = domain.sample_problem(seed, evaluation=True)
        world = domain.initial_world(problem)
        for step in solver.solve(problem, seed=seed).steps:
            path = warm(world, step.action)
            if step.action.split()[0][1:] not in WARM_SCHEMAS:
                assert path is None  # a cold start where the rollout does not pay
                # forced warm: the rollout's hand never changes, the schema's does (grasp
                # closes, putdown opens), and a warm start must keep the schema's
                rollout = warm.rollout(world, step.action)
                forced, _ = solver.refine(world, step.action, np.random.default_rng(seed), TAMPStats(),
                                          reference=rollout, init=rollout)
                assert forced is not None and len(set(rollout[:, 7])) == 1
                assert np.array_equal(forced.traj[:, 7], step.traj[:, 7]) and len(set(step.traj[:, 7])) == 2
                world = domain.apply(world, step.action, step.traj)
                continue
            assert path is not None and path.shape[1] == 8
            assert np.allclose(path[0], world.robot)
            assert np.all(path[:, :7] >= S.SAWYER_Q_LOW) and np.all(path[:, :7] <= S.SAWYER_Q_HIGH)
            s_cold, s_warm = TAMPStats(), TAMPStats()
            cold, _ = solver.refine(world, step.action, np.random.default_rng(seed), s_cold)
            hot, _ = solver.refine(world, step.action, np.random.default_rng(seed), s_warm, reference=path, init=path)
            assert cold is not None and hot is not None
            cold_it.append(s_cold.sco_iterations)
            warm_it.append(s_warm.sco_iterations)
            world = domain.apply(world, step.action, step.traj)
    assert sum(warm_it) < sum(cold_it)


@pytest.mark.skipif(not CAN.exists(), reason="no shipped can checkpoint")
def test_a_shipped_checkpoint_drives_plain_robosuite():
    import robosuite

    policy = tamprl.load_policy(CAN)
    json.dumps(policy.env_kwargs)  # plain data
    successes = 0
    for seed in SEEDS:
        env = robosuite.make(**{**policy.env_kwargs, "seed": seed})
        obs = env.reset()
        policy.reset()
        for _ in range(policy.max_steps):
            obs, reward, done, info = env.step(policy.act(obs))
            if env._check_success():
                break
        successes += bool(env._check_success())
        env.close()
    assert successes >= 2
    with pytest.raises(KeyError, match="Can_pos"):
        policy.reset()
        for _ in range(S.SETTLE_STEPS + 1):
            policy.act({"robot0_joint_pos": np.zeros(7)})


def test_load_policy_gives_the_2d_domain_the_same_entry_point():
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv

    policy = tamprl.load_policy(ROOT / "assets" / "checkpoints" / "pickplace2d" / "1obj.pt")
    env = PickPlace2DEnv(**policy.env_kwargs, seed=0)
    successes = 0
    for seed in SEEDS:
        td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([seed])))
        policy.reset()
        roll = env.rollout(policy.max_steps, policy, tensordict=td, auto_reset=False, break_when_any_done=True)
        successes += bool(roll["next", keys.SUCCESS][-1])
    assert successes >= 2


@pytest.mark.skipif(not CAN.exists(), reason="no shipped can checkpoint")
def test_the_task_planner_drives_the_shipped_can_policys_low_level():
    """tools/oracle_task_robosuite.py: π_lo under the planner's switching. Each action
    is the first of an FF plan from the simulator's state, kept until its postcondition
    holds; the shipped can's π_lo places the can so on most problems (10 of 10 measured)."""
    import importlib.util

    from tamprl.domains.robosuite_pickplace.motion import parse_action
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    spec = importlib.util.spec_from_file_location("oracle_task_robosuite", ROOT / "tools" / "oracle_task_robosuite.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    policy, recipe = load_policy(CAN)
    domain = domain_for_test(recipe, {})
    env = domain.make_env(seed=SEEDS[0], evaluation=True)
    solver = make_solver(domain)
    with torch.no_grad():
        rows = [tool.planner_episode(domain, solver, env, policy, s, grasp_delay=8) for s in SEEDS[:2]]
    env.rs.close()
    assert sum(r["success"] for r in rows) >= 1
    for r in rows:
        schemas = [parse_action(a.split(":", 1)[1])[0] for a in r["actions"]]  # "step:(schema object)"
        assert schemas[:4] == ["moveto", "grasp", "moveholding", "putdown"] or not r["success"], r["actions"]
        assert r["plans"] == len(r["actions"]) and 0 < r["steps"] <= env.max_steps
        assert r["success"] == (r["reason"] == "")
