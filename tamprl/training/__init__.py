"""Training: one trainer per algorithm (``train.algorithm``), in a plain registry, and
the one ``make_trainer`` that the CLI and :func:`tamprl.runtime.run` both call."""

from __future__ import annotations

import importlib

# train.algorithm -> "module:Class"; resolved on use (PPO pulls TorchRL's objectives)
ALGORITHMS = {
    "imitation": "tamprl.training.imitation:ImitationTrainer",
    "ppo": "tamprl.baselines.ppo:PPOTrainer",
}


def trainer_class(algorithm: str):
    if algorithm not in ALGORITHMS:
        raise ValueError(f"train.algorithm {algorithm!r} is unknown; known: {', '.join(ALGORITHMS)}")
    module, _, name = ALGORITHMS[algorithm].partition(":")
    return getattr(importlib.import_module(module), name)


def make_trainer(recipe, run_dir, progress: bool = True, verbose: bool = True):
    """The recipe's trainer on ``run_dir`` (resumed from its checkpoint when it has one)."""
    return trainer_class(recipe.train.algorithm)(recipe, run_dir, progress=progress, verbose=verbose)
