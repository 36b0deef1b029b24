"""Why a learned policy's 2D episode failed, read off its rollout.

Success rates say how often; these categories say where to look: a task policy that
flips between abstract actions (a decision boundary the motion leaves it on), one
schema that never reaches its postcondition (a motion failure), an object knocked
out of place by the robot or by the object it carries, an object picked up again
after it was placed, a robot that ends the episode standing still, or an object
carried toward a target its goal does not name (π_hi's target slot).
"""

from __future__ import annotations

import numpy as np

from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.execute import TRANSFER_DONE_TOL
from tamprl.domains.pickplace2d.features import SCHEMA_INDEX, SCHEMA_NAMES
from tamprl.domains.pickplace2d.symbolic import target_names
from tamprl.domains.pickplace2d.world import travel
from tamprl.evaluation import EpisodeTrace

DITHER_WINDOW = 60  # steps at the end of the episode that are checked for flipping
DITHER_SWITCHES = 10  # changes of (schema, parameters) in that window that count as dithering
STUCK_STEPS = 60  # an abstract action still running after this many steps at the end is stuck
PUSH_STEP = 0.02  # an object not held that moves this far in one step was pushed
PUSHED_TOTAL = 0.5  # total pushed displacement that counts as knocking it out of place
# The robot within STILL_DISTANCE (centre plus the grasp point's turn) over the last
# STILL_STEPS steps stood still: what the exploration node's stall watch catches with
# the 5-object recipes' stall_steps: 20 and the default stall_distance.
STILL_STEPS = 20
STILL_DISTANCE = 0.05

CATEGORIES = ("dithering", *(f"stuck in {s}" for s in SCHEMA_NAMES), "slow")
FLAGS = ("pushed", "regrasped a placed object", "stood still at the end", "carried an object to a wrong target")
# What the TAMP solver makes of a failed episode's end state (``replan``): whether the
# teacher could show the way out there, or the state is a dead end for it too.
REPLAN_OUTCOMES = ("solved and executed", "solved, execution fails", "no task plan", "refinement fails",
                   "budget spent")
# TAMPSolution.failure -> outcome
_UNSOLVED = {"task planner": REPLAN_OUTCOMES[2], "refinement": REPLAN_OUTCOMES[3],
             "time budget": REPLAN_OUTCOMES[4], "replan budget": REPLAN_OUTCOMES[4]}
# A stuck transfer is one policy's fault or the other's: the object is at its target
# (the postcondition holds) and π_hi never switches to place, or π_lo stopped short.
TRANSFER_DETAILS = ("at the target, no switch to place", "stopped short of the target")


def classify(trace: EpisodeTrace, problem, n_objects: int) -> dict:
    """One failed episode of the hierarchical policy: its category (one of
    :data:`CATEGORIES`), the :data:`FLAGS` that hold, the abstract-action runs at the
    end (what it was doing) and, for a stuck transfer, which of
    :data:`TRANSFER_DETAILS` it is and the carried object's distance to the
    transfer's target."""
    task, params = trace.task, trace.params
    choice = [(int(t), *map(int, p)) for t, p in zip(task, params)]
    runs: list[list] = []  # [choice, length]
    for c in choice:
        if runs and runs[-1][0] == c:
            runs[-1][1] += 1
        else:
            runs.append([c, 1])
    tail = choice[-DITHER_WINDOW:]
    switches = sum(a != b for a, b in zip(tail, tail[1:]))
    if switches >= DITHER_SWITCHES:
        category = "dithering"
    elif runs[-1][1] >= STUCK_STEPS:
        category = f"stuck in {SCHEMA_NAMES[runs[-1][0][0]]}"
    else:
        category = "slow"

    obs = trace.obs
    obj = obs[:, 5 : 5 + 2 * n_objects].reshape(len(obs), n_objects, 2)
    held = obs[:, 5 + 2 * n_objects : 5 + 3 * n_objects] > 0.5
    step = np.linalg.norm(np.diff(obj, axis=0), axis=-1)  # (T, n)
    free = ~held[:-1] & ~held[1:]
    pushed = ((step > PUSH_STEP) & free) * step
    targets = problem.world.targets
    names = target_names()
    placed = np.zeros((len(obs), n_objects), bool)
    for o, t in problem.goal.items():
        i = int(o[3:])
        placed[:, i] = np.linalg.norm(obj[:, i] - targets[names.index(t)], axis=-1) <= geo.OBJ_RADIUS
    regrasp = (held[1:] & ~held[:-1] & placed[:-1]).any()
    flags = []
    if pushed.sum(0).max(initial=0.0) > PUSHED_TOTAL:
        flags.append("pushed")
    if regrasp:
        flags.append("regrasped a placed object")
    end = obs[-STILL_STEPS - 1 :]
    poses = np.column_stack([end[:, :2], np.arctan2(end[:, 3], end[:, 2])])  # obs carry cos, sin of the heading
    if len(obs) > STILL_STEPS and travel(poses) < STILL_DISTANCE:
        flags.append("stood still at the end")
    # π_hi's target slot: a transfer that ran (STUCK_STEPS or more) toward a target
    # other than the goal's for that object
    transfer = SCHEMA_INDEX["transfer"]
    if any(c[0] == transfer and k >= STUCK_STEPS and problem.goal.get(f"can{c[1]}") != names[c[2]] for c, k in runs):
        flags.append("carried an object to a wrong target")
    detail, gap = None, None
    if category == "stuck in transfer":
        _, o, t = runs[-1][0]
        gap = float(np.linalg.norm(obj[-1, o] - targets[t]))
        detail = TRANSFER_DETAILS[0] if gap < TRANSFER_DONE_TOL else TRANSFER_DETAILS[1]
    return {"category": category, "flags": flags, "switches_at_end": int(switches),
            "detail": detail, "gap_to_target": gap,
            "last_runs": [(SCHEMA_NAMES[c[0]], list(c[1:]), n) for c, n in runs[-4:]],
            "placed_at_end": int(placed[-1].sum()), "goal_objects": len(problem.goal)}


def replan(trace: EpisodeTrace, problem, n_objects: int, solver) -> str:
    """One of :data:`REPLAN_OUTCOMES`: the TAMP solver asked for a plan from where the
    failed episode ended (its last observation, the problem's goal and target layout),
    and the plan run in MuJoCo. Relabelling a state (the exploration node's requests)
    can only teach π_lo where this solves."""
    from tamprl.domains.pickplace2d.env import decode_world
    from tamprl.domains.pickplace2d.world import PickPlaceProblem
    from tamprl.tamp.run import solve_and_execute

    world = decode_world(trace.obs[-1], n_objects)
    world.targets = np.array(problem.world.targets, dtype=np.float64)
    run = solve_and_execute(solver, PickPlaceProblem(world, dict(problem.goal), problem.seed), problem.seed)
    if run.solution.solved:
        return REPLAN_OUTCOMES[0] if run.execution.success else REPLAN_OUTCOMES[1]
    return _UNSOLVED[run.solution.failure]
