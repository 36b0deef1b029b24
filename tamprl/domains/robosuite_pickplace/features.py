"""The observation vector, the goal vector, the abstract-action labels and the
hard-coded attention of RoboSuite pick-place (paper 4.2: joint angles, gripper state,
the gripper-to-object translation and rotation, the object-to-target displacement)."""

from __future__ import annotations

import numpy as np
import torch

from tamprl.domains.robosuite_pickplace.symbolic import SCHEMA_NAMES

ARM = slice(0, 7)  # joint angles (rad)
FINGERS = slice(7, 9)  # the two finger slides (m)
# how far each finger moved over the last control step (m): the gripper's velocity, as in
# robosuite's own gripper state (qpos and qvel). Without it, fingers resting on a grasped
# can look the same whether the grasp is still closing (the expert waits) or done (it
# lifts), and π_hi stood at the grasp: 3 of the 4 failures of a 89% can policy.
FINGER_MOTION = slice(9, 11)
OBJECTS_START = 11  # where the per-object blocks begin
# per object: site->object translation in the grip site's frame (3), rotation (6: two
# columns of R_site^T R_obj), object->target displacement in the world frame (3). The
# hand-frame translation is what a grasp needs the same wherever the object lies.
PER_OBJECT = 12
SLOTS = ("obj",)
# Per-entry input scales, so that what a decision turns on is of order 1 at the network's
# input: a finger closing moves 0.01-0.02 m (x25), a grasp needs the hand within a cm of
# its pose (x10 on the translation), targets lie within ~0.5 m (x5). Under the uniform
# 0.1 of the 2D networks, the same buffers taught a can policy 5% held-out success; these
# scales taught it 65% (offline, 344 expert episodes, 8000 steps).
JOINT_SCALE, FINGER_SCALE, TRANSLATION_SCALE, ROTATION_SCALE, TARGET_SCALE = 1.0, 25.0, 10.0, 1.0, 5.0
# a closing finger moves 1-2.4 mm a step, one at rest under 0.3 mm (``execute.FINGERS_STILL``)
FINGER_MOTION_SCALE = 1000.0
OBJECT_SCALES = (TRANSLATION_SCALE,) * 3 + (ROTATION_SCALE,) * 6 + (TARGET_SCALE,) * 3
_OBJECT_SCALES = torch.tensor(OBJECT_SCALES, dtype=torch.float32)  # built once: attention runs every step
IGNORE = -1


def obs_dim(n_objects: int) -> int:
    return OBJECTS_START + PER_OBJECT * n_objects


def object_block(n_objects: int, i: int) -> slice:
    start = OBJECTS_START + PER_OBJECT * i
    return slice(start, start + PER_OBJECT)


def input_scales(n_objects: int) -> torch.Tensor:
    """The observation's per-entry scales (see OBJECT_SCALES)."""
    return torch.tensor((JOINT_SCALE,) * 7 + (FINGER_SCALE,) * 2 + (FINGER_MOTION_SCALE,) * 2
                        + OBJECT_SCALES * n_objects, dtype=torch.float32)


def encode(q: np.ndarray, fingers: np.ndarray, site_pos: np.ndarray, site_rot: np.ndarray, obj_pos: np.ndarray,
           obj_rot: np.ndarray, targets: np.ndarray, last_fingers: np.ndarray | None = None) -> np.ndarray:
    """The observation vector (float32) from the state; ``last_fingers``: the finger
    positions one control step ago (None: at rest, as at an episode's start)."""
    n = len(obj_pos)
    out = np.zeros(obs_dim(n), np.float32)
    out[ARM], out[FINGERS] = q, fingers
    if last_fingers is not None:
        out[FINGER_MOTION] = np.asarray(fingers) - np.asarray(last_fingers)
    rel = np.einsum("ji,njk->nik", site_rot, obj_rot)  # R_site^T R_obj, (n, 3, 3)
    local = (obj_pos - site_pos) @ site_rot  # R_site^T (p_obj - p_site), row-wise
    per = np.concatenate([local, rel[:, :, 0], rel[:, :, 1], targets - obj_pos], axis=1)
    out[OBJECTS_START:] = per.ravel()
    return out


def observe(env, objects: tuple[str, ...], targets: np.ndarray, last_fingers: np.ndarray | None = None) -> np.ndarray:
    """The observation vector of a robosuite env's current state."""
    from tamprl.domains.robosuite_pickplace import sim as S
    from tamprl.domains.robosuite_pickplace.world import quat_to_mat

    site_p, site_R = S.eef_pose(env)
    poses = [S.object_pose(env, o) for o in objects]
    return encode(S.arm_q(env), S.gripper_q(env), site_p, site_R, np.array([p for p, _ in poses]),
                  quat_to_mat(np.array([q for _, q in poses])), targets, last_fingers)


