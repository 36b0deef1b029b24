"""Geometric faces of the 2D domain's fluents.

Each ``expr(world, args)`` closes over the action's start state and returns a function
of sample poses (S, 3) -> (values (S, m), Jacobian (S, m, 3), labels), vectorized over
all samples and all obstacles at once.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from tamprl.core.predicate import Predicate
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.symbolic import target_names
from tamprl.domains.pickplace2d.world import World

# Clearance kept beyond touching, so tracking error in MuJoCo does not turn into contact.
# The default; a recipe's ``planner.clearance`` builds the domain with another
# (:func:`clearance_predicates`): a policy imitating the plans tracks them less closely
# than MuJoCo's controller does.
SAFETY = 0.05
# How far behind the object the grasp point starts its straight final approach, and
# how far the gripper backs off after placing.
STANDOFF = 1.0


def _point_jacobian(poses: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Point at ``offset`` along the heading, and d(point)/d(pose): (S, 2), (S, 2, 3)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    pts = poses[:, :2] + offset * np.stack([c, s], axis=1)
    J = np.zeros((len(poses), 2, 3))
    J[:, 0, 0] = 1.0
    J[:, 1, 1] = 1.0
    J[:, 0, 2] = -offset * s
    J[:, 1, 2] = offset * c
    return pts, J


def _clearance(offset: float, centres: np.ndarray, radii: np.ndarray, labels: list[tuple[str, ...]]):
    """Inequalities radii_j - ||point(q) - centre_j|| <= 0 for every obstacle j."""
    if len(centres) == 0:
        return None

    def fn(poses):
        pts, Jp = _point_jacobian(poses, offset)
        diff = pts[:, None, :] - centres[None, :, :]  # (S, m, 2)
        dist = np.maximum(np.linalg.norm(diff, axis=2), 1e-9)
        vals = radii[None, :] - dist
        unit = diff / dist[:, :, None]
        jac = -np.einsum("smk,skd->smd", unit, Jp)
        return vals, jac, labels

    return fn


def _others(world: World, exclude: set[int]) -> list[int]:
    return [i for i in range(world.n_objects) if i not in exclude and i != world.held]


def _robot_clear(world: World, args, safety: float = SAFETY):
    """Robot body clear of every object that is not held; the action's own object may
    come as close as touching (a grasp ends with the body 0.61 from its centre)."""
    (own,) = args[:1]
    idx = _others(world, set())
    own_i = world.index(own)
    radii = np.array([geo.ROBOT_RADIUS + geo.OBJ_RADIUS + (0.0 if i == own_i else safety) for i in idx])
    return _clearance(0.0, world.obj_pos[idx], radii, [(world.names[i], own) for i in idx])


def _gripper_clear(world: World, args, safety: float = SAFETY):
    """Fingers (and any held object) clear of every object other than the action's own."""
    own_i = world.index(args[0])
    idx = _others(world, {own_i})
    radii = np.full(len(idx), geo.GRIPPER_RADIUS + geo.OBJ_RADIUS + safety)
    return _clearance(geo.GRASP_OFFSET, world.obj_pos[idx], radii, [(world.names[i], args[0]) for i in idx])


def _approach_clear(world: World, args):
    """Before the final straight approach, the open fingers stay off the object itself."""
    i = world.index(args[0])
    return _clearance(
        geo.GRASP_OFFSET, world.obj_pos[[i]], np.array([geo.GRIPPER_RADIUS + geo.OBJ_RADIUS]), [(args[0],)]
    )


def _retreat_clear(world: World, args, safety: float = SAFETY):
    """After a transfer, the pose the robot will back off to must be free (the body
    ends STANDOFF behind where it stands)."""
    own_i = world.index(args[0])
    idx = _others(world, {own_i})
    radii = np.full(len(idx), geo.ROBOT_RADIUS + geo.OBJ_RADIUS + safety)
    return _clearance(-STANDOFF, world.obj_pos[idx], radii, [(world.names[i], args[0]) for i in idx])


