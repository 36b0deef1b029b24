"""Run a refined plan in MuJoCo and judge the goal from the simulator state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamprl.domains.pickplace2d.domain import parse_action
from tamprl.domains.pickplace2d.sim import PickPlaceSim
from tamprl.domains.pickplace2d.world import PickPlaceProblem, goal_satisfied

GRIPPER_STEPS = 5  # control steps spent closing or opening the gripper


@dataclass
class Execution:
    success: bool
    control_steps: int
    max_tracking_error: float
    final_obj_pos: np.ndarray
    end_poses: np.ndarray  # (actions + 1, 3) robot pose at the start and after each action
    message: str = ""


def execute_plan(problem: PickPlaceProblem, steps, sim: PickPlaceSim | None = None) -> Execution:
    """Track each refined trajectory with the gripper schedule its schema implies."""
    world = problem.world
    sim = sim or PickPlaceSim(world.n_objects)
    sim.reset(world.robot, world.obj_pos, gripper_closed=False)
    n_steps, err = 0, 0.0
    poses = [sim.state()["robot_pose"].copy()]
    message = ""
    for step in steps:
        name, args = parse_action(step.action)
        if name == "place-and-retreat":
            sim.actuate_gripper(False, GRIPPER_STEPS)
            n_steps += GRIPPER_STEPS
        out = sim.track(step.traj, gripper_closed=(name == "transfer"))
        n_steps += out["steps"]
        err = max(err, out["max_tracking_error"])
        if name == "moveto-and-grasp":
            sim.actuate_gripper(True, GRIPPER_STEPS)
            n_steps += GRIPPER_STEPS
            held = sim.held_object()
            if held != int(args[0][3:]):
                message = message or f"{step.action}: gripper closed on {held!r}, not {args[0]}"
        poses.append(sim.state()["robot_pose"].copy())
    obj = sim.state()["obj_pos"]
    ok = goal_satisfied(obj, problem.goal)
    if not ok and not message:
        message = "goal not reached in simulation"
    return Execution(ok, n_steps, err, obj, np.array(poses), "" if ok else message)
