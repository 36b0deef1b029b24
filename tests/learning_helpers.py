"""Helpers of the learning tests (``tests/test_learning_*.py``): small recipes, recipe
mappings in the layout shipped checkpoints carry, labelled batches, the plain-TorchRL
way to open a saved buffer, and seeded evaluations that report their failures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer

from conftest import make_recipe
from tamprl.data import keys

CHECKPOINTS = Path("assets/checkpoints/pickplace2d")


@pytest.fixture
def small_nets():
    """The small MLPs on one intra-op thread, as every trainer and ``tamprl eval`` runs
    them (``small_net_cpu_mode``): on a loaded 2-core machine torch's default threads
    wait on each other, 200 Adam steps of π_lo taking 30 s instead of 1 s."""
    from tamprl.policies.cpu import small_net_cpu_mode

    threads = torch.get_num_threads()
    small_net_cpu_mode()
    yield
    torch.set_num_threads(threads)


def tiny_recipe(objects: int = 1, **train):
    """One round of 2 expert episodes, 20 gradient steps, 2 evaluation episodes."""
    return make_recipe(objects=objects, collect={"episodes_per_round": 2},
                       train={"rounds": 1, "steps_per_round": 20, "batch_size": 32, **train},
                       eval={"episodes": 2}, buffers={"capacity": 5000})


def legacy_recipe(objects: int, **policy) -> dict:
    """A recipe mapping in the layout from before the ``domain:`` section (every shipped
    checkpoint's): the domain a string, ``objects`` at the top, the 2D flags under
    ``policy``; keys left out are ones saved before they existed."""
    return {"domain": "pickplace2d", "objects": objects, "policy": {"kind": "hierarchical", **policy}}


def run_with_checkpoint(tmp_path: Path, recipe: dict, name: str = "run") -> Path:
    """A run folder whose checkpoint holds ``recipe`` (a mapping) and no weights:
    enough for ``read_checkpoint``'s check against a resuming recipe."""
    run = tmp_path / name
    run.mkdir()
    torch.save({"recipe": recipe, "policy": {}}, run / "checkpoint.pt")
    return run


def labelled_batch(n: int = 64, objects: int = 2):
    """An untrained 2-object hierarchical policy and ``n`` random rows with the motion
    dataset's keys, the attention the expert's (no obstacle slots)."""
    from tamprl.domains.pickplace2d import features
    from tamprl.policies.kinds import build_policy

    policy = build_policy(make_recipe(objects=objects))
    td = TensorDict(
        {
            keys.OBSERVATION: torch.randn(n, 5 + 3 * objects),
            keys.GOAL: torch.randn(n, 10 * objects),
            keys.LIDAR: torch.rand(n, 39) * 10,
            keys.TASK: torch.randint(0, 3, (n,)),
            keys.TASK_PARAMS: torch.stack([torch.randint(0, objects, (n,)), torch.randint(0, 8, (n,))], -1),
            keys.ACTION: torch.rand(n, 4) * 2 - 1,
        },
        [n],
    )
    td[keys.ATTENTION] = features.attention(td[keys.OBSERVATION], td[keys.TASK], td[keys.TASK_PARAMS], objects)
    return policy, td


def optimize(loss, opt, td, key: str, steps: int):
    for _ in range(steps):
        out = loss(td)
        opt.zero_grad()
        out[key].backward()
        opt.step()
    return out


def open_with_plain_torchrl(path: Path) -> TensorDictReplayBuffer:
    """A saved buffer opened the way ``tamprl.data.buffers.PLAIN_TORCHRL_SNIPPET`` shows:
    tensordict and TorchRL alone, no tamprl code."""
    rows = TensorDict.load_memmap(Path(path) / "storage")
    rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(len(rows)))
    rb.extend(rows)
    return rb


def tamprl_cli(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tamprl.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def evaluate_with_failures(policy, domain, episodes: int, seed: int, **kw):
    """``evaluate`` and its failed episodes as (problem seed, trace length or None)."""
    from tamprl.evaluation import evaluate

    failed = []
    res = evaluate(policy, domain, episodes, seed,
                   on_failure=lambda trace, problem: failed.append((problem.seed, None if trace is None else len(trace))),
                   **kw)
    return res, failed


def shipped(name: str, **settings):
    """A shipped checkpoint's (policy, recipe, test domain): the domain ``tamprl eval``
    tests it on (full goals, the row targets) with ``settings`` changed."""
    from tamprl.recipes import domain_for_test
    from tamprl.training.checkpoints import load_policy

    policy, recipe = load_policy(CHECKPOINTS / f"{name}.pt")
    return policy, recipe, domain_for_test(recipe, settings)
