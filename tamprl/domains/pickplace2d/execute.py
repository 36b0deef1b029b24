"""Run refined plans in MuJoCo: the per-step control program of each abstract action,
shared by the plan executor and the expert policy, and the goal judged from the
simulator state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamprl.domains.pickplace2d.domain import parse_action
from tamprl.domains.pickplace2d.geometry import GRASP_OFFSET, TARGETS
from tamprl.domains.pickplace2d.predicates import STANDOFF
from tamprl.domains.pickplace2d.sim import PickPlaceSim, Tracker, hold_command, retime
from tamprl.domains.pickplace2d.world import PickPlaceProblem, goal_satisfied

GRIPPER_STEPS = 5  # control steps spent closing or opening the gripper
# Distance (and heading, rad) at which a tracked path counts as done, per schema: a
# grasp needs the object centred between the fingers; a transfer's path end only hands
# over to the servo below when the object is not yet over its target.
ARRIVAL_TOL = {"moveto-and-grasp": 0.05, "transfer": 0.12, "place-and-retreat": 0.1}
# A transfer also ends as soon as its postcondition holds: the carried object's centre
# within this distance of the target's. The switch to "place" is then a function of
# what π_hi observes, not of where the re-timed reference happens to be, so a π_lo
# that arrives with a slightly different heading still gets "place" (paper, appendix A:
# an abstract action runs until its postconditions hold).
TRANSFER_DONE_TOL = 0.1
# A transfer whose tracked path has ended (arrived, or the reference ran out) with the
# object still off its target servos the object onto it: at most SERVO_STEPS steps,
# and only from within SERVO_RANGE. The object sits up to ~0.25 along the jaws from the
# grasp point and DART noise leaves the robot behind its reference, so on the path's
# end alone a third of noisy 5-object transfers handed over to place with the object
# more than TRANSFER_DONE_TOL off (under 1% with the servo: tools/transfer_switches.py
# --expert 30 [--no-servo]). The expert then labelled "place"
# where the exploration monitor, judging by the postcondition, called the switch
# premature; our reading (not measured) is that π_lo then learned to stop where
# neither policy switches, the 5-object "stuck in transfer" failures.
# tests/test_collection.py holds the switch to the postcondition.
SERVO_STEPS = 15
SERVO_RANGE = 0.5
# Likewise a place-and-retreat ends once the gripper has backed off this close to its
# full standoff from the released object: "retreated" is then visible in the state.
RETREAT_DONE_TOL = 0.15


def postcondition_holds(name: str, obj: int, target: np.ndarray | None, pose: np.ndarray,
                        obj_pos: np.ndarray) -> bool:
    """Whether a transfer (object ``obj`` over ``target``) or a place-and-retreat (the
    gripper backed off from ``obj``) is done, read off the state. The executor, the
    expert and the policy rollouts of motion feedback all judge actions by this."""
    o = np.asarray(obj_pos)[obj]
    if name == "transfer":
        return float(np.hypot(*(o - target))) < TRANSFER_DONE_TOL
    if name == "place-and-retreat":
        grasp = pose[:2] + GRASP_OFFSET * np.array([np.cos(pose[2]), np.sin(pose[2])])
        return float(np.hypot(*(grasp - o))) > STANDOFF - RETREAT_DONE_TOL
    return False


class ActionProgram:
    """Controls for one refined action, one control step at a time.

    moveto-and-grasp: track the path with the gripper open, then close it;
    transfer: track with the gripper closed; place-and-retreat: open, then back off.
    """

    def __init__(self, action: str, traj: np.ndarray, targets: np.ndarray = TARGETS):
        """``targets``: the problem's target layout (for a transfer's postcondition)."""
        self.action = action
        name, args = parse_action(action)
        self.tol = ARRIVAL_TOL[name]
        # what the postcondition check needs: the object, and for a transfer its target
        self._name = name
        self._obj = int(args[0][3:])
        self._target = np.asarray(targets)[int(args[1][4:])] if name == "transfer" else None
        self.phases: list[tuple] = []
        if name == "place-and-retreat":
            self.phases.append(("grip", False, GRIPPER_STEPS))
        self.phases.append(("track", traj, name == "transfer"))
        if name == "moveto-and-grasp":
            self.phases.append(("grip", True, GRIPPER_STEPS))
        self._phase = -1
        self._servo_left = SERVO_STEPS if name == "transfer" else 0
        self._tracker: Tracker | None = None
        self._hold: np.ndarray | None = None
        self._left = 0
        self.target: np.ndarray | None = None  # reference pose after the next step

    def _next_phase(self, pose: np.ndarray) -> bool:
        self._phase += 1
        if self._phase >= len(self.phases):
            return False
        kind, arg, closed = self.phases[self._phase]
        if kind == "track":
            self._tracker = Tracker(retime(arg, pose), closed)
        else:
            self._tracker, self._hold, self._left, self._closed = None, pose.copy(), arg, closed
        return True

    @property
    def done(self) -> bool:
        return self._phase >= len(self.phases)

    def _arrived(self, pose: np.ndarray) -> bool:
        """The tracked path's end is reached (ARRIVAL_TOL): the phase ends there
        rather than after the re-timed tail. Otherwise the last slow steps of a transfer
        and the first step of the place look the same but carry different labels, and
        an imitating π_hi learns never to switch."""
        end = self._tracker.refs[-1]
        return (
            self._tracker.steps > 0
            and float(np.hypot(*(end[:2] - pose[:2]))) < self.tol
            and abs(float((end[2] - pose[2] + np.pi) % (2 * np.pi) - np.pi)) < self.tol
        )

    def _postcondition(self, pose: np.ndarray, obj_pos: np.ndarray | None) -> bool:
        """Checked while tracking: transfer, the object over its target; place-and-retreat
        (after the gripper opened), the gripper backed off from the object."""
        return obj_pos is not None and postcondition_holds(self._name, self._obj, self._target, pose, obj_pos)

    def _needs_servo(self, pose: np.ndarray, obj_pos: np.ndarray | None) -> bool:
        """The object is off its target, but near it (the caller: a transfer whose path is done)."""
        if obj_pos is None or self._postcondition(pose, obj_pos):
            return False
        return float(np.hypot(*(np.asarray(obj_pos)[self._obj] - self._target))) < SERVO_RANGE

    def command(self, pose: np.ndarray, obj_pos: np.ndarray | None = None) -> np.ndarray | None:
        """The next control, or None when the action is finished. ``obj_pos`` (n, 2)
        lets an action end on its postcondition."""
        while True:
            if self._phase >= 0 and self._tracker is not None and not self._tracker.done:
                if not self._arrived(pose) and not self._postcondition(pose, obj_pos):
                    self.target = self._tracker.target
                    return self._tracker.command(pose)
                self._tracker.steps = self._tracker.total  # arrived: end the phase
            if self._servo_left > 0 and self._tracker is not None and self._needs_servo(pose, obj_pos):
                self._servo_left -= 1
                # the robot translated by the object's error, heading kept: the held object follows
                self.target = np.r_[pose[:2] + (self._target - obj_pos[self._obj]), pose[2]]
                return hold_command(self.target, pose, True)
            if self._phase >= 0 and self._tracker is None and self._left > 0:
                self._left -= 1
                self.target = self._hold
                return hold_command(self._hold, pose, self._closed)
            if not self._next_phase(pose):
                return None


@dataclass
class Execution:
    success: bool
    control_steps: int
    max_tracking_error: float
    final_obj_pos: np.ndarray
    message: str = ""


def _pose(sim: PickPlaceSim) -> np.ndarray:
    return sim.state()["robot_pose"]


def execute_plan(problem: PickPlaceProblem, steps, sim: PickPlaceSim | None = None) -> Execution:
    """Run every refined action's program in MuJoCo; success is read off the simulator."""
    world = problem.world
    sim = sim or PickPlaceSim(world.n_objects)
    sim.reset(world.robot, world.obj_pos, gripper_closed=False)
    n_steps, err = 0, 0.0
    message = ""
    for step in steps:
        program = ActionProgram(step.action, step.traj, world.targets)
        while (cmd := program.command(_pose(sim), sim.state()["obj_pos"])) is not None:
            sim.step(cmd)
            n_steps += 1
            e = program.target - _pose(sim)
            err = max(err, float(np.hypot(e[0], e[1])))
        name, args = parse_action(step.action)
        if name == "moveto-and-grasp":
            held = sim.held_object()
            if held != int(args[0][3:]):
                message = message or f"{step.action}: gripper closed on {held!r}, not {args[0]}"
    obj = sim.state()["obj_pos"]
    ok = goal_satisfied(obj, problem.goal, world.targets)
    if not ok and not message:
        message = "goal not reached in simulation"
    return Execution(ok, n_steps, err, obj, "" if ok else message)
