"""One expert episode in the 2D world without TorchRL's per-step machinery.

A motion node executes every refined plan it makes. Through ``env.rollout`` (a
TensorDict built, checked, cloned and stacked each step, and ``step_mdp``) that
execution took 64% of the node's time in a 5-object task-feedback run, beside 20% in
``mj_step`` (py-spy, 30 s of the node). The rollout is the wrong tool for one state at
a time: this loop keeps the episode in NumPy and builds one TensorDict at the end.
It reproduces ``env.rollout(env.max_steps, expert, tensordict=env.reset_problem(p),
auto_reset=False, break_when_any_done=True)`` row for row on the keys the
supervision datasets keep (``tests/test_collection.py`` holds it to that), and draws
the same DART noise from the expert's generator in the same order.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d.env import PickPlace2DEnv
from tamprl.domains.pickplace2d.world import PickPlaceProblem
from tamprl.tamp.expert import ExpertPolicy


def expert_episode(env: PickPlace2DEnv, expert: ExpertPolicy, problem: PickPlaceProblem) -> TensorDict:
    """The episode's frames, shape (T,): observation, lidar, goal, the expert's labels
    (task, task_params, attention, the clean ``EXPERT_ACTION``), the executed (noisy)
    ``action``, ``EXPERT_OK`` and ``plan_id``; what :func:`tamprl.data.buffers.supervision`
    reads. Env and expert are left where ``env.rollout`` would leave them."""
    if env._renderer is not None:
        raise ValueError("expert_episode: the env renders pixels; use env.rollout, which records them")
    env.reset_to(problem)
    n = env.n_objects
    seed = -1 if problem.seed is None else int(problem.seed)
    goal = env._goal_vec
    obs_l, lidar_l, label_l, exec_l, task_l, params_l, ok_l, plan_l = ([] for _ in range(8))
    obs = env.observation_vector()
    lidar = env.sim.lidar().astype(np.float32)
    for step in range(env.max_steps):
        cmd, state = expert._act(0, obs, goal, step, seed)
        label = np.zeros(4, np.float32)
        task, params = 0, [features.IGNORE] * len(features.PARAM_SLOTS)
        if cmd is not None:
            label[:] = cmd
            task, params = features.label(state.program.action)
        executed = expert.perturb(label[None])[0]  # as ExpertPolicy.forward: noise on every row, ok or not
        obs_l.append(obs), lidar_l.append(lidar), label_l.append(label), exec_l.append(executed)
        task_l.append(task), params_l.append(params), ok_l.append(cmd is not None), plan_l.append(state.plan_id)
        obs, lidar, _, done = env.advance(executed)
        if done:
            break
    T = len(obs_l)
    obs_t = torch.from_numpy(np.stack(obs_l))
    goal_t = torch.from_numpy(np.broadcast_to(goal, (T, len(goal))).copy())
    task_t = torch.tensor(task_l, dtype=torch.int64)
    params_t = torch.tensor(params_l, dtype=torch.int64)
    # the attention of the whole episode in one call (ExpertPolicy.forward: one per step)
    att = features.attention(obs_t, task_t, params_t, n, goal_t)
    return TensorDict({
        keys.OBSERVATION: obs_t,
        keys.LIDAR: torch.from_numpy(np.stack(lidar_l)),
        keys.GOAL: goal_t,
        keys.TASK: task_t,
        keys.TASK_PARAMS: params_t,
        keys.ATTENTION: att,
        keys.ACTION: torch.from_numpy(np.stack(exec_l)),
        keys.EXPERT_ACTION: torch.from_numpy(np.stack(label_l)),
        keys.EXPERT_OK: torch.tensor(ok_l),
        keys.PLAN_ID: torch.tensor(plan_l, dtype=torch.int64),
    }, batch_size=[T])
