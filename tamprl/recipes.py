"""Recipe YAML -> validated dataclasses. Unknown keys, wrong types and bad values get
an error naming the file and the key."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml


class RecipeError(ValueError):
    pass


@dataclass
class EnvConfig:
    pixels: bool = False  # add an RGB frame of the top camera to every observation (OSMesa offscreen)
    pixel_size: int = 80


@dataclass
class CollectConfig:
    episodes_per_round: int = 8  # expert episodes collected before each training round
    action_noise: float = 0.0  # std of the perturbation of executed expert velocities (DART)
    workers: int = 1  # collector processes (TorchRL MultiSyncCollector when > 1), one env + expert each


@dataclass
class TrainConfig:
    rounds: int = 10
    steps_per_round: int = 200
    batch_size: int = 256
    task_lr: float = 1e-3  # paper, appendix B (2D)
    task_l2: float = 4e-4
    motion_lr: float = 2e-4
    motion_l2: float = 1e-4
    time_budget_min: float = 60.0
    # Evaluate and ship an exponential moving average of the weights (0 disables): the
    # last iterate of imitation training swings from round to round, the average less.
    ema_decay: float = 0.999


@dataclass
class EvalConfig:
    episodes: int = 20
    seed: int = 1_000_000  # held-out problem seeds start here; training seeds never reach it


@dataclass
class PolicyConfig:
    kind: str = "hierarchical"  # or "flat"
    task_hidden: list[int] = field(default_factory=lambda: [96, 96])
    motion_hidden: list[int] = field(default_factory=lambda: [64, 64])


@dataclass
class RuntimeConfig:
    # rounds: collect, then train, in turn (the Collector pipeline); inline: task, motion
    # and training nodes round-robin in one process; ray: each node a Ray actor
    kind: str = "rounds"
    task_nodes: int = 1
    motion_nodes: int = 1
    sample_prob: float = 0.1  # a task node samples a fresh problem this often even when Q_task has work
    train_steps_per_call: int = 50  # gradient steps per training-node step
    publish_every: int = 200  # gradient steps between weight versions
    train_steps_per_plan: float = 0.0  # cap on gradient steps per delivered plan (0: no cap)
    round_min: float = 1.0  # node runtimes: evaluate, checkpoint and log every this many minutes
    ray_address: str = ""  # join this Ray cluster; empty starts a local Ray instance


@dataclass
class FeedbackConfig:
    motion: bool = False  # warm-start SCO from π_lo rollouts with the deviation cost (paper 3.3)
    motion_after: int = 5  # ... once the training node has published this many weight versions


@dataclass
class BufferConfig:
    capacity: int = 500_000


@dataclass
class Recipe:
    domain: str = "pickplace2d"
    objects: int = 1
    seed: int = 0
    env: EnvConfig = field(default_factory=EnvConfig)
    collect: CollectConfig = field(default_factory=CollectConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    buffers: BufferConfig = field(default_factory=BufferConfig)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _build(cls, data: dict, where: str, path: str):
    if not isinstance(data, dict):
        raise RecipeError(f"{path}: {where or 'the recipe'} must be a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise RecipeError(f"{path}: unknown key {where + '.' if where else ''}{unknown[0]}; known: {', '.join(sorted(names))}")
    kwargs = {}
    for name, value in data.items():
        key = f"{where}.{name}" if where else name
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = _build(hint, value, key, path)
            continue
        kwargs[name] = _check(value, hint, key, path)
    return cls(**kwargs)


def _check(value, hint, key: str, path: str):
    origin = typing.get_origin(hint)
    if origin in (list,):
        (inner,) = typing.get_args(hint)
        if not isinstance(value, list):
            raise RecipeError(f"{path}: {key} must be a list, got {value!r}")
        return [_check(v, inner, f"{key}[{i}]", path) for i, v in enumerate(value)]
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint is float and isinstance(value, str):
        try:
            return float(value)  # YAML reads 1e-3 as a string
        except ValueError:
            pass
    if not isinstance(value, hint) or (hint is int and isinstance(value, bool)):
        raise RecipeError(f"{path}: {key} must be {hint.__name__}, got {value!r}")
    return value


def _override(data: dict, dotted: str, path: str) -> None:
    if "=" not in dotted:
        raise RecipeError(f"override {dotted!r} must look like key=value (e.g. train.rounds=5)")
    key, _, val = dotted.partition("=")
    node = data
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise RecipeError(f"{path}: override {key}: {p} is not a section")
    node[parts[-1]] = yaml.safe_load(val)


def load_recipe(path: str | Path, overrides: list[str] = ()) -> Recipe:
    path = Path(path)
    if not path.exists():
        raise RecipeError(f"{path}: recipe not found")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise RecipeError(f"{path}: not valid YAML: {exc}") from None
    for o in overrides:
        _override(data, o, str(path))
    recipe = _build(Recipe, data, "", str(path))
    from tamprl.domains import KNOWN_DOMAINS

    if recipe.domain not in KNOWN_DOMAINS:
        raise RecipeError(f"{path}: domain: unknown domain {recipe.domain!r}; known: {', '.join(KNOWN_DOMAINS)}")
    if not 1 <= recipe.objects <= 5:
        raise RecipeError(f"{path}: objects: pickplace2d supports 1 to 5 objects, got {recipe.objects}")
    if recipe.runtime.kind not in ("rounds", "inline", "ray"):
        raise RecipeError(f"{path}: runtime.kind must be 'rounds', 'inline' or 'ray', got {recipe.runtime.kind!r}")
    if recipe.runtime.task_nodes < 1 or recipe.runtime.motion_nodes < 1:
        raise RecipeError(f"{path}: runtime.task_nodes and runtime.motion_nodes must be at least 1")
    if recipe.runtime.kind != "rounds" and recipe.policy.kind != "hierarchical":
        raise RecipeError(f"{path}: runtime.kind {recipe.runtime.kind!r} trains the hierarchical policy only")
    if not 0.0 <= recipe.train.ema_decay < 1.0:
        raise RecipeError(f"{path}: train.ema_decay must be in [0, 1), got {recipe.train.ema_decay}")
    if recipe.collect.workers < 1:
        raise RecipeError(f"{path}: collect.workers must be at least 1, got {recipe.collect.workers}")
    if not 16 <= recipe.env.pixel_size <= 640:
        raise RecipeError(f"{path}: env.pixel_size must be between 16 and 640, got {recipe.env.pixel_size}")
    if recipe.policy.kind not in ("hierarchical", "flat"):
        raise RecipeError(f"{path}: policy.kind must be 'hierarchical' or 'flat', got {recipe.policy.kind!r}")
    return recipe
