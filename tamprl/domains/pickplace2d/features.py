"""Abstract-action labels and the hard-coded attention module of the 2D domain.

The attention module maps (observation, abstract action) to a continuous
parameterization in the frame that matters for the schema (paper 3.2): the object in
the robot frame for a grasp, the target in the frame of the held object for a transfer
or a place. It is torch code so the expert labels and the policy use one definition.
"""

from __future__ import annotations

import torch

from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.domain import parse_action
from tamprl.domains.pickplace2d.symbolic import target_names
from tamprl.policies.mlp import POSITION_SCALE

SCHEMA_NAMES = ("moveto-and-grasp", "transfer", "place-and-retreat")
SCHEMA_INDEX = {n: i for i, n in enumerate(SCHEMA_NAMES)}
# Parameter slots: (object, target); moveto-and-grasp has no target.
PARAM_SLOTS = ("obj", "targ")
SLOT_USED = torch.tensor([[True, False], [True, True], [True, True]])
IGNORE = -1  # label of an unused slot
ATTENTION_DIM = 5
_TARGETS = torch.tensor(geo.TARGETS, dtype=torch.float32)


def label(action: str) -> tuple[int, list[int]]:
    """"(transfer can1 targ3)" -> (1, [1, 3])"""
    name, args = parse_action(action)
    obj = int(args[0][3:])
    targ = target_names().index(args[1]) if len(args) > 1 else IGNORE
    return SCHEMA_INDEX[name], [obj, targ]


def action_name(task: int, params) -> str:
    """(1, [1, 3]) -> "(transfer can1 targ3)", the inverse of :func:`label`."""
    name = SCHEMA_NAMES[int(task)]
    obj = f"can{int(params[0])}"
    if not SLOT_USED[int(task), 1]:
        return f"({name} {obj})"
    return f"({name} {obj} {target_names()[int(params[1])]})"


def target_position(goal: torch.Tensor, targ_i: torch.Tensor, n_objects: int) -> torch.Tensor:
    """(..., 2): where target ``targ_i`` is, read off the goal vector (which carries the
    position of every target it assigns), else the default layout's. Reading it from the
    goal lets a policy follow targets moved at test time (paper 4.1, generalization)."""
    g = goal.unflatten(-1, (n_objects, geo.N_TARGETS + 2))
    onehot, xy = g[..., : geo.N_TARGETS], g[..., geo.N_TARGETS :]
    mask = torch.gather(onehot, -1, targ_i[..., None, None].expand(*targ_i.shape, n_objects, 1))  # (..., n, 1)
    from_goal = (mask * xy).sum(-2)
    known = mask.sum(-2) > 0.5
    return torch.where(known, from_goal, _TARGETS.to(goal.device)[targ_i])


def _robot_frame(disp: torch.Tensor, c: torch.Tensor, s: torch.Tensor):
    """World-frame displacements (..., 2) in the frame of a robot with heading (c, s)
    (broadcast against disp's leading dims): x, y and the length."""
    dx = c * disp[..., 0] + s * disp[..., 1]
    dy = -s * disp[..., 0] + c * disp[..., 1]
    return dx, dy, torch.sqrt(dx * dx + dy * dy + 1e-8)


def attention(observation: torch.Tensor, task: torch.Tensor, params: torch.Tensor, n_objects: int,
              goal: torch.Tensor | None = None, obstacles: int = 0) -> torch.Tensor:
    """(..., attention_dim(obstacles)): displacement in the robot frame (x, y), its
    length, and the heading's cos/sin relative to the displacement direction, then
    ``obstacles`` slots of :func:`obstacle_features`. Target positions come from
    ``goal`` when given (see :func:`target_position`)."""
    robot = observation[..., :2]
    c, s = observation[..., 2], observation[..., 3]
    objs = observation[..., 5 : 5 + 2 * n_objects].unflatten(-1, (n_objects, 2))
    obj_i = params[..., 0].clamp(0, n_objects - 1).long()
    targ_i = params[..., 1].clamp(0, geo.N_TARGETS - 1).long()
    obj = torch.gather(objs, -2, obj_i[..., None, None].expand(*obj_i.shape, 1, 2)).squeeze(-2)
    targ = _TARGETS.to(observation.device)[targ_i] if goal is None else target_position(goal, targ_i, n_objects)
    grasp = task == SCHEMA_INDEX["moveto-and-grasp"]
    dx, dy, dist = _robot_frame(torch.where(grasp[..., None], obj - robot, targ - obj), c, s)
    out = torch.stack([dx, dy, dist, dx / dist, dy / dist], dim=-1)
    if obstacles:
        out = torch.cat([out, obstacle_features(observation, params, n_objects, obstacles)], -1)
    return out


