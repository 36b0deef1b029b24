"""The 2D pick-place domain behind the Domain protocol (:mod:`tamprl.domains.base`).

Planning side: it turns abstract actions into trajectory optimization problems (with
seeded initializations), advances the world along refined trajectories, explains
refinement failures as new fluents, and builds grounded task-planning problems
straight from the world state (the PDDL domain is parsed once per object count).
Learning side: the MuJoCo env, the observation encoding, the abstract-action labels
and the hard-coded attention (``features``), and the NumPy speed-ups of the hot loops.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from tamprl.core.predicate import Violation
from tamprl.data import keys
from tamprl.domains.base import ActionVocabulary, Domain, PolicyInputs
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.config import PickPlace2DConfig
from tamprl.domains.pickplace2d.predicates import OBSTRUCTION_PREDICATES, SAFETY, STANDOFF
from tamprl.domains.pickplace2d.schemas import SCHEMAS, make_schemas
from tamprl.domains.pickplace2d.symbolic import domain_pddl, problem_pddl, target_names
from tamprl.domains.pickplace2d.world import PickPlaceProblem, World, heading
from tamprl.motion.resample import resample
from tamprl.motion.sco import TrajectoryProblem
from tamprl.task.grounded import GroundTask
from tamprl.task.grounding import ground, preconditions_hold
from tamprl.task.pddl_parser import Problem as PDDLProblem
from tamprl.task.pddl_parser import parse_domain


# Largest change of x, y (distance units) and heading (rad) between two planner timesteps.
MAX_PLAN_STEP = np.array([1.0, 1.0, 0.6])
# Smoothness weight of x, y and heading in SCO's cost.
SMOOTH_WEIGHTS = np.array([1.0, 1.0, 0.5])


def parse_action(action: str) -> tuple[str, tuple[str, ...]]:
    """"(transfer can0 targ3)" -> ("transfer", ("can0", "targ3"))"""
    parts = action.strip("()").split()
    return parts[0], tuple(parts[1:])


def _atom(fact: str):
    name, args = parse_action(fact)
    return (name, args)


@lru_cache(maxsize=None)
def _lifted_domain(n_objects: int):
    return parse_domain(domain_pddl(n_objects), path=f"<pickplace2d-{n_objects}obj>")


def _wrap_near(theta: float, ref: float) -> float:
    """theta shifted by 2*pi*k to lie within pi of ref."""
    return ref + (theta - ref + np.pi) % (2 * np.pi) - np.pi


def _lerp(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return a[None, :] + np.linspace(0.0, 1.0, n)[:, None] * (b - a)[None, :]


def _bend(path: np.ndarray, end: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``path`` with its last point moved to ``end``, the offset growing with arc length
    from zero at the start (so the start stays put and the shape is kept)."""
    s = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(path, axis=0)) @ weights)])
    frac = s / s[-1] if s[-1] > 1e-9 else np.linspace(0.0, 1.0, len(path))
    return path + frac[:, None] * (end - path[-1])[None, :]


