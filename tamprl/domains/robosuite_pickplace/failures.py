"""Why a RoboSuite policy's episode failed, read off its trace (``EpisodeTrace``).

A success rate says how often; these say where to look. The category is what the
episode ended in: π_hi flipping between abstract actions, one action that never
reached its postcondition (``stuck in grasp``: and how far the hand stood from the
grasp point, how far the fingers had closed), or a policy that was only slow. The
flags say what happened on the way: an object dropped, knocked over, or taken from
its target again, and π_hi changing its mind about which object to approach.
"""

from __future__ import annotations

import numpy as np

from tamprl.domains.robosuite_pickplace import features as F
from tamprl.domains.robosuite_pickplace import scene
from tamprl.domains.robosuite_pickplace.domain import CLOSED_GAP, HELD_DIST  # the monitor's own tests of a held object
from tamprl.domains.robosuite_pickplace.symbolic import SCHEMA_NAMES
from tamprl.evaluation import EpisodeTrace

DITHER_WINDOW = 60  # steps at the end of the episode that are checked for flipping
DITHER_SWITCHES = 10  # changes of abstract action in that window that count as flipping
STUCK_STEPS = 60  # an abstract action still running after this many steps at the end is stuck
# An object this close to its compartment's centre in xy (m), and not in the hand, is
# placed: a compartment is about 0.2 x 0.25 m, its objects 3-8 cm wide.
PLACED_XY = 0.06
TOPPLED_TILT = np.deg2rad(30.0)  # an object turned further than this off the vertical it started at

CATEGORIES = ("flipping", *(f"stuck in {s}" for s in SCHEMA_NAMES), "slow")
FLAGS = ("dropped an object", "knocked an object over", "took a placed object away", "changed the object to approach")


def _states(trace: EpisodeTrace, n_objects: int, arm) -> dict[str, np.ndarray]:
    """Per-step object positions, tilts, held and placed flags, from the observations
    and the arm's forward kinematics (the site pose is not in the observation)."""
    obs = np.asarray(trace.obs, np.float64)
    site_p, site_R = arm.site(obs[:, F.ARM])
    site_p, site_R = np.asarray(site_p).reshape(-1, 3), np.asarray(site_R).reshape(-1, 3, 3)
    pos = np.empty((len(obs), n_objects, 3))
    rot = np.empty((len(obs), n_objects, 3, 3))
    for t in range(len(obs)):  # decode_objects is per state; a trace is a few hundred steps
        pos[t], rot[t] = F.decode_objects(obs[t], n_objects, site_p[t], site_R[t])
    # a body frame need not have z up (the milk's does not), so the tilt is the turn of
    # the world's vertical since the start, when every object stands upright
    turn = np.einsum("tnij,nkj->tnik", rot, rot[0])  # R_t R_0^T
    tilt = np.arccos(np.clip(turn[:, :, 2, 2], -1.0, 1.0))
    per = obs[:, F.OBJECTS_START:].reshape(len(obs), n_objects, F.PER_OBJECT)
    closed = (obs[:, 7] - obs[:, 8]) < CLOSED_GAP
    near_hand = np.linalg.norm(pos - site_p[:, None], axis=2) < HELD_DIST
    held = closed[:, None] & near_hand & (pos[:, :, 2] > pos[:1, :, 2] + 0.02)  # lifted, in the closed hand
    placed = (np.linalg.norm(per[:, :, 9:11], axis=2) < PLACED_XY) & ~held
    return {"site": site_p, "pos": pos, "tilt": tilt, "held": held, "placed": placed,
            "gap": obs[:, 7] - obs[:, 8]}


def _runs(task: np.ndarray, obj: np.ndarray) -> list[tuple[int, int, int]]:
    """(schema, object, steps) of each stretch of one abstract action, in order."""
    out: list[tuple[int, int, int]] = []
    for s, o in zip(task.tolist(), obj.tolist()):
        if out and out[-1][:2] == (s, o):
            out[-1] = (s, o, out[-1][2] + 1)
        else:
            out.append((s, o, 1))
    return out


def classify(trace: EpisodeTrace, problem, objects: tuple[str, ...], arm) -> dict:
    """One failed episode's category, flags and the figures behind them."""
    n = len(objects)
    task = np.asarray(trace.task, int)
    obj = np.asarray(trace.params, int).reshape(len(task), -1)[:, 0]
    runs = _runs(task, obj)
    st = _states(trace, n, arm)
    goal = [objects.index(o) for o in problem.goal]
    end = len(task)
    window = list(zip(task[-DITHER_WINDOW:], obj[-DITHER_WINDOW:]))
    switches = sum(a != b for a, b in zip(window, window[1:]))
    last_s, last_o, last_k = runs[-1]
    if switches >= DITHER_SWITCHES:
        category = "flipping"
    elif last_k >= STUCK_STEPS:
        category = f"stuck in {SCHEMA_NAMES[last_s]}"
    else:
        category = "slow"
    flags = []
    was_held = st["held"].any(axis=0)
    if any(was_held[i] and not st["held"][-1, i] and not st["placed"][-1, i] for i in range(n)):
        flags.append("dropped an object")
    if (st["tilt"][-1] > TOPPLED_TILT).any():
        flags.append("knocked an object over")
    # for each object lying at the end: the action during which it first tipped, and
    # whether it stood on the table then (a knock) or had just been let go over its bin
    knocked = []
    for i in np.flatnonzero(st["tilt"][-1] > TOPPLED_TILT):
        t = int(np.argmax(st["tilt"][:, i] > TOPPLED_TILT))  # obs index: after action t - 1
        k = max(t - 1, 0)  # at most end - 1: obs has one more row than task
        knocked.append({"object": objects[i], "step": k,
                        "during": f"({SCHEMA_NAMES[task[k]]} {objects[obj[k]]})",
                        "on_table": bool(not st["placed"][t, i] and not st["held"][k, i])})
    if any(st["placed"][:, i].any() and not st["placed"][-1, i] for i in goal):
        flags.append("took a placed object away")
    if any(SCHEMA_NAMES[s1] == SCHEMA_NAMES[s2] == "moveto" and o1 != o2
           for (s1, o1, _), (s2, o2, _) in zip(runs, runs[1:])):
        flags.append("changed the object to approach")
    # how far the hand stood from where the last action should have taken it
    name, i = objects[last_o], last_o
    target = st["pos"][-1, i] + np.array([0.0, 0.0, scene.GRASP_HEIGHT[name]])
    if SCHEMA_NAMES[last_s] == "moveto":
        target = target + np.array([0.0, 0.0, scene.APPROACH])
    off = st["site"][-1] - target
    return {
        "category": category,
        "last_action": f"({SCHEMA_NAMES[last_s]} {name})",
        "last_steps": int(last_k),
        "placed_at_end": int(st["placed"][-1, goal].sum()),
        "goal_objects": len(goal),
        "first_placed_step": int(np.argmax(st["placed"][:, goal].any(axis=1))) if st["placed"][:, goal].any() else None,
        "flags": flags,
        "knocked": knocked,
        # for a moveto or grasp: the hand's offset from the approach or grasp point at the end (m)
        "hand_offset_xy": float(np.linalg.norm(off[:2])),
        "hand_offset_z": float(off[2]),
        "finger_gap": float(st["gap"][-1]),  # m: open 0.022, on the milk ~0.003, closed on nothing -0.024
        "switches_at_end": int(switches),
        "actions": len(runs),
        "last_runs": [(SCHEMA_NAMES[s], objects[o], int(k)) for s, o, k in runs[-4:]],
        "steps": int(end),
    }
