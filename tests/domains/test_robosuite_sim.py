"""robosuite PickPlace simulator layer: seeding, object sets, joint-velocity tracking, success."""

from __future__ import annotations

import json

import numpy as np
import pytest
import robosuite

from tamprl.domains.robosuite_pickplace import sim

# Measured by tools/bench_joint_tracking.py at the chosen setting (kp 1000, 20 Hz): all seven
# joints on a 0.5 rad/s sine for 2.5 s track within 0.004 rad (max) and 0.010 rad/s (RMS
# per-step velocity). Asserted ~3x looser so another CPU / load does not matter.
MAX_POS_ERR = 0.015
RMS_VEL_ERR = 0.03
T_PROFILE = 2.5


@pytest.fixture(scope="module")
def can_env():
    env = sim.make_robosuite_env("can", seed=0)
    yield env
    env.close()


@pytest.fixture(scope="module")
def two_env():
    env = sim.make_robosuite_env("cereal,milk", seed=0)
    yield env
    env.close()


def scene(env) -> np.ndarray:
    parts = [sim.arm_q(env), sim.gripper_q(env)]
    for n in sim.active_objects(env):
        p, q = sim.object_pose(env, n)
        parts += [p, q]
    return np.concatenate(parts)


def sine_profile(control_freq: int, amp: float = 0.5) -> np.ndarray:
    t = np.arange(int(round(T_PROFILE * control_freq))) / control_freq
    signs = np.array([1, -1, 1, -1, 1, -1, 1])
    k = np.array([1, 2, 1, 3, 2, 3, 1])
    return amp * signs * np.sin(2 * np.pi * k * t[:, None] / T_PROFILE)


def drive(env, v_prof: np.ndarray, gripper: float = -1.0) -> np.ndarray:
    adapter = sim.JointVelocityAction.for_env(env)
    qs = [sim.arm_q(env)]
    for v in v_prof:
        env.step(adapter(v, gripper))
        qs.append(sim.arm_q(env))
    return np.array(qs)


def test_same_seed_same_scene(two_env):
    state = np.random.get_state()[1].copy()
    sim.reset_scene(two_env, "cereal,milk", 7)
    a = scene(two_env)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # no global np.random use
    sim.reset_scene(two_env, "cereal,milk", 3)  # something else in between
    drive(two_env, np.full((5, 7), 0.2))
    sim.reset_scene(two_env, "cereal,milk", 7)
    b = scene(two_env)
    np.testing.assert_allclose(a, b, atol=1e-9)
    fresh = sim.make_robosuite_env("cereal,milk", seed=7)  # a new env agrees with a reused one
    try:
        np.testing.assert_allclose(scene(fresh), a, atol=1e-9)
    finally:
        fresh.close()


def test_different_seeds_differ(can_env):
    poses = []
    for seed in range(4):
        sim.reset_scene(can_env, "can", seed)
        poses.append(sim.object_pose(can_env, "can")[0])
    poses = np.array(poses)
    d = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=-1)
    assert np.all(d[~np.eye(4, dtype=bool)] > 1e-3)


def test_object_sets_data():
    assert sim.parse_objects("all") == ["milk", "bread", "cereal", "can"]
    assert sim.parse_objects("cereal,milk") == ["milk", "cereal"] == sim.parse_objects(["cereal", "milk"])
    for one in ("can", "milk", "bread", "cereal"):
        kw = sim.env_kwargs(one)
        assert kw["single_object_mode"] == 2 and kw["object_type"] == one
    for many in ("cereal,milk", "all"):
        assert sim.env_kwargs(many)["single_object_mode"] == 0
    for bad in ("banana", "can,can", ""):
        with pytest.raises(ValueError):
            sim.parse_objects(bad)
    with pytest.raises(ValueError):
        sim.env_kwargs("can", robot="UR5e")


@pytest.mark.parametrize("objects", ["can", "cereal,milk"])
def test_object_sets_in_scene(objects, can_env, two_env):
    env = can_env if objects == "can" else two_env
    sim.reset_scene(env, objects, 5)
    names = sim.parse_objects(objects)
    assert sorted(sim.active_objects(env)) == sorted(names)
    bin1 = np.asarray(env.bin1_pos)
    for n in sim.OBJECT_NAMES:
        p = sim.object_pose(env, n)[0]
        if n in names:  # in the left bin, on the table
            assert np.all(np.abs(p[:2] - bin1[:2]) < 0.25) and 0.8 < p[2] < 1.0, (n, p)
        else:  # robosuite's clear_objects: far away
            assert np.linalg.norm(p[:2]) > 5.0, (n, p)


