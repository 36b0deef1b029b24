"""Signed distances of the Sawyer arm (and a held object) to oriented boxes, vectorized.

SCO keeps the arm away from the bins, the table and the objects' bounding boxes at
every sample of a trajectory; ``mj_geomDistance`` per (geom, box, sample) is 1-3 µs of
C plus a Python call. Here every robot collision geom is covered, once, by spheres
fixed in its link, and a sweep is one NumPy pass over samples x (sphere, box) pairs:
point-to-box signed distance minus the radius, its gradient pushed through the point
Jacobians (``ArmKinematics.point_jacobian``) to the 7 joints.

Fitting (``fit_spheres``, from the model's primitive sizes, no sampling): the spheres
contain the geom, so the model's distance is never larger than the geom's while apart
and a penetrating geom always has a penetrating sphere (deep penetration depths are not
reproduced: a union of spheres reports its deepest sphere's). They overshoot the
geom's surface by about ``tol`` (default 1 cm):
- sphere: itself;
- capsule / cylinder of radius r, half-length h: ``n`` spheres on the axis, each
  covering a slab of half-thickness h/n, radius ``sqrt(r^2 + (h/n)^2)``; ``n`` is the
  smallest with a radius <= r + tol. A cylinder's flat caps are overshot by the end
  spheres' ``R - h/n`` (2-4 cm on Sawyer's links, capsule-like ends: where the links
  join each other);
- box: a grid of cells, each covered by its circumscribed sphere: the grid with the
  fewest cells that sticks out of no face by more than ``tol`` (at most 64 spheres:
  flat plates, the bins' walls, are boxes to measure against, not sphere sets);
- any other type (mesh, ellipsoid): its local bounding box (``geom_aabb``), as a box.
``robot_spheres`` also returns a report: per geom, the sphere count, radius and worst
overshoot (``overshoot``). On robosuite's Sawyer: 45 spheres over the 21 collision
geoms on moving links (the base and pedestal geoms never move and are left out).
Fingers sit at the opening frozen in ``ArmKinematics.fixed_qpos``.

Rows (``distances``): one per (group, box) pair, the closest of the group's spheres to
that box (a group is one collision geom by default, ``group_by="link"`` merges a link's
geoms). It keeps ``m`` at the number of pairs, one row per thing a failure can name,
and a min over spheres is what a convex-geom distance would report too; the price is a
Jacobian that switches sphere where two spheres tie, which SCO's trust region absorbs.
Which pairs: ``prune_pairs`` keeps those within a margin somewhere along an initial
trajectory (the broad phase, run once per problem so ``m`` stays fixed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .kinematics import ArmKinematics, cross, quat_to_mat

_SPHERE, _CAPSULE, _CYLINDER, _BOX = 2, 3, 5, 6  # mujoco.mjtGeom values
GRIP_SITE = "gripper0_right_grip_site"


# ---------------------------------------------------------------------- fitting
def fit_spheres(geom_type: int, size: np.ndarray, tol: float = 0.01,
                aabb: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(centers (k, 3) in the geom's frame, radii (k,)): spheres whose union contains the
    geom (see the module docstring for the rule per type)."""
    size = np.asarray(size, dtype=np.float64)
    if geom_type == _SPHERE:
        return np.zeros((1, 3)), size[:1].copy()
    if geom_type in (_CAPSULE, _CYLINDER):
        r, h = size[0], size[1]
        n = max(1, int(np.ceil(h / np.sqrt((r + tol) ** 2 - r ** 2) - 1e-12)))
        R = np.sqrt(r * r + (h / n) ** 2)
        z = np.linspace(-h, h, n + 1) if geom_type == _CAPSULE else -h + (2 * np.arange(n) + 1) * h / n
        return np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1), np.full(len(z), R)
    if geom_type == _BOX:
        return _fit_box(np.zeros(3), size, tol)
    if aabb is None:
        raise ValueError(f"geom type {geom_type} needs its aabb to be covered")
    return _fit_box(np.asarray(aabb[:3], dtype=np.float64), np.asarray(aabb[3:], dtype=np.float64), tol)


