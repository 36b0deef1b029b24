"""The fixed geometry of robosuite 1.5.2's PickPlace scene, as the planner models it.

Numbers read off robosuite's own model (``bins_arena.xml``, ``pick_place.py``; the
probes are described in docs/experiments/robosuite.md). The planner's collision world
is boxes: bin floors and walls as robosuite has them, and each object as its bounding
box (the meshes are convex enough that a box is a tight, conservative stand-in).
"""

from __future__ import annotations

import numpy as np

# (centre xyz, half-sizes xyz) of every collision box of the two bins (all axis-aligned)
_FLOOR_HALF = (0.2, 0.25, 0.02)
BIN1 = np.array([0.1, -0.25, 0.8])
BIN2 = np.array([0.1, 0.28, 0.8])
BIN_BOXES = (
    ((0.1, -0.25, 0.80), _FLOOR_HALF),
    ((0.1, 0.0, 0.85), (0.21, 0.01, 0.05)),
    ((0.1, -0.5, 0.85), (0.21, 0.01, 0.05)),
    ((0.3, -0.25, 0.85), (0.01, 0.25, 0.05)),
    ((-0.1, -0.25, 0.85), (0.01, 0.25, 0.05)),
    ((0.1, 0.28, 0.80), _FLOOR_HALF),
    ((0.1, 0.53, 0.85), (0.21, 0.01, 0.05)),
    ((0.1, 0.03, 0.85), (0.21, 0.01, 0.05)),
    ((0.1, 0.28, 0.85), (0.2, 0.01, 0.05)),  # the divider along x
    ((0.3, 0.28, 0.85), (0.01, 0.25, 0.05)),
    ((-0.1, 0.28, 0.85), (0.01, 0.25, 0.05)),
    ((0.1, 0.28, 0.85), (0.01, 0.25, 0.05)),  # the divider along y
)
FLOOR_TOP = 0.82
WALL_TOP = 0.90

# Per object: half extents of its mesh's bounding box in the body frame, and the
# offset of that box's centre from the body origin (z), measured from the meshes.
OBJECT_HALF = {
    "milk": np.array([0.0199, 0.0199, 0.072]),
    "bread": np.array([0.024, 0.020, 0.024]),
    "cereal": np.array([0.050, 0.015, 0.075]),
    "can": np.array([0.025, 0.025, 0.040]),
}
OBJECT_BOX_Z = {"milk": 0.011, "bread": 0.0007, "cereal": 0.0, "can": -0.0003}
# The body's height above the bin floor's top when the object rests upright.
REST_HEIGHT = {"milk": 0.061, "bread": 0.0233, "cereal": 0.075, "can": 0.0403}

# Compartments of the right bin, one per object: (x range, y range) and the centre
# robosuite's visual copy marks (pick_place.py: target_bin_placements).
COMPARTMENTS = {
    "milk": ((-0.095, 0.1), (0.035, 0.28)),
    "bread": ((0.1, 0.295), (0.035, 0.28)),
    "cereal": ((-0.095, 0.1), (0.28, 0.525)),
    "can": ((0.1, 0.295), (0.28, 0.525)),
}
TARGETS = {
    "milk": np.array([0.0025, 0.1575, 0.885]),
    "bread": np.array([0.1975, 0.1575, 0.845]),
    "cereal": np.array([0.0025, 0.4025, 0.900]),
    "can": np.array([0.1975, 0.4025, 0.860]),
}
# The authors' success test: every object within this distance of its target on each axis.
NEAR_TOL = 0.12
# robosuite's bin test also wants the gripper this far from the object (1 - tanh(10 d) < 0.6).
RELEASED_DIST = float(np.arctanh(0.4) / 10.0)

# Top-down grasps: the grip site this far above the body origin (the authors': 3 cm
# below the top, at least the origin; the bread's 8 mm up keeps the fingertips, 1.6 cm
# below the site, off the bin floor), and the approach this far above the grasp.
GRASP_HEIGHT = {"milk": 0.03, "bread": 0.008, "cereal": 0.035, "can": 0.01}
APPROACH = 0.12
# The finger-closing axis may lie along these body axes (angle about z, rad): the
# cereal box only across its 3 cm side, the others along either side; the can anywhere.
GRASP_YAWS = {"milk": (0.0, np.pi / 2), "bread": (0.0, np.pi / 2), "cereal": (np.pi / 2,), "can": None}


# The finger slides (m) robosuite's GRIP settles at: open, and closed on each object
# (tamprl plan runs, seeds 0-2; the milk varies 1-2 mm with the side it is held by). The
# motion-feedback rollout sees these (it does not simulate the fingers).
OPEN_FINGERS = (0.0112, -0.0112)
HELD_FINGERS = {"milk": (0.0025, 0.001), "bread": (0.0, 0.0), "cereal": (-0.0037, 0.0037), "can": (0.0057, -0.0056)}


def in_compartment(name: str, pos: np.ndarray) -> bool:
    """robosuite's own bin test for one object (without its gripper-distance part)."""
    (x0, x1), (y0, y1) = COMPARTMENTS[name]
    return bool(x0 < pos[0] < x1 and y0 < pos[1] < y1 and 0.8 < pos[2] < 0.9)


def near_target(name: str, pos: np.ndarray) -> bool:
    """The authors' test: within NEAR_TOL of the target on each axis."""
    return bool(np.all(np.abs(np.asarray(pos) - TARGETS[name]) < NEAR_TOL))
