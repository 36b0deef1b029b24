"""Every seed a run uses, derived by name from the recipe's one seed.

Components get independent streams (``derive(recipe.seed, "task-node", i, round)``)
instead of ad-hoc formulas, and problem seeds are split in two ranges: training draws
its problems from ``[0, EVAL_SEED_START)`` and held-out evaluation starts at
``EVAL_SEED_START``, so no training problem is ever an evaluation problem.
"""

from __future__ import annotations

import zlib

import numpy as np

EVAL_SEED_START = 1_000_000  # held-out problem seeds start here (recipe eval.seed, tamprl eval --seed)


def derive(base: int, *path: str | int) -> int:
    """A 31-bit seed for the component named by ``path`` under ``base``."""
    words = [int(base)] + [zlib.crc32(p.encode()) if isinstance(p, str) else int(p) for p in path]
    if any(w < 0 for w in words):
        raise ValueError(f"seeds are non-negative, got {words}")
    return int(np.random.SeedSequence(words).generate_state(1, np.uint32)[0] >> 1)


def training_problem_seed(rng: np.random.Generator) -> int:
    """A problem seed for training: never one of evaluation's."""
    return int(rng.integers(0, EVAL_SEED_START))
