"""The recipe's ``domain:`` section for 2D pick-place (``name: pickplace2d``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

from tamprl.domains.base import DomainConfig, DomainConfigError
from tamprl.domains.pickplace2d import geometry as geo

INPUT_SCALES = ("per-entry", "uniform")
MOTION_INPUTS = ("all", "relative")
TASK_INPUTS = ("all", "relative")
REWARDS = ("progress", "shaped")


@dataclass
class PickPlace2DConfig(DomainConfig):
    weight_keys: ClassVar[tuple[str, ...]] = ("objects", "input_scale", "obstacles", "motion_inputs", "task_inputs",
                                              "target_prior", "held_proximity", "goal_proximity")

    objects: int = 1  # cans to move, 1 to geometry.MAX_OBJECTS
    # target layout (geometry.TARGET_LAYOUTS); "edges" is the moved-targets test
    targets: str = "row"
    # Goals that name only this many of the objects, drawn per problem (empty: all).
    # Training on [1, 2, 4] and evaluating on [3] is the paper's held-out-goal test.
    goal_sizes: list[int] = field(default_factory=list)
    eval_goal_sizes: list[int] = field(default_factory=list)  # validation goal sizes (empty: goal_sizes)
    # How far beyond touching plans keep the robot and gripper off obstacles (world
    # units). A policy imitating the plans tracks them less closely than MuJoCo's
    # controller does: a wider margin leaves it room.
    clearance: float = 0.05
    reward: str = "progress"  # or "shaped": the RL baselines' dense reward (see PickPlace2DEnv)
    # How observations are normalized: "uniform" (everything x0.1: every shipped
    # checkpoint) or "per-entry" (positions x0.1, flags and one-hots as they are).
    input_scale: str = "uniform"
    # π_lo's view of obstacles: the attention adds this many nearest other objects, seen
    # from the grasp point (features.obstacle_features).
    obstacles: int = 0
    # What π_lo reads besides the attention: "all" (observation and LIDAR) or
    # "relative" (the heading and the gripper flag: no position, so targets moved at
    # test time look like those of training).
    motion_inputs: str = "all"
    # What π_hi reads: "all" or "relative" (no position: the robot, objects and targets
    # only relative to one another, features.relative_progress).
    task_inputs: str = "all"
    # A held object the goal names goes to its goal target: π_hi acts so at any logits
    # (features.held_target_rule) and its logits get a fixed bias there (features.target_prior).
    target_prior: bool = False
    # π_hi also reads the held object's distance to its goal target in units of the
    # transfer postcondition (features.held_proximity).
    held_proximity: bool = False
    # π_hi also reads every goal object's distance to its target in those units
    # (features.goal_proximity): which objects are done, at any target layout.
    goal_proximity: bool = False

    def validate(self) -> None:
        def bad(key: str, why: str):
            raise DomainConfigError(f"domain.{key} {why}, got {getattr(self, key)!r}")

        if not 1 <= self.objects <= geo.MAX_OBJECTS:
            bad("objects", f"must be 1 to {geo.MAX_OBJECTS} (pickplace2d's cans)")
        if self.targets not in geo.TARGET_LAYOUTS:
            bad("targets", f"must be one of {', '.join(geo.TARGET_LAYOUTS)}")
        for key in ("goal_sizes", "eval_goal_sizes"):
            if any(not 1 <= k <= self.objects for k in getattr(self, key)):
                bad(key, f"must lie in 1..objects ({self.objects})")
        if not 0.0 <= self.clearance < geo.MAX_CLEARANCE:
            bad("clearance", f"must be in [0, {geo.MAX_CLEARANCE}) (at {geo.MAX_CLEARANCE} a place beside a "
                             "filled neighbour target no longer refines)")
        for key, known in (("reward", REWARDS), ("input_scale", INPUT_SCALES), ("motion_inputs", MOTION_INPUTS),
                           ("task_inputs", TASK_INPUTS)):
            if getattr(self, key) not in known:
                bad(key, f"must be one of {', '.join(known)}")
        if not 0 <= self.obstacles <= 4:
            bad("obstacles", "must be an integer from 0 to 4 (nearest other objects π_lo sees)")

    def for_evaluation(self) -> "PickPlace2DConfig":
        return dataclasses.replace(self, goal_sizes=list(self.eval_goal_sizes or self.goal_sizes))

    def standard_test(self) -> "PickPlace2DConfig":
        """Full goals on the default target row (the paper's table), whatever training saw."""
        return dataclasses.replace(self, goal_sizes=[], eval_goal_sizes=[], targets="row")

    def check_policy_kind(self, kind: str) -> None:
        base = PickPlace2DConfig()
        shaping = [k for k in ("obstacles", "motion_inputs", "task_inputs", "target_prior", "held_proximity",
                               "goal_proximity") if getattr(self, k) != getattr(base, k)]
        if kind != "hierarchical" and shaping:
            raise DomainConfigError(f"domain.{shaping[0]} {getattr(self, shaping[0])!r} shapes π_lo or π_hi, which "
                                    f"only policy.kind 'hierarchical' has (got {kind!r})")
        if kind == "gaussian" and self.input_scale != "uniform":
            raise DomainConfigError(f"domain.input_scale {self.input_scale!r}: the gaussian (PPO) policy scales its "
                                    "inputs uniformly; leave it at 'uniform'")

    @staticmethod
    def from_legacy_recipe(data: dict) -> dict:
        """A recipe mapping from before the ``domain:`` section (every shipped
        checkpoint's): ``objects``, ``env.targets/goal_sizes/reward``,
        ``eval.goal_sizes``, ``planner.clearance`` and the 2D ``policy`` flags move in."""
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
        section = {"name": data.pop("domain")}
        if "objects" in data:
            section["objects"] = data.pop("objects")
        moves = {"env": ("targets", "goal_sizes", "reward"), "planner": ("clearance",),
                 "policy": ("input_scale", "obstacles", "motion_inputs", "task_inputs", "target_prior",
                            "held_proximity", "goal_proximity")}
        for part, names in moves.items():
            for name in names:
                if name in data.get(part, {}):
                    section[name] = data[part].pop(name)
        if "goal_sizes" in data.get("eval", {}):
            section["eval_goal_sizes"] = data["eval"].pop("goal_sizes")
        if not data.get("planner"):
            data.pop("planner", None)
        data["domain"] = section
        return data
