"""The three action schemas of the 2D domain (paper 4.1) with pre/mid/post conditions."""

from __future__ import annotations

from tamprl.core.schema import ActionSchema, Condition
from tamprl.core.types import Param
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d import predicates as P

O, T = Param("?o", "obj"), Param("?t", "targ")

MOVETO_AND_GRASP = ActionSchema(
    "moveto-and-grasp",
    (O,),
    geo.HORIZON_MOVETO,
    mid=(
        Condition(P.ROBOT_CLEAR, ("?o",)),
        Condition(P.GRIPPER_CLEAR, ("?o",)),
        Condition(P.IN_WORKSPACE, ()),
        Condition(P.APPROACH_CLEAR, ("?o",), (0, -3)),
        Condition(P.FACING, ("?o",), (-4, 0)),
        Condition(P.PREGRASP, ("?o",), (-4, -3)),
    ),
    post=(Condition(P.AT_GRASP, ("?o",), "post"),),
    doc="Drive to the object, finish with a straight approach along the heading, close the gripper.",
)

TRANSFER = ActionSchema(
    "transfer",
    (O, T),
    geo.HORIZON_TRANSFER,
    mid=(
        Condition(P.ROBOT_CLEAR, ("?o",)),
        Condition(P.GRIPPER_CLEAR, ("?o",)),
        Condition(P.IN_WORKSPACE, ()),
    ),
    post=(
        Condition(P.GRASP_AT_TARGET, ("?o", "?t"), "post"),
        Condition(P.RETREAT_CLEAR, ("?o",), "post"),
    ),
    doc="Carry the held object until it sits over the target, leaving room to back off.",
)

PLACE_AND_RETREAT = ActionSchema(
    "place-and-retreat",
    (O, T),
    geo.HORIZON_PLACE,
    mid=(
        Condition(P.HEADING_FIXED, ("?o",)),
        Condition(P.ROBOT_CLEAR, ("?o",)),
        Condition(P.GRIPPER_CLEAR, ("?o",)),
        Condition(P.IN_WORKSPACE, ()),
    ),
    post=(Condition(P.RETREATED, ("?o",), "post"),),
    doc="Open the gripper and back straight off the placed object.",
)

SCHEMAS = {s.name: s for s in (MOVETO_AND_GRASP, TRANSFER, PLACE_AND_RETREAT)}
