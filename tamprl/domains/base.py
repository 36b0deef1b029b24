"""What a domain provides: the one interface between a simulator plus symbolic
vocabulary (``tamprl/domains/<name>/``) and the generic layers (tamp, nodes, data,
policies, training, runtime, cli), which talk to nothing else.

A domain is built from its recipe section (a :class:`DomainConfig` dataclass it owns)
by :func:`tamprl.domains.make_domain`. Its *world* is the planning state (any object
with ``copy()``); its *problem* has ``world``, ``goal``, ``seed`` and ``goal_facts()``.

Generic code never reads an observation vector by index: it asks the domain. The
exploration node's push and stall watches read a world's ``obj_pos`` (n, d), ``held``
(an index or None) and ``robot`` (the configuration :meth:`Domain.travel` measures).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np
import torch


class DomainConfigError(ValueError):
    """A recipe's domain section is wrong: the message names the key and the value
    (the recipe loader prefixes the file)."""


@dataclass
class DomainConfig:
    """A domain's recipe section. Subclasses add their keys (with defaults); the recipe
    loader checks types against the annotations and then calls :meth:`validate`."""

    # keys that change what a policy's weights mean: a run resumed with another value is refused
    weight_keys: ClassVar[tuple[str, ...]] = ()

    def validate(self) -> None:
        """Raise :class:`DomainConfigError` naming ``key`` and value for a bad setting."""

    def for_evaluation(self) -> "DomainConfig":
        """The settings held-out evaluation runs under (e.g. other goal sizes)."""
        return self

    def standard_test(self) -> "DomainConfig":
        """The settings ``tamprl eval`` tests under unless told otherwise (the domain's
        standard held-out test, whatever the training distribution was)."""
        return self

    def check_policy_kind(self, kind: str) -> None:
        """Raise :class:`DomainConfigError` when a setting does not apply to the recipe's
        ``policy.kind`` (e.g. a π_lo input for a flat policy)."""


@dataclass(frozen=True)
class ActionVocabulary:
    """The abstract actions π_hi chooses among: schema names (index = the ``task``
    label) and parameter slots (``task_params``: one index per slot, -1 where the
    schema does not use it)."""

    schemas: tuple[str, ...]
    slots: tuple[str, ...]
    slot_sizes: tuple[int, ...]
    slot_used: torch.Tensor  # (n_schemas, n_slots) bool
    label: Callable[[str], tuple[int, list[int]]]  # "(transfer can1 targ3)" -> (1, [1, 3])
    name: Callable[[int, Any], str]  # the inverse of label
    # which parameter slot names the object an action moves (the execution monitor's push watch)
    object_slot: int = 0

    IGNORE: ClassVar[int] = -1


@dataclass
class PolicyInputs:
    """What the policies read, by TensorDict key (their sizes come from the env's
    specs), and the domain's own features and scales around the generic networks."""

    task_keys: tuple[str, ...]  # π_hi's inputs
    motion_keys: tuple[str, ...]  # π_lo's inputs besides the attention (empty with ``motion_entries``)
    flat_keys: tuple[str, ...]  # the flat and gaussian baselines' inputs
    attention: Callable[..., torch.Tensor]  # (observation, task, task_params, goal) -> attention
    attention_dim: int
    task_features: Callable[..., torch.Tensor] | None = None  # (observation, goal) -> extra π_hi inputs
    task_features_dim: int = 0
    task_scales: list | None = None  # per-entry input scales, one per task key (None: uniform)
    motion_scales: list | None = None
    flat_scales: list | None = None
    logit_prior: Callable | None = None  # (observation, goal) -> bias on π_hi's logits
    slot_rule: Callable | None = None  # (observation, goal, task, params) -> params
    motion_entries: tuple[int, ...] | None = None  # π_lo reads only these observation entries
    motion_entry_scales: torch.Tensor | None = None  # and scales them so (None: unscaled)
    # the datasets' attention labels (``Domain.expert_attention``) are not the policy's
    # attention: π_lo's loss recomputes it from the rows
    recompute_attention: bool = False
    # π_lo's control networks: one per schema and per object the action names (the
    # vocabulary's ``object_slot``), where one network per schema serves objects whose
    # motions differ (robosuite's milk and cereal grasps: height, yaw, closure)
    motion_per_object: bool = False
    # where π_hi's scaled inputs hold the robot, each object's block and its goal flag
    # (an ``ObjectLayout``), for ``policy.task_net: objects``; None: the domain has none
    task_objects: object = None


