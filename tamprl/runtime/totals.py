"""A round's figures summed over the nodes, the same in every node runtime."""

from __future__ import annotations


def motion_totals(per_node: list[dict]) -> dict:
    """From the motion nodes' running stats: warm starts and SCO cost per action."""
    actions = sum(n["actions"] for n in per_node)
    return {
        "warm_actions": sum(n["warm_actions"] for n in per_node),
        "sco_iterations_per_action": sum(n["sco_iterations"] for n in per_node) / max(1, actions),
        "refine_s_per_action": sum(n["refine_s"] for n in per_node) / max(1, actions),
    }


def explore_totals(per_node: list[dict]) -> dict:
    """Exploration counts over the nodes, prefixed ``explore_`` for the round's row."""
    if not per_node:
        return {}
    names = set().union(*per_node)
    return {f"explore_{k}": sum(n.get(k, 0) for n in per_node) for k in sorted(names)}


class RestartingCounts:
    """One node's running counters, carried over its actor's restarts and a resumed run.

    A node counts from zero whenever its actor (re)starts; the driver adds what earlier
    starts counted (``base``: the totals the run's last round recorded). A restart shows
    as the ``monotone`` counter going down.
    """

    def __init__(self, base: dict | None = None, monotone: str = "episodes"):
        self.base = dict(base or {})
        self.monotone = monotone
        self.last: dict = {}

    def update(self, stats: dict) -> None:
        if stats.get(self.monotone, 0) < self.last.get(self.monotone, 0):  # a new start of the actor
            self.base = self.totals()
        self.last = dict(stats)

    def totals(self) -> dict:
        return {k: self.base.get(k, 0) + self.last.get(k, 0) for k in sorted(set(self.base) | set(self.last))}


def explore_base(row: dict) -> dict:
    """The exploration counters of a history row, unprefixed (what a node's stats hold);
    ``explore_transitions`` is the driver's own count, not a node's."""
    return {k[len("explore_"):]: v for k, v in row.items()
            if k.startswith("explore_") and k != "explore_transitions" and isinstance(v, (int, float))}
