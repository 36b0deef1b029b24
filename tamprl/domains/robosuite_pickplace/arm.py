"""The planner's model of the arm: end-effector kinematics, collision spheres and IK,
built once per process from robosuite's MuJoCo model."""

from __future__ import annotations

import numpy as np

from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.collision import (GRIP_SITE, Boxes, CollisionModel, HeldBox, held_spheres,
                                                          merge, robot_spheres)
from tamprl.domains.robosuite_pickplace.kinematics import ArmKinematics, cross

# The finger slides' open positions (l, r): the planner's fingers are always open, the
# widest they get (a closed hand around an object is covered by the object's box).
OPEN_FINGERS = (0.020833, -0.020833)
# The held object's spheres may overshoot its faces by this much (a cereal box at 1 cm
# needs 64 spheres).
HELD_TOL = 0.015


def skew_rows(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) with skew(v) @ w = v x w."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def site_rotation(yaw: float) -> np.ndarray:
    """The grip site's rotation for a top-down grasp whose fingers close along ``yaw``:
    z axis down, x axis (the closing direction) at ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


class ArmModel:
    """Sawyer's grip site and collision spheres, from robosuite's ``MjModel``."""

    def __init__(self, model, q_low: np.ndarray, q_high: np.ndarray):
        import mujoco

        qpos = model.qpos0.copy()
        for name, v in zip(("gripper0_right_l_finger_joint", "gripper0_right_r_finger_joint"), OPEN_FINGERS):
            qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
        self.kin = ArmKinematics(model, frames=(GRIP_SITE,), fixed_qpos=qpos)
        self.spheres, self.fit_report = robot_spheres(self.kin, tol=0.01)
        self.groups = self.spheres.groups
        self.q_low, self.q_high = np.asarray(q_low, float), np.asarray(q_high, float)
        # gripper geoms (the hand and fingers): a grasp's fingers straddle its object
        self.hand_groups = tuple(g for g in self.groups if g.startswith("gripper0"))
        bins = scene.BIN_BOXES
        self.bin_boxes = Boxes(np.array([c for c, _ in bins], float), np.repeat(np.eye(3)[None], len(bins), 0),
                               np.array([h for _, h in bins], float), tuple(f"bin{i}" for i in range(len(bins))))

    # -- the grip site --
    def site(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pos (S, 3), rot (S, 3, 3)) of the grip site for joint vectors (S, 7)."""
        f = self.kin.forward(np.atleast_2d(q)[:, :7])
        return f.pos[:, 0], f.rot[:, 0]

    def site_jacobians(self, q: np.ndarray):
        """(pos (S, 3), rot (S, 3, 3), jacp (S, 3, 7), jacr (S, 3, 7))."""
        f, jp, jr = self.kin.jacobians(np.atleast_2d(q)[:, :7])
        return f.pos[:, 0], f.rot[:, 0], jp[:, 0], jr[:, 0]

    def point_and_jacobian(self, q: np.ndarray, local: np.ndarray):
        """A point fixed in the grip-site frame: world position (S, 3), Jacobian (S, 3, 7)."""
        p, R, jp, jr = self.site_jacobians(q)
        off = R @ np.asarray(local, float)
        return p + off, jp - skew_rows(off) @ jr

    # -- collision --
    def collision(self, boxes: Boxes, held: HeldBox | None = None) -> CollisionModel:
        spheres = self.spheres if held is None else merge(self.spheres, held_spheres(self.kin, held, HELD_TOL))
        return CollisionModel(self.kin, spheres, boxes)

    # -- IK --
    def ik(self, q0: np.ndarray, pos: np.ndarray, rot: np.ndarray | None, local: np.ndarray | None = None,
           iters: int = 200, tol: float = 1e-4) -> tuple[np.ndarray, float]:
        """Joints putting the grip site (or a point ``local`` in its frame) at ``pos``
        with rotation ``rot`` (None: only the z axis down), from ``q0``; returns
        (q, residual). Damped least squares on our own batched kinematics: mink's IK
        is a QP per step through qpsolvers (a solver setup each) where this is one 6x6 solve, and
        this runs for every motion problem and attempt."""
        q = np.clip(np.asarray(q0, float)[:7].copy(), self.q_low, self.q_high)
        local = np.zeros(3) if local is None else np.asarray(local, float)
        lam2 = 1e-4
        err = np.inf
        for _ in range(iters):
            p, R, jp, jr = self.site_jacobians(q)
            p, R, jp, jr = p[0], R[0], jp[0], jr[0]
            off = R @ local
            J_pos = jp - skew_rows(off) @ jr
            e_pos = pos - (p + off)
            if rot is None:  # z axis down: error as a rotation vector taking R's z to -z_world
                e_rot = cross(R[:, 2], np.array([0.0, 0.0, -1.0]))
            else:
                e_rot = 0.5 * sum(cross(R[:, i], rot[:, i]) for i in range(3))
            e = np.concatenate([e_pos, e_rot])
            err = float(np.linalg.norm(e))
            if err < tol:
                break
            J = np.vstack([J_pos, jr])
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
            n = np.linalg.norm(dq)
            if n > 0.3:
                dq *= 0.3 / n
            q = np.clip(q + dq, self.q_low, self.q_high)
        return q, err
