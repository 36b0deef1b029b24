"""The planner's state of a RoboSuite pick-place scene and its seeded problems."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.kinematics import quat_to_mat


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """A rotation matrix -> wxyz quaternion (w >= 0)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=np.float64).ravel())
    return q if q[0] >= 0 else -q


def yaw_of(R: np.ndarray) -> float:
    """Rotation about z of a frame's x axis."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


@dataclass
class World:
    """What the planner reasons about: the arm's joints and the gripper command
    (``robot``: 7 + 1, -1 open, +1 closed), each object's pose, what is held and how
    (the object's pose in the grip-site frame)."""

    names: tuple[str, ...]
    robot: np.ndarray  # (8,)
    obj_pos: np.ndarray  # (n, 3) body origins
    obj_quat: np.ndarray  # (n, 4) wxyz
    held: int | None = None
    grip: np.ndarray | None = None  # (4, 4) object in the grip-site frame while held
    # the object a ``moveto`` has brought the open hand over, until it is grasped: a plan
    # that then fails to grasp it replans from before the approach (``is_stable``)
    approached: int | None = None
    targets: np.ndarray = field(default=None)  # (n, 3), the compartment marks

    def __post_init__(self):
        if self.targets is None:
            self.targets = np.array([scene.TARGETS[o] for o in self.names])

    @property
    def n_objects(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def copy(self) -> "World":
        return replace(self, robot=self.robot.copy(), obj_pos=self.obj_pos.copy(), obj_quat=self.obj_quat.copy(),
                       grip=None if self.grip is None else self.grip.copy(), targets=self.targets.copy())

    def object_box(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(centre, rotation, half-sizes) of object i's bounding box."""
        name = self.names[i]
        R = quat_to_mat(self.obj_quat[i])
        return self.obj_pos[i] + R[:, 2] * scene.OBJECT_BOX_Z[name], R, scene.OBJECT_HALF[name]

    def fluents(self, near: str | None = None) -> frozenset[str]:
        """The symbolic state read off the poses. ``near``: the object the gripper hangs
        over (the kinematic test lives with the domain, which has the arm's model)."""
        facts = set()
        if self.held is None:
            facts.add("(handempty)")
            if near is not None:
                facts.add(f"(near {near})")
        else:
            facts.add(f"(holding {self.names[self.held]})")
            t = self.targets[self.held]
            if np.all(np.abs(self.obj_pos[self.held, :2] - t[:2]) < 0.02):
                facts.add(f"(over-target {self.names[self.held]})")
        for i, o in enumerate(self.names):
            if i != self.held and scene.in_compartment(o, self.obj_pos[i]):
                facts.add(f"(at-target {o})")
        return frozenset(facts)


@dataclass
class RoboSuiteProblem:
    world: World
    goal: tuple[str, ...]  # the objects that must reach their compartments
    seed: int | None = None

    @property
    def x0(self) -> World:
        return self.world

    def goal_facts(self) -> tuple[str, ...]:
        return tuple(f"(at-target {o})" for o in self.goal)
