"""Versioned policy weights: the training node publishes, motion nodes poll."""

from __future__ import annotations


class WeightStore:
    def __init__(self):
        self.version = 0
        self._state = None

    def publish(self, state_dict) -> int:
        self._state = {k: v.detach().clone() for k, v in state_dict.items()}
        self.version += 1
        return self.version

    def set(self, version: int, state) -> None:
        """Take a version published elsewhere (a Ray actor's copy of the driver's store)."""
        self.version, self._state = version, state

    def latest_version(self) -> int:
        return self.version

    def get(self):
        """(version, state_dict or None)."""
        return self.version, self._state
