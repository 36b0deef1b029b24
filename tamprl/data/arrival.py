"""Arrival rows: π_lo's labels for staying where an action arrived.

An expert's path ends at its last waypoint and the next action starts there, so no row
of an approach shows the arrived state: its control network extrapolates there, and
where π_hi switches a step late the arm runs on past the goal (a cereal+milk approach
passed its point by 2.2 cm and ran on for 30 cm). An arrival row is the first state of
the next action, labelled with the arrived action's schema and parameters and a control
that holds the robot (the velocities zero, the gripper's command kept). It goes to the
motion dataset only: to π_hi that state is the next action's, and a row saying the
arrived action again would teach it to stay.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from tensordict import TensorDictBase

from tamprl.data import keys


@dataclass(frozen=True)
class ArrivalHold:
    schemas: tuple[int, ...]  # vocabulary indices of the schemas whose end the next action starts from
    copies: int  # rows per arrival (1 is one row among an approach's 20-40)
    velocities: slice  # the action's entries that move the robot (zeroed); the rest is kept
    attention: Callable  # the expert's (observation, task, params, goal) -> attention
    object_slot: int = 0  # the parameter slot naming the action's object

    @classmethod
    def for_domain(cls, domain, copies: int) -> "ArrivalHold | None":
        """None where ``copies`` is 0; a domain without ``arrival_schemas`` is refused."""
        if copies <= 0:
            return None
        names = domain.vocabulary.schemas
        if not domain.arrival_schemas:
            raise ValueError(f"{domain.name} names no arrival_schemas (the schemas whose end the next action "
                             f"starts from at rest)")
        return cls(tuple(names.index(s) for s in domain.arrival_schemas), int(copies), domain.perturbed_controls,
                   domain.expert_attention, domain.vocabulary.object_slot)


def arrival_rows(frames: TensorDictBase, motion_keys: tuple[str, ...], hold: ArrivalHold) -> TensorDictBase | None:
    """The arrival rows of one batch of consecutive frames (flattened, episodes in order):
    frame i+1 continues frame i's episode, i is an arrival schema's and i+1 the next
    action's on the same object, both vouched for by the expert."""
    f = frames.reshape(-1)
    if f.shape[0] < 2:
        return None
    ok = f.get(keys.EXPERT_OK).reshape(-1)
    task = f.get(keys.TASK).reshape(-1)
    params = f.get(keys.TASK_PARAMS)
    obj = params.reshape(params.shape[0], -1)[:, hold.object_slot]
    seed = f.get(keys.PROBLEM_SEED).reshape(-1)
    step = f.get("step_count").reshape(-1)
    done = f.get(("next", "done")).reshape(-1)
    arrived = torch.isin(task[:-1], torch.tensor(hold.schemas, dtype=task.dtype))
    same_episode = (seed[1:] == seed[:-1]) & (step[1:] == step[:-1] + 1) & ~done[:-1]
    i = torch.nonzero(arrived & same_episode & ok[:-1] & ok[1:] & (task[1:] != task[:-1]) & (obj[1:] == obj[:-1]))
    i = i.reshape(-1)
    if not len(i):
        return None
    rows = f[i + 1].select(*motion_keys).clone()
    rows.set(keys.TASK, task[i].clone().reshape(rows.get(keys.TASK).shape))
    rows.set(keys.TASK_PARAMS, params[i].clone())
    att = hold.attention(f.get(keys.OBSERVATION)[i + 1].reshape(len(i), -1), task[i], params[i].reshape(len(i), -1),
                         f.get(keys.GOAL)[i + 1].reshape(len(i), -1))
    rows.set(keys.ATTENTION, att.reshape(rows.get(keys.ATTENTION).shape).to(rows.get(keys.ATTENTION).dtype))
    action = (f.get(keys.EXPERT_ACTION) if keys.EXPERT_ACTION in f.keys(True) else f.get(keys.ACTION))[i].clone()
    action[..., hold.velocities] = 0.0
    rows.set(keys.ACTION, action)
    if hold.copies > 1:
        rows = torch.cat([rows] * hold.copies)
    return rows
