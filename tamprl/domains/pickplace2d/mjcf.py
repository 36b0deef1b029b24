"""MuJoCo model of the 2D pick-place world, built from geometry.py.

The static, non-geometric part (physics options, contact defaults, materials) lives in
``assets/pickplace2d/world.xml``. Everything sized by a domain constant -- walls,
targets, the robot with its two fingers and its LIDAR, the objects, actuators, sensors
and the top camera -- is added here from :mod:`geometry`, so the planner's constraints
and the simulated bodies cannot drift apart.

Names in the compiled model (what :mod:`sim` looks up):

- joints ``robot_x``, ``robot_y`` (world-frame slides), ``robot_theta`` (hinge about z);
  ``finger_left`` / ``finger_right`` (slides, 0 = open, closing is positive);
  ``obj{i}_x``, ``obj{i}_y``, ``obj{i}_theta``
- actuators ``vel_x``, ``vel_y``, ``vel_theta`` (velocity), ``grip_left``,
  ``grip_right`` (position, force limited)
- sensors ``lidar{k}`` (rangefinders, beam k at heading + 2 pi k / LIDAR_BEAMS)
- bodies ``robot``, ``finger_left``, ``finger_right``, ``obj{i}``; camera ``top``
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

from . import geometry as g

# assets/ sits at the repository root, three levels above tamprl/domains/pickplace2d/.
ASSET_DIR = Path(__file__).resolve().parents[3] / "assets" / "pickplace2d"
WORLD_XML = ASSET_DIR / "world.xml"

# Finger joint travel from open (0) to the commanded closed position.
FINGER_TRAVEL = g.FINGER_OPEN - g.FINGER_CLOSED


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.12g}" for v in values)


def _sub(parent: ET.Element, tag: str, **attrs) -> ET.Element:
    return ET.SubElement(parent, tag, {k: str(v) for k, v in attrs.items()})


def _add_walls(world: ET.Element) -> None:
    t, h = g.WALL_THICKNESS, g.WALL_HALF_HEIGHT
    cx, cy = (g.WALL_X0 + g.WALL_X1) / 2, (g.WALL_Y0 + g.WALL_Y1) / 2
    hx, hy = (g.WALL_X1 - g.WALL_X0) / 2 + t, (g.WALL_Y1 - g.WALL_Y0) / 2 + t
    walls = {
        "wall_left": ((g.WALL_X0 - t / 2, cy), (t / 2, hy)),
        "wall_right": ((g.WALL_X1 + t / 2, cy), (t / 2, hy)),
        "wall_bottom": ((cx, g.WALL_Y0 - t / 2), (hx, t / 2)),
        "wall_top": ((cx, g.WALL_Y1 + t / 2), (hx, t / 2)),
    }
    for name, ((x, y), (sx, sy)) in walls.items():
        _sub(world, "geom", name=name, type="box", pos=_fmt(x, y, 0), size=_fmt(sx, sy, h),
             material="wall")


def _add_floor_targets_camera(world: ET.Element) -> None:
    cx, cy = (g.WALL_X0 + g.WALL_X1) / 2, (g.WALL_Y0 + g.WALL_Y1) / 2
    half_w = (g.WALL_X1 - g.WALL_X0) / 2 + g.WALL_THICKNESS
    half_h = (g.WALL_Y1 - g.WALL_Y0) / 2 + g.WALL_THICKNESS
    floor_z = -max(g.OBJ_HALF_HEIGHT, g.ROBOT_HALF_HEIGHT, g.WALL_HALF_HEIGHT) - 0.01
    # Horizontal beams never hit a horizontal plane, so the floor is invisible to LIDAR.
    _sub(world, "geom", name="floor", type="plane", pos=_fmt(cx, cy, floor_z),
         size=_fmt(half_w, half_h, 0.1), material="floor", **{"class": "visual"})
    for i, (x, y) in enumerate(g.TARGETS):
        _sub(world, "geom", name=f"target{i}", type="cylinder", pos=_fmt(x, y, floor_z + 0.01),
             size=_fmt(g.OBJ_RADIUS, 0.005), material="target", **{"class": "visual"})
    fovy = 45.0
    height = max(half_w, half_h) / math.tan(math.radians(fovy) / 2) + g.WALL_HALF_HEIGHT
    _sub(world, "camera", name="top", pos=_fmt(cx, cy, height), xyaxes="1 0 0 0 1 0",
         fovy=_fmt(fovy))


def _add_robot(world: ET.Element) -> None:
    robot = _sub(world, "body", name="robot", pos="0 0 0")
    # Slides first, hinge last: the slide axes stay in the world frame.
    _sub(robot, "joint", name="robot_x", type="slide", axis="1 0 0")
    _sub(robot, "joint", name="robot_y", type="slide", axis="0 1 0")
    _sub(robot, "joint", name="robot_theta", type="hinge", axis="0 0 1")
    _sub(robot, "geom", name="robot_body", type="cylinder",
         size=_fmt(g.ROBOT_RADIUS, g.ROBOT_HALF_HEIGHT), mass=_fmt(g.ROBOT_MASS),
         material="robot")
    # Heading marker (visual) and grasp point site.
    _sub(robot, "geom", name="robot_heading", type="box",
         pos=_fmt(g.ROBOT_RADIUS * 0.6, 0, g.ROBOT_HALF_HEIGHT),
         size=_fmt(g.ROBOT_RADIUS * 0.4, 0.03, 0.01), rgba="1 1 1 1", **{"class": "visual"})
    _sub(robot, "site", name="grasp", pos=_fmt(g.GRASP_OFFSET, 0, 0), size="0.03",
         rgba="1 1 0 1")
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = _sub(robot, "body", name=f"finger_{side}",
                      pos=_fmt(g.GRASP_OFFSET, sign * (g.FINGER_OPEN + g.FINGER_THICKNESS / 2), 0))
        # Positive joint value moves the finger towards the heading axis (closing).
        _sub(finger, "joint", name=f"finger_{side}", type="slide", axis=_fmt(0, -sign, 0),
             range=_fmt(-0.01, FINGER_TRAVEL + 0.01), damping=_fmt(g.FINGER_DAMPING))
        _sub(finger, "geom", name=f"finger_{side}", type="box",
             size=_fmt(g.FINGER_LENGTH / 2, g.FINGER_THICKNESS / 2, g.FINGER_HALF_HEIGHT),
             mass=_fmt(g.FINGER_MASS), friction=_fmt(g.FINGER_FRICTION, 0.02, 0.0001),
             **{"class": "finger"})
    # LIDAR: rangefinders cast along the site's z axis and skip the robot's own body;
    # LIDAR_Z is above the fingers (separate bodies) so beams never see them.
    for k in range(g.LIDAR_BEAMS):
        a = 2 * math.pi * k / g.LIDAR_BEAMS
        _sub(robot, "site", name=f"lidar{k}", pos=_fmt(0, 0, g.LIDAR_Z),
             zaxis=_fmt(math.cos(a), math.sin(a), 0), size="0.01", group="4")


def _add_objects(world: ET.Element, n_objects: int) -> None:
    for i in range(n_objects):
        # reset() places the objects; the model's initial positions are irrelevant.
        body = _sub(world, "body", name=f"obj{i}", pos="0 0 0")
        for axis_name, jtype, axis, damping, frictionloss in (
            ("x", "slide", "1 0 0", g.OBJ_DAMPING, g.OBJ_FRICTIONLOSS),
            ("y", "slide", "0 1 0", g.OBJ_DAMPING, g.OBJ_FRICTIONLOSS),
            ("theta", "hinge", "0 0 1", g.OBJ_ROT_DAMPING, g.OBJ_ROT_FRICTIONLOSS),
        ):
            _sub(body, "joint", name=f"obj{i}_{axis_name}", type=jtype, axis=axis,
                 damping=_fmt(damping), frictionloss=_fmt(frictionloss))
        _sub(body, "geom", name=f"obj{i}", type="cylinder",
             size=_fmt(g.OBJ_RADIUS, g.OBJ_HALF_HEIGHT), mass=_fmt(g.OBJ_MASS),
             material="object")


def _add_actuators_sensors(root: ET.Element) -> None:
    v_max = 2 * g.MAX_STEP / g.CONTROL_DT
    w_max = 2 * g.MAX_ROT_STEP / g.CONTROL_DT
    act = _sub(root, "actuator")
    for name, joint, kv, lim, f in (
        ("vel_x", "robot_x", g.ROBOT_KV, v_max, g.ROBOT_FORCE),
        ("vel_y", "robot_y", g.ROBOT_KV, v_max, g.ROBOT_FORCE),
        ("vel_theta", "robot_theta", g.ROBOT_KV_ROT, w_max, g.ROBOT_TORQUE),
    ):
        _sub(act, "velocity", name=name, joint=joint, kv=_fmt(kv), ctrlrange=_fmt(-lim, lim),
             forcerange=_fmt(-f, f))
    for side in ("left", "right"):
        _sub(act, "position", name=f"grip_{side}", joint=f"finger_{side}", kp=_fmt(g.FINGER_KP),
             ctrlrange=_fmt(0, FINGER_TRAVEL), forcerange=_fmt(-g.FINGER_FORCE, g.FINGER_FORCE))
    # Couple the fingers so a held object is centred on the grasp point.
    eq = _sub(root, "equality")
    _sub(eq, "joint", name="finger_sync", joint1="finger_left", joint2="finger_right",
         polycoef="0 1 0 0 0")
    sens = _sub(root, "sensor")
    for k in range(g.LIDAR_BEAMS):
        _sub(sens, "rangefinder", name=f"lidar{k}", site=f"lidar{k}")


def model_xml(n_objects: int) -> str:
    """MJCF text of the world with ``n_objects`` objects (template + generated parts)."""
    if not 1 <= n_objects <= g.MAX_OBJECTS:
        raise ValueError(
            f"n_objects must be an integer in 1..{g.MAX_OBJECTS} (MAX_OBJECTS), got {n_objects!r}"
        )
    root = ET.parse(WORLD_XML).getroot()
    root.find("option").set("timestep", _fmt(g.SIM_TIMESTEP))
    world = root.find("worldbody")
    _add_floor_targets_camera(world)
    _add_walls(world)
    _add_robot(world)
    _add_objects(world, n_objects)
    _add_actuators_sensors(root)
    return ET.tostring(root, encoding="unicode")


def build_model(n_objects: int) -> mujoco.MjModel:
    """Compiled MuJoCo model of the world with ``n_objects`` objects."""
    return mujoco.MjModel.from_xml_string(model_xml(n_objects))