# Obstacle features: the nearest objects other than the action's own, seen from the
# grasp point (where the fingers, or the held object, meet them). Proximity decays with
# the clearance beyond touching over this length (world units).
OBSTACLE_DECAY = 1.0


def attention_dim(obstacles: int = 0) -> int:
    """Width of :func:`attention`'s output with ``obstacles`` obstacle slots."""
    return ATTENTION_DIM + 3 * obstacles


def obstacle_features(observation: torch.Tensor, params: torch.Tensor, n_objects: int, k: int) -> torch.Tensor:
    """(..., 3 k): for the ``k`` nearest objects other than the action's own, nearest
    first, p * (unit direction from the grasp point, robot frame) and p, with
    p = exp(-clearance / OBSTACLE_DECAY) (1 touching, 0 far or absent).

    Why: π_lo must steer around an object lying between the gripper and its goal; in
    world-frame positions and 39 LIDAR ranges a nearby obstacle is a small change of
    many inputs, here it is one large, smooth one. Alone, on data without examples of
    steering away, it changed nothing (tools/fit_motion_offline.py: 96.0% either way at
    2 objects); with the exploration node's push watch supplying those examples the
    2-object policy reached 98.7% (README). Missing slots (fewer other objects than
    ``k``) read as far away, all zero."""
    robot = observation[..., :2]
    c, s = observation[..., 2:3], observation[..., 3:4]
    grip = robot + geo.GRASP_OFFSET * torch.cat([c, s], -1)
    objs = observation[..., 5 : 5 + 2 * n_objects].unflatten(-1, (n_objects, 2))
    dx, dy, dist = _robot_frame(objs - grip[..., None, :], c, s)  # (..., n) each
    own = params[..., 0:1].clamp(0, n_objects - 1).long()
    is_own = torch.arange(n_objects, device=observation.device) == own  # (..., n)
    clearance = (dist - (geo.GRIPPER_RADIUS + geo.OBJ_RADIUS)).clamp_min(0.0)
    p = torch.where(is_own, torch.zeros_like(dist), torch.exp(-clearance / OBSTACLE_DECAY))
    feats = torch.stack([p * dx / dist, p * dy / dist, p], -1)  # (..., n, 3)
    if n_objects < k:  # pad: absent obstacles are far away
        feats = torch.cat([feats, feats.new_zeros(*feats.shape[:-2], k - n_objects, 3)], -2)
    order = torch.topk(feats[..., 2], k, dim=-1).indices  # nearest first; the own object (p = 0) sorts last
    return torch.gather(feats, -2, order[..., None].expand(*order.shape, 3)).flatten(-2)


def goal_progress(observation: torch.Tensor, goal: torch.Tensor, n_objects: int) -> torch.Tensor:
    """(..., 3 n): each object's displacement to its target and its length, in world
    units. π_hi must tell "on the target" from "5 cm short" to switch from transfer to
    place; in the raw (scaled) coordinates that difference is lost in the noise."""
    objs = observation[..., 5 : 5 + 2 * n_objects].unflatten(-1, (n_objects, 2))
    g = goal.unflatten(-1, (n_objects, geo.N_TARGETS + 2))
    targets = g[..., geo.N_TARGETS :]
    has_goal = g[..., : geo.N_TARGETS].sum(-1, keepdim=True)  # 0 for an object the goal leaves out
    disp = (targets - objs) * has_goal
    dist = torch.sqrt((disp * disp).sum(-1, keepdim=True) + 1e-8)
    return torch.cat([disp, dist], dim=-1).flatten(-2)


def held_target(observation: torch.Tensor, goal: torch.Tensor, n_objects: int) -> torch.Tensor:
    """(..., N_TARGETS): the goal target of the held object, one-hot (zeros when nothing
    is held). The target head of π_hi reads it off directly; from the scaled goal
    vector it confused neighbouring targets."""
    held = observation[..., 5 + 2 * n_objects : 5 + 3 * n_objects]
    onehots = goal.unflatten(-1, (n_objects, geo.N_TARGETS + 2))[..., : geo.N_TARGETS]
    return (held[..., None] * onehots).sum(-2)


# Logit added to the held object's goal target in π_hi's target slots (policy.target_prior).
TARGET_PRIOR = 10.0


