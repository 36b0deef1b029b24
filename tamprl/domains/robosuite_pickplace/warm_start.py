"""Motion feedback (paper 3.3) in robosuite: SCO warm-started from a rollout of π_lo.

The rollout is kinematic: the commanded joint velocities integrated at the control rate,
the held object carried rigidly in the grip, the fingers at their measured open or
holding positions (``scene.OPEN_FINGERS``, ``HELD_FINGERS``). The joint-velocity action
tracks to 0.004 rad (``tools/bench_joint_tracking.py``), so this is the path MuJoCo
would give to within SCO's own bands, at a fraction of the cost: a robosuite step is
3-5 ms, so a physics rollout of a 40-step action would cost more than the SCO solve it
warm-starts (0.02-0.03 s an action, ``tools/bench_tamp_robosuite.py``).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from tamprl.data import keys
from tamprl.domains.robosuite_pickplace import features as F
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace import sim as S
from tamprl.domains.robosuite_pickplace.execute import ACTION_SCALE
from tamprl.domains.robosuite_pickplace.motion import parse_action
from tamprl.domains.robosuite_pickplace.world import mat_to_quat, quat_to_mat

# Control steps a rollout may take per schema, at most (an expert action takes 10-50).
MAX_STEPS = {"moveto": 80, "grasp": 40, "moveholding": 90, "putdown": 50}
# The schemas whose refinement starts from the rollout. On 10 can problems (the round-28
# no-feedback policy, the gripper schedule kept; docs/experiments/robosuite.md) a warm
# start cut moveto from 27.5 SCO iterations to 3 (100 -> 15 ms)
# and moveholding from 35.5 to 3 (275 -> 27 ms), but not grasp (3 -> 2.5, 8.7 -> 7.7 ms,
# with a 2 ms rollout) or putdown (3 -> 4, 15 -> 21 ms). Those two are short straight
# moves the cold start already gets right; their rollouts would only cost time.
WARM_SCHEMAS = ("moveto", "moveholding")


class PolicyWarmStart:
    """``warm(world, action)`` -> (K, 8) joint angles and gripper command along a π_lo
    rollout for ``action`` from ``world``, or None when it goes nowhere (the solver
    resamples it to the schema's horizon). Built from a HierarchicalPolicy; only its
    attention module and π_lo run (the action is given)."""

    def __init__(self, policy, domain):
        self.attention = policy.attention
        self.motion = policy.motion_policy
        self.domain = domain
        self.arm = domain.arm
        self.objects = tuple(domain.objects)
        self.targets = np.array([scene.TARGETS[o] for o in self.objects])
        self.goal = torch.ones(len(self.objects))
        self.dt = 1.0 / S.CONTROL_FREQ
        self.last_rollout_steps = 0

    def _site(self, q) -> np.ndarray:
        p, R = self.arm.site(q)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R[0], p[0]
        return T

    @torch.no_grad()
    def rollout(self, world, action: str) -> np.ndarray:
        name, obj = parse_action(action)
        task, params = self.domain.vocabulary.label(action)
        task_t, params_t = torch.tensor(task), torch.tensor(params)
        i = world.index(obj)
        q = np.array(world.robot[:7], np.float64)
        grip = float(world.robot[7])
        obj_pos = np.array(world.obj_pos, np.float64)
        obj_rot = quat_to_mat(np.array(world.obj_quat))
        held = world.held
        fingers = np.asarray(scene.HELD_FINGERS[self.objects[held]] if held is not None else scene.OPEN_FINGERS)
        out = [np.r_[q, grip]]
        site = self._site(q)  # the grip site's pose, once per step (it places the held object too)
        for _ in range(MAX_STEPS[name]):
            obs = F.encode(q, fingers, site[:3, 3], site[:3, :3], obj_pos, obj_rot, self.targets)
            td = TensorDict({keys.OBSERVATION: torch.from_numpy(obs), keys.GOAL: self.goal,
                             keys.TASK: task_t, keys.TASK_PARAMS: params_t}, [])
            a = self.motion(self.attention(td))[keys.ACTION].numpy().astype(np.float64)
            if name == "grasp" and a[7] > 0:
                break  # arrived: the grasp's path ends where the gripper closes
            if name == "putdown" and a[7] <= 0:
                break  # released: the object stays where it was set down
            q = np.clip(q + self.dt * ACTION_SCALE * np.clip(a[:7], -1.0, 1.0), S.SAWYER_Q_LOW, S.SAWYER_Q_HIGH)
            site = self._site(q)
            if held is not None:
                T = site @ world.grip
                obj_pos[held], obj_rot[held] = T[:3, 3], T[:3, :3]
            out.append(np.r_[q, grip])
            if name in ("moveto", "moveholding") and self._arrived(world, name, i, q, obj_pos, obj_rot):
                break
        self.last_rollout_steps = len(out) - 1
        return np.array(out)

    def _arrived(self, world, name, i, q, obj_pos, obj_rot) -> bool:
        """The action's postcondition in the rolled-out state (the domain's own test)."""
        w = world.copy()
        w.robot = np.r_[q, w.robot[7]]
        w.obj_pos = obj_pos.copy()
        w.obj_quat = np.array([mat_to_quat(R) for R in obj_rot])
        return self.domain.postconditions_hold(w, f"({name} {self.objects[i]})")

    def __call__(self, world, action: str) -> np.ndarray | None:
        if parse_action(action)[0] not in WARM_SCHEMAS:
            self.last_rollout_steps = 0
            return None  # the cold start (see WARM_SCHEMAS)
        path = self.rollout(world, action)
        return path if len(path) >= 2 else None
