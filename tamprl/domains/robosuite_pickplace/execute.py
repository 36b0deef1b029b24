"""Run refined plans in robosuite: each refined step's joint waypoints, re-timed and
tracked through the joint-velocity action the policies use, with the gripper's
open/close as waits; success judged by robosuite's bin test and the authors' test."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tamprl.domains.robosuite_pickplace import sim as S

# The fastest joint moves at this speed along a re-timed path (rad/s): the action tracks a
# 0.5 rad/s sine to 0.004 rad and steps at 1 rad/s to 0.19 (tools/bench_joint_tracking.py).
TRACK_SPEED = 0.8
# The normalized action's joint entries are velocities in units of this (rad/s).
ACTION_SCALE = 1.0
# Feedback (1/s) pulling the commanded velocity toward the reference where the arm lags.
FEEDBACK = 4.0
# Control steps the gripper gets to open or close, at most (robosuite's command moves 0.2
# a step). Given the fingers, a wait ends as soon as they stop (see StepProgram).
GRIPPER_STEPS = 10
# A closing wait ends once the fingers, having moved FINGERS_MOVED (m) since it began, moved
# less than FINGERS_STILL in a control step, after at least GRIPPER_MIN_STEPS of it. Then
# the next action starts from that state: a policy's π_hi learns the switch from what it
# sees (the fingers at rest on the object) instead of from a clock it cannot see. With a fixed 10-step wait, the last grasp rows and the first
# moveholding rows were the same state, and a can policy stood holding the can forever.
# An opening hand keeps its 10 steps: it opens slowly (0.2-0.3 mm a step, so each row is a
# new state) and a retreat before it is open drags the object out of the bin.
FINGERS_STILL = 3e-4
FINGERS_MOVED = 1e-3
GRIPPER_MIN_STEPS = 3
# Extra steps a step may take to settle on its last waypoint, and how close is arrived (rad).
SETTLE_STEPS = 15
ARRIVED = 0.01


def retime(waypoints: np.ndarray, dt: float, speed: float = TRACK_SPEED, decel: float = 0.0) -> np.ndarray:
    """The (T, 7) joint waypoints as a reference at every control step: each segment
    takes as many steps as its largest joint change needs at ``speed``. With ``decel``
    (rad/s^2) the same path at the same speeds is slowed at the end so that it stops at
    the last waypoint: there, the fastest joint's speed is at most sqrt(2 decel left), a
    function of the distance left (measured by the largest joint change)."""
    out = [np.asarray(waypoints[0], float)]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / (speed * dt))))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    ref = np.array(out)
    if decel <= 0.0 or len(ref) < 2:
        return ref
    step = np.max(np.abs(np.diff(ref, axis=0)), axis=1)
    ref = ref[np.r_[True, step > 1e-12]]  # a repeated waypoint's pause ends nowhere
    step = step[step > 1e-12]
    along = np.r_[0.0, np.cumsum(step)]
    total = along[-1]
    # a few dozen steps a path: the loop is the executor's, once per refined step, not SCO's
    s, ss = 0.0, [0.0]
    while total - s > 1e-9:
        i = min(int(np.searchsorted(along, s, side="right")) - 1, len(step) - 1)
        s = min(total, s + min(step[i], dt * np.sqrt(2.0 * decel * (total - s))))
        ss.append(s)
    ss[-1] = total
    return np.stack([np.interp(ss, along, ref[:, j]) for j in range(ref.shape[1])], axis=1)


class StepProgram:
    """The controls of one refined step: follow the re-timed waypoints; where the
    gripper command changes, stand still while it opens or closes."""

    def __init__(self, traj: np.ndarray, dt: float, decel: float = 0.0):
        self.dt = dt
        grip = traj[:, 7]
        # segments between gripper changes: (joint reference, gripper command, then wait)
        self.phases: list[tuple[np.ndarray, float]] = []
        start = 0
        for t in range(1, len(traj)):
            if grip[t] != grip[t - 1]:
                self.phases.append((retime(traj[start: t + 1, :7], dt, decel=decel), float(grip[t - 1])))
                self.phases.append((np.repeat(traj[t:t + 1, :7], GRIPPER_STEPS, axis=0), float(grip[t])))
                start = t
        self.phases.append((retime(traj[start:, :7], dt, decel=decel), float(grip[-1])))
        self.waits = {2 * i + 1 for i in range(len(self.phases) // 2)}  # the phases that are gripper waits
        self.phase, self.k, self.settle = 0, 0, 0
        self.final = traj[-1, :7]
        self.done = False
        self._fingers: np.ndarray | None = None
        self._wait_start: np.ndarray | None = None  # the fingers when the current wait began

    @property
    def target(self) -> np.ndarray:
        ref, _ = self.phases[self.phase]
        return ref[min(self.k, len(ref) - 1)]

    def command(self, q: np.ndarray, fingers: np.ndarray | None = None) -> np.ndarray | None:
        """(joint velocities, gripper) for the arm at ``q``, or None when done. With the
        finger positions, a gripper wait ends when they come to rest."""
        last, self._fingers = self._fingers, None if fingers is None else np.asarray(fingers, float)
        while True:
            ref, g = self.phases[self.phase]
            if self.phase in self.waits and g > 0 and self._fingers is not None:  # a closing hand
                if self.k == 0:
                    self._wait_start = self._fingers
                elif (last is not None and self.k >= GRIPPER_MIN_STEPS
                      and np.max(np.abs(self._fingers - self._wait_start)) > FINGERS_MOVED
                      and np.max(np.abs(self._fingers - last)) < FINGERS_STILL):
                    self.k = len(ref) - 1  # the fingers moved and are at rest: the wait is over
            if self.k < len(ref) - 1:
                v = (ref[self.k + 1] - ref[self.k]) / self.dt + FEEDBACK * (ref[self.k] - q)
                self.k += 1
                return np.r_[v, g]
            if self.phase + 1 < len(self.phases):
                self.phase, self.k = self.phase + 1, 0
                continue
            # the last waypoint: settle on it
            if np.max(np.abs(self.final - q)) < ARRIVED or self.settle >= SETTLE_STEPS:
                self.done = True
                return None
            self.settle += 1
            return np.r_[FEEDBACK * (self.final - q), g]


def normalized(cmd: np.ndarray) -> np.ndarray:
    """(velocities rad/s, gripper) -> the env's action in [-1, 1]."""
    return np.r_[np.clip(cmd[:7] / ACTION_SCALE, -1.0, 1.0), 1.0 if cmd[7] > 0 else -1.0]


