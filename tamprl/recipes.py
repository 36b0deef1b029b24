"""Recipe YAML -> validated dataclasses. Unknown keys, wrong types and bad values get
an error naming the file (or the command-line override) and the key.

The ``domain:`` section is the domain's own dataclass (``name:`` picks it from the
registry, the other keys are its settings); every other section is generic."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from tamprl.domains import DomainConfig, DomainConfigError

from tamprl.seeds import EVAL_SEED_START

POLICY_KINDS = ("hierarchical", "flat", "gaussian")
TASK_NETS = ("mlp", "objects")  # policy.task_net: π_hi's flat trunk, or one shared by the objects
ALGORITHMS = ("imitation", "ppo")
RUNTIMES = ("rounds", "inline", "ray")


class RecipeError(ValueError):
    pass


@dataclass
class EnvConfig:
    pixels: bool = False  # add an RGB frame of the domain's camera to every observation (OSMesa offscreen)
    pixel_size: int = 80


@dataclass
class CollectConfig:
    episodes_per_round: int = 8  # expert episodes collected before each training round
    action_noise: float = 0.0  # std of the perturbation of executed expert velocities (DART)
    # the noise's correlation time in control steps (an AR(1) process; 1: independent
    # each step). A tracked arm cancels independent noise within steps; drifts of
    # several steps leave it off its path, and the rows show the way back.
    action_noise_steps: float = 1.0
    # the schemas during which the noise applies (empty: all); e.g. [moveto]: drift on the
    # approach ends it off the grasp pose, and the grasp rows show the way back
    action_noise_schemas: list[str] = field(default_factory=list)
    workers: int = 1  # collector processes (TorchRL MultiSyncCollector when > 1), one env + expert each
    # Expert labels on the learner's own states (DAgger with a takeover, tamp/handoff.py):
    # in this share of the episodes, once a round's policy exists, the learner drives a
    # uniform 1..policy_lead_steps steps, then the expert plans from there and finishes;
    # only the expert's rows are kept. 0: every episode is the expert's from the start.
    policy_lead: float = 0.0
    policy_lead_steps: int = 200
    # the first round whose episodes the learner may start: a learner that places nothing
    # yet only leads the expert into states worth no label (knocked-over objects)
    policy_lead_from: int = 2
    # Arrival rows (data/arrival.py): this many motion rows per arrival of the domain's
    # arrival_schemas, at the next action's first state, labelled with the arrived action
    # and a control that holds still. 0: none. π_hi never sees them.
    arrival_rows: int = 0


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
    seed: int = EVAL_SEED_START  # held-out problem seeds start here; training seeds never reach it
    # processes that share a round's evaluation (tamprl/eval_pool.py); 1: the training
    # process alone. Pays where an episode is slow (robosuite), not in 2D.
    workers: int = 1
    # validate every this many rounds (rounds 1, 1 + k, ... and the last); the rounds between carry
    # the last figures, with ``eval_round`` saying whose they are. A robosuite validation
    # of a failing policy costs as much as the round's expert episodes.
    every: int = 1


@dataclass
class PolicyConfig:
    kind: str = "hierarchical"  # or "flat" (imitation baseline) or "gaussian" (PPO's actor)
    task_hidden: list[int] = field(default_factory=lambda: [96, 96])
    motion_hidden: list[int] = field(default_factory=lambda: [64, 64])
    # π_hi's trunk: "mlp" over the whole observation (the paper's), or "objects", one
    # network shared by the objects (policies/object_trunk.py; the domain says where
    # each object's entries lie)
    task_net: str = "mlp"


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
    # A switch counts as delayed (a negative and a request) only once the running action's
    # postconditions have held for more than this many steps. 0: from the first step (2D,
    # where a grasp closes at once); robosuite's postconditions hold for a few steps while
    # the fingers close and the arm settles, which its expert spends in the same action.
    delay_steps: int = 0
    # Per-schema exceptions to delay_steps, by schema name ({} : delay_steps for all). A
    # robosuite moveto drifts off within 2 steps of arrival while its grasp keeps its
    # postcondition for up to 7 steps of closing fingers.
    delay_steps_by_schema: dict[str, int] = field(default_factory=dict)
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
    domain: DomainConfig = None  # the domain's own section (see tamprl.domains); set by load_recipe
    seed: int = 0
    env: EnvConfig = field(default_factory=EnvConfig)
    collect: CollectConfig = field(default_factory=CollectConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    buffers: BufferConfig = field(default_factory=BufferConfig)
    domain_name: str = ""  # the registry name of ``domain`` (its ``name:`` key)

    def to_dict(self) -> dict:
        out = {f.name: dataclasses.asdict(getattr(self, f.name)) if dataclasses.is_dataclass(getattr(self, f.name))
               else getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("domain", "domain_name")}
        return {"domain": {"name": self.domain_name, **dataclasses.asdict(self.domain)}, **out}

    def make_domain(self):
        """The recipe's domain, built from its section."""
        from tamprl.domains import make_domain

        return make_domain(self.domain_name, self.domain)


