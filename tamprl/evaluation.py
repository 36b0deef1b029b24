"""Held-out evaluation: roll a learned policy out on seeded problems, no planner."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from tamprl.data import keys


@dataclass
class EvalResult:
    success_rate: float
    distance_reduced: float  # percent reduction of the domain's goal distance
    mean_length: float  # over successful episodes
    episodes: int
    # the domain's other success measures (``Domain.episode_measures``), each the share
    # of episodes that met it (robosuite: the authors' 0.12 m test)
    measures: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "success_rate": self.success_rate,
            "distance_reduced": self.distance_reduced,
            "mean_length": self.mean_length,
            "episodes": self.episodes,
            **{f"{k}_rate": v for k, v in self.measures.items()},
        }

    def as_row(self) -> dict:
        """The fields of a training round's history row (``episodes`` named apart)."""
        return {("eval_episodes" if k == "episodes" else k): v for k, v in self.to_dict().items()}


@dataclass
class EpisodeTrace:
    """What a failure analysis reads of one episode: π_hi's choice at each step and
    the observations around them. ``evaluate`` records it in its NumPy loop, so the
    analysis needs no rollout TensorDict (``env.rollout`` costs 1.5x the time a step)."""

    task: np.ndarray  # (T,) schema index chosen at each step
    params: np.ndarray  # (T, k) its parameters
    obs: np.ndarray  # (T + 1, obs_dim): the reset observation, then each step's next one

    def __len__(self) -> int:
        return len(self.task)

    @classmethod
    def from_rollout(cls, roll) -> "EpisodeTrace":
        """From a rollout TensorDict of the hierarchical policy (torch, or pixels)."""
        task = roll[keys.TASK].reshape(-1).numpy()
        obs = np.concatenate([roll[keys.OBSERVATION][:1].numpy(), roll["next", keys.OBSERVATION].numpy()])
        return cls(task, roll[keys.TASK_PARAMS].reshape(len(task), -1).numpy(), obs)


@dataclass
class EpisodeOutcome:
    """What :func:`evaluate` keeps of one held-out episode (a worker sends it back)."""

    seed: int
    ok: bool
    steps: int
    reduced: float  # percent of the goal distance removed
    measures: dict
    points: np.ndarray | None = None  # the robot's path, for the run log's first episodes
    trace: EpisodeTrace | None = None  # a failure's, when asked for
    problem: object = None  # a failure's problem, when a trace is asked for


@torch.no_grad()
def run_episode(domain, env, policy, seed: int, light: bool, trace: bool = False,
                keep_points: bool = False) -> EpisodeOutcome:
    """One held-out episode of problem ``seed`` in ``env`` (``light``: a fast policy's
    NumPy loop, else ``env.rollout``)."""
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([seed])))
    d0 = env.initial_distance()
    if light:
        ok, points, tr = _advance_episode(domain, env, policy, td, trace=trace)
        steps = len(points)
    else:
        roll = env.rollout(env.max_steps, policy, tensordict=td, auto_reset=False, break_when_any_done=True)
        ok, steps = bool(roll["next", keys.SUCCESS].any()), roll.shape[0]
        points = np.array([domain.robot_point(o) for o in roll["next", keys.OBSERVATION].numpy()])
        # flat and PPO policies choose no abstract action: nothing to trace
        tr = EpisodeTrace.from_rollout(roll) if trace and not ok and keys.TASK in roll.keys() else None
    failed = trace and not ok
    return EpisodeOutcome(seed, ok, steps, 100.0 * (d0 - env.goal_distance()) / max(d0, 1e-9),
                          {k: bool(v) for k, v in domain.episode_measures(env).items()},
                          points if keep_points else None, tr if failed else None, env.problem if failed else None)


@torch.no_grad()
def evaluate(policy, domain, episodes: int, seed: int, progress: bool = False, pixels: bool = False,
             pixel_size: int = 80, run_log=None, log_rollouts: int = 3, weights_version: int = 0,
             on_failure=None, fast: bool = True, pool=None, recipe=None) -> EvalResult:
    """Roll the learned policy out on ``domain``'s held-out problems seeded seed,
    seed+1, ...: no planner. The first ``log_rollouts`` episodes go to ``run_log``
    (robot path, outcome). ``on_failure(trace, problem)`` sees each failed episode's
    :class:`EpisodeTrace`, None for a policy without abstract actions (flat, PPO).
    ``fast``: the policy runs as the domain's faster stand-in where it has one (the
    same actions, one state a step); false: through its torch modules. ``pool``
    (an :class:`~tamprl.eval_pool.EvalPool`, with the ``recipe`` that builds the
    policy): the episodes run in its worker processes, the same problems and outcomes."""
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    seeds = range(seed, seed + episodes)
    keep = set(seeds[:log_rollouts]) if run_log is not None else set()
    trace = on_failure is not None
    if pool is not None and not pixels:
        if recipe is None:
            raise ValueError("evaluate: a pool rebuilds the policy from its recipe; pass recipe=")
        outcomes = pool.run(recipe, policy, domain, seeds, fast=fast, trace=trace, keep_points=keep,
                            progress=progress)
    else:
        if fast:
            policy = domain.fast_policy(policy)
        # Without pixels a fast policy steps the env through the domain's advance: the same
        # episode without TensorDicts (and, for a failure analysis, the same trace).
        light = fast and hasattr(policy, "act") and not pixels
        env = domain.make_env(seed=seed, pixels=pixels, pixel_size=pixel_size, evaluation=True)
        outcomes = [run_episode(domain, env, policy, s, light, trace, s in keep)
                    for s in tqdm(seeds, desc="eval", leave=False, disable=not progress)]
    measured: dict = {}
    for o in outcomes:
        if not o.ok and on_failure is not None:
            on_failure(o.trace, o.problem)
        for k, v in o.measures.items():
            measured[k] = measured.get(k, 0) + v
        if o.points is not None:
            run_log.log_rollout("evaluator", o.seed, o.ok, o.steps, o.points, weights_version)
    lengths = [o.steps for o in outcomes if o.ok]
    return EvalResult(sum(o.ok for o in outcomes) / episodes, float(np.mean([o.reduced for o in outcomes])),
                      float(np.mean(lengths)) if lengths else float("nan"), episodes,
                      {k: n / episodes for k, n in measured.items()})


def _advance_episode(domain, env, policy, td, trace: bool = False) -> tuple[bool, np.ndarray, EpisodeTrace | None]:
    """One episode of a fast policy (``act``) from the reset ``td``, stepped by the
    domain's ``advance``: success, the robot's point after each step (``env.rollout``'s
    ``("next", observation)``) and, with ``trace``, what ``env.rollout`` would have
    recorded for a failure analysis."""
    inputs = {k: td[k].numpy() for k in domain.observation_keys}
    seen, tasks, params, ok = [inputs[keys.OBSERVATION]], [], [], False
    for _ in range(env.max_steps):
        action, task, param, _ = policy.act(inputs)
        inputs, ok, done = domain.advance(env, action)
        seen.append(inputs[keys.OBSERVATION])
        tasks.append(task)
        params.append(param)
        if done:
            break
    points = np.array([domain.robot_point(o) for o in seen[1:]], dtype=np.float32).reshape(len(seen) - 1, -1)
    if not trace:
        return ok, points, None
    return ok, points, EpisodeTrace(np.asarray(tasks, dtype=np.int64),
                                    np.asarray(params, dtype=np.int64).reshape(len(tasks), -1), np.stack(seen))
