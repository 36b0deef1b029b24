"""World state of the 2D pick-place domain and its seeded problem sampler."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.symbolic import check_object_count, object_names, target_names


def heading(theta) -> np.ndarray:
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


@dataclass
class World:
    """Poses the planner reasons about: robot (x, y, theta), object centres, what is held."""

    robot: np.ndarray  # (3,)
    obj_pos: np.ndarray  # (n, 2)
    held: int | None = None
    targets: np.ndarray = field(default_factory=lambda: geo.TARGETS.copy())  # (8, 2), the problem's layout

    @property
    def n_objects(self) -> int:
        return len(self.obj_pos)

    @property
    def names(self) -> list[str]:
        return object_names(self.n_objects)

    def index(self, name: str) -> int:
        return int(name[3:])

    def grasp_point(self, pose: np.ndarray | None = None) -> np.ndarray:
        pose = self.robot if pose is None else pose
        return pose[:2] + geo.GRASP_OFFSET * heading(pose[2])

    def copy(self) -> "World":
        return replace(self, robot=self.robot.copy(), obj_pos=self.obj_pos.copy(), targets=self.targets.copy())

    @classmethod
    def from_sim(cls, sim, targets: np.ndarray | None = None) -> "World":
        """The planner's view of a MuJoCo state (a :class:`PickPlaceSim`); the targets
        are the problem's (they are not bodies in the simulation)."""
        st = sim.state()
        t = geo.TARGETS if targets is None else targets
        return cls(st["robot_pose"].copy(), st["obj_pos"].copy(), sim.held_object(), np.array(t, dtype=np.float64))

    def obstructions(self, clearance: float = geo.ROBOT_RADIUS + geo.OBJ_RADIUS) -> frozenset[str]:
        """(obstructs x o): x's disc cuts the straight corridor the robot body would sweep
        from where it stands to its grasp pose for o. A geometric reading for monitors
        and plots; the TAMP loop learns obstructions from failed refinements instead,
        since SCO can often route around what blocks a straight line."""
        out = set()
        names, p = self.names, self.robot[:2]
        for i, o in enumerate(names):
            if i == self.held:
                continue
            d = self.obj_pos[i] - p
            dist = np.linalg.norm(d)
            if dist < 1e-9:
                continue
            end = self.obj_pos[i] - geo.GRASP_OFFSET * d / dist
            seg = end - p
            for j, x in enumerate(names):
                if j in (i, self.held):
                    continue
                s = np.clip(np.dot(self.obj_pos[j] - p, seg) / max(np.dot(seg, seg), 1e-12), 0.0, 1.0)
                if np.linalg.norm(p + s * seg - self.obj_pos[j]) < clearance:
                    out.add(f"(obstructs {x} {o})")
        return frozenset(out)

    def fluents(self) -> frozenset[str]:
        """Symbolic state read off the geometry (the task planner's Phi)."""
        names, targs = self.names, target_names()
        facts = set()
        if self.held is None:
            facts.add("(handempty)")
        else:
            facts.add(f"(holding {names[self.held]})")
            g = self.grasp_point()
            for j, t in enumerate(targs):
                if np.linalg.norm(g - self.targets[j]) <= geo.OBJ_RADIUS:
                    facts.add(f"(over {names[self.held]} {t})")
        for i, o in enumerate(names):
            if i == self.held:
                continue
            d = np.linalg.norm(self.targets - self.obj_pos[i], axis=1)
            j = int(np.argmin(d))
            if d[j] <= geo.OBJ_RADIUS:
                facts.add(f"(at {o} {targs[j]})")
        return frozenset(facts)


@dataclass
class PickPlaceProblem:
    world: World
    goal: dict[str, str]  # object -> target
    seed: int | None = None

    @property
    def x0(self) -> World:
        return self.world

    @property
    def phi0(self) -> frozenset[str]:
        return self.world.fluents()

    def goal_facts(self) -> tuple[str, ...]:
        return tuple(f"(at {o} {t})" for o, t in sorted(self.goal.items()))