class _Where:
    """Who to blame for a key: the recipe file, or the command-line override that set it."""

    def __init__(self, path: str, overrides: dict[str, str] | None = None):
        self.path, self.overrides = path, overrides or {}

    def __call__(self, key: str) -> str:
        for dotted, text in self.overrides.items():
            if key == dotted or key.startswith(dotted + ".") or dotted.startswith(key + "."):
                return f"command-line override {text!r}"
        return self.path


def _build(cls, data: dict, where: str, blame: _Where):
    if not isinstance(data, dict):
        raise RecipeError(f"{blame(where)}: {where or 'the recipe'} must be a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        key = f"{where + '.' if where else ''}{unknown[0]}"
        raise RecipeError(f"{blame(key)}: unknown key {key}; known: {', '.join(sorted(names))}")
    kwargs = {}
    for name, value in data.items():
        key = f"{where}.{name}" if where else name
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = _build(hint, value, key, blame)
            continue
        kwargs[name] = _check(value, hint, key, blame)
    return cls(**kwargs)


def _check(value, hint, key: str, blame: _Where):
    origin = typing.get_origin(hint)
    if origin is dict:
        k_hint, v_hint = typing.get_args(hint)
        if not isinstance(value, dict):
            raise RecipeError(f"{blame(key)}: {key} must be a mapping, got {value!r}")
        return {_check(k, k_hint, f"{key} key", blame): _check(v, v_hint, f"{key}.{k}", blame) for k, v in value.items()}
    if origin in (list,):
        (inner,) = typing.get_args(hint)
        if not isinstance(value, list):
            raise RecipeError(f"{blame(key)}: {key} must be a list, got {value!r}")
        return [_check(v, inner, f"{key}[{i}]", blame) for i, v in enumerate(value)]
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint is float and isinstance(value, str):
        try:
            return float(value)  # YAML reads 1e-3 as a string
        except ValueError:
            pass
    if not isinstance(value, hint) or (hint is int and isinstance(value, bool)):
        what = getattr(hint, "__name__", None) or str(hint).replace("NoneType", "null")  # bool | None: "bool | null"
        raise RecipeError(f"{blame(key)}: {key} must be {what}, got {value!r}")
    return value


def _override(data: dict, dotted: str) -> str:
    """Applies ``key=value``; returns the key."""
    if "=" not in dotted:
        raise RecipeError(f"command-line override {dotted!r} must look like key=value (e.g. train.rounds=5)")
    key, _, val = dotted.partition("=")
    node = data
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise RecipeError(f"command-line override {dotted!r}: {p} is not a section")
    try:
        node[parts[-1]] = yaml.safe_load(val)
    except yaml.YAMLError as exc:
        raise RecipeError(f"command-line override {dotted!r}: the value is not valid YAML ({exc})") from None
    return key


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
    return _merge(_with_parents(_read_yaml(ppath), ppath, seen + (ppath,)), _upgrade(data, str(path)))


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise RecipeError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise RecipeError(f"{path}: a recipe must be a mapping of sections, got {type(data).__name__}")
    return _upgrade(data, str(path))


def _upgrade(data: dict, path: str = "") -> dict:
    """A recipe in the layout from before the ``domain:`` section (its name a string,
    the domain's keys spread over ``objects``, ``env``, ``eval``, ``planner`` and
    ``policy``): the domain's config class moves them (shipped checkpoints carry it)."""
    name = data.get("domain")
    if isinstance(name, dict):
        return data
    from tamprl.domains import UnknownDomain, domain_class

    if name is None:
        return data
    try:
        cls = domain_class(name).config_class
    except UnknownDomain as exc:
        raise RecipeError(f"{path + ': ' if path else ''}domain: {exc}") from None
    upgrade = getattr(cls, "from_legacy_recipe", None)
    data = upgrade(data) if upgrade is not None else data
    if not isinstance(data.get("domain"), dict):
        data = {**data, "domain": {"name": name}}
    return data


def recipe_from_dict(data: dict, path: str, overrides: dict[str, str] | None = None) -> Recipe:
    """A validated :class:`Recipe` from its mapping (a YAML file's, or a checkpoint's
    ``recipe``); errors name ``path``, or the command-line override that set the key."""
    from tamprl.domains import UnknownDomain, domain_class

    blame = _Where(path, overrides)
    data = _upgrade(dict(data), path)
    from tamprl.domains import DEFAULT_DOMAIN

    section = dict(data.get("domain") or {"name": DEFAULT_DOMAIN})
    name = section.pop("name", None)
    if not isinstance(name, str):
        raise RecipeError(f"{blame('domain.name')}: domain.name must name a domain, got {name!r}")
    try:
        cls = domain_class(name)
    except UnknownDomain as exc:
        raise RecipeError(f"{blame('domain.name')}: domain: {exc}") from None
    config = _domain_config(cls, section, blame)
    recipe = _build(Recipe, {k: v for k, v in data.items() if k != "domain"}, "", blame)
    recipe.domain, recipe.domain_name = config, name
    _validate(recipe, blame)
    return recipe


def _domain_config(cls, data: dict, blame: _Where):
    config = _build(cls.config_class, data, "domain", blame)
    try:
        config.validate()
    except DomainConfigError as exc:
        raise RecipeError(f"{blame(str(exc).split()[0])}: {exc}") from None
    return config


def domain_from_settings(name: str, values: dict, plan: bool = False):
    """A domain from command-line settings (``tamprl plan``): its defaults, the
    domain's ``plan_defaults`` with ``plan``, then ``values``."""
    from tamprl.domains import UnknownDomain, domain_class

    try:
        cls = domain_class(name)
    except UnknownDomain as exc:
        raise RecipeError(f"--domain: {exc}") from None
    return cls(_domain_config(cls, {**(cls.plan_defaults if plan else {}), **values}, _Where("command line")))


def domain_for_test(recipe: Recipe, values: dict):
    """The domain ``tamprl eval`` tests a policy on: its recipe's section under the
    domain's standard test (:meth:`DomainConfig.standard_test`), then ``values``."""
    from tamprl.domains import domain_class

    cls = domain_class(recipe.domain_name)
    base = dataclasses.asdict(recipe.domain.standard_test())
    return cls(_domain_config(cls, {**base, **values}, _Where("command line")))


def load_recipe(path: str | Path, overrides: list[str] = ()) -> Recipe:
    path = Path(path)
    if not path.exists():
        raise RecipeError(f"{path}: recipe not found")
    data = _with_parents(_read_yaml(path), path, seen=(path.resolve(),))
    keys_ = {_override(data, o): o for o in overrides}
    return recipe_from_dict(data, str(path), keys_)


def _ignored_by_runtime(recipe: Recipe) -> list[str]:
    """Keys set away from their defaults that the chosen runtime never reads."""
    base = Recipe()
    kind, algo = recipe.runtime.kind, recipe.train.algorithm
    unread = []
    if algo == "ppo":
        unread += ["collect.episodes_per_round", "collect.action_noise", "collect.action_noise_steps",
                   "collect.action_noise_schemas", "collect.policy_lead", "collect.arrival_rows",
                   "collect.policy_lead_from",
                   "train.steps_per_round", "train.mix",
                   "train.polish_min", "train.ema_decay"]
    elif kind != "rounds":
        unread += ["collect.workers", "collect.episodes_per_round", "collect.policy_lead", "collect.policy_lead_from",
                   "train.steps_per_round"]
    else:
        unread += ["runtime.task_nodes", "runtime.motion_nodes", "runtime.sample_prob", "runtime.train_steps_per_call",
                   "runtime.publish_every", "runtime.train_steps_per_plan", "runtime.round_min"]
    if kind != "ray":
        unread.append("runtime.ray_address")
    out = []
    for key in unread:
        section, name = key.split(".")
        if getattr(getattr(recipe, section), name) != getattr(getattr(base, section), name):
            out.append(key)
    return out


def _validate(recipe: Recipe, blame: _Where) -> None:
    def bad(key: str, message: str):
        raise RecipeError(f"{blame(key)}: {message}")

    rt, tr = recipe.runtime, recipe.train
    if recipe.seed < 0:
        bad("seed", f"seed must be >= 0, got {recipe.seed}")
    if rt.kind not in RUNTIMES:
        bad("runtime.kind", f"runtime.kind must be 'rounds', 'inline' or 'ray', got {rt.kind!r}")
    if rt.task_nodes < 1 or rt.motion_nodes < 1:
        bad("runtime.task_nodes", "runtime.task_nodes and runtime.motion_nodes must be at least 1")
    if rt.kind != "rounds" and recipe.policy.kind != "hierarchical":
        bad("runtime.kind", f"runtime.kind {rt.kind!r} trains the hierarchical policy only")
    if tr.rounds < 1:
        bad("train.rounds", f"train.rounds must be at least 1, got {tr.rounds}")
    if tr.time_budget_min <= 0:
        bad("train.time_budget_min", f"train.time_budget_min must be > 0, got {tr.time_budget_min}")
    if tr.batch_size < 1 or tr.steps_per_round < 0:
        bad("train.batch_size", f"train.batch_size must be >= 1 and train.steps_per_round >= 0, got "
                                f"{tr.batch_size} and {tr.steps_per_round}")
    if recipe.eval.episodes < 1:
        bad("eval.episodes", f"eval.episodes must be at least 1, got {recipe.eval.episodes}")
    if recipe.eval.every < 1:
        bad("eval.every", f"eval.every must be at least 1 (rounds between validations), got {recipe.eval.every}")
    if not 1 <= recipe.eval.workers <= 64:
        bad("eval.workers", f"eval.workers must be in 1..64 (evaluation processes), got {recipe.eval.workers}")
    if recipe.eval.seed < EVAL_SEED_START:
        bad("eval.seed", f"eval.seed must be >= {EVAL_SEED_START} (training problems use the seeds below it), "
                         f"got {recipe.eval.seed}")
    if recipe.buffers.capacity < tr.batch_size:
        bad("buffers.capacity", f"buffers.capacity must hold at least one batch (train.batch_size "
                                f"{tr.batch_size}), got {recipe.buffers.capacity}")
    if not 0.0 <= tr.polish_min < tr.time_budget_min:
        bad("train.polish_min", f"train.polish_min must be in [0, train.time_budget_min = {tr.time_budget_min}), "
                                f"got {tr.polish_min}")
    if not 0.0 <= tr.polish_lr_end <= 1.0:
        bad("train.polish_lr_end", f"train.polish_lr_end must be in [0, 1] (a fraction of the learning rates), "
                                   f"got {tr.polish_lr_end}")
    if tr.polish_min > 0 and tr.algorithm != "imitation":
        bad("train.polish_min", f"train.polish_min polishes imitation training, got train.algorithm {tr.algorithm!r}")
    if not 0.0 <= tr.ema_decay < 1.0:
        bad("train.ema_decay", f"train.ema_decay must be in [0, 1), got {tr.ema_decay}")
    if recipe.collect.workers < 1:
        bad("collect.workers", f"collect.workers must be at least 1, got {recipe.collect.workers}")
    if recipe.collect.episodes_per_round < 1:
        bad("collect.episodes_per_round", f"collect.episodes_per_round must be at least 1, got "
                                          f"{recipe.collect.episodes_per_round}")
    if not 0.0 <= recipe.collect.policy_lead <= 1.0:
        bad("collect.policy_lead", f"collect.policy_lead must be in [0, 1] (a share of the episodes), got "
                                   f"{recipe.collect.policy_lead}")
    if not recipe.collect.action_noise_steps >= 1:
        bad("collect.action_noise_steps", f"collect.action_noise_steps must be at least 1 (control steps), got "
                                          f"{recipe.collect.action_noise_steps}")
    if recipe.collect.action_noise_schemas:  # names the domain's schemas: build it only then
        names = recipe.make_domain().vocabulary.schemas
        unknown = [n for n in recipe.collect.action_noise_schemas if n not in names]
        if unknown:
            bad("collect.action_noise_schemas", f"collect.action_noise_schemas: unknown schema {unknown[0]!r}; "
                                                f"{recipe.domain_name}'s schemas are {list(names)}")
    if not 0 <= recipe.collect.arrival_rows <= 20:
        bad("collect.arrival_rows", f"collect.arrival_rows must be between 0 and 20 (rows per arrival), got "
                                    f"{recipe.collect.arrival_rows}")
    if recipe.collect.arrival_rows and not recipe.make_domain().arrival_schemas:
        bad("collect.arrival_rows", f"collect.arrival_rows: {recipe.domain_name} names no arrival_schemas (schemas "
                                    f"whose path ends at rest where the next action starts); leave it 0")
    if recipe.collect.policy_lead_from < 2:
        bad("collect.policy_lead_from", f"collect.policy_lead_from must be at least 2 (round 1 has no learner yet), got "
                                        f"{recipe.collect.policy_lead_from}")
    if recipe.collect.policy_lead_steps < 1:
        bad("collect.policy_lead_steps", f"collect.policy_lead_steps must be at least 1, got "
                                         f"{recipe.collect.policy_lead_steps}")
    if not 16 <= recipe.env.pixel_size <= 640:
        bad("env.pixel_size", f"env.pixel_size must be between 16 and 640, got {recipe.env.pixel_size}")
    mix = tr.mix
    if len(mix) != 3 or any(m < 0 for m in mix) or mix[0] <= 0:
        bad("train.mix", f"train.mix must be three shares [base, exploration, negatives] >= 0 with base > 0, got {mix}")
    if (recipe.feedback.task or recipe.feedback.motion) and recipe.policy.kind != "hierarchical":
        bad("feedback", f"feedback.task and feedback.motion need policy.kind 'hierarchical' (π_hi's logits, "
                        f"π_lo's rollouts), got policy.kind {recipe.policy.kind!r}")
    if recipe.feedback.task and rt.kind == "rounds":
        bad("feedback.task", f"feedback.task needs the node runtime (runtime.kind: inline or ray), "
                             f"got runtime.kind {rt.kind!r}")
    ex = recipe.exploration
    if ex.stall_steps < 0 or ex.stall_distance <= 0:
        bad("exploration.stall_steps", f"exploration.stall_steps must be >= 0 and exploration.stall_distance > 0, "
                                       f"got {ex.stall_steps} and {ex.stall_distance}")
    if ex.delay_steps < 0:
        bad("exploration.delay_steps", f"exploration.delay_steps must be >= 0, got {ex.delay_steps}")
    for schema, steps in ex.delay_steps_by_schema.items():
        if steps < 0:
            bad("exploration.delay_steps_by_schema", f"exploration.delay_steps_by_schema.{schema} must be >= 0, got {steps}")
    if ex.push_tolerance < 0 or ex.push_backup < 0:
        bad("exploration.push_tolerance", f"exploration.push_tolerance and exploration.push_backup must be >= 0, got "
                                          f"{ex.push_tolerance} and {ex.push_backup}")
    if ex.nodes < 1 or ex.temperature <= 0 or ex.eta <= 0 or ex.max_candidates < 1:
        bad("exploration", f"exploration: nodes and max_candidates must be >= 1, temperature and eta > 0; "
                           f"got nodes={ex.nodes}, temperature={ex.temperature}, eta={ex.eta}, "
                           f"max_candidates={ex.max_candidates}")
    if recipe.policy.task_net not in TASK_NETS:
        bad("policy.task_net", f"policy.task_net must be 'mlp' or 'objects', got {recipe.policy.task_net!r}")
    if recipe.policy.kind not in POLICY_KINDS:
        bad("policy.kind", f"policy.kind must be 'hierarchical', 'flat' or 'gaussian', got {recipe.policy.kind!r}")
    if tr.algorithm not in ALGORITHMS:
        bad("train.algorithm", f"train.algorithm must be 'imitation' or 'ppo', got {tr.algorithm!r}")
    if (tr.algorithm == "ppo") != (recipe.policy.kind == "gaussian"):
        bad("train.algorithm", f"train.algorithm 'ppo' goes with policy.kind 'gaussian' (and only it); "
                               f"got {tr.algorithm!r} with {recipe.policy.kind!r}")
    try:
        recipe.domain.check_policy_kind(recipe.policy.kind)
    except DomainConfigError as exc:
        bad(str(exc).split()[0], str(exc))
    ignored = _ignored_by_runtime(recipe)
    if ignored:
        where = f"train.algorithm {tr.algorithm!r}" if tr.algorithm == "ppo" else f"runtime.kind {rt.kind!r}"
        bad(ignored[0], f"{', '.join(ignored)}: not read under {where}; remove "
                        f"{'it' if len(ignored) == 1 else 'them'} (or choose the runtime that reads "
                        f"{'it' if len(ignored) == 1 else 'them'})")