def test_velocity_action_tracks(can_env):
    sim.reset_scene(can_env, "can", 0)
    f = can_env.control_freq
    v = sine_profile(f)
    qs = drive(can_env, v)
    q_ref = qs[0] + np.r_[np.zeros((1, 7)), np.cumsum(v / f, axis=0)]
    assert np.abs(qs - q_ref).max() < MAX_POS_ERR
    v_real = np.diff(qs, axis=0) * f
    assert np.sqrt(np.mean((v_real - v) ** 2)) < RMS_VEL_ERR
    # and it really moved (the reference controller lags ~0.34 rad here)
    assert np.abs(qs - qs[0]).max() > 0.2


def test_adapter_is_stateful_not_drifting():
    a = sim.JointVelocityAction(control_freq=20)
    a.reset(np.zeros(7))
    v = np.full(7, 0.4)
    for _ in range(10):
        act = a(v, 1.0)
    np.testing.assert_allclose(a.q_ref, 0.2)  # integral of the command, not of the realised motion
    assert act.shape == (8,) and act[-1] == 1.0
    assert a(np.zeros(7), -0.3)[-1] == -1.0
    a.reset(np.zeros(7))
    a(np.full(7, 100.0), 1.0)  # clipped to the joint velocity limits
    np.testing.assert_allclose(a.q_ref, sim.SAWYER_V_MAX / 20)


def test_env_kwargs_plain_robosuite_same_trajectory(two_env):
    kw = sim.env_kwargs("cereal,milk")
    assert json.loads(json.dumps(kw)) == kw  # plain data
    plain = robosuite.make(**kw)
    try:
        v = sine_profile(kw["control_freq"], amp=0.3)[:20]
        out = []
        for env in (two_env, plain):
            sim.reset_scene(env, "cereal,milk", 11)
            adapter = sim.JointVelocityAction(control_freq=kw["control_freq"])  # from constants, not the env
            adapter.reset(sim.arm_q(env))
            traj = [scene(env)]
            for k, vk in enumerate(v):
                env.step(adapter(vk, 1.0 if k >= 10 else -1.0))
                traj.append(scene(env))
            out.append(np.array(traj))
        np.testing.assert_allclose(out[0], out[1], atol=1e-6)
    finally:
        plain.close()


def test_state_helpers(can_env):
    sim.reset_scene(can_env, "can", 2)
    q = sim.arm_q(can_env) + np.array([0.1, -0.1, 0.05, 0.1, -0.05, 0.1, 0.2])
    adapter = sim.JointVelocityAction.for_env(can_env)
    sim.set_arm_q(can_env, q, adapter)
    np.testing.assert_allclose(sim.arm_q(can_env), q)
    np.testing.assert_allclose(adapter.q_ref, q)
    pos, rot = sim.eef_pose(can_env)
    assert pos.shape == (3,) and rot.shape == (3, 3)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-9)
    site = sim.mj_model(can_env).site(sim.GRIP_SITE).id
    np.testing.assert_allclose(sim.mj_data(can_env).site_xpos[site], pos)
    q7 = sim.arm_q(can_env)
    can_env.step(adapter(np.zeros(7), -1.0))  # holds the set pose
    assert np.abs(sim.arm_q(can_env) - q7).max() < 5e-3


@pytest.mark.parametrize("objects", ["can", "cereal,milk"])
def test_success_measures(objects, can_env, two_env):
    env = can_env if objects == "can" else two_env
    sim.reset_scene(env, objects, 4)
    assert not sim.robosuite_success(env)
    assert not env._check_success()
    assert not sim.within_12cm(env)
    for n, target in sim.object_targets(env).items():
        sim.set_object_pose(env, n, target, np.array([1.0, 0, 0, 0]))
    assert sim.within_12cm(env)
    adapter = sim.JointVelocityAction.for_env(env)
    for _ in range(10):  # let them settle in their compartments
        env.step(adapter(np.zeros(7), -1.0))
    assert sim.within_12cm(env)
    assert sim.robosuite_success(env)
    if objects == "can":
        assert env._check_success()  # robosuite's own, single-object mode