def robosuite_action(adapter: S.JointVelocityAction, action: np.ndarray) -> np.ndarray:
    """The env's normalized action -> robosuite's action vector."""
    return adapter(np.asarray(action[:7], float) * ACTION_SCALE, float(action[7]))


@dataclass
class Execution:
    success: bool  # robosuite's own bin test over the goal's objects
    within_12cm: bool  # the authors' test
    control_steps: int
    message: str = ""
    final_obj_pos: dict = field(default_factory=dict)
    frames: list = field(default_factory=list, repr=False)

    @property
    def measures(self) -> dict:
        """What ``tamprl plan --json`` reports beside ``executed_success``."""
        return {"within_12cm": self.within_12cm}


def goal_success(env, goal) -> tuple[bool, bool]:
    """(robosuite's bin test, the authors' 0.12 m test), over the objects ``goal`` names."""
    env._check_success()  # fills env.objects_in_bins
    in_bins = all(env.objects_in_bins[S.OBJECT_NAMES.index(o)] for o in goal)
    near = all(np.all(np.abs(S.object_pose(env, o)[0] - S.object_target(env, o)) < 0.12) for o in goal)
    return bool(in_bins), bool(near)


def execute_steps(env, steps, goal, render=None, max_steps: int = 100000, decel: float = 0.0) -> Execution:
    """Track each refined step in ``env`` (already reset to the problem's scene);
    ``decel``: the paths' slowing before their ends (``domain.stop_decel``)."""
    adapter = S.JointVelocityAction.for_env(env)
    dt = 1.0 / env.control_freq
    n = 0
    frames = []
    for step in steps:
        prog = StepProgram(step.traj, dt, decel)
        while n < max_steps:
            cmd = prog.command(S.arm_q(env), S.gripper_q(env))
            if cmd is None:
                break
            env.step(robosuite_action(adapter, normalized(cmd)))
            n += 1
            if render is not None:
                frames.append(render(env))
    ok, near = goal_success(env, goal)
    final = {o: S.object_pose(env, o)[0].tolist() for o in S.active_objects(env)}
    msg = "" if ok else "not every goal object ended in its compartment (robosuite's bin test)"
    return Execution(ok, near, n, msg, final, frames)