def _fit_box(center: np.ndarray, half: np.ndarray, tol: float, max_spheres: int = 64):
    """Circumscribed spheres of an n0 x n1 x n2 grid of cells: the grid with the fewest
    cells whose spheres stick out of no face by more than ``tol`` (an exhaustive search
    over grids of up to ``max_spheres`` cells); when none does, the one that sticks out
    least."""
    half = np.maximum(np.asarray(half, dtype=np.float64), 1e-9)
    top = np.minimum(np.ceil(half / (0.25 * tol)) + 1, max_spheres).astype(np.int64)
    grids = np.stack(np.meshgrid(*[np.arange(1, t + 1) for t in top], indexing="ij"), axis=-1).reshape(-1, 3)
    cell = half / grids
    over = (np.linalg.norm(cell, axis=1)[:, None] - cell).max(axis=1)
    count = grids.prod(axis=1)
    ok = np.flatnonzero((over <= tol + 1e-12) & (count <= max_spheres))
    if len(ok):  # fewest spheres, then least overshoot
        pick = ok[np.lexsort((over[ok], count[ok]))[0]]
    else:  # least overshoot within the cap
        within = np.flatnonzero(count <= max_spheres)
        pick = within[np.lexsort((count[within], over[within]))[0]]
    n = grids[pick]
    cell = half / n
    axes = [-half[i] + (2 * np.arange(n[i]) + 1) * cell[i] for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return center + grid, np.full(len(grid), np.linalg.norm(cell))


def overshoot(geom_type: int, size: np.ndarray, centers: np.ndarray, radii: np.ndarray,
              aabb: np.ndarray | None = None) -> float:
    """How far the spheres stick out of the geom at most, along the geom's face normals
    (box, cylinder caps) and radially (cylinder): the model's conservatism."""
    size = np.asarray(size, dtype=np.float64)
    if geom_type == _SPHERE:
        return 0.0
    if geom_type in (_CAPSULE, _CYLINDER):
        radial = float((radii - size[0]).max())
        if geom_type == _CAPSULE:
            return radial
        return max(radial, float((np.abs(centers[:, 2]) + radii - size[1]).max()))
    lo, hi = (-size, size) if geom_type == _BOX else (aabb[:3] - aabb[3:], aabb[:3] + aabb[3:])
    return float(np.maximum(centers + radii[:, None] - hi, lo - (centers - radii[:, None])).max())


# ---------------------------------------------------------------------- boxes
@dataclass(frozen=True)
class Boxes:
    """Oriented boxes: ``center`` (B, 3), ``rot`` (B, 3, 3) (columns: the box axes in the
    world), ``half`` (B, 3) half-sizes, ``names`` what labels call them."""

    center: np.ndarray
    rot: np.ndarray
    half: np.ndarray
    names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.names)

    def __add__(self, other: Boxes) -> Boxes:
        return Boxes(np.concatenate([self.center, other.center]), np.concatenate([self.rot, other.rot]),
                     np.concatenate([self.half, other.half]), self.names + other.names)


def boxes_from_geoms(model, data, geoms: Sequence[int], names: Sequence[str] | None = None) -> Boxes:
    """The world bounding boxes of geoms at ``data``'s current poses (exact for box
    geoms; a mesh object gets its local bounding box, ``geom_aabb``, oriented with it).
    Planes are refused: they have no box."""
    geoms = [int(g) for g in geoms]
    for g in geoms:
        if model.geom_type[g] == 0:
            raise ValueError(f"geom {g} is a plane: give the table/floor as a box")
    aabb = model.geom_aabb[geoms]
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    center = data.geom_xpos[geoms] + np.einsum("bij,bj->bi", rot, aabb[:, :3])
    if names is None:
        names = [model.geom(g).name or f"{model.body(model.geom_bodyid[g]).name}/geom{g}" for g in geoms]
    return Boxes(center.copy(), rot.copy(), aabb[:, 3:].copy(), tuple(names))


