"""The three action schemas of the 2D domain (paper 4.1) with pre/mid/post conditions."""

from __future__ import annotations

from tamprl.core.schema import ActionSchema, Condition
from tamprl.core.types import Param
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d import predicates as P

O, T = Param("?o", "obj"), Param("?t", "targ")


def make_schemas(safety: float = P.SAFETY) -> dict[str, ActionSchema]:
    """The schemas by name, with obstacle clearance ``safety`` beyond touching."""
    robot_clear, gripper_clear, retreat_clear = P.clearance_predicates(safety)
    moveto_and_grasp = ActionSchema(
        "moveto-and-grasp",
        (O,),
        geo.HORIZON_MOVETO,
        mid=(
            Condition(robot_clear, ("?o",)),
            Condition(gripper_clear, ("?o",)),
            Condition(P.IN_WORKSPACE, ()),
            Condition(P.APPROACH_CLEAR, ("?o",), (0, -3)),
            Condition(P.FACING, ("?o",), (-4, 0)),
            Condition(P.PREGRASP, ("?o",), (-4, -3)),
        ),
        post=(Condition(P.AT_GRASP, ("?o",), "post"),),
        doc="Drive to the object, finish with a straight approach along the heading, close the gripper.",
    )

    transfer = ActionSchema(
        "transfer",
        (O, T),
        geo.HORIZON_TRANSFER,
        mid=(
            Condition(robot_clear, ("?o",)),
            Condition(gripper_clear, ("?o",)),
            Condition(P.IN_WORKSPACE, ()),
        ),
        post=(
            Condition(P.GRASP_AT_TARGET, ("?o", "?t"), "post"),
            Condition(retreat_clear, ("?o",), "post"),
        ),
        doc="Carry the held object until it sits over the target, leaving room to back off.",
    )

    place_and_retreat = ActionSchema(
        "place-and-retreat",
        (O, T),
        geo.HORIZON_PLACE,
        mid=(
            Condition(P.HEADING_FIXED, ("?o",)),
            Condition(robot_clear, ("?o",)),
            Condition(gripper_clear, ("?o",)),
            Condition(P.IN_WORKSPACE, ()),
        ),
        post=(Condition(P.RETREATED, ("?o",), "post"),),
        doc="Open the gripper and back straight off the placed object.",
    )
    return {s.name: s for s in (moveto_and_grasp, transfer, place_and_retreat)}


SCHEMAS = make_schemas()
