"""The NumPy arm kinematics and sphere collision model against MuJoCo on robosuite's
Sawyer: poses and Jacobians to ~1e-9, collision Jacobians against finite differences,
and the spheres never reporting more clearance than MuJoCo's geom distance."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import robosuite

from tamprl.domains.robosuite_pickplace import collision as C
from tamprl.domains.robosuite_pickplace.kinematics import ArmKinematics

GRIP = "gripper0_right_grip_site"


@pytest.fixture(scope="module")
def sim():
    """One PickPlace env for the module (its first build JIT-compiles for seconds)."""
    env = robosuite.make("PickPlace", robots="Sawyer", single_object_mode=2, object_type="can",
                         has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False)
    env.reset()
    yield env.sim.model._model, env.sim.data._data
    env.close()


def _random_q(model, n, seed):
    lo, hi = model.jnt_range[:7].T
    return np.random.default_rng(seed).uniform(lo, hi, (n, 7))


def _fixed_qpos(model, seed=1):
    """qpos with the fingers at a random opening: the frozen joints must be honoured."""
    q = model.qpos0.copy()
    rng = np.random.default_rng(seed)
    for j in (7, 8):
        q[model.jnt_qposadr[j]] = rng.uniform(*model.jnt_range[j])
    return q


def _set(model, data, fixed, q):
    data.qpos[:] = fixed
    data.qpos[:7] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def _robot_bodies(model):
    return [model.body(b).name for b in range(model.nbody) if model.body(b).name.startswith(("robot0_", "gripper0_"))]


def _robot_sites(model):
    return [model.site(s).name for s in range(model.nsite) if model.site(s).name.startswith(("robot0_", "gripper0_"))]


def _bin_geoms(model):
    return [g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name in ("bin1", "bin2")
            and (model.geom_contype[g] or model.geom_conaffinity[g])]


def test_poses_and_jacobians_match_mujoco(sim):
    model, data = sim
    fixed = _fixed_qpos(model)
    sites, bodies = _robot_sites(model), _robot_bodies(model)
    kin = ArmKinematics(model, sites + bodies, fixed_qpos=fixed)
    q = _random_q(model, 12, seed=0)
    frames, jacp, jacr = kin.jacobians(q)
    Jp, Jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for s in range(len(q)):
        _set(model, data, fixed, q[s])
        for i, name in enumerate(sites + bodies):
            if i < len(sites):
                sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
                pos, rot = data.site_xpos[sid], data.site_xmat[sid].reshape(3, 3)
                mujoco.mj_jacSite(model, data, Jp, Jr, sid)
            else:
                bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
                pos, rot = data.xpos[bid], data.xmat[bid].reshape(3, 3)
                mujoco.mj_jacBody(model, data, Jp, Jr, bid)
            np.testing.assert_allclose(frames.pos[s, i], pos, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(frames.rot[s, i], rot, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(jacp[s, i], Jp[:, :7], atol=1e-9, err_msg=name)
            np.testing.assert_allclose(jacr[s, i], Jr[:, :7], atol=1e-9, err_msg=name)
        # joint axes and anchors, MuJoCo's xaxis / xanchor
        np.testing.assert_allclose(frames.axis[s], data.xaxis[:7], atol=1e-9)
        np.testing.assert_allclose(frames.anchor[s], data.xanchor[:7], atol=1e-9)


def test_point_jacobian_of_collision_spheres_matches_mj_jac(sim):
    model, data = sim
    fixed = _fixed_qpos(model, seed=2)
    kin = ArmKinematics(model, fixed_qpos=fixed)
    spheres, _ = C.robot_spheres(kin)
    q = _random_q(model, 6, seed=3)
    T, axis, anchor = kin.links(q)
    pts, _ = kin.place(T, spheres.link, spheres.center)
    J = kin.point_jacobian(pts, spheres.link, axis, anchor)
    link_body = model.jnt_bodyid[kin.joint_ids]
    Jp = np.zeros((3, model.nv))
    for s in range(len(q)):
        _set(model, data, fixed, q[s])
        for i in range(len(spheres.link)):
            mujoco.mj_jac(model, data, Jp, None, pts[s, i], int(link_body[spheres.link[i]]))
            np.testing.assert_allclose(J[s, i], Jp[:, :7], atol=1e-9)


def test_only_hinges_are_optimized(sim):
    model, _ = sim
    with pytest.raises(ValueError, match="not a hinge"):
        ArmKinematics(model, joints=["gripper0_right_l_finger_joint"])
    with pytest.raises(ValueError, match="neither hinge nor slide"):  # the can's free joint
        ArmKinematics(model, ["Can_main"])


def test_sphere_fits_contain_their_primitive():
    """Boundary-heavy samples of each primitive (points pushed outside, projected back)
    all lie in some sphere; a box's spheres overshoot its faces by at most ``tol``, a
    cylinder's its radius by at most ``tol``."""
    rng = np.random.default_rng(0)
    tol = 0.01
    for gtype, size in ((5, [0.06, 0.17, 0]), (5, [0.055, 0.025, 0]), (3, [0.03, 0.1, 0]),
                        (6, [0.005, 0.00675, 0.0375]), (6, [0.015, 0.05, 0.075]), (2, [0.07, 0, 0])):
        size = np.array(size, dtype=np.float64)
        c, r = C.fit_spheres(gtype, size, tol=tol)
        ext = np.array([size[0], size[0], size[1]]) if gtype in (3, 5) else size
        pts = rng.uniform(-1.4, 1.4, (20000, 3)) * (ext + (size[0] if gtype == 3 else 0))
        if gtype == 6:
            pts = np.clip(pts, -size, size)
        elif gtype == 2:
            n = np.linalg.norm(pts, axis=1, keepdims=True)
            pts = pts * np.minimum(1.0, size[0] / n)
        else:
            axial = np.clip(pts[:, 2], -size[1], size[1])
            rel = pts - np.stack([0 * axial, 0 * axial, axial], axis=1)
            if gtype == 5:
                rel[:, 2] = 0.0
            n = np.linalg.norm(rel, axis=1, keepdims=True)
            pts = np.stack([0 * axial, 0 * axial, axial], axis=1) + rel * np.minimum(1.0, size[0] / n)
        inside = (np.linalg.norm(pts[:, None] - c[None], axis=2) <= r[None] + 1e-12).any(axis=1)
        assert inside.all(), (gtype, size)
        if gtype == 6:
            assert C.overshoot(gtype, size, c, r) <= tol + 1e-12
        else:
            assert r.max() - size[0] <= tol + 1e-12