class PickPlace2DDomain(Domain):
    name = "pickplace2d"
    config_class = PickPlace2DConfig
    # FF's cover tie-break gives one grasp, transfer and place per object here (with
    # the published one FF detours through spare targets: bad demonstrations).
    planner_options = {"ff": {"achievers": "cover"}}
    plan_defaults = {"objects": 5}
    observation_keys = (keys.OBSERVATION, keys.LIDAR, keys.GOAL)
    perturbed_controls = slice(0, 3)  # DART noise on the velocities, not the gripper
    # Path length when a rollout is resampled to a horizon: |dx| + |dy| + 0.3 |dtheta|.
    path_weights = np.array([1.0, 1.0, 0.3])

    def __init__(self, config: PickPlace2DConfig | None = None):
        super().__init__(config)
        # how far beyond touching plans keep off obstacles (domain.clearance)
        self.schemas = SCHEMAS if self.config.clearance == SAFETY else make_schemas(self.config.clearance)

    # -- task planning --
    def ground_task(self, world: World, extra: frozenset[str], goal: tuple[str, ...]) -> GroundTask:
        domain = _lifted_domain(world.n_objects)
        init = frozenset(_atom(f) for f in world.fluents() | extra)
        problem = PDDLProblem(
            name="tamp",
            domain_name=domain.name,
            objects={},
            init=init,
            goal_pos=tuple(_atom(f) for f in goal),
            goal_neg=(),
        )
        return ground(domain, problem)

    def task_pddl(self, world: World, extra: frozenset[str], goal: tuple[str, ...]) -> tuple[str, str]:
        """The same task as PDDL text, for planners that read files (Fast Downward)."""
        goal_map = dict(parse_action(f)[1] for f in goal)
        facts = sorted(world.fluents() | extra)
        return domain_pddl(world.n_objects), problem_pddl(world.n_objects, goal_map, init=facts)

    # -- motion planning --
    def motion_problem(
        self, world: World, action: str, rng: np.random.Generator | None = None, attempt: int = 0
    ) -> TrajectoryProblem:
        """The SCO problem refining ``action`` from ``world``; attempt > 0 randomizes the
        initialization (final heading and a detour through a random via point)."""
        name, args = parse_action(action)
        schema = self.schemas[name]
        T = schema.horizon
        q0 = world.robot.copy()
        jitter = attempt > 0 and rng is not None
        if name == "moveto-and-grasp":
            p = world.obj_pos[world.index(args[0])]
            theta = np.arctan2(*(p - q0[:2])[::-1])
            if jitter:
                theta += rng.uniform(-np.pi / 2, np.pi / 2)
            theta = _wrap_near(theta, q0[2])
            h = heading(theta)
            pre = np.r_[p - (geo.GRASP_OFFSET + STANDOFF) * h, theta]
            end = np.r_[p - geo.GRASP_OFFSET * h, theta]
            init = np.vstack([self._path(q0, pre, T - 3, rng if jitter else None), _lerp(pre, end, 4)[1:]])
        elif name == "transfer":
            t = world.targets[target_names().index(args[1])]
            g0 = world.grasp_point()
            theta = np.arctan2(*(t - g0)[::-1]) if np.linalg.norm(t - g0) > 1e-6 else q0[2]
            if jitter:
                theta += rng.uniform(-np.pi / 2, np.pi / 2)
            theta = _wrap_near(theta, q0[2])
            end = np.r_[t - geo.GRASP_OFFSET * heading(theta), theta]
            init = self._path(q0, end, T, rng if jitter else None)
        elif name == "place-and-retreat":
            end = np.r_[q0[:2] - STANDOFF * heading(q0[2]), q0[2]]
            init = _lerp(q0, end, T)
        else:
            raise ValueError(f"pickplace2d has no action schema {name!r}; known: {sorted(self.schemas)}")
        fixed = np.zeros_like(init, dtype=bool)
        fixed[0] = True
        init[0] = q0
        return TrajectoryProblem(
            init=init,
            blocks=schema.constraint_blocks(world, args),
            fixed=fixed,
            max_step=MAX_PLAN_STEP,
            name=action,
            smooth_weights=SMOOTH_WEIGHTS,
        )

    def warm_init(self, world: World, action: str, rollout: np.ndarray, T: int) -> np.ndarray:
        """SCO's (T, 3) initialization from a policy rollout (motion feedback).

        The rollout is resampled by arc length and bent (the offset growing along the
        path) so that it ends on the nearest pose meeting the action's end constraints;
        a grasp keeps the cold initialization's straight final approach. A rollout that
        stops short of the grasp or overshoots the target would otherwise cost SCO
        iterations under a small trust region just to close the gap."""
        name, args = parse_action(action)
        q0 = world.robot
        near = rollout[-1]
        if name == "moveto-and-grasp":
            p = world.obj_pos[world.index(args[0])]
            theta = _wrap_near(np.arctan2(*(p - near[:2])[::-1]), near[2])
            h = heading(theta)
            pre = np.r_[p - (geo.GRASP_OFFSET + STANDOFF) * h, theta]
            end = np.r_[p - geo.GRASP_OFFSET * h, theta]
            # The rollout up to where it passes the pre-grasp pose; the approach is rebuilt.
            cut = int(np.argmin(np.linalg.norm(rollout[:, :2] - pre[:2], axis=1)))
            head = rollout[: cut + 1] if cut > 0 else np.vstack([q0, pre])
            body = _bend(resample(head, T - 3, self.path_weights), pre, self.path_weights)
            init = np.vstack([body, _lerp(pre, end, 4)[1:]])
        elif name == "transfer":
            t = world.targets[target_names().index(args[1])]
            end = np.r_[t - geo.GRASP_OFFSET * heading(near[2]), near[2]]
            init = _bend(resample(rollout, T, self.path_weights), end, self.path_weights)
        elif name == "place-and-retreat":
            end = np.r_[q0[:2] - STANDOFF * heading(q0[2]), q0[2]]
            init = _bend(resample(rollout, T, self.path_weights), end, self.path_weights)
            init[:, 2] = q0[2]  # the schema holds the heading while backing off
        else:
            raise ValueError(f"pickplace2d has no action schema {name!r}; known: {sorted(self.schemas)}")
        init[0] = q0
        return init

    @staticmethod
    def _path(q0: np.ndarray, q1: np.ndarray, n: int, rng) -> np.ndarray:
        """Straight line (heading turning over the first half), or through a random via point."""
        if rng is None:
            path = _lerp(q0, q1, n)
            half = max(2, n // 2)
            path[:half, 2] = np.linspace(q0[2], q1[2], half)
            path[half:, 2] = q1[2]
            return path
        mid = 0.5 * (q0 + q1)
        span = max(1.0, 0.5 * np.linalg.norm(q1[:2] - q0[:2]))
        via = mid + np.r_[rng.normal(0.0, span, 2), 0.0]
        via[:2] = np.clip(via[:2], [geo.WALL_X0 + 1, geo.WALL_Y0 + 1], [geo.WALL_X1 - 1, geo.WALL_Y1 - 1])
        k = n // 2 + 1
        return np.vstack([_lerp(q0, via, k), _lerp(via, q1, n - k + 1)[1:]])

    def apply(self, world: World, action: str, traj: np.ndarray) -> World:
        """The world after ``action`` follows ``traj`` (held objects ride at the grasp point)."""
        name, args = parse_action(action)
        out = world.copy()
        out.robot = np.array(traj[-1], dtype=np.float64)
        if name == "moveto-and-grasp":
            out.held = world.index(args[0])
        elif name == "transfer":
            out.obj_pos[world.held] = out.grasp_point()
        elif name == "place-and-retreat":
            out.held = None
        return out

    def is_stable(self, world: World) -> bool:
        """States a replan may restart from: nothing in the gripper."""
        return world.held is None

    def failure_fluents(self, action: str, violations: list[Violation]) -> frozenset[str]:
        """Obstacles named by violated clearance constraints become (obstructs x obj)."""
        _, args = parse_action(action)
        out = set()
        for v in violations:
            if v.predicate in OBSTRUCTION_PREDICATES and len(v.args) == 2 and v.args[0] != args[0]:
                out.add(f"(obstructs {v.args[0]} {args[0]})")
        return frozenset(out)

    def cleared_fluents(self, action: str, extra: frozenset[str]) -> frozenset[str]:
        """Expansion fluents an action makes false (grasping x ends its obstructions)."""
        name, args = parse_action(action)
        if name != "moveto-and-grasp":
            return extra
        return frozenset(f for f in extra if not f.startswith(f"(obstructs {args[0]} "))

    # -- the execution monitor (task feedback, appendix A) --
    def preconditions_hold(self, world: World, action: str) -> bool:
        """``action``'s PDDL precondition in the symbolic state read off ``world``
        (expansion fluents aside: those only come from failed refinements)."""
        name, args = parse_action(action)
        state = {_atom(f) for f in world.fluents()}
        return preconditions_hold(_lifted_domain(world.n_objects), name, args, state)

    def postconditions_hold(self, world: World, action: str) -> bool:
        """Whether ``action`` is done in ``world`` (read off the simulator): the object
        held, over its target, or released and backed off from. The same tests end
        the expert's actions, so monitor and labels agree on where actions switch."""
        from tamprl.domains.pickplace2d.execute import postcondition_holds

        name, args = parse_action(action)
        obj = world.index(args[0])
        if name == "moveto-and-grasp":
            return world.held == obj
        target = world.targets[target_names().index(args[1])]
        if name == "transfer":
            return world.held == obj and postcondition_holds(name, obj, target, world.robot, world.obj_pos)
        return world.held is None and postcondition_holds(name, obj, target, world.robot, world.obj_pos)

    def initial_world(self, problem: PickPlaceProblem) -> World:
        return problem.x0.copy()

    # -- problems and the simulator --
    def sample_problem(self, seed: int, evaluation: bool = False) -> PickPlaceProblem:
        from tamprl.domains.pickplace2d.world import sample_problem

        cfg = self.config.for_evaluation() if evaluation else self.config
        return sample_problem(cfg.objects, seed, tuple(cfg.goal_sizes), cfg.targets)

    def subproblem(self, problem: PickPlaceProblem, world: World) -> PickPlaceProblem:
        return PickPlaceProblem(world, dict(problem.goal), problem.seed)

    def make_env(self, seed: int = 0, pixels: bool = False, pixel_size: int = 80, evaluation: bool = False):
        from tamprl.domains.pickplace2d.env import PickPlace2DEnv

        return PickPlace2DEnv(seed=seed, pixels=pixels, pixel_size=pixel_size, **self.env_kwargs(evaluation))

    def env_kwargs(self, evaluation: bool = False) -> dict:
        """``PickPlace2DEnv(**kwargs)``'s problem settings."""
        cfg = self.config.for_evaluation() if evaluation else self.config
        return {"n_objects": cfg.objects, "reward": cfg.reward, "goal_sizes": tuple(cfg.goal_sizes),
                "targets": cfg.targets}

    def world_from_env(self, env) -> World:
        return World.from_sim(env.sim, env.problem.world.targets)

    def problem_from_observation(self, observation: np.ndarray, goal: np.ndarray, seed: int) -> PickPlaceProblem:
        from tamprl.domains.pickplace2d.env import decode_goal, decode_world

        n = self.config.objects
        return PickPlaceProblem(decode_world(observation, n, goal), decode_goal(goal, n), seed)

    def robot_point(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation[:2])

    def travel(self, configurations: np.ndarray) -> float:
        from tamprl.domains.pickplace2d.world import travel

        return travel(configurations)

    def advance(self, env, action: np.ndarray) -> tuple[dict, bool, bool]:
        """``env.advance``: the step without TensorDicts (see the env)."""
        obs, lidar, success, done = env.advance(action)
        return {keys.OBSERVATION: obs, keys.LIDAR: lidar, keys.GOAL: env._goal_vec}, success, done

    # -- executing refined plans --
    def tracker(self, step, observation: np.ndarray, goal: np.ndarray):
        from tamprl.domains.pickplace2d.tracking import StepTracker

        return StepTracker(step, observation, goal, self.config.objects)

    def execute_plan(self, problem: PickPlaceProblem, steps):
        from tamprl.domains.pickplace2d.execute import execute_plan

        return execute_plan(problem, steps)

    def plot_run(self, run, path: str, title: str = "") -> None:
        from tamprl.domains.pickplace2d.plot import plot_solution

        final = run.execution.final_obj_pos if run.execution is not None else None
        plot_solution(run.problem, run.solution.steps, path, final, title=title)

    def expert_episode(self, env, expert, problem: PickPlaceProblem):
        if env._renderer is not None:  # the NumPy loop records no frames
            return super().expert_episode(env, expert, problem)
        from tamprl.domains.pickplace2d.expert_episode import expert_episode

        return expert_episode(env, expert, problem)

    # -- learning side --
    @property
    def vocabulary(self) -> ActionVocabulary:
        from tamprl.domains.pickplace2d import features

        return ActionVocabulary(features.SCHEMA_NAMES, features.PARAM_SLOTS, (self.config.objects, geo.N_TARGETS),
                                features.SLOT_USED, features.label, features.action_name, object_slot=0)

    def policy_inputs(self) -> PolicyInputs:
        from tamprl.domains.pickplace2d import features

        cfg, n = self.config, self.config.objects
        sc = features.input_scales(n) if cfg.input_scale == "per-entry" else None
        extra = features.TaskFeatures(n, cfg.held_proximity, cfg.goal_proximity, relative=cfg.task_inputs == "relative")
        k = cfg.obstacles
        relative_motion = cfg.motion_inputs == "relative"
        return PolicyInputs(
            task_keys=(keys.OBSERVATION, keys.GOAL),
            motion_keys=() if relative_motion else (keys.OBSERVATION, keys.LIDAR),
            flat_keys=(keys.OBSERVATION, keys.LIDAR, keys.GOAL),
            attention=lambda o, t, p, g: features.attention(o, t, p, n, g, obstacles=k),
            attention_dim=features.attention_dim(k),
            task_features=extra,
            task_features_dim=extra.dim,
            task_scales=(features.relative_task_scales(n, sc is not None) if extra.relative
                         else sc and [sc["observation"], sc["goal"]]),
            motion_scales=sc and [sc["observation"], sc["lidar"]],
            flat_scales=sc and [sc["observation"], sc["lidar"], sc["goal"]],
            logit_prior=(lambda o, g: features.target_prior(o, g, n)) if cfg.target_prior else None,
            slot_rule=(lambda o, g, t, p: features.held_target_rule(o, g, t, p, n)) if cfg.target_prior else None,
            motion_entries=features.RELATIVE_ENTRIES if relative_motion else None,
            # the datasets hold the attention without obstacle slots: with them, recompute it from the rows
            recompute_attention=k > 0,
        )

    def expert_attention(self, observation, task, params, goal):
        from tamprl.domains.pickplace2d import features

        return features.attention(observation, task, params, self.config.objects, goal)

    def policy_warm_start(self, policy):
        from tamprl.domains.pickplace2d.warm_start import PolicyWarmStart

        return PolicyWarmStart(policy, self.config.objects)

    def reference_warm_start(self, policy):
        from tamprl.domains.pickplace2d.warm_start import PolicyWarmStart

        return PolicyWarmStart(policy, self.config.objects, numpy=False)

    def fast_policy(self, policy):
        from tamprl.policies import HierarchicalPolicy

        if not isinstance(policy, HierarchicalPolicy):
            return policy
        from tamprl.domains.pickplace2d.policy_numpy import NumpyHierarchicalPolicy

        return NumpyHierarchicalPolicy(policy, self.config.objects)

    def fast_steps(self, policy):
        from tamprl.domains.pickplace2d.fast_steps import NumpySteps

        return NumpySteps(policy, self.config.objects)
