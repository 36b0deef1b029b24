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