@pytest.fixture(scope="module")
def scene(sim):
    model, data = sim
    fixed = data.qpos.copy()
    kin = ArmKinematics(model, fixed_qpos=fixed)
    bins = _bin_geoms(model)
    can = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "Can_g0")]
    boxes = C.boxes_from_geoms(model, data, bins + can)
    held = C.HeldBox(pos=np.array([0.0, 0.0, -0.03]), rot=np.eye(3), half=np.array([0.03, 0.02, 0.05]), name="Cereal")
    return kin, C.CollisionModel.for_robot(kin, boxes, held=held), bins, fixed


def test_collision_jacobian_matches_finite_differences(scene, sim):
    model, _ = sim
    _, cm, _, _ = scene
    pairs = cm.all_pairs()
    q = _random_q(model, 20, seed=4)
    vals, jac = cm.distances(q, pairs)
    assert vals.shape == (20, len(pairs)) and jac.shape == (20, len(pairs), 7)
    eps = 1e-6
    fd = np.stack([(cm.values(q + eps * e, pairs) - cm.values(q - eps * e, pairs)) / (2 * eps)
                   for e in np.eye(7)], axis=2)
    # a min over spheres switches where two tie: skip the rare rows within a step of a switch
    d, _, _, starts, counts, _, _ = cm._sphere_distances(q, pairs)
    gap = d - np.repeat(vals, counts, axis=1)
    second = np.minimum.reduceat(np.where(gap > 0, gap, np.inf), starts, axis=1)
    smooth = second > 1e-4  # inf for one-sphere rows
    assert smooth.mean() > 0.9
    np.testing.assert_allclose(jac[smooth], fd[smooth], atol=1e-6)
    assert (np.abs(jac[:, [i for i, (g, _) in enumerate(cm.labels(pairs)) if g == "Cereal"]]).sum() > 0)


def _box_surface(center, rot, half, n=9):
    """Points on a box's faces (a grid per face), world frame."""
    t = np.linspace(-1, 1, n)
    a, b = np.meshgrid(t, t, indexing="ij")
    a, b = a.ravel(), b.ravel()
    faces = []
    for k in range(3):
        for s in (-1.0, 1.0):
            p = np.zeros((len(a), 3))
            i, j = [x for x in range(3) if x != k]
            p[:, k], p[:, i], p[:, j] = s, a, b
            faces.append(p)
    return center + (np.concatenate(faces) * half) @ rot.T


