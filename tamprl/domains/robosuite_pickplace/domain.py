"""RoboSuite pick-place behind the Domain protocol (:mod:`tamprl.domains.base`).

Planning side: FF over the four-schema PDDL view (``symbolic``), SCO problems in joint
space (``motion``), the world advanced along refined trajectories with a held object
riding in the hand. Simulator side: robosuite 1.5.2's PickPlace with a Sawyer under a
joint-velocity action (``sim``, ``execute``); one env per process, reseeded per problem.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from tamprl.core.predicate import Violation
from tamprl.data import keys
from tamprl.domains.base import Domain
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.config import RoboSuitePickPlaceConfig
from tamprl.domains.robosuite_pickplace.motion import MotionProblems, parse_action
from tamprl.domains.robosuite_pickplace.symbolic import domain_pddl, problem_pddl
from tamprl.domains.robosuite_pickplace.world import RoboSuiteProblem, World, mat_to_quat, quat_to_mat
from tamprl.motion.sco import TrajectoryProblem
from tamprl.task.grounded import GroundTask
from tamprl.task.grounding import ground, preconditions_hold
from tamprl.task.pddl_parser import Problem as PDDLProblem
from tamprl.task.pddl_parser import parse_domain

# The gripper hangs over an object ("near") when the grip site is this close to the
# object's approach line (xy) and above its grasp.
NEAR_XY = 0.03
# A closed hand holds an object whose body is this close to the grip site.
HELD_DIST = 0.06
# The fingers count as closed below this gap between the slides' positions (m): open
# 0.0224 (robosuite's GRIP at rest open), around the can 0.0113, the milk 0.0015-0.004,
# the bread -0.002-0.002, the cereal -0.007, closed on nothing -0.024. (It was 0.03, above
# the open gap: every hand counted as closed, so an object within HELD_DIST of an open
# hand was "held". Planning never met it; the execution monitor did, in grasp descents.)
CLOSED_GAP = 0.018
# moveto has arrived when the grip site is this close to the approach point (m): where
# the expert's moveto ends (the monitor's postcondition; the planner's "near" is wider).
ARRIVED = 0.02


@lru_cache(maxsize=None)
def _lifted_domain(objects: tuple[str, ...]):
    return parse_domain(domain_pddl(objects), path=f"<robosuite-pickplace-{','.join(objects)}>")


def _atom(fact: str):
    parts = fact.strip("()").split()
    return parts[0], tuple(parts[1:])


_ENVS: dict[tuple[str, ...], object] = {}


def scene_env(objects: tuple[str, ...]):
    """This process's robosuite env for an object set (built once: the first build
    compiles robosuite's numba code, ~2-7 s; a reset costs ~3 ms)."""
    env = _ENVS.get(objects)
    if env is None:
        from tamprl.domains.robosuite_pickplace import sim

        env = _ENVS[objects] = sim.make_robosuite_env(",".join(objects), seed=0)
    return env


