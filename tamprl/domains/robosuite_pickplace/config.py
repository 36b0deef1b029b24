"""The recipe's ``domain:`` section for RoboSuite pick-place (``name: robosuite-pickplace``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

from tamprl.domains.base import DomainConfig, DomainConfigError

# robosuite's four PickPlace objects, in robosuite's own id order (pick_place.py: object_to_id)
OBJECTS = ("milk", "bread", "cereal", "can")
# the object sets the paper and its code evaluate (``all`` is every object)
NAMED_SETS = {"all": OBJECTS}
ROBOTS = ("Sawyer",)
MOTION_INPUTS = ("full", "robot")


def parse_objects(spec: str) -> tuple[str, ...]:
    """"cereal,milk" -> ("milk", "cereal") in robosuite's order; ValueError names what is wrong."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"objects must name robosuite objects ({', '.join(OBJECTS)}, comma-separated, or 'all'), "
                         f"got {spec!r}")
    if spec.strip() in NAMED_SETS:
        return NAMED_SETS[spec.strip()]
    names = [s.strip() for s in spec.split(",")]
    unknown = [n for n in names if n not in OBJECTS]
    if unknown:
        raise ValueError(f"unknown object {unknown[0]!r} in objects={spec!r}; robosuite PickPlace has "
                         f"{', '.join(OBJECTS)} (or 'all')")
    if len(set(names)) != len(names):
        raise ValueError(f"objects={spec!r} names an object twice: robosuite's scene holds one of each")
    return tuple(o for o in OBJECTS if o in names)


@dataclass
class RoboSuitePickPlaceConfig(DomainConfig):
    weight_keys: ClassVar[tuple[str, ...]] = ("objects", "robot", "symmetric_yaw", "object_kind", "motion_inputs", "task_features",
                                               "neighbour_input", "object_networks", "grasp_turn")

    # the objects in the scene, each to its own compartment of the right bin:
    # can | milk | bread | cereal | cereal,milk | all (any comma-separated subset)
    objects: str = "can"
    robot: str = "Sawyer"
    # goals that name only this many of the objects, drawn per problem (empty: all);
    # training on [1, 2] and evaluating on [3] is the paper's held-out-goal test
    goal_sizes: list[int] = field(default_factory=list)
    eval_goal_sizes: list[int] = field(default_factory=list)
    # how far beyond touching plans keep the arm, gripper and held object off the scene (m)
    clearance: float = 0.01
    # the paper's all-noisy condition: Gaussian noise on every entry of the policies'
    # observation, its standard deviation this fraction of the entry's range over initial
    # scenes (0.01 in the paper). The expert still plans from the true state.
    observation_noise: float = 0.0
    # π_lo's attention also gives the object's yaw in the hand's frame modulo its grasp
    # symmetry, as (cos kθ, sin kθ) (see features.attention): what a milk or cereal
    # approach must turn the wrist by is then a smooth function of the input
    symmetric_yaw: bool = False
    # π_lo's attention also gives the wrist turn to the object's nearest grasp yaw (rad,
    # features.grasp_turns): the expert turns to the nearest one, so its label jumps where
    # two grasp yaws are equally near (45 degrees off the milk's faces), and a network
    # reading the yaw averages the two turns into none there; given the turn it need not
    grasp_turn: bool = False
    # π_lo's attention also says which kind of object the action names (one-hot over
    # robosuite's four): a schema's control network serves every object, and their grasps
    # differ (height, yaws, finger closure). None: on when the scene holds two or more.
    object_kind: bool | None = None

    # what π_lo's control networks read besides the attention: "full", the whole
    # observation (every object's block); "robot", the arm's and the fingers' own entries
    # only, so an action on one object looks the same whatever else stands in the scene
    motion_inputs: str = "full"
    # π_lo's attention also gives the nearest other object's offset from the action's
    # object (features.attention): with motion_inputs=robot, the one thing of the rest of
    # the scene a control network needs to keep the fingers and the carried object off it
    neighbour_input: bool = False
    # π_lo has a control network per schema and object, where one per schema serves
    # every object: robosuite's objects are one of each kind, so each object's motions
    # get the network a one-object scene's policy has (its grasps alone learn in minutes)
    object_networks: bool = False
    # π_hi also reads each object's nearness to the hand and to its target
    # (features.proximity): one number per object says which one is held or placed
    task_features: bool = False
    # the expert's first grasp yaw closes the fingers across the line to a neighbour
    # within motion.NEIGHBOUR_XY; off, it is the allowed yaw nearest the hand's whatever
    # stands beside (a grasp that refinement then fails is retried at another yaw, or
    # replanned with the other object first): what π_lo reads with motion_inputs=robot
    # cannot see the neighbour, so the rule is noise to it
    neighbour_yaw: bool = True
    # the expert's re-timed paths slow down to their last waypoint at this deceleration
    # of the fastest joint (rad/s^2; 0: full speed to the end, then a stop in one step).
    # π_lo reads positions only, so with an abrupt stop its labels near an action's end
    # jump from full speed to none: its approaches overshoot and π_hi switches in motion
    stop_decel: float = 0.0

    @property
    def kind_in_attention(self) -> bool:
        return len(self.object_names) > 1 if self.object_kind is None else bool(self.object_kind)

    @property
    def object_names(self) -> tuple[str, ...]:
        return parse_objects(self.objects)

    def validate(self) -> None:
        def bad(key: str, why: str):
            raise DomainConfigError(f"domain.{key} {why}, got {getattr(self, key)!r}")

        try:
            names = parse_objects(self.objects)
        except ValueError as exc:
            raise DomainConfigError(f"domain.objects: {exc}") from None
        if not 0.0 <= self.observation_noise < 1.0:
            bad("observation_noise", "must lie in [0, 1) (a fraction of each entry's initial range)")
        if self.robot not in ROBOTS:
            bad("robot", f"must be one of {', '.join(ROBOTS)} (the arm the paper's RoboSuite runs use)")
        for key in ("goal_sizes", "eval_goal_sizes"):
            if any(not 1 <= k <= len(names) for k in getattr(self, key)):
                bad(key, f"must lie in 1..{len(names)} (the number of objects)")
        if self.neighbour_input and len(names) < 2:
            bad("neighbour_input", "needs two or more objects (a one-object scene has no neighbour)")
        if self.motion_inputs not in MOTION_INPUTS:
            bad("motion_inputs", f"must be one of {', '.join(MOTION_INPUTS)}")
        if not 0.0 <= self.clearance <= 0.05:
            bad("clearance", "must be in [0, 0.05] m")
        if not 0.0 <= self.stop_decel <= 100.0:
            bad("stop_decel", "must be in [0, 100] rad/s^2 (0: no slowing before a path's end)")

    def for_evaluation(self) -> "RoboSuitePickPlaceConfig":
        return dataclasses.replace(self, goal_sizes=list(self.eval_goal_sizes or self.goal_sizes))

    def standard_test(self) -> "RoboSuitePickPlaceConfig":
        return dataclasses.replace(self, goal_sizes=[], eval_goal_sizes=[])