def _in_workspace(world: World, args):
    """Robot body and fingers inside the walls: 8 inequality rows per sample."""
    lo = np.array([geo.WALL_X0, geo.WALL_Y0])
    hi = np.array([geo.WALL_X1, geo.WALL_Y1])

    def fn(poses):
        S = len(poses)
        vals = np.empty((S, 8))
        jac = np.zeros((S, 8, 3))
        for k, (offset, r) in enumerate(((0.0, geo.ROBOT_RADIUS), (geo.GRASP_OFFSET, geo.GRIPPER_RADIUS))):
            pts, Jp = _point_jacobian(poses, offset)
            vals[:, 4 * k : 4 * k + 2] = pts - (hi - r)
            jac[:, 4 * k : 4 * k + 2] = Jp
            vals[:, 4 * k + 2 : 4 * k + 4] = (lo + r) - pts
            jac[:, 4 * k + 2 : 4 * k + 4] = -Jp
        return vals, jac, [("walls",)] * 8

    return fn


def _point_at(offset: float, target: np.ndarray, label):
    def fn(poses):
        pts, Jp = _point_jacobian(poses, offset)
        return pts - target[None, :], Jp, [label, label]

    return fn


def _object_pos(world: World, name: str) -> np.ndarray:
    return world.obj_pos[world.index(name)].copy()


def _target_pos(world: World, name: str) -> np.ndarray:
    return world.targets[target_names().index(name)].copy()


def _at_grasp(world: World, args):
    return _point_at(geo.GRASP_OFFSET, _object_pos(world, args[0]), (args[0],))


def _pregrasp(world: World, args):
    """Grasp point STANDOFF behind the object, along the heading."""
    return _point_at(geo.GRASP_OFFSET + STANDOFF, _object_pos(world, args[0]), (args[0],))


def _retreated(world: World, args):
    """Gripper backed off STANDOFF from the object it just released."""
    return _point_at(geo.GRASP_OFFSET + STANDOFF, world.grasp_point(), (args[0],))


def _grasp_at_target(world: World, args):
    return _point_at(geo.GRASP_OFFSET, _target_pos(world, args[1]), (args[0], args[1]))


def _facing(world: World, args):
    """The heading points at the object: cross(p_obj - centre, h(theta)) = 0."""
    p = _object_pos(world, args[0])

    def fn(poses):
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        v = p[None, :] - poses[:, :2]
        vals = (v[:, 0] * s - v[:, 1] * c)[:, None]
        jac = np.stack([-s, c, v[:, 0] * c + v[:, 1] * s], axis=1)[:, None, :]
        return vals, jac, [(args[0],)]

    return fn


def _heading_fixed(world: World, args):
    theta0 = float(world.robot[2])

    def fn(poses):
        jac = np.zeros((len(poses), 1, 3))
        jac[:, 0, 2] = 1.0
        return (poses[:, 2] - theta0)[:, None], jac, [(args[0],)]

    return fn


def clearance_predicates(safety: float = SAFETY) -> tuple[Predicate, Predicate, Predicate]:
    """robot-clear, gripper-clear and retreat-clear keeping ``safety`` beyond touching."""
    if not 0.0 <= safety < geo.MAX_CLEARANCE:
        raise ValueError(f"obstacle clearance must be in [0, {geo.MAX_CLEARANCE}), got {safety}")

    return (
        Predicate("robot-clear", ("obj",), "ineq", partial(_robot_clear, safety=safety)),
        Predicate("gripper-clear", ("obj",), "ineq", partial(_gripper_clear, safety=safety)),
        Predicate("retreat-clear", ("obj",), "ineq", partial(_retreat_clear, safety=safety)),
    )


ROBOT_CLEAR, GRIPPER_CLEAR, RETREAT_CLEAR = clearance_predicates()
APPROACH_CLEAR = Predicate("approach-clear", ("obj",), "ineq", _approach_clear)
IN_WORKSPACE = Predicate("in-workspace", (), "ineq", _in_workspace)
AT_GRASP = Predicate("at-grasp", ("obj",), "eq", _at_grasp)
PREGRASP = Predicate("pregrasp", ("obj",), "eq", _pregrasp)
RETREATED = Predicate("retreated", ("obj",), "eq", _retreated)
GRASP_AT_TARGET = Predicate("grasp-at-target", ("obj", "targ"), "eq", _grasp_at_target)
FACING = Predicate("facing", ("obj",), "eq", _facing)
HEADING_FIXED = Predicate("heading-fixed", ("obj",), "eq", _heading_fixed)

# Violations of these name an obstacle first: they become (obstructs obstacle obj).
OBSTRUCTION_PREDICATES = {"robot-clear", "gripper-clear", "retreat-clear"}
