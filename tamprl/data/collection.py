"""Expert supervision into the task and motion buffers, through TorchRL collectors.

One worker runs a :class:`~torchrl.collectors.Collector` in this process; more run a
:class:`~torchrl.collectors.MultiSyncCollector`, one env and one expert per worker
process. Each worker's problems and noise are seeded from (seed, worker), so the same
recipe collects the same data.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import partial

import torch
from tqdm import tqdm

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.policies.cpu import small_net_cpu_mode


def make_env(n_objects: int, seed: int, pixels: bool = False, pixel_size: int = 80, reward: str = "progress",
             goal_sizes=(), targets: str = "row"):
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv

    return PickPlace2DEnv(n_objects, seed=seed, pixels=pixels, pixel_size=pixel_size, reward=reward,
                          goal_sizes=goal_sizes, targets=targets)


def env_factory(n_objects: int, seed: int, **kwargs):
    """A picklable env constructor for collector worker processes."""
    return partial(make_env, n_objects, seed, **kwargs)


def make_expert(domain: str, n_objects: int, action_noise: float, seed: int, run_dir=None, node: str = "expert",
                domain_options: dict | None = None):
    from tamprl.data.run_log import RunLog
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    small_net_cpu_mode()
    log = RunLog(run_dir) if run_dir is not None else None
    solver = make_solver(domain, **(domain_options or {}))
    return ExpertPolicy(solver, n_objects, action_noise=action_noise, seed=seed, run_log=log, node=node)


@dataclass
class CollectStats:
    episodes: int = 0
    frames: int = 0
    kept: int = 0  # transitions the expert vouched for
    plans: int = 0
    expert_failures: int = 0

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class SupervisionCollector:
    """Runs the expert in the env(s) and extends both buffers, ``collect(n)`` episodes at
    a time. The TorchRL collector (and its worker processes) lives across calls: starting
    worker processes costs seconds, a training round should not pay it every time."""

    def __init__(self, domain: str, n_objects: int, seed: int, workers: int = 1, action_noise: float = 0.0,
                 pixels: bool = False, pixel_size: int = 80, run_dir=None, goal_sizes=(), targets: str = "row",
                 domain_options: dict | None = None):
        """``run_dir``: the experts log their plans and trajectories to its event log;
        ``domain_options``: the experts' domain settings (``Recipe.domain_options``)."""
        from torchrl.collectors import Collector, MultiSyncCollector

        from tamprl.domains.pickplace2d.env import STEPS_PER_OBJECT

        self.workers = workers
        steps = STEPS_PER_OBJECT * n_objects
        seeds = [seed * 1_000 + w for w in range(workers)] if workers > 1 else [seed]
        envs = [partial(make_env, n_objects, s, pixels, pixel_size, goal_sizes=tuple(goal_sizes), targets=targets)
                for s in seeds]
        experts = [partial(make_expert, domain, n_objects, action_noise, s, run_dir, f"expert-{w}", domain_options)
                   for w, s in enumerate(seeds)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if workers == 1:
                self._collector = Collector(envs[0](), experts[0](), frames_per_batch=steps, total_frames=-1,
                                            auto_register_policy_transforms=False)
            else:
                self._collector = MultiSyncCollector(envs, policy_factory=experts, frames_per_batch=steps * workers,
                                                     total_frames=-1, auto_register_policy_transforms=False)
        self._batches = iter(self._collector)
        self._plans = [0] * workers  # the experts' running counts, per worker
        self._failures = [0] * workers

    def collect(self, episodes: int, task_buffer, motion_buffer, desc: str = "expert episodes",
                progress: bool = True) -> CollectStats:
        """Until ``episodes`` more episodes have finished."""
        stats = CollectStats()
        plans0, failures0 = sum(self._plans), sum(self._failures)
        bar = tqdm(total=episodes, desc=desc, leave=False, disable=not progress)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            while stats.episodes < episodes:
                batch = next(self._batches)
                task_td, motion_td = B.supervision(batch)
                if len(task_td):
                    task_buffer.extend(task_td)
                    motion_buffer.extend(motion_td)
                done = int(batch["next", "done"].sum())
                stats.episodes += done
                stats.frames += batch.numel()
                stats.kept += len(task_td)
                per_worker = batch.reshape(self.workers, -1)
                for w in range(self.workers):
                    self._plans[w] = max(self._plans[w], int(per_worker[w].get(keys.EXPERT_PLANS).max()))
                    self._failures[w] = max(self._failures[w], int(per_worker[w].get(keys.EXPERT_FAILURES).max()))
                bar.update(done)
        bar.close()
        stats.plans = sum(self._plans) - plans0
        stats.expert_failures = sum(self._failures) - failures0
        return stats

    def shutdown(self) -> None:
        self._collector.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown()
