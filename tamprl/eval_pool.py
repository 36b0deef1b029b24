"""Held-out evaluation spread over worker processes.

A robosuite step is 8-16 ms of one core's Python, so a round's 20 evaluation episodes
of a still-failing policy took up to 75 s on one core while the collection workers'
cores idled. The workers live as long as the pool (a spawn costs seconds: imports,
the simulator), keep one env each, and rebuild the policy from its recipe and weights
once per evaluation. Each episode is its own task, so long and short ones balance.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from tqdm import tqdm

_WORKER: dict = {}  # in a worker: the evaluation it holds (its payload, the policy, the domain and its env)


class EvalWorkerError(RuntimeError):
    """An evaluation worker died (the message names the problem seed it had)."""


class EvalPool:
    def __init__(self, workers: int):
        if workers < 1:
            raise ValueError(f"an evaluation pool needs at least 1 worker, got {workers}")
        self.workers = workers
        self._pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_start_worker)
        self._version = 0

    def run(self, recipe, policy, domain, seeds, fast: bool = True, trace: bool = False, keep_points=(),
            progress: bool = False) -> list:
        """The :class:`~tamprl.evaluation.EpisodeOutcome` of each seed, in seed order.
        ``policy``'s weights must load into ``build_policy(recipe)``."""
        self._version += 1
        state = {k: v.detach().cpu() for k, v in policy.state_dict().items()}
        payload = pickle.dumps((self._version, recipe.to_dict(), state, type(domain), domain.config))
        futures = [self._pool.submit(_episode, payload, int(s), fast, trace, s in keep_points) for s in seeds]
        out = []
        for s, f in tqdm(list(zip(seeds, futures)), desc="eval", leave=False, disable=not progress):
            try:
                out.append(f.result())
            except BrokenProcessPool as exc:
                for g in futures:
                    g.cancel()
                raise EvalWorkerError(
                    f"an evaluation worker died while episode seed {s} ran ({exc}); a run's checkpoint is intact: "
                    "rerun or resume (a script that starts a pool needs `if __name__ == '__main__':`, as spawned "
                    "workers import it)") from None
        return out

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> "EvalPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _start_worker() -> None:
    from tamprl.policies.cpu import small_net_cpu_mode

    small_net_cpu_mode()


def _episode(payload: bytes, seed: int, fast: bool, trace: bool, keep_points: bool):
    from tamprl.evaluation import run_episode

    if _WORKER.get("payload") != payload:  # this evaluation's first episode here
        _load(payload)
    w = _WORKER
    policy, light = (w["fast_policy"], w["light"]) if fast else (w["policy"], False)
    return run_episode(w["domain"], w["env"], policy, seed, light, trace, keep_points)


def _load(payload: bytes) -> None:
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import recipe_from_dict

    _version, recipe_dict, state, domain_cls, config = pickle.loads(payload)
    recipe = recipe_from_dict(recipe_dict, "<evaluation worker>")
    if _WORKER.get("config") != (domain_cls, config):  # a new domain: a new env
        if "env" in _WORKER:
            _WORKER["env"].close()
        domain = domain_cls(config)
        _WORKER.update(domain=domain, env=domain.make_env(seed=0, evaluation=True), config=(domain_cls, config))
    domain = _WORKER["domain"]
    policy = build_policy(recipe)
    policy.load_state_dict(state)
    policy.eval()
    fast = domain.fast_policy(policy)
    _WORKER.update(payload=payload, policy=policy, fast_policy=fast, light=hasattr(fast, "act"))
