"""The TAMP solver as a TorchRL policy: the expert that supervises π_hi and π_lo.

It reads the planning state from the observation, plans when it has no valid plan
(new episode, a finished plan that missed the goal, or the robot too far from the
reference), and writes the tracking control plus the abstract-action labels and the
attention features. Where it cannot plan, ``("info", "expert_ok")`` is False so the
transition never reaches a buffer.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from tamprl.data import keys
from tamprl.seeds import derive
from tamprl.tamp.solver import TAMPSolver


@dataclass
class _EnvState:
    """One environment's plan and where the expert is in it."""

    steps: list = field(default_factory=list)
    index: int = -1
    program: object = None  # the domain's tracker for the current step
    ok: bool = False
    plan_id: int = -1
    replans: int = 0


class ExpertPolicy(TensorDictModuleBase):
    """Plans with a :class:`TAMPSolver` and tracks the refined trajectories."""

    def __init__(self, solver: TAMPSolver, max_replans_per_episode: int = 3,
                 action_noise: float = 0.0, seed: int = 0, run_log=None, node: str = "expert",
                 noise_steps: float = 1.0, noise_schemas: tuple[str, ...] = ()):
        """``run_log``: a :class:`~tamprl.data.run_log.RunLog` that gets every plan and
        refined trajectory (for ``tamprl export-mcap``)."""
        super().__init__()
        self.run_log = run_log
        self.node = node
        # Executed velocities are perturbed by N(0, action_noise) (DART, Laskey et al.
        # 2017) while the clean control is the label: the data then shows how the
        # tracking controller recovers from small deviations, which plain
        # demonstrations never visit.
        self.action_noise = action_noise
        # Independent noise each step barely moves a tracked arm: the tracker's feedback
        # cancels it within a few steps (RoboSuite: 0.05 rad/s keeps the joints within ~0.01 rad).
        # With a correlation time of ``noise_steps`` control steps (an AR(1) process of
        # the same std), a drift lasts long enough to leave the arm centimetres and
        # degrees off its path, and the rows show the way back from there.
        if noise_steps < 1:
            raise ValueError(f"noise_steps must be at least 1 (control steps), got {noise_steps}")
        self.noise_steps = float(noise_steps)
        self._noise: np.ndarray | None = None  # (B, width): each row's current AR(1) draw
        # Only while the expert executes these schemas (all where empty): drift during an
        # approach leaves the hand where a policy's approach ends, off the grasp pose, and
        # the grasp that follows shows the way back, where drift in a grasp knocks objects over.
        names = solver.domain.vocabulary.schemas
        unknown = sorted(set(noise_schemas) - set(names))
        if unknown:
            raise ValueError(f"collect.action_noise_schemas: unknown schema(s) {unknown}; this domain's schemas "
                             f"are {list(names)}")
        self._noisy = np.array([n in noise_schemas for n in names]) if noise_schemas else None
        self._rng = np.random.default_rng(seed)
        self.solver = solver
        self.domain = solver.domain
        self.action_dim = int(self.domain.action_spec().shape[-1])
        self.vocabulary = self.domain.vocabulary
        self.max_replans = max_replans_per_episode
        self.in_keys = [keys.OBSERVATION, keys.GOAL, "step_count", keys.PROBLEM_SEED]
        self.out_keys = [keys.ACTION, keys.TASK, keys.TASK_PARAMS, keys.ATTENTION, keys.EXPERT_OK, keys.PLAN_ID,
                         keys.EXPERT_ACTION, keys.EXPERT_PLANS, keys.EXPERT_FAILURES]
        self._envs: dict[int, _EnvState] = {}
        self._presets: dict[int, list] = {}
        self._next_plan_id = 0
        self.plans = self.failures = 0

    def restart(self, env_index: int) -> None:
        """Forget env ``env_index``'s plan: the next row it acts on plans afresh from
        there (a learner drove the episode so far, :class:`~tamprl.tamp.handoff.LearnerLead`)."""
        self._envs.pop(env_index, None)

    def follow(self, steps: list, env_index: int = 0) -> None:
        """Execute these refined steps in env ``env_index``'s next episode instead of
        planning (it still replans if the execution leaves them behind)."""
        self._presets[env_index] = list(steps)

    def _plan(self, state: _EnvState, obs: np.ndarray, goal: np.ndarray, seed: int, step: int) -> None:
        problem = self.domain.problem_from_observation(obs, goal, seed)
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # backends warn on inexact QP solves; SCO checks every step itself
            sol = self.solver.solve(problem, seed=derive(max(seed, 0), "expert-plan", step))
        self.plans += 1
        if self.run_log is not None:
            self.run_log.log_plan(self.node, seed, sol.actions, sol.solved, time.perf_counter() - t0)
            for s in sol.steps:
                self.run_log.log_trajectory(self.node, seed, self._next_plan_id, s.action, s.traj, s.iterations,
                                            s.time_s, s.warm)
        state.steps, state.index, state.program = sol.steps, -1, None
        state.ok = sol.solved and len(sol.steps) > 0
        state.plan_id = self._next_plan_id
        self._next_plan_id += 1
        if not state.ok:
            self.failures += 1

    def _act(self, i: int, obs: np.ndarray, goal: np.ndarray, step: int, seed: int):
        state = self._envs.get(i)
        if state is None or step == 0:
            state = self._envs[i] = _EnvState()
            if i in self._presets:  # a plan refined elsewhere (a motion node): follow it
                state.steps, state.ok = self._presets.pop(i), True
                state.plan_id = self._next_plan_id
                self._next_plan_id += 1
            else:
                self._plan(state, obs, goal, seed, step)
        for _ in range(2):  # follow the current plan; if it has nothing left, plan once more
            if not state.ok:
                return None, state
            cmd = None
            if not (state.program is not None and state.program.off_track(obs)):
                while cmd is None:
                    if state.program is None or state.program.done:
                        state.index += 1
                        if state.index >= len(state.steps):
                            break
                        state.program = self.domain.tracker(state.steps[state.index], obs, goal)
                    cmd = state.program.command(obs)
            if cmd is not None:
                return cmd, state
            # the plan is finished or left behind but the episode goes on: plan again
            if state.replans >= self.max_replans:
                state.ok = False
                return None, state
            state.replans += 1
            self._plan(state, obs, goal, seed, step)
        return None, state

    def perturb(self, action: np.ndarray, new_episode: np.ndarray | None = None,
                task: np.ndarray | None = None) -> np.ndarray:
        """The executed controls: ``action`` (B, A) with DART noise on the domain's
        ``perturbed_controls`` (drawn for every row, planned or not). ``new_episode``
        (B,): rows whose correlated noise starts afresh; ``task`` (B,): each row's
        schema, for ``noise_schemas``."""
        if self.action_noise <= 0:
            return action
        out = action.copy()
        part = self.domain.perturbed_controls
        width = len(range(action.shape[-1])[part])
        fresh = self._rng.normal(0.0, self.action_noise, (len(out), width))
        if self.noise_steps > 1:
            if self._noise is None or self._noise.shape != fresh.shape:
                self._noise = fresh  # a stationary draw to start from
            else:
                rho = float(np.exp(-1.0 / self.noise_steps))
                drift = rho * self._noise + np.sqrt(1.0 - rho * rho) * fresh
                if new_episode is not None:
                    drift[new_episode] = fresh[new_episode]
                self._noise = drift
            fresh = self._noise
        if self._noisy is not None and task is not None:
            fresh = fresh * self._noisy[task][:, None]
        out[:, part] = np.clip(out[:, part] + fresh, -1.0, 1.0)
        return out

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.act(tensordict)

    def act(self, tensordict: TensorDictBase, active: np.ndarray | None = None) -> TensorDictBase:
        """:meth:`forward` on the rows where ``active`` (B,) is True (all without it);
        the others get no plan, a zero action and ``expert_ok`` False."""
        # the batch flattened, key by key (a TensorDict reshape costs more than the rest of a step);
        # the true state where the env makes the policies' observations noisy
        obs = tensordict.get(keys.STATE, None)
        if obs is None:
            obs = tensordict.get(keys.OBSERVATION)
        obs = obs.reshape(-1, obs.shape[-1]).cpu().numpy()
        goal = tensordict.get(keys.GOAL).reshape(len(obs), -1).cpu().numpy()
        steps = tensordict.get("step_count").reshape(-1).cpu().numpy()
        seeds = tensordict.get(keys.PROBLEM_SEED).reshape(-1).cpu().numpy()
        B, A = len(obs), self.action_dim
        action = np.zeros((B, A), np.float32)
        task = np.zeros(B, np.int64)
        params = np.full((B, len(self.vocabulary.slots)), self.vocabulary.IGNORE, np.int64)
        ok = np.zeros(B, bool)
        plan_id = np.full(B, -1, np.int64)
        for b in range(B):
            if active is not None and not active[b]:
                continue
            cmd, state = self._act(b, obs[b], goal[b], int(steps[b]), int(seeds[b]))
            plan_id[b] = state.plan_id
            if cmd is None:
                continue
            ok[b] = True
            action[b] = cmd
            t, p = self.vocabulary.label(state.program.action)
            task[b], params[b] = t, p
        task_t = torch.from_numpy(task)
        params_t = torch.from_numpy(params)
        seen = tensordict.get(keys.OBSERVATION).reshape(len(obs), -1)  # what the policies see
        att = self.domain.expert_attention(seen, task_t, params_t, torch.from_numpy(goal))
        shape = tensordict.batch_size
        executed = self.perturb(action, new_episode=steps == 0, task=task)
        tensordict.set(keys.EXPERT_ACTION, torch.from_numpy(action).reshape(*shape, A))
        tensordict.set(keys.ACTION, torch.from_numpy(executed).reshape(*shape, A))
        tensordict.set(keys.TASK, task_t.reshape(shape))
        tensordict.set(keys.TASK_PARAMS, params_t.reshape(*shape, -1))
        tensordict.set(keys.ATTENTION, att.reshape(*shape, -1))
        tensordict.set(keys.EXPERT_OK, torch.from_numpy(ok).reshape(shape))
        tensordict.set(keys.PLAN_ID, torch.from_numpy(plan_id).reshape(shape))
        # running counts, readable from the frames when the expert lives in a worker process
        tensordict.set(keys.EXPERT_PLANS, torch.full(shape, self.plans, dtype=torch.int64))
        tensordict.set(keys.EXPERT_FAILURES, torch.full(shape, self.failures, dtype=torch.int64))
        return tensordict