def target_prior(observation: torch.Tensor, goal: torch.Tensor, n_objects: int) -> torch.Tensor:
    """(..., n_types (1 + n + N_TARGETS)): a bias on π_hi's logits, TARGET_PRIOR on the
    held object's goal target in the target slot of every type that has one, 0 elsewhere.

    Why: a held object goes to its own goal target. Learned from the goal vector, the
    slot follows the target positions it was trained on; with the targets moved to the
    edges at test time it picked a wrong target in 36 of 100 episodes. The trunk still
    learns the residual (an object the goal leaves out gets no bias)."""
    ht = held_target(observation, goal, n_objects)  # (..., N_TARGETS)
    n_types = len(SCHEMA_NAMES)
    used = SLOT_USED[:, 1].to(ht.dtype).to(ht.device)[:, None]  # (n_types, 1)
    targ = TARGET_PRIOR * used * ht[..., None, :]  # (..., n_types, N_TARGETS)
    per_type = torch.cat([targ.new_zeros(*targ.shape[:-1], n_objects), targ], -1).flatten(-2)
    return torch.cat([per_type.new_zeros(*per_type.shape[:-1], n_types), per_type], -1)


def held_target_rule(observation: torch.Tensor, goal: torch.Tensor, task: torch.Tensor, params: torch.Tensor,
                     n_objects: int) -> torch.Tensor:
    """π_hi's slots at act time with ``policy.target_prior``: a held object the goal
    names goes to its goal target. Measured on the centre-trained 2-object policy at
    the edges: the +TARGET_PRIOR bias alone gave 20% on 100 problems, this rule 88%
    (the trunk's target logits, fed target positions it never saw, outgrew the bias)."""
    ht = held_target(observation, goal, n_objects)
    use = (ht.sum(-1) > 0.5) & SLOT_USED.to(task.device)[task.long().clamp(0, len(SCHEMA_NAMES) - 1)][..., 1]
    return torch.cat([params[..., :1], torch.where(use, ht.argmax(-1), params[..., 1])[..., None]], -1)


# The transfer postcondition (execute.TRANSFER_DONE_TOL; not imported: execute imports
# the simulator, and π_hi's features must not) and where held_proximity saturates.
PROXIMITY_TOL = 0.1
PROXIMITY_CAP = 3.0


def held_proximity(observation: torch.Tensor, goal: torch.Tensor, n_objects: int,
                   progress: torch.Tensor | None = None) -> torch.Tensor:
    """(..., 1): the held object's distance to its goal target in units of the transfer
    postcondition, saturating at PROXIMITY_CAP (also when nothing held has a target).
    ``progress``: :func:`goal_progress` of the same state, when the caller has it.

    Why: the fourth 5-object run's main transfer failure was π_hi not switching to place
    with the object 0.01-0.07 from its target, where every label says place. In
    :func:`goal_progress` that boundary is 0.1 in an input that spans about 10, beside
    four other objects' entries; here it is 1 in an input that spans 3, and only the
    held object's."""
    if progress is None:
        progress = goal_progress(observation, goal, n_objects)
    ratio = (progress[..., 2::3] / PROXIMITY_TOL).clamp(max=PROXIMITY_CAP)
    named = goal.unflatten(-1, (n_objects, geo.N_TARGETS + 2))[..., : geo.N_TARGETS].sum(-1) > 0.5
    w = observation[..., 5 + 2 * n_objects : 5 + 3 * n_objects] * named  # the held object, if the goal names it
    return (w * ratio).sum(-1, keepdim=True) + PROXIMITY_CAP * (1.0 - w.sum(-1, keepdim=True))


def goal_proximity(observation: torch.Tensor, goal: torch.Tensor, n_objects: int,
                   progress: torch.Tensor | None = None) -> torch.Tensor:
    """(..., n): every object's distance to its goal target in units of the transfer
    postcondition, saturating at PROXIMITY_CAP; an object the goal leaves out reads 0
    (nothing left to do for it).

    Why: with the targets moved to the edges at test time, the centre-trained 2-object
    policy's main failure was π_hi flipping between grasping and placing an object
    already on its target instead of going for the other (8 of 11 failures). Which
    objects are done is then read off positions it never saw; this is the same
    "done" reading at any layout."""
    if progress is None:
        progress = goal_progress(observation, goal, n_objects)
    ratio = (progress[..., 2::3] / PROXIMITY_TOL).clamp(max=PROXIMITY_CAP)
    named = goal.unflatten(-1, (n_objects, geo.N_TARGETS + 2))[..., : geo.N_TARGETS].sum(-1)
    return ratio * named


# Length (world units) at which relative_progress's saturating lengths read 0.5.
RELATIVE_LENGTH = 3.0


