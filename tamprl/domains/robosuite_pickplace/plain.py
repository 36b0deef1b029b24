"""A shipped policy driving an env made with ``robosuite.make`` (robosuite's own API).

    import tamprl, robosuite
    policy = tamprl.load_policy("assets/checkpoints/robosuite/can.pt")
    env = robosuite.make(**policy.env_kwargs)
    obs = env.reset(); policy.reset()
    for _ in range(policy.max_steps):
        obs, reward, done, info = env.step(policy.act(obs))
        if env._check_success(): break

``env_kwargs`` name ``TamprlPickPlace``: robosuite's ``PickPlace`` (registered with robosuite
when this module is imported, as robosuite registers every env class) for the policy's
object set, with the joint-position controller the policies were trained on. Its only
changes to PickPlace are applied after each reset: ``sim.fix_model`` (the two defects of
the shipped model that stop the arm from tracking) and, for two or three objects,
robosuite's own ``clear_objects`` on the others. Success stays robosuite's: for one object
PickPlace's own ``_check_success``; for a subset, its per-object bin test over the subset.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from tamprl.data import keys
from tamprl.domains.robosuite_pickplace import features as F
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace import sim as S
from tamprl.domains.robosuite_pickplace.env import STEPS_PER_OBJECT
from tamprl.domains.robosuite_pickplace.execute import robosuite_action
from tamprl.loaded_policy import LoadedPolicy

ENV_NAME = "TamprlPickPlace"


_ENV_CLASS = None


def register_env():
    """Define ``TamprlPickPlace`` (robosuite registers every env class it sees defined),
    once per process. Deferred to first use: importing robosuite sets ``MUJOCO_GL``."""
    global _ENV_CLASS
    if _ENV_CLASS is not None:
        return _ENV_CLASS
    from robosuite.environments.manipulation.pick_place import PickPlace

    class TamprlPickPlace(PickPlace):
        """robosuite's PickPlace for an object subset, ``fix_model`` applied after each reset."""

        def __init__(self, objects: str = "can", **kwargs):
            self.tamprl_objects = S.parse_objects(objects)
            if len(self.tamprl_objects) == 1:
                kwargs.update(single_object_mode=2, object_type=self.tamprl_objects[0])
            else:
                kwargs.update(single_object_mode=0)
            super().__init__(**kwargs)

        def reset(self):
            return S.after_reset(self, self.tamprl_objects, super().reset())

        def _check_success(self):
            whole = super()._check_success()  # fills objects_in_bins
            if self.single_object_mode == 2:
                return whole
            return all(self.objects_in_bins[S.OBJECT_NAMES.index(o)] for o in self.tamprl_objects)

    assert TamprlPickPlace.__name__ == ENV_NAME
    _ENV_CLASS = TamprlPickPlace
    return _ENV_CLASS


def native_env_kwargs(objects, horizon: int) -> dict:
    """``robosuite.make`` kwargs of the env a policy for ``objects`` acts in."""
    kw = S.env_kwargs(",".join(objects), horizon=horizon)
    for k in ("single_object_mode", "object_type"):
        kw.pop(k, None)
    kw.update(env_name=ENV_NAME, objects=",".join(objects))
    return kw


class RoboSuitePolicy(LoadedPolicy):
    """robosuite's observation dict -> its action vector (8: joint-position goals, gripper).

    The first ``sim.SETTLE_STEPS`` actions hold the arm still with the gripper opening, as
    the training env does after each reset (the objects settle; robosuite resets its
    gripper half closed); then the observation vector is built from robosuite's own
    observables (joint angles, finger positions, the grip site's pose, the objects'
    poses) and the policy's joint velocities go through ``sim.JointVelocityAction``."""

    def __init__(self, module, recipe, domain):
        super().__init__(module, recipe, domain)
        register_env()  # so that robosuite.make(**env_kwargs) finds it
        self.objects = tuple(domain.objects)
        self.targets = np.array([scene.TARGETS[o] for o in self.objects])
        self.goal = torch.ones(len(self.objects))  # every object of the env to its bin
        self._joint: S.JointVelocityAction | None = None
        self._steps = 0
        self._last_fingers: np.ndarray | None = None

    @property
    def max_steps(self) -> int:
        return S.SETTLE_STEPS + STEPS_PER_OBJECT * len(self.objects)

    def reset(self) -> None:
        self._joint, self._steps, self._last_fingers = None, 0, None

    def observation(self, obs: dict) -> np.ndarray:
        """The policy's observation vector from robosuite's observation dict."""
        names = [o.capitalize() for o in self.objects]
        self._require(obs, names)
        from robosuite.utils.transform_utils import quat2mat

        quats = np.array([obs[f"{n}_quat"] for n in names])  # x, y, z, w
        rots = np.array([quat2mat(q) for q in quats])
        return F.encode(np.asarray(obs["robot0_joint_pos"]), np.asarray(obs["robot0_gripper_qpos"]),
                        np.asarray(obs["robot0_eef_pos"]), quat2mat(obs["robot0_eef_quat_site"]),
                        np.array([obs[f"{n}_pos"] for n in names]), rots, self.targets, self._last_fingers)

    @staticmethod
    def _require(obs: dict, names: list[str]) -> None:
        missing = [k for k in ("robot0_joint_pos", "robot0_gripper_qpos", "robot0_eef_pos", "robot0_eef_quat_site",
                               *(f"{n}_{p}" for n in names for p in ("pos", "quat"))) if k not in obs]
        if missing:
            raise KeyError(f"robosuite observation lacks {missing}: make the env with robosuite.make(**policy.env_kwargs)")

    @torch.no_grad()
    def act(self, obs: dict) -> np.ndarray:
        if self._joint is None:
            self._joint = S.JointVelocityAction()
            self._joint.reset(np.asarray(obs["robot0_joint_pos"]))
        self._steps += 1
        if self._steps <= S.SETTLE_STEPS:
            return self._joint(np.zeros(7), S.OPEN)
        if self._steps == S.SETTLE_STEPS + 1:  # the training env's episode starts here, its reference at the arm
            self._require(obs, [o.capitalize() for o in self.objects])
            self._joint.reset(np.asarray(obs["robot0_joint_pos"]))
            self._last_fingers = np.array(obs["robot0_gripper_qpos"], float)  # ... and its fingers' motion at rest (a copy:
            # robosuite may refill its arrays in place)
        td = TensorDict({keys.OBSERVATION: torch.from_numpy(self.observation(obs)), keys.GOAL: self.goal}, [])
        self._last_fingers = np.array(obs["robot0_gripper_qpos"], float)
        action = self.module(td)[keys.ACTION].numpy().astype(np.float64)
        return robosuite_action(self._joint, np.clip(action, -1.0, 1.0))
