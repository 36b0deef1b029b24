"""Motion problems for the four schemas: SCO over (T, 8) joint trajectories (the 7 arm
joints and the gripper command, which is fixed), with end-effector pose constraints
from our batched kinematics and signed-distance constraints from the sphere model.

- ``moveto(o)``: to the approach pose above o's grasp (z axis down, fingers across o),
  clear of the bins and every object.
- ``grasp(o)``: straight down onto the grasp, then the gripper closes (last step).
- ``moveholding(o)``: o rides in the hand to above its compartment, upright, the hand
  and o clear of the bins and the other objects.
- ``putdown(o)``: straight down until o hovers just above the floor, the gripper opens,
  straight back up.
Seeded variety for attempts after the first: the grasp's yaw among o's allowed ones and
a random joint-space via point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamprl.core.predicate import ConstraintBlock
from tamprl.core.schema import Condition
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.arm import ArmModel, site_rotation, skew_rows
from tamprl.domains.robosuite_pickplace.collision import Boxes, HeldBox
from tamprl.domains.robosuite_pickplace.world import World, quat_to_mat, yaw_of
from tamprl.motion.sco import TrajectoryProblem

HORIZON = {"moveto": 16, "grasp": 6, "moveholding": 18, "putdown": 9}
PUTDOWN_RELEASE = 5  # putdown's step where the gripper opens (down before it, up after)
# Largest joint change per planner step (rad); the gripper column is fixed (its open/close
# jump must not count as a step).
MAX_STEP = np.r_[np.full(7, 0.25), 2.0]
SMOOTH_WEIGHTS = np.r_[np.ones(7), 0.0]
# How far apart the hand's and the held object's spheres and the scene's boxes are paired
# at all (the broad phase, from the initial trajectory).
PAIR_MARGIN = 0.25
# Collision rows further than this (m) from their clearance stay out of a QP: SCO's step
# is judged on every row, so one that a step makes active only costs a smaller step.
INACTIVE_MARGIN = 0.05
# Another object this close (m, centre to centre in xy) decides the grasp's yaw.
NEIGHBOUR_XY = 0.12
# A held object counts as starting beside another when their distance is within the
# clearance plus this (m): its lift may keep that close.
BESIDE_MARGIN = 0.02
# The held object hovers this far above the floor when released.
RELEASE_GAP = 0.012
OPEN, CLOSE = -1.0, 1.0
# How far a straight-down or straight-up path may stray sideways (m), and a carried
# object's z axis from vertical (about 3 degrees).
PATH_BAND = 0.004
# How far a lift may stray sideways (m): room to part from an object the held one
# starts beside, which rubbing past would topple (the cereal box, the milk carton).
LIFT_BAND = 0.03
# How far the grasp may lie from its nominal point (m, per axis; the z axis within as
# much of vertical): the fingers are 7.9 cm apart around objects 3-5 cm wide, and an
# exact point costs refinements that miss it by a tenth of a millimetre beside a neighbour.
GRASP_BAND = 0.002
UPRIGHT_BAND = 0.05


def parse_action(action: str) -> tuple[str, str]:
    parts = action.strip("()").split()
    if len(parts) != 2 or parts[0] not in HORIZON:
        raise ValueError(f"robosuite-pickplace has no action {action!r}; schemas: {', '.join(HORIZON)}")
    return parts[0], parts[1]


def _window(when, T: int):
    return Condition(None, (), when).window(T)  # type: ignore[arg-type]


def _block(name: str, args: tuple[str, ...], kind: str, fn, when, T: int) -> ConstraintBlock:
    times, alphas = _window(when, T)
    return ConstraintBlock(name, args, kind, fn, times, alphas)


def pose_fn(arm: ArmModel, label: tuple[str, ...], pos: np.ndarray | None = None, xy: np.ndarray | None = None,
            down: bool = True, yaw: float | None = None, local: np.ndarray | None = None, band: float = 0.0):
    """A constraint on the grip site (or a point ``local`` in its frame): position ``pos``
    (or only its ``xy``), the z axis down, the fingers closing along ``yaw``. With
    ``band`` > 0 an inequality: each entry within ``band`` (m; the z axis's entries in
    units of its length). Paths get bands, end poses equalities: exact equalities at
    every step of a path are redundant rows that cost SCO its convergence."""
    local = np.zeros(3) if local is None else np.asarray(local, float)
    across = None if yaw is None else np.array([-np.sin(yaw), np.cos(yaw), 0.0])  # the x axis is normal to it
    zdown = np.array([0.0, 0.0, -1.0])
    names = []
    if pos is not None:
        names += [f"{a}" for a in "xyz"]
    elif xy is not None:
        names += ["x", "y"]
    if down:
        names += ["rx", "ry", "rz"]
    if across is not None:
        names += ["yaw"]
    labels = [label + (n,) for n in names]

    def fn(poses: np.ndarray):
        q = np.atleast_2d(poses)
        S = len(q)
        p, R, jp, jr = arm.site_jacobians(q)
        vals, jacs = [], []
        if pos is not None or xy is not None:
            off = R @ local
            J = jp - skew_rows(off) @ jr
            w = p + off
            if pos is not None:
                vals.append(w - pos)
                jacs.append(J)
            else:
                vals.append(w[:, :2] - xy)
                jacs.append(J[:, :2])
        if down:
            z = R[:, :, 2]
            vals.append(z - zdown)
            jacs.append(-np.einsum("sij,sjk->sik", skew_rows(z), jr))  # d(R e_z)/dq = w x (R e_z)
        if across is not None:
            x = R[:, :, 0]
            vals.append((x @ across)[:, None])
            jacs.append(np.einsum("i,sij,sjk->sk", across, -skew_rows(x), jr)[:, None, :])
        v = np.concatenate(vals, axis=1)
        J7 = np.concatenate(jacs, axis=1)
        if band > 0:
            v = np.concatenate([v - band, -v - band], axis=1)
            J7 = np.concatenate([J7, -J7], axis=1)
        jac = np.zeros((S, v.shape[1], 8))
        jac[:, :, :7] = J7
        return v, jac, labels + labels if band > 0 else labels

    return fn


@dataclass
class Grasp:
    """Where the grip site goes for a top-down grasp of an object."""

    yaw: float  # the fingers' closing direction
    pos: np.ndarray  # the site at the grasp
    approach: np.ndarray  # the site above it


def grasp_yaws(world: World, i: int, current_yaw: float, rng: np.random.Generator | None = None,
               neighbour: bool = True) -> list[float]:
    """The grasp yaws for object i, best first, each within pi/2 of the hand's (the hand
    is symmetric). With another object within NEIGHBOUR_XY the fingers had best close
    across the line to it (they straddle i and would meet the neighbour), else the
    yaw nearest the hand's (always, with ``neighbour`` off); ``rng`` (a retry) adds a
    random yaw where any will do (the can)."""
    name = world.names[i]
    base = yaw_of(quat_to_mat(world.obj_quat[i]))
    allowed = scene.GRASP_YAWS[name]
    others = [j for j in range(world.n_objects) if j != i and j != world.held] if neighbour else []
    d = [np.linalg.norm(world.obj_pos[j, :2] - world.obj_pos[i, :2]) for j in others]
    near = None if not others or min(d) > NEIGHBOUR_XY else world.obj_pos[others[int(np.argmin(d))], :2]
    across = None if near is None else float(np.arctan2(*(near - world.obj_pos[i, :2])[::-1]) + np.pi / 2)
    if allowed is None:
        cands = [current_yaw] if across is None else [across, current_yaw]
        if rng is not None:
            cands.append(float(rng.uniform(-np.pi, np.pi)))
    else:
        cands = [base + a for a in allowed]
    out = [_near_hand(c, current_yaw) for c in cands]
    if across is not None:  # most across the neighbour first
        return sorted(out, key=lambda c: -abs(np.sin(c - (across - np.pi / 2))))
    return sorted(out, key=lambda c: abs(c - current_yaw))


def _near_hand(yaw: float, current_yaw: float) -> float:
    """``yaw`` or ``yaw + pi``, whichever is within pi/2 of ``current_yaw`` (the hand is symmetric)."""
    return current_yaw + (yaw - current_yaw + np.pi / 2) % np.pi - np.pi / 2


def nearest_grasp_yaw(world: World, i: int, current_yaw: float) -> float:
    """Object i's allowed grasp yaw nearest ``current_yaw``."""
    base = yaw_of(quat_to_mat(world.obj_quat[i]))
    cands = [_near_hand(base + a, current_yaw) for a in scene.GRASP_YAWS[world.names[i]]]
    return float(min(cands, key=lambda c: abs(c - current_yaw)))


