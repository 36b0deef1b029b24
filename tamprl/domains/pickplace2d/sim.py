"""MuJoCo simulator of the 2D pick-place world.

A circular robot on planar joints (world-frame x/y slides, a hinge for the heading)
driven by velocity actuators, with a parallel-jaw gripper whose two coupled fingers
hold objects by contact friction only -- nothing is welded or teleported. Objects are
cylinders on planar joints with joint damping, so they stop as soon as nothing pushes
them. The model is built by :mod:`mjcf` from :mod:`geometry`.

The TAMP executor drives it per abstract action:

- moveto-and-grasp: ``track(path, gripper_closed=False)``; ``actuate_gripper(True, k)``
- transfer: ``track(path, gripper_closed=True)``
- place-and-retreat: ``actuate_gripper(False, k)``; ``track(path, gripper_closed=False)``
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from . import geometry as g
from .mjcf import FINGER_TRAVEL, build_model

# Position feedback gain of the tracking controller (1/s): half the remaining error
# is removed per control step on top of the path's feed-forward velocity.
TRACK_KP = 0.5 / g.CONTROL_DT
# Tracking commands are clipped at this multiple of the re-timed maximum speed.
TRACK_SPEED_MARGIN = 1.5


def _wrap(angle):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


# The last stretch of every re-timed path decelerates: each step covers this fraction
# of what is left (down to EASE_MIN_STEP), instead of stopping dead from full speed.
# A discontinuous stop is what a network imitating the controls blurs into stopping short.
EASE_FRACTION = 0.5
EASE_MIN_STEP = 0.15  # in units of one full step


def retime(path: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Dense reference from ``current`` through ``path``: no step moves more than
    MAX_STEP or turns more than MAX_ROT_STEP, and the end is approached with
    geometrically shrinking steps. Headings are unwrapped (shortest turn per segment)
    onto the current heading."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    cur = np.asarray(current, dtype=np.float64).reshape(3)
    way = np.vstack([cur, path])
    dth = _wrap(np.diff(way[:, 2]))
    way[:, 2] = cur[2] + np.concatenate([[0.0], np.cumsum(dth)])
    seg = np.diff(way, axis=0)
    # length of each segment in "full steps" (whichever of translation or rotation binds)
    units = np.maximum(np.hypot(seg[:, 0], seg[:, 1]) / g.MAX_STEP, np.abs(seg[:, 2]) / g.MAX_ROT_STEP)
    total = float(units.sum())
    if total < 1e-9:
        return cur[None, :].copy()
    cum = np.concatenate([[0.0], np.cumsum(units)])
    u, progress = 0.0, []
    while total - u > 1e-9:
        step = min(1.0, max(EASE_MIN_STEP, EASE_FRACTION * (total - u)))
        u = min(total, u + step) if total - u > EASE_MIN_STEP else total
        progress.append(u)
    progress = np.array(progress)
    idx = np.clip(np.searchsorted(cum, progress, side="right") - 1, 0, len(seg) - 1)
    frac = np.where(units[idx] > 0, (progress - cum[idx]) / np.maximum(units[idx], 1e-12), 1.0)
    refs = way[idx] + seg[idx] * frac[:, None]
    return np.vstack([cur, refs])


def hold_command(target: np.ndarray, pose: np.ndarray, closed: bool) -> np.ndarray:
    """Control that holds the robot at ``target`` (P control) with the gripper set."""
    err = np.asarray(target, dtype=np.float64) - pose
    err[2] = float(_wrap(err[2]))
    return np.append(TRACK_KP * err, 1.0 if closed else -1.0)


class PickPlaceSim:
    """The 2D pick-place world with ``n_objects`` cylinders, in real contact physics.

    Poses are ``(x, y, theta)`` with theta the heading (gripper along +x of the robot
    frame). ``step`` advances one control step of ``CONTROL_DT`` seconds
    (``CONTROL_DT / SIM_TIMESTEP`` physics steps).
    """

    def __init__(self, n_objects: int):
        if isinstance(n_objects, bool) or not isinstance(n_objects, (int, np.integer)):
            raise ValueError(f"n_objects must be an integer in 1..{g.MAX_OBJECTS}, got {n_objects!r}")
        if not 1 <= n_objects <= g.MAX_OBJECTS:
            raise ValueError(
                f"n_objects must be in 1..{g.MAX_OBJECTS} (MAX_OBJECTS), got {n_objects}"
            )
        self.n_objects = int(n_objects)
        self.model = build_model(self.n_objects)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.n_substeps = int(round(g.CONTROL_DT / m.opt.timestep))

        def qadr(name):
            return int(m.jnt_qposadr[m.joint(name).id])

        def vadr(name):
            return int(m.jnt_dofadr[m.joint(name).id])

        self._q_robot = np.array([qadr(n) for n in ("robot_x", "robot_y", "robot_theta")])
        self._v_robot = np.array([vadr(n) for n in ("robot_x", "robot_y", "robot_theta")])
        self._q_fingers = np.array([qadr("finger_left"), qadr("finger_right")])
        self._q_obj = np.array(
            [[qadr(f"obj{i}_{a}") for a in ("x", "y", "theta")] for i in range(self.n_objects)]
        )
        self._u_robot = np.array([m.actuator(n).id for n in ("vel_x", "vel_y", "vel_theta")])
        self._u_grip = np.array([m.actuator(n).id for n in ("grip_left", "grip_right")])
        self._lidar_adr = np.array(
            [m.sensor_adr[m.sensor(f"lidar{k}").id] for k in range(g.LIDAR_BEAMS)]
        )
        self._target_geoms = np.array([m.geom(f"target{j}").id for j in range(g.N_TARGETS)])
        lo, hi = m.actuator_ctrlrange[self._u_robot].T
        self._u_lo, self._u_hi = lo.copy(), hi.copy()
        # Sensors are only needed by lidar(): skip them inside the physics substeps.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._gripper_closed = False
        self.reset(np.array([0.0, g.ROBOT_START_Y[0], np.pi / 2]),
                   self._default_obj_pos())

    def show_targets(self, targets: np.ndarray) -> None:
        """Draw the target discs at this layout (they are visual only: no physics, no LIDAR)."""
        self.model.geom_pos[self._target_geoms, :2] = np.asarray(targets, dtype=np.float64)

    def _default_obj_pos(self) -> np.ndarray:
        xs = np.linspace(g.START_X[0], g.START_X[1], self.n_objects + 2)[1:-1]
        return np.stack([xs, np.full(self.n_objects, np.mean(g.START_Y))], axis=1)

    # ------------------------------------------------------------------ state
    def reset(self, robot_pose: np.ndarray, obj_pos: np.ndarray, gripper_closed: bool = False) -> None:
        """Place robot and objects (at rest); the fingers start open or closed.

        With ``gripper_closed`` the fingers start at the closed position, or touching
        an object that lies between them (so a state "holding object i" can be reset).
        """
        robot_pose = np.asarray(robot_pose, dtype=np.float64).reshape(3)
        obj_pos = np.asarray(obj_pos, dtype=np.float64)
        if obj_pos.shape != (self.n_objects, 2):
            raise ValueError(f"obj_pos must have shape ({self.n_objects}, 2), got {obj_pos.shape}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._q_robot] = robot_pose
        d.qpos[self._q_obj[:, :2]] = obj_pos
        d.qpos[self._q_obj[:, 2]] = 0.0
        finger_q = 0.0
        if gripper_closed:
            finger_q = FINGER_TRAVEL
            if self._object_in_jaws(robot_pose, obj_pos) is not None:
                finger_q = g.FINGER_OPEN - g.OBJ_RADIUS
        d.qpos[self._q_fingers] = finger_q
        self._set_controls(np.zeros(3), gripper_closed)
        mujoco.mj_forward(m, d)

    def state(self) -> dict:
        """``robot_pose`` (3,) with theta wrapped to [-pi, pi); ``obj_pos`` (n, 2);
        ``gripper_closed`` (last command); ``finger_gap`` (distance between the
        fingers' inner faces: 2*FINGER_OPEN open, 2*FINGER_CLOSED closed on nothing,
        about 2*OBJ_RADIUS closed on an object)."""
        return {
            "robot_pose": self.robot_pose(),
            "obj_pos": self.object_positions(),
            "gripper_closed": self.gripper_closed,
            "finger_gap": self._finger_gap(),
        }

    # The per-step reads of the env's observation, without the dict of state().
    def robot_pose(self) -> np.ndarray:
        """(3,), theta wrapped to [-pi, pi)."""
        return self._robot_pose(wrap=True)

    def object_positions(self) -> np.ndarray:
        """(n, 2) object centres (a copy)."""
        return self.data.qpos[self._q_obj[:, :2]]

    @property
    def gripper_closed(self) -> bool:
        """The last gripper command."""
        return bool(self._gripper_closed)

    def _robot_pose(self, wrap: bool = False) -> np.ndarray:
        pose = self.data.qpos[self._q_robot].copy()
        if wrap:
            pose[2] = float(_wrap(pose[2]))
        return pose

    def _finger_gap(self) -> float:
        return float(2 * g.FINGER_OPEN - self.data.qpos[self._q_fingers].sum())

    def grasp_point(self) -> np.ndarray:
        x, y, th = self.data.qpos[self._q_robot]
        return np.array([x + g.GRASP_OFFSET * math.cos(th), y + g.GRASP_OFFSET * math.sin(th)])

    @staticmethod
    def _object_in_jaws(robot_pose: np.ndarray, obj_pos: np.ndarray, lateral_tol: float | None = None):
        """Index of the object whose centre lies between the fingers, else None."""
        x, y, th = robot_pose
        c, s = math.cos(th), math.sin(th)
        rel = obj_pos - np.array([x, y])
        along = rel @ np.array([c, s]) - g.GRASP_OFFSET
        across = rel @ np.array([-s, c])
        tol = g.FINGER_OPEN - g.OBJ_RADIUS if lateral_tol is None else lateral_tol
        inside = (np.abs(along) <= g.FINGER_LENGTH / 2) & (np.abs(across) <= tol)
        if not inside.any():
            return None
        return int(np.argmin(np.where(inside, np.hypot(along, across), np.inf)))

    def held_object(self) -> int | None:
        """Index of the object held between the closed fingers, else None.

        Held means: the gripper is commanded closed, the fingers are stopped short of
        their closed position (something is between them), and an object's centre is
        in the jaws, centred across them.
        """
        if not self._gripper_closed:
            return None
        # Halfway between "closed on nothing" and "closed on an object".
        if self._finger_gap() < g.FINGER_CLOSED + g.OBJ_RADIUS:
            return None
        return self._object_in_jaws(
            self._robot_pose(), self.data.qpos[self._q_obj[:, :2]], lateral_tol=0.1
        )

    # --------------------------------------------------------------- control
    def _set_controls(self, vel: np.ndarray, closed: bool) -> None:
        self._gripper_closed = bool(closed)
        self.data.ctrl[self._u_robot] = np.clip(vel, self._u_lo, self._u_hi)
        self.data.ctrl[self._u_grip] = FINGER_TRAVEL if closed else 0.0

    def step(self, control: np.ndarray) -> None:
        """Apply ``(vx, vy, vtheta, grip)`` for one control step (CONTROL_DT seconds).

        vx, vy are world-frame velocities, vtheta the heading rate (per second); grip
        > 0 closes the gripper, <= 0 opens it. Velocities beyond the actuators'
        ctrlrange (2 MAX_STEP / CONTROL_DT, 2 MAX_ROT_STEP / CONTROL_DT) are clipped.
        """
        control = np.asarray(control, dtype=np.float64).reshape(4)
        self._set_controls(control[:3], control[3] > 0)
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)

    def lidar(self) -> np.ndarray:
        """39 ranges from the robot centre, beam k at heading + 2 pi k / 39, clipped
        to LIDAR_RANGE (no hit reads LIDAR_RANGE)."""
        m, d = self.model, self.data
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        try:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_sensorPos(m, d)
        finally:
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        r = d.sensordata[self._lidar_adr].copy()
        r[(r < 0) | (r > g.LIDAR_RANGE)] = g.LIDAR_RANGE
        return r

    def actuate_gripper(self, closed: bool, steps: int) -> None:
        """Hold the current pose and open/close the gripper for ``steps`` control steps."""
        hold = self._robot_pose()
        for _ in range(int(steps)):
            self.step(hold_command(hold, self._robot_pose(), closed))

    def retime(self, path: np.ndarray) -> np.ndarray:
        """:func:`retime` from the robot's current pose."""
        return retime(path, self._robot_pose())

    def track(self, path: np.ndarray, gripper_closed: bool, settle_steps: int = 0) -> dict:
        """Follow a planned pose path with a feed-forward + P velocity controller.

        The path (K, 3), whose first pose should be about the current one, is re-timed
        (:meth:`retime`) and tracked one reference pose per control step with the
        gripper held at ``gripper_closed``. One braking step holding the last pose
        always follows (the robot ends at rest: releasing an object right after a
        transfer leaves it in place) and ``settle_steps`` extra steps hold it longer.
        Returns ``steps`` (control steps taken), ``max_tracking_error`` (largest
        distance between the robot centre and its reference after a step) and
        ``max_heading_error`` (rad).
        """
        tracker = Tracker(self.retime(path), gripper_closed, settle_steps)
        max_err = max_herr = 0.0
        while not tracker.done:
            target = tracker.target
            self.step(tracker.command(self._robot_pose()))
            err = target - self._robot_pose()
            max_err = max(max_err, float(np.hypot(err[0], err[1])))
            max_herr = max(max_herr, abs(float(err[2])))
        return {"steps": tracker.steps, "max_tracking_error": max_err, "max_heading_error": max_herr}