def _pose(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_to_mat(quat)
    T[:3, 3] = pos
    return T


class RoboSuitePickPlaceDomain(Domain):
    name = "robosuite-pickplace"
    config_class = RoboSuitePickPlaceConfig
    planner_options = {"ff": {"achievers": "cover"}}
    plan_defaults = {"objects": "can"}
    perturbed_controls = slice(0, 7)  # DART noise on the joint velocities, not the gripper
    arrival_schemas = ("moveto", "moveholding")  # the grasp and the putdown start at their ends
    observation_keys = (keys.OBSERVATION, keys.GOAL)

    def __init__(self, config: RoboSuitePickPlaceConfig | None = None):
        super().__init__(config)
        self.objects = self.config.object_names
        self._arm = None
        self._motion = None

    # -- the models, built on first use --
    @property
    def env(self):
        return scene_env(self.objects)

    @property
    def arm(self):
        if self._arm is None:
            from tamprl.domains.robosuite_pickplace import sim
            from tamprl.domains.robosuite_pickplace.arm import ArmModel

            self._arm = ArmModel(sim.mj_model(self.env), sim.SAWYER_Q_LOW, sim.SAWYER_Q_HIGH)
        return self._arm

    @property
    def motion(self) -> MotionProblems:
        if self._motion is None:
            self._motion = MotionProblems(self.arm, self.config.clearance, self.config.neighbour_yaw)
        return self._motion

    # -- task planning --
    def fluents(self, world: World) -> frozenset[str]:
        return world.fluents(near=self.near_object(world))

    def near_object(self, world: World) -> str | None:
        """The object whose approach line the open hand is on, above its grasp."""
        if world.held is not None:
            return None
        p, _ = self.arm.site(world.robot[:7])
        for i, o in enumerate(world.names):
            g = world.obj_pos[i] + np.array([0.0, 0.0, scene.GRASP_HEIGHT[o]])
            if np.linalg.norm(p[0, :2] - g[:2]) < NEAR_XY and p[0, 2] > g[2] + 0.02:
                return o
        return None

    def ground_task(self, world: World, extra: frozenset[str], goal: tuple[str, ...]) -> GroundTask:
        domain = _lifted_domain(world.names)
        init = frozenset(_atom(f) for f in self.fluents(world) | extra)
        problem = PDDLProblem(name="tamp", domain_name=domain.name, objects={}, init=init,
                              goal_pos=tuple(_atom(f) for f in goal), goal_neg=())
        return ground(domain, problem)

    def task_pddl(self, world: World, extra: frozenset[str], goal: tuple[str, ...]) -> tuple[str, str]:
        objs = tuple(_atom(f)[1][0] for f in goal)
        return domain_pddl(world.names), problem_pddl(world.names, objs, sorted(self.fluents(world) | extra))

    # -- motion planning --
    def motion_problem(self, world: World, action: str, rng: np.random.Generator | None = None,
                       attempt: int = 0) -> TrajectoryProblem:
        return self.motion.problem(world, action, rng, attempt)

    def warm_init(self, world: World, action: str, rollout: np.ndarray, horizon: int) -> np.ndarray:
        from tamprl.motion.resample import resample

        init = resample(rollout, horizon, np.r_[np.ones(7), 0.0])
        init[0] = world.robot
        return init

    def apply(self, world: World, action: str, traj: np.ndarray) -> World:
        name, obj = parse_action(action)
        i = world.index(obj)
        out = world.copy()
        out.robot = np.array(traj[-1], dtype=np.float64)
        p, R = self.arm.site(out.robot[:7])
        site = np.eye(4)
        site[:3, :3], site[:3, 3] = R[0], p[0]
        out.approached = i if name == "moveto" else None
        if name == "grasp":
            out.held = i
            out.grip = np.linalg.inv(site) @ _pose(world.obj_pos[i], world.obj_quat[i])
        elif name in ("moveholding", "putdown"):
            if name == "putdown":
                from tamprl.domains.robosuite_pickplace.motion import PUTDOWN_RELEASE

                q = traj[PUTDOWN_RELEASE, :7]
                p, R = self.arm.site(q)
                site[:3, :3], site[:3, 3] = R[0], p[0]
            T = site @ world.grip
            out.obj_pos[i] = T[:3, 3]
            out.obj_quat[i] = mat_to_quat(T[:3, :3])
            if name == "putdown":
                out.obj_pos[i, 2] = scene.FLOOR_TOP + scene.REST_HEIGHT[obj]
                out.held, out.grip = None, None
        return out

    def is_stable(self, world: World) -> bool:
        """Nothing held, and the hand not over an object it came to grasp. A grasp that
        fails refinement (another object in the fingers' way) then replans from before
        its approach: the expert's rows go to the other object first, not to this one
        and away again (a wasted approach that π_hi learned to copy where the planner
        had gone straight on, and that left π_lo a second approach from a rare start)."""
        return world.held is None and world.approached is None

    def failure_fluents(self, action: str, violations: list[Violation]) -> frozenset[str]:
        """Objects the arm or the held object could not clear become (obstructs x o)."""
        _, obj = parse_action(action)
        out = set()
        for v in violations:
            if v.predicate == "collision-free" and len(v.args) == 2 and v.args[1] in self.objects \
                    and v.args[1] != obj:
                out.add(f"(obstructs {v.args[1]} {obj})")
        return frozenset(out)

    def cleared_fluents(self, action: str, extra: frozenset[str]) -> frozenset[str]:
        name, obj = parse_action(action)
        if name != "grasp":
            return extra
        return frozenset(f for f in extra if not f.startswith(f"(obstructs {obj} "))

    def preconditions_hold(self, world: World, action: str) -> bool:
        name, obj = parse_action(action)
        state = {_atom(f) for f in self.fluents(world)}
        return preconditions_hold(_lifted_domain(world.names), name, (obj,), state)

    def postconditions_hold(self, world: World, action: str) -> bool:
        name, obj = parse_action(action)
        facts = self.fluents(world)
        if name == "moveto" and not self._at_approach(world, obj):
            return False
        return {"moveto": f"(near {obj})", "grasp": f"(holding {obj})", "moveholding": f"(over-target {obj})",
                "putdown": f"(at-target {obj})"}[name] in facts and (name != "putdown" or world.held is None)

    def _at_approach(self, world: World, obj: str) -> bool:
        return bool(np.linalg.norm(self.approach_offset(world, obj)) < ARRIVED)

    def approach_offset(self, world: World, obj: str) -> np.ndarray:
        """The grip site's offset (m, world frame) from ``obj``'s approach point, APPROACH
        above its grasp point: where a ``moveto`` ends."""
        p, _ = self.arm.site(world.robot[:7])
        return p[0] - (world.obj_pos[world.index(obj)] + np.array([0.0, 0.0, scene.GRASP_HEIGHT[obj] + scene.APPROACH]))

    def initial_world(self, problem: RoboSuiteProblem) -> World:
        return problem.world.copy()

    # -- problems and the simulator --
    def sample_problem(self, seed: int, evaluation: bool = False) -> RoboSuiteProblem:
        from tamprl.domains.robosuite_pickplace import sim

        sim.reset_scene(self.env, ",".join(self.objects), seed)
        return self.problem_from_scene(self.env, seed, evaluation)

    def problem_from_scene(self, env, seed: int, evaluation: bool = False) -> RoboSuiteProblem:
        """The problem of a robosuite env just reset to ``seed``'s scene: its state and
        the seed's goal (every object, or a seeded subset of ``goal_sizes`` of them)."""
        cfg = self.config.for_evaluation() if evaluation else self.config
        goal = self.objects
        if cfg.goal_sizes:
            rng = np.random.default_rng([int(seed), 7])
            k = int(rng.choice(cfg.goal_sizes))
            keep = sorted(int(i) for i in rng.choice(len(self.objects), size=k, replace=False))
            goal = tuple(self.objects[i] for i in keep)
        return RoboSuiteProblem(self.world_from_env(env), goal, seed)

    def set_scene(self, env, problem: RoboSuiteProblem) -> None:
        """Put a robosuite env in a problem's state: its seed's scene, then the world's
        joints and object poses (a subproblem's may differ). A held object cannot be
        set: problems start with an empty hand."""
        from tamprl.domains.robosuite_pickplace import sim

        sim.reset_scene(env, ",".join(self.objects), problem.seed if problem.seed is not None else 0)
        w = problem.world
        sim.set_arm_q(env, w.robot[:7])
        for o, p, q in zip(w.names, w.obj_pos, w.obj_quat):
            sim.set_object_pose(env, o, p, q)

    def episode_measures(self, env) -> dict[str, bool]:
        return {"within_12cm": env.within_12cm()}  # the authors' test, beside robosuite's bin test

    def can_start_from(self, world: World) -> bool:
        # set_scene cannot put an object in the hand: set at its pose, it would fall out,
        # and the plan from there would teach a carry with an empty hand
        return world.held is None

    def subproblem(self, problem: RoboSuiteProblem, world: World) -> RoboSuiteProblem:
        return RoboSuiteProblem(world, problem.goal, problem.seed)

    def world_from_env(self, env) -> World:
        """The world of a robosuite env (or of our TorchRL env around one)."""
        from tamprl.domains.robosuite_pickplace import sim

        env = getattr(env, "rs", env)
        q = sim.arm_q(env)
        fingers = sim.gripper_q(env)
        closed = float(fingers[0] - fingers[1]) < CLOSED_GAP
        poses = [sim.object_pose(env, o) for o in self.objects]
        pos = np.array([p for p, _ in poses])
        quat = np.array([q_ for _, q_ in poses])
        world = World(self.objects, np.r_[q, 1.0 if closed else -1.0], pos, quat)
        self._attach_held(world, *sim.eef_pose(env), closed)
        return world

    # -- executing refined plans --
    def execute_plan(self, problem: RoboSuiteProblem, steps, render=None):
        from tamprl.domains.robosuite_pickplace.execute import execute_steps

        self.set_scene(self.env, problem)
        return execute_steps(self.env, steps, problem.goal, render=render, decel=self.config.stop_decel)

    def video_run(self, run, path: str, size: int = 128, fps: int | None = None) -> int:
        from tamprl.domains.robosuite_pickplace import sim
        from tamprl.domains.robosuite_pickplace.video import record

        return record(self, run.problem, run.solution.steps, path, size, fps or sim.CONTROL_FREQ)

    def policy_warm_start(self, policy):
        from tamprl.domains.robosuite_pickplace.warm_start import PolicyWarmStart

        return PolicyWarmStart(policy, self)

    def native_policy(self, module, recipe):
        from tamprl.domains.robosuite_pickplace.plain import RoboSuitePolicy

        return RoboSuitePolicy(module, recipe, self)

    def env_kwargs(self, evaluation: bool = False) -> dict:
        """``robosuite.make(**kwargs)``: the env a policy for this object set acts in."""
        from tamprl.domains.robosuite_pickplace import sim
        from tamprl.domains.robosuite_pickplace.env import STEPS_PER_OBJECT
        from tamprl.domains.robosuite_pickplace.plain import native_env_kwargs

        return native_env_kwargs(self.objects, sim.SETTLE_STEPS + STEPS_PER_OBJECT * len(self.objects))

    def tracker(self, step, observation: np.ndarray, goal: np.ndarray):
        from tamprl.domains.robosuite_pickplace.tracking import StepTracker

        return StepTracker(step, decel=self.config.stop_decel)

    # -- the learning side --
    def make_env(self, seed: int = 0, pixels: bool = False, pixel_size: int = 128, evaluation: bool = False):
        from tamprl.domains.robosuite_pickplace.env import RoboSuitePickPlaceEnv

        return RoboSuitePickPlaceEnv(self, seed=seed, evaluation=evaluation, pixels=pixels, pixel_size=pixel_size)

    def problem_from_observation(self, observation: np.ndarray, goal: np.ndarray, seed: int) -> RoboSuiteProblem:
        from tamprl.domains.robosuite_pickplace import features as F

        obs = np.asarray(observation, np.float64)
        q = obs[F.ARM]
        fingers = obs[F.FINGERS]
        closed = float(fingers[0] - fingers[1]) < CLOSED_GAP
        p, R = self.arm.site(q)
        pos, rot = F.decode_objects(obs, len(self.objects), p[0], R[0])
        quat = np.array([mat_to_quat(r) for r in rot])
        world = World(self.objects, np.r_[q, 1.0 if closed else -1.0], pos, quat)
        self._attach_held(world, p[0], R[0], closed)
        objs = tuple(o for o, g in zip(self.objects, np.asarray(goal)) if g > 0.5)
        return RoboSuiteProblem(world, objs, seed)

    def _attach_held(self, world: World, site_p: np.ndarray, site_R: np.ndarray, closed: bool) -> None:
        """A closed hand holds the object nearest the grip site, if it is close."""
        if not closed:
            return
        d = np.linalg.norm(world.obj_pos - site_p, axis=1)
        i = int(np.argmin(d))
        if d[i] < HELD_DIST:
            site = np.eye(4)
            site[:3, :3], site[:3, 3] = site_R, site_p
            world.held = i
            world.grip = np.linalg.inv(site) @ _pose(world.obj_pos[i], world.obj_quat[i])

    def robot_point(self, observation: np.ndarray) -> np.ndarray:
        p, _ = self.arm.site(np.asarray(observation, np.float64)[:7])
        return p[0]

    @property
    def vocabulary(self):
        import torch

        from tamprl.domains.base import ActionVocabulary
        from tamprl.domains.robosuite_pickplace import features as F
        from tamprl.domains.robosuite_pickplace.symbolic import SCHEMA_NAMES

        objs = self.objects
        return ActionVocabulary(SCHEMA_NAMES, F.SLOTS, (len(objs),), torch.ones(len(SCHEMA_NAMES), 1, dtype=torch.bool),
                                lambda a: F.label(objs, a), lambda t, p: F.action_name(objs, t, p), object_slot=0)

    def policy_inputs(self):
        import torch

        from tamprl.domains.base import PolicyInputs
        from tamprl.domains.robosuite_pickplace import features as F
        from tamprl.policies.object_trunk import ObjectLayout

        n = len(self.objects)
        obs, goal = F.input_scales(n), torch.ones(n)  # the goal is a 0/1 flag per object
        orders = F.grasp_orders(self.objects) if self.config.symmetric_yaw else None
        kinds = F.object_kinds(self.objects) if self.config.kind_in_attention else None
        robot_only = self.config.motion_inputs == "robot"
        neighbour = self.config.neighbour_input
        turns = F.grasp_turns(self.objects) if self.config.grasp_turn else None
        return PolicyInputs(
            task_keys=(keys.OBSERVATION, keys.GOAL),
            motion_keys=() if robot_only else (keys.OBSERVATION,),
            flat_keys=(keys.OBSERVATION, keys.GOAL),
            attention=lambda o, t, p, g: F.attention(o, t, p, n, orders, kinds, neighbour, turns),
            attention_dim=(F.ATTENTION_DIM + (F.SYMMETRIC_YAW_DIM if orders is not None else 0)
                           + (F.KIND_DIM if kinds is not None else 0) + (F.NEIGHBOUR_DIM if neighbour else 0)
                           + (F.GRASP_TURN_DIM if turns is not None else 0)),
            task_scales=[obs, goal],
            motion_scales=[obs],
            flat_scales=[obs, goal],
            recompute_attention=True,  # buffers keep the observation; the attention follows the scales
            task_features=(lambda o, g: F.proximity(o, n)) if self.config.task_features else None,
            task_features_dim=F.proximity_dim(n) if self.config.task_features else 0,
            motion_entries=tuple(range(F.OBJECTS_START)) if robot_only else None,
            motion_entry_scales=obs[:F.OBJECTS_START] if robot_only else None,
            motion_per_object=self.config.object_networks,
            # π_hi's inputs are the observation, then one goal flag per object
            task_objects=ObjectLayout(tuple(range(F.OBJECTS_START)), F.OBJECTS_START, F.PER_OBJECT, n, F.obs_dim(n)),
        )
