"""Vectorized forward kinematics of the Sawyer arm, read once from a ``mujoco.MjModel``.

SCO evaluates constraints at many sample poses at once; calling ``mj_kinematics`` and
``mj_jacSite`` per sample in a Python loop costs ~6 µs a sample plus the loop. Here the
arm is folded, at construction, into 7 hinge joints separated by fixed transforms (the
fixed bodies between joints, and joints that are not optimized, e.g. the fingers' slide
joints at a given opening, are composed into those transforms), so a batch of ``S``
configurations costs 7 batched Rodrigues rotations and products of (S, 3, 3) matrices.

It reproduces MuJoCo's conventions: a body's frame is its parent's composed with
``body_pos``/``body_quat``, a hinge rotates by ``qpos - qpos0`` about ``jnt_axis``
through ``jnt_pos`` (both in the body's frame), and the Jacobian of a point fixed in a
link is ``axis_j x (p - anchor_j)`` over the joints above the link (``mj_jac``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

_HINGE, _SLIDE = 3, 2  # mujoco.mjtJoint values (mjJNT_HINGE, mjJNT_SLIDE)


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of MuJoCo quaternions (..., 4) ``(w, x, y, z)``
    (normalized here)."""
    q = np.asarray(quat, dtype=np.float64)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def axis_angle_mats(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (S, 3, 3) by ``angle`` (S,) about the unit ``axis`` (3,) (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


_WORLD = np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` over the last axis of broadcast arrays, without its axis juggling
    (several µs a call at these sizes)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _fixed_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    return axis_angle_mats(axis, np.array([angle]))[0]


@dataclass(frozen=True)
class Frames:
    """World poses of requested frames and of the joints, for a batch of ``S`` poses.

    ``pos`` (S, F, 3), ``rot`` (S, F, 3, 3) in the order the frames were requested;
    ``axis`` / ``anchor`` (S, 7, 3): world joint axes and anchors (MuJoCo's ``xaxis``,
    ``xanchor``), what every Jacobian below is built from."""

    pos: np.ndarray
    rot: np.ndarray
    axis: np.ndarray
    anchor: np.ndarray


class ArmKinematics:
    """Forward kinematics and Jacobians of a fixed-base serial chain of hinges.

    ``joints``: the optimized joints' names, root to tip (default: the hinge joints at
    qpos addresses 0..6, robosuite's arm). ``fixed_qpos``: the (nq,) values at which every
    other joint on the way to a requested frame is frozen (default ``model.qpos0``); only
    hinge and slide joints can be frozen, only hinges optimized. ``frames``: the bodies
    and sites whose poses ``forward`` returns; a name is looked up as a site first.
    """

    def __init__(self, model, frames: Sequence[str] = ("gripper0_right_grip_site",),
                 joints: Sequence[str] | None = None, fixed_qpos: np.ndarray | None = None):
        import mujoco  # construction only: the hot path below is NumPy

        self._mj = mujoco
        self.model = model
        self.fixed_qpos = np.array(model.qpos0 if fixed_qpos is None else fixed_qpos, dtype=np.float64)
        if joints is None:
            joints = [model.joint(j).name for j in range(model.njnt) if model.jnt_qposadr[j] < 7]
        self.joint_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joints])
        if (self.joint_ids < 0).any():
            raise ValueError(f"unknown joint among {list(joints)}")
        for j in self.joint_ids:
            if model.jnt_type[j] != _HINGE:
                raise ValueError(f"joint {model.joint(j).name!r} is not a hinge (type {model.jnt_type[j]}): "
                                 "only hinge joints can be optimized")
            if model.body_jntnum[model.jnt_bodyid[j]] != 1:
                raise ValueError(f"body {model.body(model.jnt_bodyid[j]).name!r} has several joints")
        self.n = len(self.joint_ids)
        self.qpos_adr = model.jnt_qposadr[self.joint_ids]
        self.dof_adr = model.jnt_dofadr[self.joint_ids]
        self._joint_of_body = {int(model.jnt_bodyid[j]): k for k, j in enumerate(self.joint_ids)}
        # Chain: joint k's body is reached from link k-1 (-1: world) by a fixed transform.
        self._pre_pos, self._pre_rot, self._axis, self._jpos = [], [], [], []
        self._q0 = model.qpos0[self.qpos_adr].copy()
        prev = -1
        for k, j in enumerate(self.joint_ids):
            link, p, R = self._fold(int(model.jnt_bodyid[j]), include_last_joint=False)
            if link != prev:
                raise ValueError(f"joint {model.joint(j).name!r} does not follow joint {prev} in a serial chain")
            self._pre_pos.append(p)
            self._pre_rot.append(R)
            self._axis.append(model.jnt_axis[j] / np.linalg.norm(model.jnt_axis[j]))
            self._jpos.append(model.jnt_pos[j].copy())
            prev = k
        # Joint k as constants of its rotation: the link-(k-1)-frame rotation to link k is
        # A0 + sin(dq) A1 + (1 - cos(dq)) A2, the origin moves by v0 + sin v1 + (1-cos) v2.
        K = [np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]) for a in self._axis]
        Rp = np.array(self._pre_rot)
        self._A = np.stack([Rp, Rp @ np.array(K), Rp @ np.array([k @ k for k in K])], axis=1)  # (7, 3, 3, 3)
        jp = np.array(self._jpos)
        self._V = np.einsum("kcij,kj->kci", self._A, jp)  # (7, 3, 3): A_c @ jpos
        self._V[:, 0] = np.array(self._pre_pos)  # ppre + Rpre jpos - Rpre jpos
        self._V[:, 1:] *= -1.0
        # [M | V] of every joint from w = (1, sin, 1 - cos) in one product: (7, 3, 12)
        self._AV = np.concatenate([self._A, self._V[..., None]], axis=3).reshape(self.n, 3, 12)
        axis_pre = np.einsum("kij,kj->ki", Rp, np.array(self._axis))  # the axis in link k-1
        anchor_pre = np.array(self._pre_pos) + np.einsum("kij,kj->ki", Rp, jp)
        self._axis_anchor_pre = np.stack([axis_pre, anchor_pre], axis=2)  # (7, 3, 2)
        self.frame_names = list(frames)
        self.frame_link, self.frame_pos, self.frame_rot = self.locate(frames)

    # ------------------------------------------------------------------ construction
    def _fold(self, body: int, include_last_joint: bool = True) -> tuple[int, np.ndarray, np.ndarray]:
        """(link, p, R): ``body``'s frame relative to the nearest optimized joint's link
        above it (-1: world), composing fixed bodies and frozen joints. With
        ``include_last_joint=False`` the body's own optimized joint is not applied."""
        m = self.model
        path = []
        b = body
        while b != 0:
            path.append(b)
            if b in self._joint_of_body and not (b == body and not include_last_joint):
                break
            b = int(m.body_parentid[b])
        path.reverse()
        start = path[0]
        if start in self._joint_of_body and not (start == body and not include_last_joint):
            link, path = self._joint_of_body[start], path[1:]
        else:
            link = -1
        p, R = np.zeros(3), np.eye(3)
        for b in path:
            p = p + R @ m.body_pos[b]
            R = R @ quat_to_mat(m.body_quat[b])
            if b == body and not include_last_joint:
                break
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                dq = self.fixed_qpos[m.jnt_qposadr[j]] - m.qpos0[m.jnt_qposadr[j]]
                axis = m.jnt_axis[j] / np.linalg.norm(m.jnt_axis[j])
                if m.jnt_type[j] == _HINGE:
                    Rj = _fixed_rotation(axis, dq)
                    p = p + R @ (m.jnt_pos[j] - Rj @ m.jnt_pos[j])
                    R = R @ Rj
                elif m.jnt_type[j] == _SLIDE:
                    p = p + R @ (axis * dq)
                else:
                    raise ValueError(f"joint {m.joint(j).name!r} (type {m.jnt_type[j]}) above body "
                                     f"{m.body(body).name!r} is neither hinge nor slide: cannot be frozen")
        return link, p, R

    def locate(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(link (F,), pos (F, 3), rot (F, 3, 3)): where each named site or body sits in
        its link's frame. What ``forward`` and the collision spheres are expressed in."""
        m, mj = self.model, self._mj
        links, ps, Rs = [], [], []
        for name in names:
            sid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, name)
            if sid >= 0:
                link, p, R = self._fold(int(m.site_bodyid[sid]))
                p, R = p + R @ m.site_pos[sid], R @ quat_to_mat(m.site_quat[sid])
            else:
                bid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, name)
                if bid < 0:
                    raise ValueError(f"no site or body named {name!r}")
                link, p, R = self._fold(bid)
            links.append(link)
            ps.append(p)
            Rs.append(R)
        return np.array(links, dtype=np.int64), np.array(ps).reshape(-1, 3), np.array(Rs).reshape(-1, 3, 3)

    def body_link(self, body: int) -> tuple[int, np.ndarray, np.ndarray]:
        """(link, pos, rot) of a body id in its link's frame (see ``locate``)."""
        return self._fold(int(body))

    # ------------------------------------------------------------------ hot path
    def links(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Link frames and the joints' world axes/anchors for ``q`` (S, 7): (T (S, 8, 3, 4)
        ``[rot | pos]`` of the world (index 0) and of link k after joint k (index k + 1),
        axis (S, 7, 3), anchor (S, 7, 3)).

        Why so terse: at S = 30 NumPy's per-call overhead is the cost, so every joint's
        local transform is built in one batched product before the serial loop, which
        then does one matrix product per joint."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, self.n)
        S = len(q)
        dq = q - self._q0
        w = np.stack([np.ones_like(dq), np.sin(dq), 1.0 - np.cos(dq)], axis=2)  # (S, 7, 3)
        MV = np.matmul(w[:, :, None, :], self._AV).reshape(S, self.n, 3, 4)  # link k-1 -> k
        T = np.empty((S, self.n + 1, 3, 4))
        T[:, 0] = _WORLD
        for k in range(self.n):
            np.matmul(T[:, k, :, :3], MV[:, k], out=T[:, k + 1])
            T[:, k + 1, :, 3] += T[:, k, :, 3]
        prev = T[:, :-1]
        aa = np.matmul(prev[..., :3], self._axis_anchor_pre)  # (S, 7, 3, 2)
        return T, aa[..., 0], prev[..., 3] + aa[..., 1]

    def forward(self, q: np.ndarray) -> Frames:
        """World poses of the frames given at construction for ``q`` (S, 7)."""
        T, axis, anchor = self.links(q)
        pos, rot = self.place(T, self.frame_link, self.frame_pos, self.frame_rot)
        return Frames(pos=pos, rot=rot, axis=axis, anchor=anchor)

    @staticmethod
    def place(T: np.ndarray, link: np.ndarray, pos: np.ndarray, rot: np.ndarray | None = None):
        """World poses of frames fixed in links, from ``links``' ``T``: ``link`` (F,) (-1:
        the world), ``pos`` (F, 3), ``rot`` (F, 3, 3) or None. Returns (S, F, 3) and
        (S, F, 3, 3) or None."""
        L = T[:, np.asarray(link) + 1]  # (S, F, 3, 4)
        world_pos = L[..., 3] + np.matmul(L[..., :3], pos[..., None])[..., 0]
        return world_pos, None if rot is None else np.matmul(L[..., :3], rot)

    def point_jacobian(self, points: np.ndarray, link: np.ndarray, axis: np.ndarray,
                       anchor: np.ndarray) -> np.ndarray:
        """Positional Jacobians (S, P, 3, 7) of world ``points`` (S, P, 3) fixed in
        ``link`` (P,): column j is ``axis_j x (p - anchor_j)`` for joints at or above the
        link, zero otherwise (MuJoCo's ``mj_jac``)."""
        mask = np.arange(self.n)[None, :] <= np.asarray(link)[:, None]  # (P, 7)
        J = cross(axis[:, None], points[:, :, None, :] - anchor[:, None, :, :])  # (S, P, 7, 3)
        J *= mask[None, :, :, None]
        return J.transpose(0, 1, 3, 2)

    def rotation_jacobian(self, link: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Rotational Jacobians (S, F, 3, 7) of frames in ``link`` (F,): the joint axes
        at or above the link (MuJoCo's ``jacr``)."""
        mask = np.arange(self.n)[None, :] <= np.asarray(link)[:, None]  # (F, 7)
        return (axis[:, None, :, :] * mask[None, :, :, None]).transpose(0, 1, 3, 2)

    def jacobians(self, q: np.ndarray) -> tuple[Frames, np.ndarray, np.ndarray]:
        """(frames, jacp (S, F, 3, 7), jacr (S, F, 3, 7)) of the construction's frames,
        what ``mj_jacSite`` gives column-wise on the arm's dofs."""
        f = self.forward(q)
        return (f, self.point_jacobian(f.pos, self.frame_link, f.axis, f.anchor),
                self.rotation_jacobian(self.frame_link, f.axis))