def relative_progress(observation: torch.Tensor, goal: torch.Tensor, n_objects: int,
                      progress: torch.Tensor | None = None) -> torch.Tensor:
    """(..., 6 n): per object, the unit direction to its goal target and the length as
    d / (d + RELATIVE_LENGTH) (all zero for an object the goal leaves out), then the
    unit direction from the robot to it in the robot frame and that length likewise.

    Why (``policy.task_inputs: relative``, in place of :func:`goal_progress`): with the
    targets moved to the edges, π_hi's failures came right after the first place at an
    edge target, in states it reads through positions never seen in training. These
    are the same under any shift of robot, objects and targets together, and the
    lengths saturate, so a longer way across the free space than in training is still
    a familiar input. ``progress``: :func:`goal_progress` of the same state, when the
    caller has it."""
    if progress is None:
        progress = goal_progress(observation, goal, n_objects)
    robot = observation[..., :2]
    c, s = observation[..., 2:3], observation[..., 3:4]
    objs = observation[..., 5 : 5 + 2 * n_objects].unflatten(-1, (n_objects, 2))
    has_goal = goal.unflatten(-1, (n_objects, geo.N_TARGETS + 2))[..., : geo.N_TARGETS].sum(-1, keepdim=True)
    disp, d = progress.unflatten(-1, (n_objects, 3)).split([2, 1], -1)
    to_target = torch.cat([disp / d, d / (d + RELATIVE_LENGTH)], -1) * has_goal
    dx, dy, dist = _robot_frame(objs - robot[..., None, :], c, s)
    to_object = torch.stack([dx / dist, dy / dist, dist / (dist + RELATIVE_LENGTH)], -1)
    return torch.cat([to_target, to_object], -1).flatten(-2)


def relative_task_scales(n_objects: int, per_entry: bool) -> list[torch.Tensor]:
    """π_hi's input scales (observation, goal) with ``policy.task_inputs: relative``:
    those of ``policy.input_scale`` with every position zeroed (the robot's, the
    objects', the goal's targets'), so only the heading, the flags and one-hots and
    the goal features reach the trunk, at an unchanged input width."""
    if per_entry:
        sc = input_scales(n_objects)
        obs, goal = sc["observation"].clone(), sc["goal"].clone()
    else:  # policy.input_scale: uniform
        obs = torch.full((5 + 3 * n_objects,), POSITION_SCALE)
        goal = torch.full((n_objects * (geo.N_TARGETS + 2),), POSITION_SCALE)
    obs[:2] = 0.0
    obs[5 : 5 + 2 * n_objects] = 0.0
    goal = goal.reshape(n_objects, geo.N_TARGETS + 2)
    goal[:, geo.N_TARGETS :] = 0.0
    return [obs, goal.flatten()]


class TaskFeatures:
    """What π_hi gets besides the observation and the goal: :func:`goal_progress`
    (:func:`relative_progress` with ``relative``) and :func:`held_target`, then
    :func:`held_proximity` with ``held_proximity`` and :func:`goal_proximity` with
    ``goal_proximity`` (the recipe's ``policy.`` keys; ``relative``:
    ``policy.task_inputs``). A class, not a closure, so the NumPy mirror can read them."""

    def __init__(self, n_objects: int, held_proximity: bool = False, goal_proximity: bool = False,
                 relative: bool = False):
        self.n_objects, self.held_proximity, self.goal_proximity = n_objects, held_proximity, goal_proximity
        self.relative = relative
        self.dim = ((6 if relative else 3) * n_objects + geo.N_TARGETS + int(held_proximity)
                    + n_objects * int(goal_proximity))

    def __call__(self, observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        n = self.n_objects
        progress = goal_progress(observation, goal, n)
        first = relative_progress(observation, goal, n, progress) if self.relative else progress
        parts = [first, held_target(observation, goal, n)]
        if self.held_proximity:
            parts.append(held_proximity(observation, goal, n, progress))
        if self.goal_proximity:
            parts.append(goal_proximity(observation, goal, n, progress))
        return torch.cat(parts, -1)


# Observation entries π_lo keeps with ``policy.motion_inputs: relative``: the heading's
# cos/sin and the gripper flag. The attention carries the rest in the robot frame; the
# controls are world-frame velocities, so the heading turns one into the other (and any
# heading is seen in training: it is not a position).
RELATIVE_ENTRIES = (2, 3, 4)


def input_scales(n_objects: int) -> dict[str, torch.Tensor]:
    """Per-entry input scales of the policies (``policy.input_scale: per-entry``):
    positions and LIDAR ranges (world units, about +-10) times 0.1; heading cos/sin,
    the gripper flag, the held one-hot and the goal's target one-hots as they are."""
    obs = torch.full((5 + 3 * n_objects,), 0.1)
    obs[2:5] = 1.0  # cos, sin, gripper closed
    obs[5 + 2 * n_objects :] = 1.0  # held one-hot
    goal = torch.full((n_objects, geo.N_TARGETS + 2), 0.1)
    goal[:, : geo.N_TARGETS] = 1.0  # target one-hot (its x, y stay positions)
    return {"observation": obs, "goal": goal.flatten(), "lidar": torch.full((geo.LIDAR_BEAMS,), 0.1)}
