"""MuJoCo simulator of the 2D pick-place world: model, LIDAR, control, real grasping."""

import math

import numpy as np
import pytest

from tamprl.domains.pickplace2d import geometry as g
from tamprl.domains.pickplace2d.mjcf import WORLD_XML, build_model
from tamprl.domains.pickplace2d.sim import PickPlaceSim

# Other objects parked in the corners of the free space, out of every test path.
CORNERS = np.array([[-9.8, -9.3], [9.8, -9.3], [-9.8, 3.3], [9.8, 3.3], [0.0, -9.3]])


def heading(theta):
    return np.array([math.cos(theta), math.sin(theta)])


def expected_lidar(pose, obj_pos):
    """Analytic ranges: first hit of each beam on the inner wall faces or an object."""
    x, y, th = pose
    out = []
    for k in range(g.LIDAR_BEAMS):
        d = heading(th + 2 * math.pi * k / g.LIDAR_BEAMS)
        ts = []
        for lim, p, v in ((g.WALL_X0, x, d[0]), (g.WALL_X1, x, d[0]),
                          (g.WALL_Y0, y, d[1]), (g.WALL_Y1, y, d[1])):
            if abs(v) > 1e-12 and (lim - p) / v > 0:
                ts.append((lim - p) / v)
        for c in obj_pos:
            rel = np.array([x, y]) - c
            b = rel @ d
            disc = b * b - (rel @ rel - g.OBJ_RADIUS**2)
            if disc >= 0 and -b - math.sqrt(disc) > 0:
                ts.append(-b - math.sqrt(disc))
        out.append(min(min(ts), g.LIDAR_RANGE))
    return np.array(out)


@pytest.mark.parametrize("n", range(1, g.MAX_OBJECTS + 1))
def test_model_loads(n):
    assert WORLD_XML.is_file()
    model = build_model(n)
    sim = PickPlaceSim(n)
    assert sim.n_objects == n
    assert model.nq == 3 + 2 + 3 * n
    assert model.nu == 5
    assert model.nsensor == g.LIDAR_BEAMS
    assert model.camera("top") is not None
    for i in range(g.N_TARGETS):  # targets are visual only
        gid = model.geom(f"target{i}").id
        assert model.geom_contype[gid] == 0 and model.geom_conaffinity[gid] == 0
    assert sim.state()["obj_pos"].shape == (n, 2)


@pytest.mark.parametrize("n", [0, 6, -1])
def test_rejects_bad_object_count(n):
    with pytest.raises(ValueError, match="n_objects"):
        PickPlaceSim(n)


def test_reset_validates_and_sets_state():
    sim = PickPlaceSim(2)
    with pytest.raises(ValueError, match="obj_pos"):
        sim.reset(np.zeros(3), np.zeros((3, 2)))
    sim.reset(np.array([1.0, -2.0, 0.5]), np.array([[3.0, -3.0], [-3.0, -3.0]]))
    st = sim.state()
    np.testing.assert_allclose(st["robot_pose"], [1.0, -2.0, 0.5])
    np.testing.assert_allclose(st["obj_pos"], [[3.0, -3.0], [-3.0, -3.0]])
    assert st["gripper_closed"] is False
    assert st["finger_gap"] == pytest.approx(2 * g.FINGER_OPEN)
    np.testing.assert_allclose(sim.grasp_point(), np.array([1.0, -2.0]) + g.GRASP_OFFSET * heading(0.5))
    # A reset holding an object: fingers closed on it, and it stays held as the robot moves.
    pose = np.array([1.0, -2.0, 0.5])
    objs = np.array([pose[:2] + g.GRASP_OFFSET * heading(0.5), [-3.0, -3.0]])
    sim.reset(pose, objs, gripper_closed=True)
    assert sim.held_object() == 0
    for _ in range(5):
        sim.step(np.array([2.0, 0.0, 0.0, 1.0]))
    assert sim.held_object() == 0
    assert np.linalg.norm(sim.state()["obj_pos"][0] - sim.grasp_point()) < 0.02


def test_lidar_matches_walls_and_objects():
    sim = PickPlaceSim(2)
    objs = np.array([[3.0, -3.0], [-9.8, 3.3]])
    for pose, closed in (((0.0, -3.0, 0.0), False), ((8.0, -8.0, 2.0), True), ((-5.0, 1.0, -1.0), False)):
        sim.reset(np.array(pose), objs, gripper_closed=closed)
        r = sim.lidar()
        assert r.shape == (g.LIDAR_BEAMS,)
        # Every beam reads the nearest wall or object (never the robot's own fingers),
        # clipped to LIDAR_RANGE where nothing is in range.
        np.testing.assert_allclose(r, expected_lidar(pose, objs), atol=1e-6)
    # Beam 0 looks along the heading: facing the right wall from 2 units away.
    sim.reset(np.array([g.WALL_X1 - 2.0, -3.0, 0.0]), objs)
    assert sim.lidar()[0] == pytest.approx(2.0, abs=1e-6)
    assert np.all(sim.lidar() <= g.LIDAR_RANGE)


def test_velocity_control_moves_robot_in_world_frame():
    sim = PickPlaceSim(1)
    sim.reset(np.array([0.0, -3.0, 0.7]), np.array([[-6.0, 0.0]]))
    for _ in range(10):
        sim.step(np.array([1.0, 0.5, 0.0, -1.0]))
    x, y, th = sim.state()["robot_pose"]
    assert x == pytest.approx(1.0, abs=0.02)  # 10 steps x 0.1 s x 1.0 per s
    assert y == pytest.approx(-2.5, abs=0.02)
    assert th == pytest.approx(0.7, abs=1e-3)
    for _ in range(5):
        sim.step(np.array([0.0, 0.0, 1.0, -1.0]))
    assert sim.state()["robot_pose"][2] == pytest.approx(1.2, abs=0.02)


