"""Recipe YAML -> validated dataclasses. Unknown keys, wrong types and bad values get
an error naming the file and the key."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

INPUT_SCALES = ("per-entry", "uniform")  # policy.input_scale
MOTION_INPUTS = ("all", "relative")  # policy.motion_inputs
TASK_INPUTS = ("all", "relative")  # policy.task_inputs


class RecipeError(ValueError):
    pass


@dataclass
class EnvConfig:
    pixels: bool = False  # add an RGB frame of the top camera to every observation (OSMesa offscreen)
    pixel_size: int = 80
    reward: str = "progress"  # or "shaped": the RL baselines' dense reward (see PickPlace2DEnv)
    # Goals that name only this many of the objects, drawn per problem (empty: all).
    # Training on [1, 2, 4] and evaluating on [3] is the paper's held-out-goal test.
    goal_sizes: list[int] = field(default_factory=list)
    targets: str = "row"  # target layout (geometry.TARGET_LAYOUTS); "edges" is the moved-targets test


@dataclass
class CollectConfig:
    episodes_per_round: int = 8  # expert episodes collected before each training round
    action_noise: float = 0.0  # std of the perturbation of executed expert velocities (DART)
    workers: int = 1  # collector processes (TorchRL MultiSyncCollector when > 1), one env + expert each


@dataclass
class TrainConfig:
    algorithm: str = "imitation"  # or "ppo" (the RL baseline, with policy.kind: gaussian)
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
    # Shares of a batch from the base problems, the exploration problems and the negative
    # examples (task feedback; paper appendix B: 48/48/4). A share whose buffer is still
    # empty goes to the others; π_lo's batches use the first two, renormalized.
    mix: list[float] = field(default_factory=lambda: [0.48, 0.48, 0.04])
    # The last this many minutes of time_budget_min train only, on everything collected,
    # with the learning rates decaying linearly to polish_lr_end of their value; the
    # planners and explorers stop. A constant learning rate leaves the last iterate
    # (and its average) noisy: on the sixth 5-object run's buffers, 20,000 decaying
    # steps reached 88.3% on 300 held-out episodes, constant ones 87.0%, none 86.3%
    # (tools/polish_offline.py); in a run, within noise of none (README).
    polish_min: float = 0.0
    polish_lr_end: float = 0.05

    @property
    def collect_min(self) -> float:
        """Minutes of the budget that collect and train (the rest polishes)."""
        return self.time_budget_min - self.polish_min


@dataclass
class EvalConfig:
    episodes: int = 20
    seed: int = 1_000_000  # held-out problem seeds start here; training seeds never reach it
    goal_sizes: list[int] = field(default_factory=list)  # validation goal sizes (empty: env.goal_sizes)


@dataclass
class PolicyConfig:
    kind: str = "hierarchical"  # or "flat"
    task_hidden: list[int] = field(default_factory=lambda: [96, 96])
    motion_hidden: list[int] = field(default_factory=lambda: [64, 64])
    # How observations are normalized: "uniform" (everything x0.1: every shipped
    # checkpoint, and checkpoints saved without this key) or "per-entry" (positions
    # x0.1, flags and one-hots as they are; better offline, not yet better in closed loop).
    input_scale: str = "uniform"
    # π_lo's view of obstacles: the attention adds this many nearest other objects, seen
    # from the grasp point (features.obstacle_features). 0: every checkpoint before it.
    obstacles: int = 0
    # What π_lo reads besides the attention: "all" (observation and LIDAR: every
    # checkpoint before this key) or "relative" (the heading and the gripper flag: no
    # position, so targets moved at test time look like those of training).
    motion_inputs: str = "all"
    # What π_hi reads: "all" (every checkpoint before this key) or "relative" (no
    # position: the robot, objects and targets only relative to one another,
    # features.relative_progress, with the positions' input scales zeroed).
    task_inputs: str = "all"
    # A held object the goal names goes to its goal target: π_hi acts so at any logits
    # (features.held_target_rule) and its logits get a fixed bias there
    # (features.target_prior); false: the target slot is learned alone. The
    # exploration node then all but never samples another target for a held object
    # the goal names (e^-10 at temperature 1): that slot gets no task feedback.
    target_prior: bool = False
    # π_hi also reads the held object's distance to its goal target in units of the
    # transfer postcondition (features.held_proximity). false: every checkpoint before it.
    held_proximity: bool = False
    # π_hi also reads every goal object's distance to its target in those units
    # (features.goal_proximity): which objects are done, at any target layout.
    # false: every checkpoint before it.
    goal_proximity: bool = False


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
class PlannerConfig:
    """Settings of the TAMP solver that teaches (the domain's own options)."""

    # How far beyond touching plans keep the robot and gripper off obstacles (world
    # units; predicates.SAFETY is the default). A policy imitating the plans tracks them
    # less closely than MuJoCo's controller does: a wider margin leaves it room.
    clearance: float = 0.05


@dataclass
class FeedbackConfig:
    motion: bool = False  # warm-start SCO from π_lo rollouts with the deviation cost (paper 3.3)
    motion_after: int = 5  # ... once the training node has published this many weight versions
    task: bool = False  # exploration nodes: execution monitor, negative examples, Q_task requests (appendix A)
    task_after: int = 5  # ... once this many weight versions are published


@dataclass
class ExplorationConfig:
    """The exploration node (paper appendix A, algorithm 3)."""

    nodes: int = 1
    # Alternatives to a rejected action are drawn from softmax(logits / temperature);
    # each rejection multiplies the temperature by eta (the paper's lambda <- eta lambda),
    # so with eta > 1 the search widens as candidates fail.
    temperature: float = 1.0
    eta: float = 1.5
    max_candidates: int = 10  # draws per state before the episode is abandoned
    requests_per_episode: int = 2  # Q_task requests one rollout may make (keeps base problems in the mix)
    max_queue: int = 8  # requests are only pushed while Q_task holds fewer (negatives are always kept)
    stuck_steps: int = 40  # a rollout whose action holds its postcondition this long without a switch ends
    # Monitored rollouts per refined plan, at most (0: no limit): on a small machine the
    # exploration nodes would otherwise take the cores the motion nodes plan on.
    episodes_per_plan: float = 1.0
    # π_lo pushing an object other than its action's own (and the held one) more than
    # this ends the rollout and requests a plan from push_backup steps before the
    # contact (0: not watched, as before this key existed).
    push_tolerance: float = 0.0
    push_backup: int = 5
    # Whether a push ends the rollout. At 5 objects most rollouts brush something, and
    # ending them there leaves the later actions unexplored: false requests the plan
    # and lets the rollout go on, watching for the next push from where things lie.
    push_ends_rollout: bool = True
    # Whether a caught push also requests a plan from the state it was caught in, the
    # robot touching the object: the planner's way out of the contact (SCO forgives
    # what the start already violates) is the supervision for a π_lo that has run
    # into something, which the plan from push_backup steps before does not show.
    push_recovery: bool = False
    # A stall: the robot within stall_distance (centre plus the grasp point's turn) of
    # where it stood stall_steps steps before, its action unfinished. It ends the
    # rollout and requests a plan from the stalled state (0: not watched).
    stall_steps: int = 0
    stall_distance: float = 0.05


@dataclass
class PPOConfig:
    """TorchRL's ClipPPOLoss with GAE (train.algorithm: ppo); stable-baselines-like defaults."""

    frames_per_round: int = 8192  # env steps collected per round (collect.workers envs)
    epochs: int = 10  # passes over each round's frames
    minibatch: int = 256
    lr: float = 3e-4
    gamma: float = 0.99
    lmbda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coeff: float = 1e-3
    max_grad_norm: float = 0.5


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
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    buffers: BufferConfig = field(default_factory=BufferConfig)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def domain_options(self) -> dict:
        """What ``make_solver`` passes to the domain."""
        return {"clearance": self.planner.clearance}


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


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _with_parents(data: dict, path: Path, seen: tuple) -> dict:
    """``extends: other.yaml`` (relative to this file): that recipe, with this one's
    keys merged over it section by section. Variants of an experiment then state only
    what differs (``feedback.task: true``), not a copy of everything."""
    if not isinstance(data, dict) or "extends" not in data:
        return data
    data = dict(data)
    parent = data.pop("extends")
    if not isinstance(parent, str):
        raise RecipeError(f"{path}: extends must be a recipe file name, got {parent!r}")
    ppath = (path.parent / parent).resolve()
    if ppath in seen:
        raise RecipeError(f"{path}: extends {parent!r} makes a cycle")
    if not ppath.exists():
        raise RecipeError(f"{path}: extends {parent!r}: {ppath} not found")
    return _merge(_with_parents(_read_yaml(ppath), ppath, seen + (ppath,)), data)


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise RecipeError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise RecipeError(f"{path}: a recipe must be a mapping of sections, got {type(data).__name__}")
    return data


def load_recipe(path: str | Path, overrides: list[str] = ()) -> Recipe:
    path = Path(path)
    if not path.exists():
        raise RecipeError(f"{path}: recipe not found")
    data = _with_parents(_read_yaml(path), path, seen=(path.resolve(),))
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
    from tamprl.domains.pickplace2d.geometry import MAX_CLEARANCE

    if not 0.0 <= recipe.planner.clearance < MAX_CLEARANCE:
        raise RecipeError(f"{path}: planner.clearance must be in [0, {MAX_CLEARANCE}) (at {MAX_CLEARANCE} a place "
                          f"beside a filled neighbour target no longer refines), got {recipe.planner.clearance}")
    tr = recipe.train
    if not 0.0 <= tr.polish_min < tr.time_budget_min:
        raise RecipeError(f"{path}: train.polish_min must be in [0, train.time_budget_min = {tr.time_budget_min}), "
                          f"got {tr.polish_min}")
    if not 0.0 <= tr.polish_lr_end <= 1.0:
        raise RecipeError(f"{path}: train.polish_lr_end must be in [0, 1] (a fraction of the learning rates), "
                          f"got {tr.polish_lr_end}")
    if tr.polish_min > 0 and recipe.train.algorithm != "imitation":
        raise RecipeError(f"{path}: train.polish_min polishes imitation training, got train.algorithm "
                          f"{recipe.train.algorithm!r}")
    if not 0.0 <= recipe.train.ema_decay < 1.0:
        raise RecipeError(f"{path}: train.ema_decay must be in [0, 1), got {recipe.train.ema_decay}")
    if recipe.collect.workers < 1:
        raise RecipeError(f"{path}: collect.workers must be at least 1, got {recipe.collect.workers}")
    if not 16 <= recipe.env.pixel_size <= 640:
        raise RecipeError(f"{path}: env.pixel_size must be between 16 and 640, got {recipe.env.pixel_size}")
    mix = recipe.train.mix
    if len(mix) != 3 or any(m < 0 for m in mix) or mix[0] <= 0:
        raise RecipeError(f"{path}: train.mix must be three shares [base, exploration, negatives] >= 0 "
                          f"with base > 0, got {mix}")
    if (recipe.feedback.task or recipe.feedback.motion) and recipe.policy.kind != "hierarchical":
        raise RecipeError(f"{path}: feedback.task and feedback.motion need policy.kind 'hierarchical' "
                          f"(π_hi's logits, π_lo's rollouts), got policy.kind {recipe.policy.kind!r}")
    if recipe.feedback.task and recipe.runtime.kind == "rounds":
        raise RecipeError(f"{path}: feedback.task needs the node runtime (runtime.kind: inline or ray), "
                          f"got runtime.kind {recipe.runtime.kind!r}")
    ex = recipe.exploration
    if ex.stall_steps < 0 or ex.stall_distance <= 0:
        raise RecipeError(f"{path}: exploration.stall_steps must be >= 0 and exploration.stall_distance > 0, got "
                          f"{ex.stall_steps} and {ex.stall_distance}")
    if ex.push_tolerance < 0 or ex.push_backup < 0:
        raise RecipeError(f"{path}: exploration.push_tolerance and exploration.push_backup must be >= 0, got "
                          f"{ex.push_tolerance} and {ex.push_backup}")
    if ex.nodes < 1 or ex.temperature <= 0 or ex.eta <= 0 or ex.max_candidates < 1:
        raise RecipeError(f"{path}: exploration: nodes and max_candidates must be >= 1, temperature and eta > 0; "
                          f"got nodes={ex.nodes}, temperature={ex.temperature}, eta={ex.eta}, "
                          f"max_candidates={ex.max_candidates}")
    if recipe.policy.input_scale not in INPUT_SCALES:
        raise RecipeError(f"{path}: policy.input_scale must be one of {', '.join(INPUT_SCALES)}, "
                          f"got {recipe.policy.input_scale!r}")
    if recipe.policy.motion_inputs not in MOTION_INPUTS:
        raise RecipeError(f"{path}: policy.motion_inputs must be one of {', '.join(MOTION_INPUTS)}, "
                          f"got {recipe.policy.motion_inputs!r}")
    if recipe.policy.task_inputs not in TASK_INPUTS:
        raise RecipeError(f"{path}: policy.task_inputs must be one of {', '.join(TASK_INPUTS)}, "
                          f"got {recipe.policy.task_inputs!r}")
    if recipe.policy.kind != "hierarchical" and (recipe.policy.motion_inputs != "all" or recipe.policy.target_prior
                                                 or recipe.policy.task_inputs != "all"
                                                 or recipe.policy.held_proximity or recipe.policy.goal_proximity):
        raise RecipeError(f"{path}: policy.motion_inputs, policy.task_inputs, policy.target_prior, "
                          f"policy.held_proximity and policy.goal_proximity shape π_lo "
                          f"and π_hi, which only policy.kind 'hierarchical' has (got {recipe.policy.kind!r})")
    if not isinstance(recipe.policy.obstacles, int) or not 0 <= recipe.policy.obstacles <= 4:
        raise RecipeError(f"{path}: policy.obstacles must be an integer from 0 to 4 (nearest other objects "
                          f"π_lo sees), got {recipe.policy.obstacles!r}")
    if recipe.policy.obstacles and recipe.policy.kind != "hierarchical":
        raise RecipeError(f"{path}: policy.obstacles {recipe.policy.obstacles}: obstacle features feed π_lo's "
                          f"attention, which only policy.kind 'hierarchical' has (got {recipe.policy.kind!r})")
    if recipe.policy.kind == "gaussian" and recipe.policy.input_scale != "uniform":
        raise RecipeError(f"{path}: policy.input_scale {recipe.policy.input_scale!r}: the gaussian (PPO) policy "
                          "scales its inputs uniformly; leave policy.input_scale at 'uniform'")
    if recipe.policy.kind not in ("hierarchical", "flat", "gaussian"):
        raise RecipeError(f"{path}: policy.kind must be 'hierarchical', 'flat' or 'gaussian', got {recipe.policy.kind!r}")
    if recipe.train.algorithm not in ("imitation", "ppo"):
        raise RecipeError(f"{path}: train.algorithm must be 'imitation' or 'ppo', got {recipe.train.algorithm!r}")
    if (recipe.train.algorithm == "ppo") != (recipe.policy.kind == "gaussian"):
        raise RecipeError(f"{path}: train.algorithm 'ppo' goes with policy.kind 'gaussian' (and only it); "
                          f"got {recipe.train.algorithm!r} with {recipe.policy.kind!r}")
    for key, sizes in (("env.goal_sizes", recipe.env.goal_sizes), ("eval.goal_sizes", recipe.eval.goal_sizes)):
        if any(not 1 <= k <= recipe.objects for k in sizes):
            raise RecipeError(f"{path}: {key} must lie in 1..objects ({recipe.objects}), got {sizes}")
    from tamprl.domains.pickplace2d.geometry import TARGET_LAYOUTS

    if recipe.env.targets not in TARGET_LAYOUTS:
        raise RecipeError(f"{path}: env.targets must be one of {', '.join(TARGET_LAYOUTS)}, got {recipe.env.targets!r}")
    if recipe.env.reward not in ("progress", "shaped"):
        raise RecipeError(f"{path}: env.reward must be 'progress' or 'shaped', got {recipe.env.reward!r}")
    return recipe
