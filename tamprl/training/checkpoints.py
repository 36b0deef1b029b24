"""Checkpoints: written atomically, checked when opened, refused by name when damaged.

A run's ``checkpoint.pt`` holds what training resumes from (weights, optimizer state,
history, the recipe); a shipped policy file holds :data:`SHIPPED_KEYS` only. Beside
each one ``<file>.sha256`` is written last: a file that does not match it (cut short,
overwritten) is refused; files from before it (the shipped ones) are read without.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import torch

CHECKPOINT = "checkpoint.pt"
BEFORE_POLISH = "policy-before-polish.pt"  # the shipped policy as it was before train.polish_min
SHIPPED_KEYS = ("recipe", "policy", "round", "elapsed", "history", "episodes_collected", "domain")
# the generic settings that change what the weights mean (the domain names its own)
POLICY_WEIGHT_KEYS = ("kind", "task_hidden", "motion_hidden", "task_net")


class DamagedCheckpoint(ValueError):
    pass


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def atomic_save(obj, path: Path) -> None:
    """``torch.save`` to a sibling file, swapped in, then its checksum beside it."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    digest = _digest(tmp)
    os.replace(tmp, path)
    side = path.with_name(path.name + ".sha256")
    side_tmp = side.with_name(side.name + ".tmp")
    side_tmp.write_text(digest + "\n")
    os.replace(side_tmp, side)


def read_file(path: str | Path) -> dict:
    """A checkpoint's contents, checked against its checksum when it has one."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    side = path.with_name(path.name + ".sha256")
    if side.exists():
        want = side.read_text().strip()
        if _digest(path) != want:
            raise DamagedCheckpoint(f"{path}: damaged checkpoint (its bytes do not match {side.name}); "
                                    "restore it or start a fresh run directory")
    try:
        state = torch.load(path, weights_only=False)
    except Exception as exc:  # noqa: BLE001 - any unreadable file gets the same clear message
        raise DamagedCheckpoint(f"{path}: not a readable tamprl checkpoint ({exc.__class__.__name__}: "
                                f"{str(exc)[:120]})") from None
    if not isinstance(state, dict) or "recipe" not in state or "policy" not in state:
        raise DamagedCheckpoint(f"{path}: not a tamprl checkpoint (no recipe/policy)")
    return state


def saved_recipe(state: dict, path: str | Path):
    from tamprl.recipes import RecipeError, recipe_from_dict

    try:
        return recipe_from_dict(state["recipe"], str(path))
    except RecipeError as exc:
        raise DamagedCheckpoint(f"{path}: its recipe does not load: {exc}") from None


def read_checkpoint(recipe, run_dir: str | Path) -> dict | None:
    """The run's checkpoint (None for a fresh run), checked against the recipe: a
    resume with settings that change what the weights mean is refused, naming the key."""
    ck = Path(run_dir) / CHECKPOINT
    if not ck.exists():
        return None
    state = read_file(ck)
    saved = saved_recipe(state, ck)
    if saved.domain_name != recipe.domain_name:
        raise ValueError(f"{ck}: the run is of domain {saved.domain_name!r}, the recipe says {recipe.domain_name!r}")
    for key in type(recipe.domain).weight_keys:
        was, now = getattr(saved.domain, key), getattr(recipe.domain, key)
        if was != now:
            raise ValueError(f"{ck}: the run was trained with domain.{key} {was!r}, the recipe says {now!r}; "
                             f"resume with domain.{key}={was} or start another run directory")
    for key in POLICY_WEIGHT_KEYS:
        was, now = getattr(saved.policy, key), getattr(recipe.policy, key)
        if was != now:
            raise ValueError(f"{ck}: the run was trained with policy.{key} {was!r}, the recipe says {now!r}; "
                             f"resume with policy.{key}={was} or start another run directory")
    if saved.train.algorithm != recipe.train.algorithm:
        raise ValueError(f"{ck}: the run was trained with train.algorithm {saved.train.algorithm!r}, the recipe "
                         f"says {recipe.train.algorithm!r}")
    return state


def save_policy(state: dict, out: str | Path) -> Path:
    """Writes a shipped-policy file (at least ``recipe`` and ``policy``) atomically;
    :func:`load_policy` reads it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(state, out)
    return out


def export_policy(checkpoint: str | Path, out: str | Path) -> Path:
    """A small copy of a training checkpoint for shipping: recipe, policy weights and
    history, no optimizer state (it evaluates; it does not resume training)."""
    state = read_file(checkpoint)
    return save_policy({k: state[k] for k in SHIPPED_KEYS if k in state}, out)


def load_policy(checkpoint: str | Path):
    """(policy, recipe) from a run's checkpoint or a shipped policy file."""
    from tamprl.policies.kinds import build_policy

    path = Path(checkpoint)
    state = read_file(path)
    recipe = saved_recipe(state, path)
    policy = build_policy(recipe)
    try:
        policy.load_state_dict(state["policy"])
    except RuntimeError as exc:
        raise DamagedCheckpoint(f"{path}: its weights do not fit its recipe's policy ({str(exc)[:200]})") from None
    policy.eval()
    return policy, recipe