class Domain(ABC):
    """A TAMP domain and its simulator. Subclasses set ``name`` and ``config_class``
    and implement the abstract methods; the others have generic defaults."""

    name: ClassVar[str]
    config_class: ClassVar[type[DomainConfig]]
    # options of the task planners for this domain, by planner name (e.g. FF's tie-break)
    planner_options: ClassVar[dict] = {}
    # ``tamprl plan``'s defaults where they differ from a recipe's
    plan_defaults: ClassVar[dict] = {}
    # the env entries the supervision datasets keep beside the labels (what any policy reads)
    observation_keys: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: DomainConfig | None = None):
        self.config = config if config is not None else self.config_class()

    def with_config(self, **changes) -> "Domain":
        """The same domain with some settings changed (``tamprl eval``'s overrides)."""
        return type(self)(dataclasses.replace(self.config, **changes))

    # -- planning side: what the plan-refine-expand loop asks --
    @abstractmethod
    def initial_world(self, problem):
        """The world a problem starts from (a copy the planner may change)."""

    @abstractmethod
    def ground_task(self, world, extra: frozenset[str], goal: tuple[str, ...]):
        """The grounded task-planning problem (:class:`tamprl.task.grounded.GroundTask`)
        of reaching ``goal`` from ``world`` plus the expansion fluents ``extra``."""

    @abstractmethod
    def task_pddl(self, world, extra: frozenset[str], goal: tuple[str, ...]) -> tuple[str, str]:
        """The same task as (domain, problem) PDDL text, for planners that read files."""

    @abstractmethod
    def motion_problem(self, world, action: str, rng: np.random.Generator | None = None, attempt: int = 0):
        """The SCO problem (:class:`tamprl.motion.sco.TrajectoryProblem`) refining
        ``action`` from ``world``; attempt > 0 randomizes the initialization. Its
        ``smooth_weights`` say how the trajectory's dimensions count in smoothness."""

    @abstractmethod
    def warm_init(self, world, action: str, rollout: np.ndarray, horizon: int) -> np.ndarray:
        """SCO's (horizon, d) initialization from a policy rollout (motion feedback)."""

    @abstractmethod
    def apply(self, world, action: str, traj: np.ndarray):
        """The world after ``action`` follows ``traj``."""

    @abstractmethod
    def is_stable(self, world) -> bool:
        """Whether a replan may restart from ``world`` (e.g. nothing held)."""

    @abstractmethod
    def failure_fluents(self, action: str, violations: list) -> frozenset[str]:
        """Fluents that explain a failed refinement (e.g. an obstructing object)."""

    @abstractmethod
    def cleared_fluents(self, action: str, extra: frozenset[str]) -> frozenset[str]:
        """The expansion fluents that still hold after ``action``."""

    @abstractmethod
    def preconditions_hold(self, world, action: str) -> bool:
        """The execution monitor's test before an action starts (read off a simulated state)."""

    @abstractmethod
    def postconditions_hold(self, world, action: str) -> bool:
        """The execution monitor's test that an action is done."""

    # -- problems and the simulator --
    @abstractmethod
    def sample_problem(self, seed: int, evaluation: bool = False):
        """A seeded problem from the recipe's distribution (``evaluation``: the
        held-out one of :meth:`DomainConfig.for_evaluation`)."""

    @abstractmethod
    def subproblem(self, problem, world):
        """``problem``'s goal from ``world`` (a request back to the task planner)."""

    @abstractmethod
    def make_env(self, seed: int = 0, pixels: bool = False, pixel_size: int = 80, evaluation: bool = False):
        """A TorchRL ``EnvBase`` over this domain's problems; ``reset`` with a
        ``problem_seed`` entry starts that seeded problem. It offers
        ``reset_problem(problem)``, ``problem``, ``max_steps``, ``initial_distance()``
        and ``goal_distance()`` (the progress measure)."""

    @abstractmethod
    def world_from_env(self, env):
        """The planning state of the env's simulator now."""

    @abstractmethod
    def problem_from_observation(self, observation: np.ndarray, goal: np.ndarray, seed: int):
        """The planning problem an observation and goal vector describe (the expert
        plans from a TensorDict alone, inside any collector process)."""

    @abstractmethod
    def robot_point(self, observation: np.ndarray) -> np.ndarray:
        """Where the robot is in an observation vector, as a point for logs and plots."""

    def travel(self, configurations: np.ndarray) -> float:
        """How far the robot got from the first of ``configurations``: the stall watch."""
        return float(np.max(np.linalg.norm(configurations - configurations[0], axis=-1)))

    # -- executing refined plans --
    @abstractmethod
    def tracker(self, step, observation: np.ndarray, goal: np.ndarray):
        """A controller for one refined step (an object with ``command(observation) ->
        normalized action | None`` (None: done), ``done`` and ``off_track(observation)``)."""

    @abstractmethod
    def execute_plan(self, problem, steps):
        """Runs refined steps in the simulator; an object with ``success``,
        ``control_steps`` and ``message``."""

    # DART noise perturbs these control entries (velocities, not the gripper)
    perturbed_controls: ClassVar[slice] = slice(None)
    # Schemas whose path ends at rest where the next action starts (``collect.arrival_rows``
    # teaches π_lo to hold there, ``data/arrival.py``); holding zeroes perturbed_controls.
    arrival_schemas: ClassVar[tuple[str, ...]] = ()

    def plot_run(self, run, path: str, title: str = "") -> None:
        """Draws a solved problem (``tamprl plan --plot``): a :class:`tamprl.tamp.run.PlanRun`."""
        raise NotImplementedError(f"domain {self.name!r} draws no plots")

    def video_run(self, run, path: str, size: int = 128, fps: int | None = None) -> int:
        """Renders a solved problem's executed plan offscreen to a video file
        (``tamprl plan --video``); returns the frame count."""
        raise NotImplementedError(f"domain {self.name!r} renders no videos")

    def expert_episode(self, env, expert, problem):
        """One expert episode's frames from ``problem``: TorchRL's rollout; a domain
        with a faster loop of its own overrides it (same rows)."""
        return env.rollout(env.max_steps, expert, tensordict=env.reset_problem(problem), auto_reset=False,
                           break_when_any_done=True)

    # -- learning side --
    @property
    @abstractmethod
    def vocabulary(self) -> ActionVocabulary:
        """The abstract actions π_hi chooses among."""

    @abstractmethod
    def policy_inputs(self) -> PolicyInputs:
        """What π_hi, π_lo and the baselines read, and the domain's features."""

    def expert_attention(self, observation: torch.Tensor, task: torch.Tensor, params: torch.Tensor,
                         goal: torch.Tensor) -> torch.Tensor:
        """The attention the expert labels rows with (the hard-coded module)."""
        return self.policy_inputs().attention(observation, task, params, goal)

    def episode_measures(self, env) -> dict[str, bool]:
        """Success measures besides the env's own ``success``, read at an episode's end
        (``tamprl eval`` reports each as a rate)."""
        return {}

    def can_start_from(self, world) -> bool:
        """Whether the simulator can be put in ``world`` (``set_scene``): the exploration
        node asks for plans only from such states, since a motion node executes them."""
        return True

    def native_policy(self, module, recipe):
        """``tamprl.load_policy``'s object: the policy in the domain's own simulator API.
        Default: the domain's TorchRL env (``LoadedPolicy``)."""
        from tamprl.loaded_policy import LoadedPolicy

        return LoadedPolicy(module, recipe, self)

    def env_kwargs(self, evaluation: bool = False) -> dict:
        """Plain-data keyword arguments of the domain's own simulator env, what a script
        builds it from (2D: ``PickPlace2DEnv``; robosuite: ``robosuite.make``)."""
        raise NotImplementedError(f"{type(self).__name__} does not list its env's arguments")

    def policy_warm_start(self, policy):
        """``warm(world, action) -> path | None``: a π_lo rollout for motion feedback,
        or None where the domain has none."""
        return None

    def reference_warm_start(self, policy):
        """Optional: ``policy_warm_start``'s rollout through the policy's torch modules,
        where the domain's own runs a faster copy of π_lo (``tools/bench_feedback.py``
        times both); None: the domain's rollout is already the reference."""
        return None

    def fast_policy(self, policy):
        """An optional faster stand-in for ``policy`` (same actions), or ``policy``."""
        return policy

    def fast_steps(self, policy):
        """Optional: π_hi's ``logits(inputs)`` and ``choose(inputs, logits)`` and π_lo's
        ``start(task, params, inputs)`` and ``controls(inputs)`` for one state, on
        dictionaries of arrays (the exploration node's hot loop); None: the torch
        modules run."""
        return None

    def advance(self, env, action: np.ndarray) -> tuple[dict, bool, bool]:
        """One env step from a NumPy action: (the policies' inputs as arrays, success,
        done). A domain whose env has a faster step than TorchRL's overrides it."""
        from tensordict import TensorDict

        from tamprl.data import keys

        td = env.step(TensorDict({keys.ACTION: torch.as_tensor(action)}, batch_size=[]))["next"]
        done = bool(td["done"].any())
        return {k: td[k].numpy() for k in self.observation_keys}, bool(td[keys.SUCCESS].any()), done

    @property
    def _spec_env(self):
        """An env built once for its specs."""
        env = getattr(self, "_spec_env_cache", None)
        if env is None:
            env = self._spec_env_cache = self.make_env(seed=0)
        return env

    def observation_spec(self):
        return self._spec_env.observation_spec

    def action_spec(self):
        return self._spec_env.action_spec

    def key_dim(self, key: str) -> int:
        """The trailing size of an observation entry, from the env's spec."""
        return int(self.observation_spec()[key].shape[-1])