def box_signed_distance(points: np.ndarray, center: np.ndarray, rot: np.ndarray,
                        half: np.ndarray, grad: bool = True):
    """Signed distances (...,) of points (..., 3) to boxes broadcast against them
    (center (..., 3), rot (..., 3, 3), half (..., 3)), negative inside, and with
    ``grad`` their world gradients (..., 3) (unit length; the nearest face's normal
    inside)."""
    local = np.matmul((points - center)[..., None, :], rot)[..., 0, :]  # rot^T (p - c)
    q = np.abs(local) - half
    qp = np.maximum(q, 0.0)
    sq = qp * qp  # reductions over a length-3 axis are slow in NumPy: spell them out
    out = np.sqrt(sq[..., 0] + sq[..., 1] + sq[..., 2])
    qmax = np.maximum(np.maximum(q[..., 0], q[..., 1]), q[..., 2])
    dist = out + np.minimum(qmax, 0.0)
    if not grad:
        return dist
    sgn = np.where(local < 0, -1.0, 1.0)
    inside = out <= 0.0
    g_out = sgn * qp / np.where(inside, 1.0, out)[..., None]
    g_in = sgn * (np.arange(3) == np.argmax(q, axis=-1)[..., None])
    g_local = np.where(inside[..., None], g_in, g_out)
    return dist, np.matmul(rot, g_local[..., None])[..., 0]


# ---------------------------------------------------------------------- spheres
@dataclass(frozen=True)
class Spheres:
    """Spheres fixed in links: ``link`` (N,) (-1: world), ``center`` (N, 3) in the
    link's frame, ``radius`` (N,), ``group`` (N,) index into ``groups`` (names)."""

    link: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    group: np.ndarray
    groups: tuple[str, ...]


@dataclass(frozen=True)
class HeldBox:
    """A grasped object's box in the grip site's frame: ``pos`` (3,), ``rot`` (3, 3),
    ``half`` (3,). It moves with the hand, so it gets spheres (group ``name``)."""

    pos: np.ndarray
    rot: np.ndarray
    half: np.ndarray
    name: str = "held"


def robot_geoms(model, root: str = "robot0_base") -> list[int]:
    """Collision geoms (contype or conaffinity set) of the bodies under ``root``: the
    arm, its mount and the gripper."""
    import mujoco

    rid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root)
    if rid < 0:
        raise ValueError(f"no body named {root!r}")
    under = set()
    for b in range(model.nbody):
        a = b
        while a != 0 and a != rid:
            a = int(model.body_parentid[a])
        if a == rid:
            under.add(b)
    return [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in under
            and (model.geom_contype[g] or model.geom_conaffinity[g])]


def robot_spheres(kin: ArmKinematics, geoms: Sequence[int] | None = None, tol: float = 0.01,
                  moving_only: bool = True, group_by: str = "geom") -> tuple[Spheres, list[dict]]:
    """Spheres covering the robot's collision geoms, in link frames, and a fit report
    (one dict per geom: name, link, spheres, radius, overshoot). ``moving_only`` drops
    geoms on no optimized joint (base, pedestal): their distances never change."""
    if group_by not in ("geom", "link"):
        raise ValueError(f"group_by is 'geom' or 'link', not {group_by!r}")
    m = kin.model
    geoms = robot_geoms(m) if geoms is None else list(geoms)
    links, centers, radii, groups, names, report = [], [], [], [], [], []
    for g in geoms:
        link, p, R = kin.body_link(int(m.geom_bodyid[g]))
        if moving_only and link < 0:
            continue
        c, r = fit_spheres(int(m.geom_type[g]), m.geom_size[g], tol, m.geom_aabb[g])
        Rg = quat_to_mat(m.geom_quat[g])
        centers.append(p + (R @ (m.geom_pos[g] + c @ Rg.T).T).T)
        radii.append(r)
        links.append(np.full(len(r), link))
        name = m.geom(g).name or f"geom{g}"
        key = name if group_by == "geom" else (
            m.body(int(m.geom_bodyid[g])).name if link < 0 else m.body(int(m.jnt_bodyid[kin.joint_ids[link]])).name)
        if key not in names:
            names.append(key)
        groups.append(np.full(len(r), names.index(key)))
        report.append({"geom": name, "link": int(link), "spheres": len(r), "radius": float(r.max()),
                       "overshoot": overshoot(int(m.geom_type[g]), m.geom_size[g], c, r, m.geom_aabb[g])})
    spheres = Spheres(np.concatenate(links), np.concatenate(centers), np.concatenate(radii),
                      np.concatenate(groups), tuple(names))
    return spheres, report