def grasp_for(world: World, i: int, yaw: float) -> Grasp:
    p = world.obj_pos[i]
    g = p + np.array([0.0, 0.0, scene.GRASP_HEIGHT[world.names[i]]])
    return Grasp(yaw, g, g + np.array([0.0, 0.0, scene.APPROACH]))


class MotionProblems:
    """Builds each action's :class:`TrajectoryProblem` from a world."""

    def __init__(self, arm: ArmModel, clearance: float, neighbour_yaw: bool = True):
        self.arm = arm
        self.clearance = clearance
        self.neighbour_yaw = neighbour_yaw

    # -- the scene's boxes --
    def _object_boxes(self, world: World, skip: tuple[int, ...] = ()) -> Boxes:
        idx = [i for i in range(world.n_objects) if i not in skip]
        if not idx:
            return Boxes(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)), ())
        parts = [world.object_box(i) for i in idx]
        return Boxes(np.array([c for c, _, _ in parts]), np.array([R for _, R, _ in parts]),
                     np.array([h for _, _, h in parts]), tuple(world.names[i] for i in idx))

    def _held_box(self, world: World) -> HeldBox | None:
        if world.held is None:
            return None
        i = world.held
        c, R, h = world.object_box(i)
        p_site, R_site = self.arm.site(world.robot[:7])
        return HeldBox(R_site[0].T @ (c - p_site[0]), R_site[0].T @ R, h, name=world.names[i])

    def _collision_blocks(self, world: World, init: np.ndarray, skip_objects: tuple[int, ...],
                          hand_skip: tuple[int, ...] = (), held_on_floor: bool = False,
                          lift_steps: int = 0) -> list[ConstraintBlock]:
        """No collision of the arm (and a held object) with the bins and the objects but
        ``skip_objects``; the hand also ignores ``hand_skip`` (an object it grasps or
        releases), and with ``held_on_floor`` the held object the bin floors (a put-down
        lowers it onto one). Over the first ``lift_steps`` (a straight lift) the held
        object may stay as close to the objects it starts beside as it starts: sliding
        up along a neighbour does not part them until it is clear of the top, and the
        start's allowance (``ConstraintBlock.forgiving_start``) fades within one step.
        Rows are pruned once from ``init``."""
        T = len(init)
        boxes = self.arm.bin_boxes + self._object_boxes(world, skip_objects)
        held = self._held_box(world)
        model = self.arm.collision(boxes, held)
        pairs = model.all_pairs()
        if hand_skip:
            names = {world.names[i] for i in hand_skip}
            hand = {model.group_index(g) for g in self.arm.hand_groups}
            keep = [not (g in hand and boxes.names[b] in names) for g, b in pairs]
            pairs = pairs[np.array(keep, bool)]
        if held_on_floor and held is not None:
            g_held = model.group_index(held.name)
            floors = {b for b, h in enumerate(boxes.half) if b < len(self.arm.bin_boxes) and h[2] == 0.02}
            pairs = pairs[np.array([not (g == g_held and b in floors) for g, b in pairs], bool)]
        windows = [("mid", pairs)]
        if lift_steps and held is not None:
            g_held = model.group_index(held.name)
            d0 = model.values(init[:1, :7], pairs)[0]
            beside = (pairs[:, 0] == g_held) & (d0 < self.clearance + BESIDE_MARGIN)
            beside &= np.array([b >= len(self.arm.bin_boxes) for b in pairs[:, 1]])
            if beside.any():
                windows = [((0, lift_steps + 1), pairs[~beside]), ((lift_steps, 0), pairs)]
        blocks = []
        for when, rows in windows:
            times, alphas = _window(when, T)
            a = alphas[:, None]
            samples = (1 - a) * init[times, :7] + a * init[np.minimum(times + 1, T - 1), :7]
            rows = model.prune_pairs(samples, PAIR_MARGIN, rows)
            if len(rows):
                # rows labelled (robot geom or held object, bin box or object): failure_fluents reads them
                fn = model.constraint(rows, clearance=self.clearance, dof=8)
                blocks.append(ConstraintBlock("collision-free", (), "ineq", fn, times, alphas))
        return blocks

    # -- the problems --
    def problem(self, world: World, action: str, rng: np.random.Generator | None, attempt: int) -> TrajectoryProblem:
        name, obj = parse_action(action)
        i = world.index(obj)
        T = HORIZON[name]
        q0 = world.robot.copy()
        jitter = attempt > 0 and rng is not None
        p_site, R_site = self.arm.site(q0[:7])
        hand_yaw = yaw_of(R_site[0])
        blocks: list[ConstraintBlock] = []
        grip = np.full(T, OPEN if world.held is None else CLOSE)
        if name in ("moveto", "grasp"):
            yaws = grasp_yaws(world, i, hand_yaw, rng if jitter else None, self.neighbour_yaw)
            yaw = yaws[int(rng.integers(len(yaws)))] if jitter else yaws[0]
            gr = grasp_for(world, i, yaw)
            if name == "moveto":
                # the hand is symmetric: yaw (within pi/2 of the hand's) unless the arm reaches
                # yaw + pi better (the wrist's joint limit can rule one out). Choosing by the
                # largest joint change instead turned the wrist past 100 degrees in 8-17% of
                # the milk and cereal approaches, at random for π_lo: it never learned them.
                sols = [self.arm.ik(q0, gr.approach, site_rotation(y)) + (y,) for y in (yaw, yaw + np.pi)]
                q_end, _, yaw = min(sols, key=lambda s: (round(s[1], 3), abs(s[2] - yaw)))
                gr = grasp_for(world, i, yaw)
                init = self._path(q0[:7], q_end, T, rng if jitter else None)
                blocks.append(_block("approach", (obj,), "eq",
                                     pose_fn(self.arm, ("approach", obj), pos=gr.approach,
                                             yaw=None if scene.GRASP_YAWS[obj] is None else yaw), "post", T))
                coll = self._collision_blocks(world, _with_grip(init, grip), skip_objects=())
            else:  # straight down onto the grasp
                # the wrist turns to o's nearest grasp yaw on the way down: from the expert's
                # own approach that is the hand's yaw already, but from a learner's approach
                # (tamp/handoff.py) 29 degrees off a carton's faces the fingers jammed on it
                g_yaw = hand_yaw if scene.GRASP_YAWS[obj] is None else nearest_grasp_yaw(world, i, hand_yaw)
                q_end, _ = self.arm.ik(q0, gr.pos, site_rotation(g_yaw))
                init = _lerp(q0[:7], q_end, T)
                grip[-1] = CLOSE
                blocks.append(_block("at-grasp", (obj,), "ineq", pose_fn(
                    self.arm, ("at-grasp", obj), pos=gr.pos, yaw=None if scene.GRASP_YAWS[obj] is None else g_yaw,
                    band=GRASP_BAND), "post", T))
                blocks.append(_block("vertical", (obj,), "ineq", pose_fn(self.arm, ("vertical", obj), xy=gr.pos[:2],
                                                                         band=PATH_BAND), (1, 0), T))
                coll = self._collision_blocks(world, _with_grip(init, grip), skip_objects=(i,))
        elif name == "moveholding":
            if world.held != i:
                raise ValueError(f"{action}: the hand holds {world.held and world.names[world.held]!r}, not {obj!r}")
            local = self._held_local(world)
            above = world.targets[i].copy()
            above[2] = scene.FLOOR_TOP + scene.REST_HEIGHT[obj] + RELEASE_GAP + scene.APPROACH
            q_end, _ = self.arm.ik(q0, above, None, local=local)
            q_lift, _ = self.arm.ik(q0, p_site[0] + np.array([0.0, 0.0, scene.APPROACH]), R_site[0])
            k = 3
            init = np.vstack([_lerp(q0[:7], q_lift, k + 1)[:-1], self._path(q_lift, q_end, T - k, rng if jitter else None)])
            blocks.append(_block("above-target", (obj,), "eq",
                                 pose_fn(self.arm, ("above-target", obj), pos=above, local=local), "post", T))
            blocks.append(_block("upright", (obj,), "ineq", pose_fn(self.arm, ("upright", obj), band=UPRIGHT_BAND),
                                 (1, 0), T))
            blocks.append(_block("lift", (obj,), "ineq", pose_fn(self.arm, ("lift", obj), xy=p_site[0, :2], down=False,
                                                         band=LIFT_BAND), (1, k + 1), T))
            coll = self._collision_blocks(world, _with_grip(init, grip), skip_objects=(i,))
        else:  # putdown
            if world.held != i:
                raise ValueError(f"{action}: the hand holds {world.held and world.names[world.held]!r}, not {obj!r}")
            local = self._held_local(world)
            obj_p = world.obj_pos[i]
            drop = obj_p[2] - (scene.FLOOR_TOP + scene.REST_HEIGHT[obj] + RELEASE_GAP)
            r = PUTDOWN_RELEASE
            place_site = p_site[0] - np.array([0.0, 0.0, drop])
            up_site = place_site + np.array([0.0, 0.0, scene.APPROACH])
            q_place, _ = self.arm.ik(q0, place_site, R_site[0])
            q_up, _ = self.arm.ik(q_place, up_site, R_site[0])
            init = np.vstack([_lerp(q0[:7], q_place, r + 1), _lerp(q_place, q_up, T - r)[1:]])
            grip[r:] = OPEN
            blocks.append(_block("placed", (obj,), "eq", pose_fn(self.arm, ("placed", obj), pos=place_site),
                                 (r, r + 1), T))
            blocks.append(_block("retreated", (obj,), "eq", pose_fn(self.arm, ("retreated", obj), pos=up_site,
                                                                    down=False), "post", T))
            blocks.append(_block("vertical", (obj,), "ineq", pose_fn(self.arm, ("vertical", obj), xy=p_site[0, :2],
                                                             band=PATH_BAND), (1, 0), T))
            # the held object is in the hand until the release: the world's boxes then
            # skip it and the hand ignores it after letting go
            coll = self._collision_blocks(world, _with_grip(init, grip), skip_objects=(i,), held_on_floor=True)
        blocks += coll
        traj = _with_grip(init, grip)
        traj[0, :7] = q0[:7]
        fixed = np.zeros_like(traj, dtype=bool)
        fixed[0] = True
        fixed[:, 7] = True
        lo = np.r_[self.arm.q_low, -1.0]
        hi = np.r_[self.arm.q_high, 1.0]
        return TrajectoryProblem(init=traj, blocks=blocks, fixed=fixed, lower=np.broadcast_to(lo, traj.shape).copy(),
                                 upper=np.broadcast_to(hi, traj.shape).copy(), max_step=MAX_STEP, name=action,
                                 smooth_weights=SMOOTH_WEIGHTS, inactive_margin=INACTIVE_MARGIN)

    def _held_local(self, world: World) -> np.ndarray:
        """The held object's body origin in the grip-site frame."""
        return world.grip[:3, 3].copy()

    @staticmethod
    def _path(q0: np.ndarray, q1: np.ndarray, n: int, rng) -> np.ndarray:
        if rng is None:
            return _lerp(q0, q1, n)
        via = 0.5 * (q0 + q1) + rng.normal(0.0, 0.3, size=q0.shape)
        k = n // 2 + 1
        return np.vstack([_lerp(q0, via, k), _lerp(via, q1, n - k + 1)[1:]])


def _lerp(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return a[None, :] + np.linspace(0.0, 1.0, n)[:, None] * (b - a)[None, :]


def _with_grip(q: np.ndarray, grip: np.ndarray) -> np.ndarray:
    return np.hstack([q, grip[:, None]])
