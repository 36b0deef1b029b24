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
from tamprl.seeds import derive


def make_env(domain_name: str, config, seed: int, pixels: bool = False, pixel_size: int = 80):
    """The domain's env (the domain is rebuilt from its name and recipe section: both
    pickle, so worker processes get constructors, not instances)."""
    from tamprl.domains import make_domain

    return make_domain(domain_name, config).make_env(seed=seed, pixels=pixels, pixel_size=pixel_size)


def env_factory(domain_name: str, config, seed: int, **kwargs):
    """A picklable env constructor for collector worker processes."""
    return partial(make_env, domain_name, config, seed, **kwargs)


def make_expert(domain_name: str, config, action_noise: float, seed: int, run_dir=None, node: str = "expert",
                learner_lead: tuple[float, int] | None = None, noise_steps: float = 1.0,
                noise_schemas: tuple[str, ...] = ()):
    """``learner_lead``: (share, max steps) of episodes the run's learner starts
    (:class:`~tamprl.tamp.handoff.LearnerLead`, which reads it from ``run_dir``)."""
    from tamprl.data.run_log import RunLog
    from tamprl.domains import make_domain
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    small_net_cpu_mode()
    log = RunLog(run_dir) if run_dir is not None else None
    solver = make_solver(make_domain(domain_name, config))
    expert = ExpertPolicy(solver, action_noise=action_noise, seed=seed, run_log=log, node=node, noise_steps=noise_steps,
                          noise_schemas=noise_schemas)
    if learner_lead is None or learner_lead[0] <= 0:
        return expert
    from pathlib import Path

    from tamprl.tamp.handoff import LEARNER_FILE, LearnerLead

    if run_dir is None:
        raise ValueError("collect.policy_lead needs a run directory (the learner's weights travel through it)")
    return LearnerLead(expert, Path(run_dir) / LEARNER_FILE, learner_lead[0], learner_lead[1], seed=seed)


@dataclass
class CollectStats:
    episodes: int = 0
    frames: int = 0
    kept: int = 0  # transitions the expert vouched for
    after_learner: int = 0  # of which in episodes a learner started
    plans: int = 0
    expert_failures: int = 0

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class SupervisionCollector:
    """Runs the expert in the env(s) and extends both buffers, ``collect(n)`` episodes at
    a time. The TorchRL collector (and its worker processes) lives across calls: starting
    worker processes costs seconds, a training round should not pay it every time."""

    def __init__(self, domain_name: str, config, seed: int, workers: int = 1, action_noise: float = 0.0,
                 pixels: bool = False, pixel_size: int = 80, run_dir=None,
                 learner_lead: tuple[float, int] | None = None, noise_steps: float = 1.0,
                 noise_schemas: tuple[str, ...] = (), hold=None):
        """``domain_name``, ``config``: the recipe's domain and its section; ``run_dir``:
        the experts log their plans and trajectories to its event log; ``learner_lead``:
        see :func:`make_expert`; ``hold``: the arrival rows' :class:`ArrivalHold`, or None."""
        from torchrl.collectors import Collector, MultiSyncCollector

        from tamprl.domains import domain_class

        self.workers = workers
        self.hold = hold
        self.observation_keys = domain_class(domain_name).observation_keys
        seeds = [derive(seed, "collect-worker", w) for w in range(workers)] if workers > 1 else [seed]
        envs = [partial(make_env, domain_name, config, s, pixels, pixel_size) for s in seeds]
        experts = [partial(make_expert, domain_name, config, action_noise, s, run_dir, f"expert-{w}", learner_lead,
                           noise_steps, noise_schemas) for w, s in enumerate(seeds)]
        first = envs[0]()
        steps = first.max_steps  # one episode's frames per worker and batch
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if workers == 1:
                self._collector = Collector(first, experts[0](), frames_per_batch=steps, total_frames=-1,
                                            auto_register_policy_transforms=False)
            else:
                first.close()
                self._collector = MultiSyncCollector(envs, policy_factory=experts, frames_per_batch=steps * workers,
                                                     total_frames=-1, auto_register_policy_transforms=False)
        self._batches = iter(self._collector)
        self._plans = [0] * workers  # the experts' running counts, per worker
        self._failures = [0] * workers

    def collect(self, episodes: int, task_buffer, motion_buffer, desc: str = "expert episodes",
                progress: bool = True, explore_buffers: tuple | None = None) -> CollectStats:
        """Until ``episodes`` more episodes have finished. ``explore_buffers`` (task,
        motion) get the rows of the episodes a learner started (``learner_lead``)."""
        stats = CollectStats()
        plans0, failures0 = sum(self._plans), sum(self._failures)
        bar = tqdm(total=episodes, desc=desc, leave=False, disable=not progress)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            while stats.episodes < episodes:
                batch = next(self._batches)
                flat = batch.reshape(-1)
                parts = [(flat, (task_buffer, motion_buffer))]
                if keys.AFTER_LEARNER in flat.keys(True):
                    after = flat.get(keys.AFTER_LEARNER).reshape(-1)
                    parts = [(flat[~after], parts[0][1]), (flat[after], explore_buffers or parts[0][1])]
                    stats.after_learner += int((after & flat.get(keys.EXPERT_OK).reshape(-1)).sum())
                for frames, (task_to, motion_to) in parts:
                    if not frames.shape[0]:  # (a TensorDict of batch size [0] has numel() 1)
                        continue
                    task_td, motion_td = B.supervision(frames, self.observation_keys, self.hold)
                    if len(task_td):
                        task_to.extend(task_td)
                        motion_to.extend(motion_td)
                    stats.kept += len(task_td)
                done = int(batch["next", "done"].sum())
                stats.episodes += done
                stats.frames += batch.numel()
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
