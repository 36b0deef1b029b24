"""The 2D pick-place world as a TorchRL environment.

Observations carry the full planning state (robot pose, object centres, what is held),
so the expert policy can plan from a TensorDict alone, inside any collector process.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Unbounded
from torchrl.envs import EnvBase

from tamprl.data import keys
from tamprl.data.episode_specs import episode_entries, reset_seed, set_episode_specs
from tamprl.rendering import make_renderer
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.sim import TRACK_SPEED_MARGIN, PickPlaceSim
from tamprl.domains.pickplace2d.symbolic import check_object_count, object_names, target_names
from tamprl.domains.pickplace2d.world import PickPlaceProblem, World, sample_problem

# Action in [-1, 1]^4 -> (vx, vy, vtheta) up to the tracker's limits, grip > 0 closes.
V_LIM = TRACK_SPEED_MARGIN * geo.MAX_STEP / geo.CONTROL_DT
W_LIM = TRACK_SPEED_MARGIN * geo.MAX_ROT_STEP / geo.CONTROL_DT
ACTION_SCALE = np.array([V_LIM, V_LIM, W_LIM, 1.0])
STEPS_PER_OBJECT = 160
REWARDS = ("progress", "shaped")
SUCCESS_BONUS = 10.0


def obs_dim(n_objects: int) -> int:
    # robot x, y, cos, sin, gripper closed | object x, y | held one-hot
    return 5 + 3 * n_objects


def goal_dim(n_objects: int) -> int:
    # target one-hot | target x, y, per object
    return n_objects * (geo.N_TARGETS + 2)


def encode_goal(goal: dict[str, str], n_objects: int, targets: np.ndarray = geo.TARGETS) -> np.ndarray:
    """Per object: its target's one-hot and the target's position (in the problem's layout)."""
    targs = target_names()
    out = np.zeros((n_objects, geo.N_TARGETS + 2), dtype=np.float32)
    for o, t in goal.items():
        i, j = int(o[3:]), targs.index(t)
        out[i, j] = 1.0
        out[i, geo.N_TARGETS :] = targets[j]
    return out.ravel()


def decode_goal(goal: np.ndarray, n_objects: int) -> dict[str, str]:
    """Object -> target; an object whose one-hot is all zero has no target in this goal."""
    g = np.asarray(goal).reshape(n_objects, geo.N_TARGETS + 2)
    targs = target_names()
    return {f"can{i}": targs[int(np.argmax(g[i, : geo.N_TARGETS]))] for i in range(n_objects)
            if g[i, : geo.N_TARGETS].max() > 0.5}


def decode_world(obs: np.ndarray, n_objects: int, goal: np.ndarray | None = None) -> World:
    """Planner state from an observation vector (inverse of the env's encoding). The
    goal vector, when given, supplies the positions of the targets it names (a moved
    layout); the others keep the default layout's."""
    obs = np.asarray(obs, dtype=np.float64)
    robot = np.array([obs[0], obs[1], np.arctan2(obs[3], obs[2])])
    obj = obs[5 : 5 + 2 * n_objects].reshape(n_objects, 2)
    held = obs[5 + 2 * n_objects : 5 + 3 * n_objects]
    targets = geo.TARGETS.copy()
    if goal is not None:
        g = np.asarray(goal, dtype=np.float64).reshape(n_objects, geo.N_TARGETS + 2)
        for row in g:
            if row[: geo.N_TARGETS].max() > 0.5:
                targets[int(np.argmax(row[: geo.N_TARGETS]))] = row[geo.N_TARGETS :]
    return World(robot, obj.copy(), int(np.argmax(held)) if held.max() > 0.5 else None, targets)


def _succeeded(goal_distances: np.ndarray) -> bool:
    """world.goal_satisfied on the env's per-step distances: every goal object within
    its radius of its target."""
    return bool((goal_distances <= geo.OBJ_RADIUS).all())


class PickPlace2DEnv(EnvBase):
    """Move ``n_objects`` cylinders onto their targets; success when each is within its
    radius of its target (judged from the MuJoCo state).

    ``pixels=True`` adds an RGB frame from the top camera (``pixel_size`` square,
    uint8 HWC) rendered offscreen by MuJoCo; see :mod:`tamprl.rendering`."""

    def __init__(self, n_objects: int = 1, max_steps: int | None = None, seed: int = 0, device="cpu",
                 pixels: bool = False, pixel_size: int = 80, reward: str = "progress", goal_sizes=(),
                 targets: str = "row"):
        """``reward``: "progress", how much closer the objects got to their targets; or
        "shaped" (the RL baselines' dense reward), that plus how much closer the grasp
        point got to the nearest misplaced object while the gripper is empty, plus
        SUCCESS_BONUS on success."""
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        self.reward_mode = reward
        self.goal_sizes = tuple(goal_sizes)  # see sample_problem; empty: every object has a target
        if targets not in geo.TARGET_LAYOUTS:
            raise ValueError(f"targets must be one of {sorted(geo.TARGET_LAYOUTS)}, got {targets!r}")
        self.targets = targets  # the target layout of sampled problems
        check_object_count(n_objects)
        super().__init__(device=device, batch_size=torch.Size([]))
        self.n_objects = n_objects
        self.max_steps = max_steps or STEPS_PER_OBJECT * n_objects
        self.sim = PickPlaceSim(n_objects)
        self.pixel_size = pixel_size
        self._renderer = make_renderer(self.sim.model, pixel_size, pixel_size) if pixels else None
        self._scene_option = mujoco.MjvOption()
        self._scene_option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False  # no LIDAR rays in the picture
        pixel_spec = {keys.PIXELS: Bounded(0, 255, (pixel_size, pixel_size, 3), dtype=torch.uint8)} if pixels else {}
        set_episode_specs(self, {
            **pixel_spec,
            keys.OBSERVATION: Unbounded((obs_dim(n_objects),), dtype=torch.float32),
            keys.LIDAR: Bounded(0.0, geo.LIDAR_RANGE, (geo.LIDAR_BEAMS,), dtype=torch.float32),
            keys.GOAL: Unbounded((goal_dim(n_objects),), dtype=torch.float32),
        })
        self.action_spec = Bounded(-1.0, 1.0, (4,), dtype=torch.float32)
        self._set_seed(seed)
        self.problem: PickPlaceProblem | None = None
        self._steps = 0
        self._goal_vec = np.zeros(goal_dim(n_objects), dtype=np.float32)

    # -- TorchRL hooks --
    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        seed = reset_seed(tensordict, self._rng)
        self.reset_to(sample_problem(self.n_objects, seed, self.goal_sizes, self.targets))
        return self._observe(reward=None)

    def reset_problem(self, problem: PickPlaceProblem) -> TensorDictBase:
        """Start an episode from a given problem; the first observation, for ``rollout``."""
        self.reset_to(problem)
        return self._observe(reward=None)

    def reset_to(self, problem: PickPlaceProblem) -> None:
        """Start an episode from a given problem (evaluation, tests)."""
        self.problem = problem
        w = problem.world
        self.sim.reset(w.robot, w.obj_pos, gripper_closed=w.held is not None)
        self.sim.show_targets(w.targets)
        self._goal_vec = encode_goal(problem.goal, self.n_objects, w.targets)
        self._goal_t = torch.from_numpy(self._goal_vec)
        self._seed_t = torch.tensor([-1 if problem.seed is None else problem.seed])
        # the goal as index arrays, for the per-step distance and success tests
        targs = target_names()
        self._goal_obj = np.array([int(o[3:]) for o in problem.goal], dtype=np.int64)
        self._goal_xy = np.array([w.targets[targs.index(t)] for t in problem.goal.values()]).reshape(-1, 2)
        self._steps = 0
        self._dist = self.goal_distance()
        self._reach = self._reach_distance()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward, obj_pos, dists = self._advance(tensordict[keys.ACTION].detach().cpu().numpy())
        return self._observe(reward, obj_pos, dists)

    def _advance(self, action: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """One control step: (reward, object positions, goal distances)."""
        self.sim.step(np.clip(action.astype(np.float64), -1.0, 1.0) * ACTION_SCALE)
        self._steps += 1
        obj_pos = self.sim.object_positions()
        dists = self._goal_distances(obj_pos)
        reward = self._dist - float(dists.sum())  # dense: progress of objects toward their targets
        self._dist = float(dists.sum())
        if self.reward_mode == "shaped":
            reach = self._reach_distance(obj_pos, dists)
            if reach is not None and self._reach is not None:
                reward += self._reach - reach
            self._reach = reach
            if _succeeded(dists):
                reward += SUCCESS_BONUS
        return reward, obj_pos, dists

    def advance(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, bool]:
        """``step`` without TensorDicts, for loops that run one state at a time in NumPy
        (a motion node's plan execution, the exploration node): the next observation
        and lidar (float32, as ``step`` gives them), success, and done (success, or the
        step limit). ``env.step`` spends most of a 5-object step building, checking and
        copying TensorDicts (``tools/bench_expert_episode.py``); this is the same step."""
        _, obj_pos, dists = self._advance(np.asarray(action, dtype=np.float32))
        success = _succeeded(dists)
        obs = self.observation_vector(obj_pos)
        return obs, self.sim.lidar().astype(np.float32), success, success or self._steps >= self.max_steps

    # -- helpers --
    def _goal_distances(self, obj_pos: np.ndarray | None = None) -> np.ndarray:
        """Each goal object's distance to its target, in the goal's order (index arrays
        set at reset: this runs every step)."""
        obj = self.sim.object_positions() if obj_pos is None else obj_pos
        return np.sqrt(((obj[self._goal_obj] - self._goal_xy) ** 2).sum(-1))

    def goal_distance(self) -> float:
        return float(self._goal_distances().sum())

    def _reach_distance(self, obj_pos: np.ndarray | None = None, dists: np.ndarray | None = None) -> float | None:
        """Grasp point to the nearest object off its target, while nothing is held
        (``obj_pos``, ``dists``: the step's, when it has them)."""
        if self.reward_mode != "shaped" or self.sim.held_object() is not None:
            return None
        x, y, th = self.sim.robot_pose()
        g = np.array([x + geo.GRASP_OFFSET * np.cos(th), y + geo.GRASP_OFFSET * np.sin(th)])
        obj_pos = self.sim.object_positions() if obj_pos is None else obj_pos
        dists = self._goal_distances(obj_pos) if dists is None else dists
        off = obj_pos[self._goal_obj][dists > geo.OBJ_RADIUS]
        return float(np.sqrt(((off - g) ** 2).sum(-1)).min()) if len(off) else None

    def initial_distance(self) -> float:
        return float(self._goal_distances(self.problem.world.obj_pos).sum())

    def observation_vector(self, obj_pos: np.ndarray | None = None) -> np.ndarray:
        n = self.n_objects
        out = np.zeros(obs_dim(n), dtype=np.float32)
        x, y, th = self.sim.robot_pose()
        out[:5] = x, y, np.cos(th), np.sin(th), float(self.sim.gripper_closed)
        out[5 : 5 + 2 * n] = (self.sim.object_positions() if obj_pos is None else obj_pos).ravel()
        h = self.sim.held_object()
        if h is not None:
            out[5 + 2 * n + h] = 1.0
        return out

    def _observe(self, reward: float | None, obj_pos: np.ndarray | None = None,
                 dists: np.ndarray | None = None) -> TensorDictBase:
        """``obj_pos`` and ``dists`` (:meth:`_goal_distances`), when the step has them."""
        obj_pos = self.sim.object_positions() if obj_pos is None else obj_pos
        success = _succeeded(self._goal_distances(obj_pos) if dists is None else dists)
        truncated = (not success) and self._steps >= self.max_steps
        out = {
            keys.OBSERVATION: torch.from_numpy(self.observation_vector(obj_pos)),
            keys.LIDAR: torch.from_numpy(self.sim.lidar().astype(np.float32)),
            keys.GOAL: self._goal_t.clone(),
            **({keys.PIXELS: torch.from_numpy(self.render())} if self._renderer is not None else {}),
            **episode_entries(self._seed_t, self._steps, success, truncated),
        }
        if reward is not None:
            out["reward"] = torch.tensor([reward], dtype=torch.float32)
        return TensorDict(out, batch_size=[])

    def render(self) -> np.ndarray:
        """The top camera's RGB frame, (pixel_size, pixel_size, 3) uint8."""
        if self._renderer is None:
            self._renderer = make_renderer(self.sim.model, self.pixel_size, self.pixel_size)
        self._renderer.update_scene(self.sim.data, camera="top", scene_option=self._scene_option)
        return self._renderer.render().copy()

    def close(self, *, raise_if_closed: bool = True) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close(raise_if_closed=raise_if_closed)

    @property
    def episode_steps(self) -> int:
        """Control steps since the last reset."""
        return self._steps

    @property
    def object_names(self) -> list[str]:
        return object_names(self.n_objects)