def travel(poses: np.ndarray) -> float:
    """How far the robot got from the first of ``poses`` (N, 3: x, y, heading): the
    centre's displacement plus the grasp point's arc of the turn, at most over the
    window. A turn on the spot is movement; the stall watch and the failure flag
    "stood still" both read this."""
    d_centre = np.linalg.norm(poses[:, :2] - poses[0, :2], axis=1)
    d_turn = geo.GRASP_OFFSET * np.abs(np.angle(np.exp(1j * (poses[:, 2] - poses[0, 2]))))
    return float(np.max(d_centre + d_turn))


def goal_satisfied(obj_pos: np.ndarray, goal: dict[str, str], targets: np.ndarray = geo.TARGETS) -> bool:
    """Every object within its radius of its target (the paper's success test)."""
    targs = target_names()
    for o, t in goal.items():
        if np.linalg.norm(obj_pos[int(o[3:])] - targets[targs.index(t)]) > geo.OBJ_RADIUS:
            return False
    return True


def parse_goal_sizes(text: str, n_objects: int) -> tuple[int, ...]:
    """``"3"`` or ``"1,2"`` from a command line; ``""`` is every object. The error
    names the value and the bound; the command prefixes its flag and its file."""
    try:
        sizes = tuple(int(k) for k in text.split(",") if k.strip())
    except ValueError:
        raise ValueError(f"not a list of integers: {text!r}") from None
    if any(not 1 <= k <= n_objects for k in sizes):
        raise ValueError(f"{text}: sizes must lie in 1..{n_objects}")
    return sizes


def sample_problem(n_objects: int, seed: int, goal_sizes=(), targets: str = "row") -> PickPlaceProblem:
    """Objects in x in [-7, 7), y in [-6, 0), at least 2 apart; distinct random targets.

    ``goal_sizes`` (e.g. ``(1, 2, 4)``): the goal names only that many of the objects,
    the size drawn from the list (the paper's generalization test holds some sizes out
    of training); the others are obstacles. Empty: every object has a target.
    ``targets``: the target layout, a key of ``geometry.TARGET_LAYOUTS``; the rest of
    the problem does not depend on it (same seed, same scene and goal)."""
    if targets not in geo.TARGET_LAYOUTS:
        raise ValueError(f"unknown target layout {targets!r}; known: {', '.join(geo.TARGET_LAYOUTS)}")
    check_object_count(n_objects)
    rng = np.random.default_rng(seed)
    pos: list[np.ndarray] = []
    layout = geo.TARGET_LAYOUTS[targets]
    clear_of = layout if targets == "centre" else np.zeros((0, 2))  # the others lie outside the start region
    while len(pos) < n_objects:
        p = np.array([rng.uniform(*geo.START_X), rng.uniform(*geo.START_Y)])
        if all(np.linalg.norm(p - q) >= geo.MIN_OBJ_DIST for q in pos) and np.all(
            np.linalg.norm(clear_of - p, axis=1) >= geo.TARGET_START_CLEARANCE
        ):
            pos.append(p)
    obj_pos = np.array(pos)
    while True:
        robot_xy = np.array([rng.uniform(*geo.ROBOT_START_X), rng.uniform(*geo.ROBOT_START_Y)])
        if np.all(np.linalg.norm(obj_pos - robot_xy, axis=1) >= 1.5):
            break
    robot = np.array([robot_xy[0], robot_xy[1], np.pi / 2])
    picks = rng.choice(geo.N_TARGETS, size=n_objects, replace=False)
    goal = {o: target_names()[j] for o, j in zip(object_names(n_objects), picks)}
    if len(goal_sizes):
        sizes = [int(k) for k in goal_sizes]
        if not all(1 <= k <= n_objects for k in sizes):
            raise ValueError(f"goal sizes must lie in 1..{n_objects}, got {sizes}")
        k = int(rng.choice(sizes))
        keep = sorted(int(i) for i in rng.choice(n_objects, size=k, replace=False))
        goal = {f"can{i}": goal[f"can{i}"] for i in keep}
    return PickPlaceProblem(World(robot, obj_pos, targets=geo.TARGET_LAYOUTS[targets].copy()), goal, seed)