def test_spheres_are_conservative_against_mujoco(scene, sim):
    """Where MuJoCo says apart, the sphere model's distance is no larger; where MuJoCo
    says penetrating, so does the sphere model. Checked in the near field (distances
    under 0.3 m, what SCO's constraints act on): MuJoCo 3.9's mj_geomDistance returns a
    spurious 0.0 for some far pairs at a large distmax, and for some separated box-box
    pairs at any distmax, so the box geoms (the fingers) are measured from a grid of
    their surface points instead (an upper bound of their distance)."""
    model, data = sim
    kin, cm, bins, fixed = scene
    pairs = np.array([(g, b) for g, b in cm.all_pairs() if b < len(bins) and cm.spheres.groups[g] != "Cereal"])
    q = _random_q(model, 25, seed=5)
    vals = cm.values(q, pairs)
    near = penetrating = 0
    for s in range(len(q)):
        _set(model, data, fixed, q[s])
        for row, (g, b) in enumerate(pairs):
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, cm.spheres.groups[g])
            if model.geom_type[gid] == 6:
                pts = _box_surface(data.geom_xpos[gid], data.geom_xmat[gid].reshape(3, 3), model.geom_size[gid])
                ref = C.box_signed_distance(pts, cm.boxes.center[b], cm.boxes.rot[b], cm.boxes.half[b])[0].min()
            else:
                ref = mujoco.mj_geomDistance(model, data, gid, bins[b], 0.3, None)
            if ref >= 0.3:
                continue
            near += 1
            if ref < 0:
                penetrating += 1
                assert vals[s, row] < 0, cm.labels(pairs[row:row + 1])
            else:
                assert vals[s, row] <= ref + 1e-6, (cm.labels(pairs[row:row + 1]), vals[s, row], ref)
    assert near > 100 and penetrating > 0


def test_held_box_is_covered(scene):
    """The held box's surface, carried by the grip site, is never nearer a box than the
    held spheres say."""
    kin, cm, _, _ = scene
    held_kin = ArmKinematics(kin.model, [GRIP], fixed_qpos=kin.fixed_qpos)
    pairs = cm.all_pairs(["Cereal"])
    q = _random_q(kin.model, 10, seed=6)
    vals = cm.values(q, pairs)
    f = held_kin.forward(q)
    for s in range(len(q)):
        R = f.rot[s, 0]
        pts = _box_surface(f.pos[s, 0] + R @ np.array([0.0, 0.0, -0.03]), R, np.array([0.03, 0.02, 0.05]))
        for row, (_, b) in enumerate(pairs):
            ref = C.box_signed_distance(pts, cm.boxes.center[b], cm.boxes.rot[b], cm.boxes.half[b])[0].min()
            assert vals[s, row] <= ref + 1e-9 or (ref < 0 and vals[s, row] < 0)


def test_broad_phase_keeps_m_fixed(scene, sim):
    model, _ = sim
    _, cm, _, _ = scene
    traj = np.linspace(_random_q(model, 1, 7)[0], _random_q(model, 1, 8)[0], 30)
    closest = cm.values(traj, cm.all_pairs()).min(axis=0)
    margin = float(np.median(closest))
    pairs = cm.prune_pairs(traj, margin=margin)
    assert 0 < len(pairs) < len(cm.all_pairs())
    assert len(pairs) == (closest <= margin).sum()
    fn = cm.constraint(pairs, clearance=0.01, dof=8)
    poses = np.concatenate([traj, np.zeros((30, 1))], axis=1)
    vals, jac, labels = fn(poses)
    assert vals.shape == (30, len(pairs)) and jac.shape == (30, len(pairs), 8) and len(labels) == len(pairs)
    assert not jac[:, :, 7].any()
    far = _random_q(model, 4, 9)
    assert fn(np.concatenate([far, np.ones((4, 1))], axis=1))[0].shape == (4, len(pairs))


def test_link_groups_are_the_min_over_their_geoms(scene, sim):
    model, _ = sim
    kin, cm, _, _ = scene
    by_link = C.CollisionModel.for_robot(kin, cm.boxes, group_by="link")
    assert len(by_link.spheres.groups) == 7
    spheres, _ = C.robot_spheres(kin)
    by_geom = C.CollisionModel(kin, spheres, cm.boxes)
    q = _random_q(model, 5, seed=10)
    per_geom = by_geom.values(q, by_geom.all_pairs()).reshape(5, len(spheres.groups), len(cm.boxes))
    per_link = by_link.values(q, by_link.all_pairs()).reshape(5, 7, len(cm.boxes))
    for g in range(len(spheres.groups)):
        link = spheres.link[spheres.group == g][0]
        row = by_link.group_index(model.body(int(model.jnt_bodyid[kin.joint_ids[link]])).name)
        assert (per_link[:, row] <= per_geom[:, g] + 1e-12).all()
    np.testing.assert_allclose(per_link.min(axis=1), per_geom.min(axis=1))
