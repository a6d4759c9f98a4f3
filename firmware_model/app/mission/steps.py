"""A mission item as the flight state machine flies it (`Step`): the paper frame, the hold time, the
acceptance radius, the heading, a speed, or a command for the vehicle link."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from mavdialect import geo, ned
from mavdialect import mavlink as ml
from mavdialect.mission_items import Item, here, local_position

C = ml  # the command numbers, by their MAVLink names
ACCEPT_RADIUS_M = 0.2  # a waypoint with acceptance radius 0: reached within this of the estimate


class StepKind(IntEnum):
    WAYPOINT = 1
    LOITER_TIME = 2
    LOITER_UNLIM = 3
    TAKEOFF = 4
    LAND = 5
    RTL = 6
    SPEED = 7
    ACTION = 8  # the update law, learning or the payload release: the vehicle link carries it out


@dataclass(frozen=True)
class Step:
    """A mission item as the flight state machine flies it: paper frame (x north, y west, z up), None where
    the item says "where it is"; the hold time, the acceptance radius, the heading (None: kept), a speed,
    or a command for the vehicle link."""

    kind: StepKind
    x: float | None = None
    y: float | None = None
    z: float | None = None
    hold_s: float = 0.0
    radius_m: float = ACCEPT_RADIUS_M
    heading: float | None = None
    speed: float = 0.0
    action: tuple[int, float, float] = (0, 0.0, 0.0)


_KIND = {C.MAV_CMD_NAV_WAYPOINT: StepKind.WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME: StepKind.LOITER_TIME,
         C.MAV_CMD_NAV_LOITER_UNLIM: StepKind.LOITER_UNLIM, C.MAV_CMD_NAV_TAKEOFF: StepKind.TAKEOFF,
         C.MAV_CMD_NAV_LAND: StepKind.LAND, C.MAV_CMD_NAV_RETURN_TO_LAUNCH: StepKind.RTL,
         C.MAV_CMD_DO_CHANGE_SPEED: StepKind.SPEED, C.MAV_CMD_QS_SET_ADAPT: StepKind.ACTION,
         C.MAV_CMD_QS_SET_LEARNING: StepKind.ACTION, C.MAV_CMD_DO_GRIPPER: StepKind.ACTION}


def to_step(it: Item, origin: geo.Origin) -> Step:
    """A checked mission item (check_item passed) as the flight state machine flies it."""
    kind = _KIND[it.command]
    if kind == StepKind.SPEED:  # -1 keeps the speed (a negative step speed), -2 is WPNAV_SPEED (0)
        return Step(kind, speed=0.0 if it.param2 == -2 else it.param2)
    if kind == StepKind.ACTION:
        return Step(kind, action=(it.command, it.param1, it.param2))
    if kind == StepKind.RTL:
        return Step(kind)
    n, e, d = local_position(it, origin)
    x, y, z = ned.from_ned(n, e, d)
    yaw = it.param4 if kind != StepKind.LOITER_TIME else math.nan
    heading = None if not math.isfinite(yaw) else ned.yaw_from_ned(math.radians(yaw))
    if kind == StepKind.TAKEOFF:
        return Step(kind, z=z, heading=heading)
    at_here = here(it)
    return Step(kind, None if at_here else x, None if at_here else y, None if kind == StepKind.LAND else z,
                hold_s=it.param1 if kind in (StepKind.WAYPOINT, StepKind.LOITER_TIME) else 0.0,
                radius_m=it.param2 if kind == StepKind.WAYPOINT and it.param2 > 0 else ACCEPT_RADIUS_M,
                heading=heading)