def decode_objects(obs: np.ndarray, n_objects: int, site_pos: np.ndarray, site_rot: np.ndarray):
    """(object positions (n, 3), rotations (n, 3, 3)) from an observation and the site's
    pose (the domain's kinematics gives it from the joint angles)."""
    per = np.asarray(obs[OBJECTS_START:], np.float64).reshape(n_objects, PER_OBJECT)
    pos = site_pos + per[:, :3] @ site_rot.T
    c0, c1 = per[:, 3:6], per[:, 6:9]
    c0 = c0 / np.linalg.norm(c0, axis=1, keepdims=True)
    c1 = c1 - (c1 * c0).sum(1, keepdims=True) * c0
    c1 = c1 / np.linalg.norm(c1, axis=1, keepdims=True)
    rel = np.stack([c0, c1, np.cross(c0, c1)], axis=2)
    return pos, np.einsum("ij,njk->nik", site_rot, rel)


def label(objects: tuple[str, ...], action: str) -> tuple[int, list[int]]:
    """"(grasp can)" -> (1, [index of can])"""
    name, obj = action.strip("()").split()
    return SCHEMA_NAMES.index(name), [objects.index(obj)]


def action_name(objects: tuple[str, ...], task: int, params) -> str:
    return f"({SCHEMA_NAMES[int(task)]} {objects[int(params[0])]})"


ATTENTION_DIM = PER_OBJECT
SYMMETRIC_YAW_DIM = 2  # (cos kθ, sin kθ) of the object's yaw in the hand's frame


def grasp_orders(objects: tuple[str, ...]) -> torch.Tensor:
    """Per object, how many grasp yaws a turn of the hand holds (its grasp symmetry):
    4 for the milk and the bread (either side, and the hand is symmetric), 2 for the
    cereal (its narrow side only), 0 for the can (any yaw grasps it)."""
    from tamprl.domains.robosuite_pickplace.scene import GRASP_YAWS

    return torch.tensor([0.0 if GRASP_YAWS[o] is None else 2.0 * len(GRASP_YAWS[o]) for o in objects])


def object_kinds(objects: tuple[str, ...]) -> torch.Tensor:
    """(n_objects, 4): each object's kind, one-hot over robosuite's four objects."""
    from tamprl.domains.robosuite_pickplace.config import OBJECTS

    return torch.eye(len(OBJECTS))[[OBJECTS.index(o) for o in objects]]


GRASP_TURN_DIM = 1


def grasp_turns(objects: tuple[str, ...]) -> torch.Tensor:
    """(n_objects, 2): per object, the period of its grasp yaws in the hand's frame and
    the first of them (rad): the milk every pi/2 from 0, the cereal every pi from pi/2
    (the hand is symmetric); the can (any yaw grasps it) a period of 0."""
    from tamprl.domains.robosuite_pickplace.scene import GRASP_YAWS

    return torch.tensor([[0.0, 0.0] if GRASP_YAWS[o] is None else [np.pi / len(GRASP_YAWS[o]), GRASP_YAWS[o][0]]
                         for o in objects])


KIND_DIM = 4
NEIGHBOUR_DIM = 3  # the nearest other object's offset from the action's object, in the hand's frame