def straight(a, b, n):
    return np.linspace(np.asarray(a, float), np.asarray(b, float), n)


def test_track_small_error_and_retime_limits():
    sim = PickPlaceSim(5)
    start = np.array([-7.0, -8.0, 0.0])
    sim.reset(start, CORNERS)
    # 20 waypoints spanning ~15 units with a half turn on the way.
    t = np.linspace(0, 1, 20)
    path = np.stack([-7 + 14 * t, -8 + 3 * np.sin(np.pi * t), np.pi * t], axis=1)
    refs = sim.retime(path)
    steps = np.diff(refs, axis=0)
    assert np.hypot(steps[:, 0], steps[:, 1]).max() <= g.MAX_STEP + 1e-9
    assert np.abs(steps[:, 2]).max() <= g.MAX_ROT_STEP + 1e-9
    out = sim.track(path, gripper_closed=False, settle_steps=3)
    assert out["steps"] == len(refs) - 1 + 1 + 3
    assert out["max_tracking_error"] < 0.08
    final = sim.state()["robot_pose"]
    assert np.linalg.norm(final[:2] - path[-1, :2]) < 0.02
    assert abs(final[2] - math.pi) < 0.02 or abs(final[2] + math.pi) < 0.02
    np.testing.assert_allclose(sim.state()["obj_pos"], CORNERS, atol=1e-9)


def test_grasp_transfer_place_retreat_in_real_physics():
    sim = PickPlaceSim(3)
    obj = np.array([-2.0, -3.0])
    objs = np.vstack([obj, CORNERS[:2]])
    th0 = math.pi / 2
    start = np.array([-4.0, -7.0, 0.0])
    sim.reset(start, objs)
    assert sim.held_object() is None
    # moveto-and-grasp: swing round to face the object, then approach straight along
    # the heading over the last steps so the object passes between the open fingers.
    pre = np.array([*(obj - (g.GRASP_OFFSET + 0.6) * heading(th0)), th0])
    grasp = np.array([*(obj - g.GRASP_OFFSET * heading(th0)), th0])
    path = np.vstack([straight(start, pre, 18), straight(pre, grasp, 3)[1:]])
    out = sim.track(path, gripper_closed=False)
    assert out["max_tracking_error"] < 0.08
    assert np.linalg.norm(sim.state()["obj_pos"][0] - obj) < 0.02  # not pushed away
    sim.actuate_gripper(True, 3)
    assert sim.held_object() == 0
    assert sim.state()["gripper_closed"] is True
    assert 2 * g.FINGER_CLOSED < sim.state()["finger_gap"] <= 2 * g.OBJ_RADIUS + 1e-3
    # transfer: ~5 units and a quarter turn, at full speed.
    p0 = sim.state()["robot_pose"]
    p1 = p0 + np.array([4.0, 3.0, -math.pi / 2])
    out = sim.track(straight(p0, p1, 20), gripper_closed=True)
    assert out["max_tracking_error"] < 0.08
    assert sim.held_object() == 0
    release_at = sim.grasp_point()
    assert np.linalg.norm(sim.state()["obj_pos"][0] - release_at) < 0.05
    # place-and-retreat: open, then back off along the heading.
    sim.actuate_gripper(False, 3)
    assert sim.held_object() is None
    assert sim.state()["finger_gap"] == pytest.approx(2 * g.FINGER_OPEN, abs=1e-3)
    p0 = sim.state()["robot_pose"]
    back = p0 - np.array([*(1.2 * heading(p0[2])), 0.0])
    sim.track(straight(p0, back, 9), gripper_closed=False)
    assert sim.held_object() is None
    placed = sim.state()["obj_pos"][0]
    assert np.linalg.norm(placed - release_at) < 0.05
    for _ in range(10):  # and it stays there
        sim.step(np.zeros(4))
    np.testing.assert_allclose(sim.state()["obj_pos"][0], placed, atol=1e-6)
    np.testing.assert_allclose(sim.state()["obj_pos"][1:], CORNERS[:2], atol=1e-9)


def test_object_untouched_when_robot_passes_at_distance():
    sim = PickPlaceSim(1)
    obj = np.array([0.0, -3.0])
    # Robot centre passes 0.7 from the object centre, gripper pointing away from it
    # (as the planner keeps the grasp point >= GRIPPER_RADIUS + OBJ_RADIUS away).
    th = -math.pi / 2
    a, b = np.array([-4.0, -3.7, th]), np.array([4.0, -3.7, th])
    sim.reset(a, obj[None])
    out = sim.track(straight(a, b, 20), gripper_closed=False)
    assert out["max_tracking_error"] < 0.08
    np.testing.assert_allclose(sim.state()["obj_pos"][0], obj, atol=1e-6)
    # Same with the gripper closed (on nothing) and the heading along the motion.
    th = 0.0
    a, b = np.array([-4.0, -2.3, th]), np.array([4.0, -2.3, th])
    sim.reset(a, obj[None], gripper_closed=True)
    sim.track(straight(a, b, 20), gripper_closed=True)
    np.testing.assert_allclose(sim.state()["obj_pos"][0], obj, atol=1e-6)
