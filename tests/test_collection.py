"""Expert supervision through TorchRL collectors, in this process and in workers."""

import torch

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.data.collection import SupervisionCollector


def _collect(workers: int, episodes: int = 3, seed: int = 4):
    task, motion = B.make_buffer(20_000), B.make_buffer(20_000)
    with SupervisionCollector("pickplace2d", 1, seed=seed, workers=workers) as c:
        first = c.collect(episodes, task, motion, progress=False)
        second = c.collect(1, task, motion, progress=False)  # the collector lives across calls
    return first, second, task, motion


def test_multiprocess_collection_fills_both_buffers():
    first, second, task, motion = _collect(workers=2)
    assert first.episodes >= 3 and second.episodes >= 1
    assert first.plans >= first.episodes and first.expert_failures == 0
    assert len(task) == len(motion) == first.kept + second.kept
    rows = motion[: len(motion)]
    # grasp and transfer (one object: the episode succeeds as the transfer ends on the target)
    assert set(rows[keys.TASK].unique().tolist()) == {0, 1}
    assert rows[keys.ACTION].abs().max() <= 1
    # two workers ran two different problem streams
    goals = {tuple(g.tolist()) for g in task[: len(task)][keys.GOAL]}
    assert len(goals) >= 2


def test_collection_is_seeded():
    a = _collect(workers=1, episodes=2)[3]
    b = _collect(workers=1, episodes=2)[3]
    assert len(a) == len(b) and torch.equal(a[: len(a)][keys.ACTION], b[: len(b)][keys.ACTION])
