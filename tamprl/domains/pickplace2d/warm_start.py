"""Motion feedback (paper 3.3) in 2D: SCO warm-started from a rollout of the current π_lo
(the domain's ``policy_warm_start``).

Before refining an action, π_lo is rolled out for it in MuJoCo from the action's start
state; the rollout, resampled to the schema's horizon, is SCO's initialization and the
reference of the rollout-deviation cost. SCO then starts near a trajectory the policy
can already follow, and the supervision it returns stays close to what the policy does.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d.domain import parse_action
from tamprl.domains.pickplace2d.env import ACTION_SCALE, PickPlace2DEnv, encode_goal
from tamprl.domains.pickplace2d.execute import postcondition_holds
from tamprl.domains.pickplace2d.motion_numpy import NumpyMotionStep
from tamprl.domains.pickplace2d.symbolic import target_names


class PolicyWarmStart:
    """``warm(world, action)`` -> the robot path of a π_lo rollout for ``action`` from
    ``world`` ((K, 3), heading unwrapped from the world's), or None when it goes
    nowhere; the solver resamples it to the schema's horizon. ``policy`` is a
    HierarchicalPolicy; only its attention module and π_lo run (the action is given),
    from a NumPy snapshot of their weights (:mod:`motion_numpy`: the torch modules cost
    more in dispatch than in arithmetic, one state at a time): build a new one when the
    weights change. ``numpy=False`` runs the torch modules themselves."""

    def __init__(self, policy, n_objects: int, max_steps: int = 80, numpy: bool = True):
        self.attention = policy.attention
        self.motion = policy.motion_policy
        self.step_numpy = NumpyMotionStep(policy, n_objects) if numpy else None
        self.n_objects = n_objects
        self.max_steps = max_steps
        self.env = PickPlace2DEnv(n_objects)  # its simulator and observation encoding
        self.last_rollout_steps = 0

    @torch.no_grad()
    def rollout(self, world, action: str) -> np.ndarray:
        """(K, 3) robot poses of π_lo executing ``action`` from ``world`` in MuJoCo."""
        name, args = parse_action(action)
        obj = int(args[0][3:])
        target = world.targets[int(args[1][4:])] if name == "transfer" else None
        sim = self.env.sim
        sim.reset(world.robot, world.obj_pos, gripper_closed=world.held is not None)
        task, params = features.label(action)
        # π_lo's attention reads target positions off a goal: one naming this action's target
        targ = args[1] if len(args) > 1 else target_names()[0]
        goal_t = torch.from_numpy(encode_goal({args[0]: targ}, self.n_objects, world.targets))
        fast = self.step_numpy
        if fast is not None:
            fast.start(task, params, goal_t.numpy())
        else:
            task_t, params_t = torch.tensor(task), torch.tensor(params)
        poses = [np.asarray(world.robot, dtype=np.float64).copy()]
        for k in range(self.max_steps):
            obs = self.env.observation_vector()
            if fast is not None:
                a = fast.controls(obs, None if fast.relative else sim.lidar())
            else:
                td = TensorDict({
                    keys.OBSERVATION: torch.from_numpy(obs),
                    keys.LIDAR: torch.from_numpy(sim.lidar().astype(np.float32)),
                    keys.TASK: task_t, keys.TASK_PARAMS: params_t, keys.GOAL: goal_t,
                }, batch_size=[])
                a = self.motion(self.attention(td))[keys.ACTION].numpy().astype(np.float64)
            if name == "moveto-and-grasp" and a[3] > 0:
                break  # arrived: the trajectory ends where the gripper closes
            sim.step(np.clip(a, -1.0, 1.0) * ACTION_SCALE)
            pose = sim.state()["robot_pose"].copy()
            poses.append(pose)
            if postcondition_holds(name, obj, target, pose, sim.state()["obj_pos"]):
                break
        self.last_rollout_steps = len(poses) - 1
        return np.array(poses)

    def __call__(self, world, action: str) -> np.ndarray | None:
        poses = self.rollout(world, action)
        if len(poses) < 2:
            return None
        poses[:, 2] = world.robot[2] + np.unwrap(poses[:, 2]) - poses[0, 2]
        poses[0] = world.robot
        return poses