class Tracker:
    """Step-by-step form of :meth:`PickPlaceSim.track`: the control for each step
    from the current pose, so an expert policy can emit exactly what ``track`` does."""

    def __init__(self, refs: np.ndarray, gripper_closed: bool, settle_steps: int = 0):
        self.refs = np.asarray(refs, dtype=np.float64)
        self.grip = 1.0 if gripper_closed else -1.0
        self.total = len(self.refs) + int(settle_steps)
        self.steps = 0

    @property
    def done(self) -> bool:
        return self.steps >= self.total

    @property
    def target(self) -> np.ndarray:
        return self.refs[min(self.steps + 1, len(self.refs) - 1)]

    def command(self, pose: np.ndarray) -> np.ndarray:
        """(vx, vy, vtheta, grip) for the next step; advances the reference."""
        n_ref = len(self.refs)
        k = self.steps + 1
        target = self.refs[min(k, n_ref - 1)]
        prev = self.refs[min(k - 1, n_ref - 1)]
        v_lim = TRACK_SPEED_MARGIN * g.MAX_STEP / g.CONTROL_DT
        w_lim = TRACK_SPEED_MARGIN * g.MAX_ROT_STEP / g.CONTROL_DT
        err = prev - pose
        err[2] = float(_wrap(err[2]))  # poses may come wrapped (observations) or not (qpos)
        cmd = (target - prev) / g.CONTROL_DT + TRACK_KP * err
        speed = float(np.hypot(cmd[0], cmd[1]))
        if speed > v_lim:
            cmd[:2] *= v_lim / speed
        cmd[2] = float(np.clip(cmd[2], -w_lim, w_lim))
        self.steps += 1
        return np.append(cmd, self.grip)
