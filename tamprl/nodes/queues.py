"""Q_task and Q_motion: priority queues (lowest priority value first, FIFO among equals)."""

from __future__ import annotations

import heapq
import itertools


class PriorityQueue:
    """A plain heap. Under ``runtime: ray`` the same class runs as an actor and nodes
    call it through a proxy with these method names."""

    def __init__(self, maxsize: int = 10_000):
        self.maxsize = maxsize
        self._heap: list = []
        self._count = itertools.count()

    def push(self, priority: float, item) -> bool:
        """False (and the item dropped) when the queue is full: the sampler keeps
        producing problems, a stalled consumer must not grow memory without bound."""
        if len(self._heap) >= self.maxsize:
            return False
        heapq.heappush(self._heap, (priority, next(self._count), item))
        return True

    def pop(self):
        """The first item, or None when empty."""
        return heapq.heappop(self._heap)[2] if self._heap else None

    def size(self) -> int:
        return len(self._heap)

    def __len__(self) -> int:
        return len(self._heap)