def attention(observation: torch.Tensor, task: torch.Tensor, params: torch.Tensor, n_objects: int,
              orders: torch.Tensor | None = None, kinds: torch.Tensor | None = None,
              neighbour: bool = False, turns: torch.Tensor | None = None) -> torch.Tensor:
    """(..., 12): the action's object's block of the observation (where it is from the
    hand, how it is turned, how far from its target), scaled like the observation: what
    π_lo's control networks need. With ``orders`` (``grasp_orders``), (..., 14): also the
    object's yaw in the hand's frame as (cos kθ, sin kθ) for its grasp symmetry k. The
    wrist turn an approach needs is θ modulo 2π/k: from θ itself a control network must
    learn a k-toothed sawtooth, and near each tooth's edge it averages two turns into
    none (a milk approach ended 29° off and the fingers jammed on the carton's corners).
    With ``kinds`` (``object_kinds``), the object's kind follows (4 more): one control
    network per schema serves every object, and without it a cereal+milk network had to
    guess from the target displacement which object's grasp to reach for. With
    ``neighbour``, the nearest other object's offset from the action's object follows (3
    more): control networks blind to the other objects (``motion_inputs: robot``) swept
    the carried milk through a cereal box 10 cm away, or closed the fingers on it. With
    ``turns`` (``grasp_turns``), the wrist turn to the object's nearest grasp yaw follows
    (1 more, rad; 0 for the can): the expert turns to the nearest, so where two are
    equally near its label jumps from one turn to the opposite one, and a network that
    must find the turn from the yaw averages the two into none (milk approaches that
    started 40-45 degrees off its faces ended 25-30 off, and the fingers closed on the
    carton's corners)."""
    per = observation[..., OBJECTS_START:OBJECTS_START + PER_OBJECT * n_objects].unflatten(-1, (n_objects, PER_OBJECT))
    i = params[..., 0].clamp(0, n_objects - 1).long()
    raw = torch.gather(per, -2, i[..., None, None].expand(*i.shape, 1, PER_OBJECT)).squeeze(-2)
    block = raw * _OBJECT_SCALES.to(raw.dtype)
    parts = [block]
    if orders is not None:
        k = orders.to(block.dtype)[i]
        theta = torch.atan2(block[..., 4], block[..., 3])  # the object's x axis in the hand's frame (rotation x1)
        parts.append(torch.stack([torch.cos(k * theta), torch.sin(k * theta)], dim=-1))
    if kinds is not None:
        parts.append(kinds.to(block.dtype)[i])
    if neighbour:
        rel = per[..., :3] - raw[..., None, :3]  # every object's offset from the action's object
        d = rel.norm(dim=-1).masked_fill(torch.nn.functional.one_hot(i, n_objects).bool(), float("inf"))
        j = d.argmin(dim=-1)
        near = torch.gather(rel, -2, j[..., None, None].expand(*j.shape, 1, 3)).squeeze(-2)
        parts.append(near * TRANSLATION_SCALE)
    if turns is not None:
        period, first = turns.to(block.dtype)[i].unbind(-1)
        theta = torch.atan2(raw[..., 4], raw[..., 3])  # the object's x axis in the hand's frame
        wrapped = torch.remainder(first - theta + period / 2, period.clamp_min(1e-6)) - period / 2
        parts.append(torch.where(period > 0, wrapped, torch.zeros_like(wrapped))[..., None])
    return torch.cat(parts, dim=-1) if len(parts) > 1 else block


# π_hi's proximity features (``domain.task_features``): how near the hand each object
# is, exp(-d / NEAR_HAND_M), and how near its target, exp(-d / NEAR_TARGET_M)
NEAR_HAND_M, NEAR_TARGET_M = 0.1, 0.05


def proximity_dim(n_objects: int) -> int:
    return 2 * n_objects


def proximity(observation: torch.Tensor, n_objects: int) -> torch.Tensor:
    """(..., 2n): per object, its nearness to the hand and to its target, in (0, 1].
    Which object a held, an approached or a placed state is about is then one number
    per object: from the hand-frame offsets, a small π_hi flipped between "moveholding
    milk" and "moveholding cereal" while the milk sat in the closed hand."""
    per = observation[..., OBJECTS_START:OBJECTS_START + PER_OBJECT * n_objects].unflatten(-1, (n_objects, PER_OBJECT))
    hand = torch.exp(-per[..., :3].norm(dim=-1) / NEAR_HAND_M)
    target = torch.exp(-per[..., 9:12].norm(dim=-1) / NEAR_TARGET_M)
    return torch.stack([hand, target], dim=-1).flatten(-2)


# Seeded scenes whose observations give each entry's initial range (the all-noisy condition).
RANGE_SCENES = 50


def initial_ranges(objects: tuple[str, ...], scenes: int = RANGE_SCENES) -> np.ndarray:
    """Each observation entry's range (max - min) over ``scenes`` seeded initial scenes."""
    from tamprl.domains.robosuite_pickplace import scene as SC
    from tamprl.domains.robosuite_pickplace import sim as S

    env = S.make_robosuite_env(",".join(objects), seed=0)
    targets = np.array([SC.TARGETS[o] for o in objects])
    rows = []
    for seed in range(scenes):
        S.reset_scene(env, ",".join(objects), 10_000_000 + seed)
        rows.append(observe(env, objects, targets))
    env.close()
    rows = np.array(rows)
    return rows.max(0) - rows.min(0)


_RANGES: dict = {}


def noise_scales(domain, objects: tuple[str, ...]) -> np.ndarray:
    """The noise's standard deviation per entry: ``domain.observation_noise`` of its
    initial range (computed once per process and object set)."""
    key = tuple(objects)
    if key not in _RANGES:
        _RANGES[key] = initial_ranges(key)
    return (domain.config.observation_noise * _RANGES[key]).astype(np.float32)
