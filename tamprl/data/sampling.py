"""Uniform minibatches straight from a replay buffer's memmap storage.

A training step draws from up to five buffers (base, exploration and negative rows for
π_hi, base and exploration rows for π_lo). Through ``ReplayBuffer.sample`` those draws
took 36% of a 5-object step (9 of 25 ms, cProfile of ``Trainer.fit``): the sampler,
the writer's bookkeeping and a TensorDict index over every stored key, each a
``MemoryMappedTensor.__getitem__``, for a few hundred rows. The buffers stay TorchRL's
(they are written, saved and inspected as such); this reads the same rows the
buffer's uniform ``RandomSampler`` would, with replacement from ``[0, len)``, indexing
only the keys the loss reads, as plain tensors over the same memory.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer


class StorageSampler:
    """Samples ``keys`` of one buffer; its views follow the storage if it is replaced
    (a resume loads new memmaps)."""

    def __init__(self, buffer: TensorDictReplayBuffer, keys: tuple):
        if not isinstance(buffer.storage, LazyMemmapStorage):
            raise TypeError(f"StorageSampler reads a LazyMemmapStorage, got {type(buffer.storage).__name__}")
        self.buffer = buffer
        self.keys = tuple(keys)
        self._source = None
        self._views: dict = {}

    def _refresh(self) -> None:
        data = self.buffer.storage._storage  # the TensorDict of memmaps, allocated at full capacity
        if data is not self._source:
            present = set(data.keys())
            # plain tensors over the memmaps' memory: indexing one skips MemoryMappedTensor's Python
            self._views = {k: data.get(k).as_subclass(torch.Tensor) for k in self.keys if k in present}
            self._source = data

    def sample(self, k: int) -> TensorDict:
        self._refresh()
        idx = torch.randint(len(self.buffer), (k,))
        return TensorDict({key: v[idx] for key, v in self._views.items()}, batch_size=[k])
