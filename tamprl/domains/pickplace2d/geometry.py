"""Geometry of the 2D pick-place world (the authors' values, see DESIGN.md).

Everything that plans, simulates or draws this world reads these constants, so the
planner's constraints and the MuJoCo model cannot drift apart.
"""

import numpy as np

ROBOT_RADIUS = 0.3
OBJ_RADIUS = 0.3
# Grasp point: distance from the robot centre along its heading.
GRASP_OFFSET = 0.61
# Radius of a disc centred on the grasp point that contains the (open or closed)
# fingers: what collision constraints keep away from objects other than the grasped one.
GRIPPER_RADIUS = 0.5
# Gripper finger geometry (robot frame, heading = +x).
FINGER_LENGTH = 0.52  # along the heading, centred on the grasp point
FINGER_THICKNESS = 0.06
FINGER_OPEN = 0.42  # inner face distance from the heading axis when open
FINGER_CLOSED = 0.24  # commanded inner face when closed (squeezes the r=0.3 object)

N_TARGETS = 8
TARGET_XS = (-6.4, -4.6, -2.8, -1.0, 1.0, 2.8, 4.6, 6.4)
TARGET_Y = 2.0
TARGETS = np.array([[x, TARGET_Y] for x in TARGET_XS], dtype=np.float64)
# Where the 8 targets lie. Training uses "row" (the default, above the objects' start
# region). The paper's moved-targets test (4.1, generalization) trains on "centre", a
# square ring in the middle of the free space (targets in every direction from the
# objects), and tests on "edges", every target at the left or right edge of the free
# space, outside the region seen in training.
_EDGE_YS = (-6.0, -3.5, -1.0, 1.5)
_RING = [(x, y) for y in (-5.4, -3.0, -0.6) for x in (-2.4, 0.0, 2.4) if (x, y) != (0.0, -3.0)]
TARGET_LAYOUTS = {
    "row": TARGETS,
    "centre": np.array(_RING, dtype=np.float64),
    "edges": np.array([[x, y] for x in (-9.3, 9.3) for y in _EDGE_YS], dtype=np.float64),
}
# In a layout that overlaps the objects' start region, no object starts this close to a
# target (two objects on each other's targets would block each other for good).
TARGET_START_CLEARANCE = 1.0
# Upper bound (exclusive) on the planner's obstacle clearance (planner.clearance): at 0.3
# a place beside a filled neighbour target no longer refines (23 of 100 5-object problems).
MAX_CLEARANCE = 0.3

# Walls: the free space is x in [WALL_X0, WALL_X1], y in [WALL_Y0, WALL_Y1].
WALL_X0, WALL_X1 = -10.5, 10.5
WALL_Y0, WALL_Y1 = -10.0, 4.0
WALL_THICKNESS = 0.5

# Problem sampling region for object starts and minimum pairwise distance.
START_X = (-7.0, 7.0)
START_Y = (-6.0, 0.0)
MIN_OBJ_DIST = 2.0
# Robot start region (below the objects, facing +y).
ROBOT_START_X = (-7.0, 7.0)
ROBOT_START_Y = (-8.5, -7.5)

MAX_OBJECTS = 5

# Planner horizons (timesteps per schema).
HORIZON_MOVETO = 20
HORIZON_TRANSFER = 20
HORIZON_PLACE = 9

# Execution: the refined trajectory is re-timed so that no control step moves the
# robot more than MAX_STEP (distance units), then tracked in MuJoCo.
MAX_STEP = 0.3
CONTROL_DT = 0.1  # seconds per control step
LIDAR_BEAMS = 39
LIDAR_RANGE = 10.0

# ---------------------------------------------------------------------------
# MuJoCo simulator (sim.py / mjcf.py). Not used by the planner.
# ---------------------------------------------------------------------------
# Largest heading change per control step when re-timing a path (rad), the
# rotational counterpart of MAX_STEP.
MAX_ROT_STEP = 0.3
SIM_TIMESTEP = 0.005  # physics step (s); CONTROL_DT / SIM_TIMESTEP = 20 substeps
# Heights (z) of the planar world: the LIDAR plane lies above the fingers (so beams
# never see them) and below the tops of objects and walls (so beams hit those).
FINGER_HALF_HEIGHT = 0.1
OBJ_HALF_HEIGHT = 0.3
ROBOT_HALF_HEIGHT = 0.3
WALL_HALF_HEIGHT = 0.4
LIDAR_Z = 0.2
# Masses (kg) and actuation.
ROBOT_MASS = 5.0
FINGER_MASS = 0.1
OBJ_MASS = 0.2
ROBOT_KV = 1000.0  # velocity actuator gain on x, y (N per m/s)
ROBOT_KV_ROT = 100.0  # velocity actuator gain on theta (N m per rad/s)
ROBOT_FORCE = 1500.0  # force limit of the x, y actuators (N)
ROBOT_TORQUE = 60.0  # torque limit of the theta actuator (N m)
FINGER_KP = 1500.0  # finger position actuator gain (N/m)
FINGER_FORCE = 80.0  # finger squeeze force limit (N)
FINGER_DAMPING = 15.0  # finger slide joint damping (N s/m)
FINGER_FRICTION = 2.0  # sliding friction coefficient, finger/object contacts
# Objects resist motion with dry friction (joint frictionloss) plus a little damping:
# a released or brushed object stops within millimetres instead of drifting.
OBJ_FRICTIONLOSS = 5.0  # object slide joint dry friction (N)
OBJ_ROT_FRICTIONLOSS = 0.1  # object hinge dry friction (N m)
OBJ_DAMPING = 2.0  # object slide joint damping (N s/m)
OBJ_ROT_DAMPING = 0.05  # object hinge damping (N m s/rad)