def held_spheres(kin: ArmKinematics, held: HeldBox, tol: float = 0.01, site: str = GRIP_SITE) -> Spheres:
    """Spheres covering a held box, fixed in the grip site's link."""
    link, p, R = kin.locate([site])
    c, r = _fit_box(np.zeros(3), np.asarray(held.half, dtype=np.float64), tol)
    local = np.asarray(held.pos) + c @ np.asarray(held.rot).T  # in the site's frame
    return Spheres(np.full(len(r), link[0]), p[0] + local @ R[0].T, r, np.zeros(len(r), dtype=np.int64),
                   (held.name,))


def merge(a: Spheres, b: Spheres) -> Spheres:
    return Spheres(np.concatenate([a.link, b.link]), np.concatenate([a.center, b.center]),
                   np.concatenate([a.radius, b.radius]), np.concatenate([a.group, b.group + len(a.groups)]),
                   a.groups + b.groups)


# ---------------------------------------------------------------------- model
class CollisionModel:
    """Distances of sphere groups (robot geoms, a held object) to a fixed set of boxes.

    ``pairs`` (m, 2) int arrays of (group, box) indices name the rows; build them with
    ``all_pairs`` or ``prune_pairs`` once per problem and keep them, so ``m`` is fixed.
    """

    def __init__(self, kin: ArmKinematics, spheres: Spheres, boxes: Boxes):
        self.kin, self.spheres, self.boxes = kin, spheres, boxes
        self._members = [np.flatnonzero(spheres.group == g) for g in range(len(spheres.groups))]
        self._cache = None

    @classmethod
    def for_robot(cls, kin: ArmKinematics, boxes: Boxes, held: HeldBox | None = None,
                  tol: float = 0.01, group_by: str = "geom") -> CollisionModel:
        spheres, _ = robot_spheres(kin, tol=tol, group_by=group_by)
        if held is not None:
            spheres = merge(spheres, held_spheres(kin, held, tol))
        return cls(kin, spheres, boxes)

    def group_index(self, name: str) -> int:
        return self.spheres.groups.index(name)

    def all_pairs(self, groups: Sequence[str] | None = None) -> np.ndarray:
        gs = range(len(self.spheres.groups)) if groups is None else [self.group_index(n) for n in groups]
        return np.array([(g, b) for g in gs for b in range(len(self.boxes))], dtype=np.int64).reshape(-1, 2)

    def labels(self, pairs: np.ndarray) -> list[tuple[str, str]]:
        return [(self.spheres.groups[g], self.boxes.names[b]) for g, b in pairs]

    def prune_pairs(self, traj: np.ndarray, margin: float, pairs: np.ndarray | None = None) -> np.ndarray:
        """The broad phase: the pairs within ``margin`` of touching at some pose of
        ``traj`` (T, 7) (e.g. the initial trajectory, with a margin that covers how far
        SCO may move it). Run once per problem; the result is the row set."""
        pairs = self.all_pairs() if pairs is None else np.asarray(pairs, dtype=np.int64)
        if len(pairs) == 0:
            return pairs
        vals = self.values(traj, pairs)
        return pairs[vals.min(axis=0) <= margin]

    def _layout(self, pairs: np.ndarray):
        """The sphere-level (sphere, box) pairs of all rows, row after row, and where
        each row starts: one flat axis, so groups of 1 and of 24 spheres cost what
        they hold. Cached for the last pair set: SCO asks for the same rows every
        iteration."""
        key = pairs.tobytes()
        if self._cache is None or self._cache[0] != key:
            members = [self._members[g] for g in pairs[:, 0]]
            counts = np.array([len(s) for s in members])
            sph = np.concatenate(members)
            box = np.repeat(pairs[:, 1], counts)
            s, b = self.spheres, self.boxes
            self._cache = (key, (sph, np.concatenate([[0], np.cumsum(counts)[:-1]]), counts, s.link[sph],
                                 s.center[sph], s.radius[sph], b.center[box], b.rot[box], b.half[box]))
        return self._cache[1]

    def _sphere_distances(self, q: np.ndarray, pairs: np.ndarray):
        """Every sphere-level signed distance (S, K), the sphere centres (S, K, 3) and
        the links' joint axes/anchors (the Jacobian's ingredients)."""
        T, axis, anchor = self.kin.links(q)
        sph, starts, counts, link, center, radius, bc, br, bh = self._layout(pairs)
        centers, _ = self.kin.place(T, link, center)  # (S, K, 3)
        d = box_signed_distance(centers, bc, br, bh, grad=False)
        return d - radius, centers, sph, starts, counts, axis, anchor

    def values(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """Row distances (S, m) without the Jacobian (the broad phase, checks)."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        if len(pairs) == 0:
            return np.zeros((len(q), 0))
        d, _, _, starts, _, _, _ = self._sphere_distances(q, pairs)
        return np.minimum.reduceat(d, starts, axis=1)

    def distances(self, q: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (S, m), jac (S, m, 7)): each row's closest sphere's signed distance
        to its box (negative: penetrating) and its gradient w.r.t. the 7 joints."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        S, m = len(q), len(pairs)
        if m == 0:
            return np.zeros((S, 0)), np.zeros((S, 0, self.kin.n))
        d, centers, sph, starts, counts, axis, anchor = self._sphere_distances(q, pairs)
        vals = np.minimum.reduceat(d, starts, axis=1)  # (S, m)
        K = d.shape[1]
        hit = np.where(d == np.repeat(vals, counts, axis=1), np.arange(K), K)
        best = np.minimum.reduceat(hit, starts, axis=1)  # (S, m): first closest sphere
        p = np.take_along_axis(centers, best[..., None], axis=1)  # (S, m, 3)
        b = self.boxes  # the gradient of the closest sphere only: one per row
        _, grad = box_signed_distance(p, b.center[pairs[:, 1]], b.rot[pairs[:, 1]], b.half[pairs[:, 1]])
        link = self.spheres.link[sph[best]]  # (S, m)
        # d(dist)/dq_j = grad . (axis_j x (p - anchor_j)) = axis_j . ((p - anchor_j) x grad)
        r = p[:, :, None, :] - anchor[:, None, :, :]  # (S, m, 7, 3)
        c = axis[:, None] * cross(r, grad[:, :, None, :])
        jac = c[..., 0] + c[..., 1] + c[..., 2]
        jac *= np.arange(self.kin.n)[None, None, :] <= link[..., None]
        return vals, jac

    def constraint(self, pairs: np.ndarray, clearance: float = 0.0, dof: int | None = None):
        """An SCO inequality ``clearance - distance <= 0`` over ``pairs``: a function of
        poses (S, dof) (the arm's joints first; further columns, the gripper, get zero
        Jacobian) returning (values, jac, labels)."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        labels = self.labels(pairs)
        n = self.kin.n
        dof = n if dof is None else dof

        def fn(poses: np.ndarray):
            poses = np.atleast_2d(poses)
            vals, jac = self.distances(poses[:, :n], pairs)
            full = np.zeros((len(poses), len(pairs), dof))
            full[:, :, :n] = -jac
            return clearance - vals, full, labels

        return fn
