"""RoboSuite pick-place as a TorchRL environment.

The observation is the paper's (``features``): joint angles, finger positions, and per
object the translation and rotation from the grip site and the displacement to its
target. Together with the joint angles (through the arm's kinematics) that is the whole
planning state, so the expert plans from a TensorDict alone, in any collector process.
The action is 7 joint velocities (in units of ``execute.ACTION_SCALE``) and the gripper.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Unbounded
from torchrl.envs import EnvBase

from tamprl.data import keys
from tamprl.data.episode_specs import episode_entries, reset_seed, set_episode_specs
from tamprl.domains.robosuite_pickplace import features as F
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace import sim as S
from tamprl.domains.robosuite_pickplace.execute import robosuite_action

# Control steps per object in an episode (a refined plan executes in ~100 per object).
STEPS_PER_OBJECT = 160


class RoboSuitePickPlaceEnv(EnvBase):
    """Move the scene's objects into their compartments of the right bin; success when
    every goal object passes robosuite's bin test (gripper away, object inside)."""

    def __init__(self, domain, seed: int = 0, evaluation: bool = False, pixels: bool = False,
                 pixel_size: int = 128, max_steps: int | None = None):
        super().__init__(device="cpu", batch_size=torch.Size([]))
        self.domain = domain
        self.objects = domain.objects
        self.evaluation = evaluation
        n = len(self.objects)
        self.max_steps = max_steps or STEPS_PER_OBJECT * n
        self.pixel_size = pixel_size if pixels else None
        self.rs = S.make_robosuite_env(",".join(self.objects), seed=0, render_size=self.pixel_size)
        self.adapter = S.JointVelocityAction.for_env(self.rs)
        pixel_spec = {keys.PIXELS: Bounded(0, 255, (pixel_size, pixel_size, 3), dtype=torch.uint8)} if pixels else {}
        self.noise = F.noise_scales(domain, self.objects) if domain.config.observation_noise > 0 else None
        state_spec = {keys.STATE: Unbounded((F.obs_dim(n),), dtype=torch.float32)} if self.noise is not None else {}
        set_episode_specs(self, {
            **pixel_spec,
            **state_spec,
            keys.OBSERVATION: Unbounded((F.obs_dim(n),), dtype=torch.float32),
            keys.GOAL: Bounded(0.0, 1.0, (n,), dtype=torch.float32),
        })
        self.action_spec = Bounded(-1.0, 1.0, (8,), dtype=torch.float32)
        self._set_seed(seed)
        self.problem = None
        self._steps = 0
        self._goal = np.zeros(n, np.float32)
        self._targets = np.array([scene.TARGETS[o] for o in self.objects])

    # -- TorchRL hooks --
    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)
        self._noise_rng = np.random.default_rng(None if seed is None else [int(seed), 1])

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        seed = reset_seed(tensordict, self._rng)
        # the observation noise of an episode follows its problem alone, so an evaluation
        # split over workers (eval_pool) sees what one env stepping every seed would
        self._noise_rng = np.random.default_rng([int(seed), 1])
        S.reset_scene(self.rs, ",".join(self.objects), seed)
        self._start(self.domain.problem_from_scene(self.rs, seed, self.evaluation))
        return self._observe(None)

    def reset_problem(self, problem) -> TensorDictBase:
        """Start an episode from a given problem (evaluation, tests)."""
        self.domain.set_scene(self.rs, problem)
        self._start(problem)
        return self._observe(None)

    def _start(self, problem) -> None:
        self.problem = problem
        self.adapter.reset(S.arm_q(self.rs))
        self._goal = np.array([o in problem.goal for o in self.objects], np.float32)
        self._goal_idx = np.flatnonzero(self._goal > 0.5)
        self._steps = 0
        self._dist = self.goal_distance()
        self._last_fingers = S.gripper_q(self.rs)  # the fingers' motion starts at rest

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = np.clip(tensordict[keys.ACTION].detach().cpu().numpy().astype(np.float64), -1.0, 1.0)
        self.rs.step(robosuite_action(self.adapter, action))
        self._steps += 1
        d = self.goal_distance()
        reward, self._dist = self._dist - d, d
        return self._observe(reward)

    # -- measures --
    def _object_positions(self) -> np.ndarray:
        return np.array([S.object_pose(self.rs, o)[0] for o in self.objects])

    def goal_distance(self) -> float:
        p = self._object_positions()[self._goal_idx]
        return float(np.linalg.norm(p - self._targets[self._goal_idx], axis=1).sum())

    def initial_distance(self) -> float:
        p = self.problem.world.obj_pos[self._goal_idx]
        return float(np.linalg.norm(p - self._targets[self._goal_idx], axis=1).sum())

    def succeeded(self) -> bool:
        """robosuite's bin test over the goal's objects."""
        from tamprl.domains.robosuite_pickplace.execute import goal_success

        return goal_success(self.rs, [self.objects[i] for i in self._goal_idx])[0]

    def within_12cm(self) -> bool:
        from tamprl.domains.robosuite_pickplace.execute import goal_success

        return goal_success(self.rs, [self.objects[i] for i in self._goal_idx])[1]

    def observation_vector(self) -> np.ndarray:
        return F.observe(self.rs, self.objects, self._targets, self._last_fingers)

    def _observe(self, reward: float | None) -> TensorDictBase:
        success = self.succeeded()
        truncated = (not success) and self._steps >= self.max_steps
        seed = torch.tensor([-1 if self.problem.seed is None else int(self.problem.seed)])
        state = self.observation_vector()
        self._last_fingers = S.gripper_q(self.rs)
        seen = state if self.noise is None else (state + self._noise_rng.normal(0.0, 1.0, state.shape) * self.noise).astype(np.float32)
        out = {
            **({} if self.noise is None else {keys.STATE: torch.from_numpy(state)}),
            keys.OBSERVATION: torch.from_numpy(seen),
            keys.GOAL: torch.from_numpy(self._goal.copy()),
            **episode_entries(seed, self._steps, success, truncated),
        }
        if self.pixel_size:
            out[keys.PIXELS] = torch.from_numpy(self.render())
        if reward is not None:
            out["reward"] = torch.tensor([reward], dtype=torch.float32)
        return TensorDict(out, batch_size=[])

    def render(self) -> np.ndarray:
        """The front camera's RGB frame, (size, size, 3) uint8, upright."""
        img = self.rs.sim.render(width=self.pixel_size or 128, height=self.pixel_size or 128, camera_name="frontview")
        return np.ascontiguousarray(img[::-1])

    @property
    def episode_steps(self) -> int:
        return self._steps
