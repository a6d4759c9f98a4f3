"""A command's outcome as the flight state machine gives it (`Answer`), and why a setpoint was refused
(`Refusal`): the vehicle link turns them into COMMAND_ACK or QS_SETPOINT_ACK and STATUSTEXT."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from mavdialect.wire import Result


class Refusal(IntEnum):
    """Why a setpoint was refused, as a type: a stream of refusals for one cause is said once."""

    NONE = 0
    NOT_FINITE = 1
    NOT_HOVERING = 2
    NO_FIX = 3
    ALTITUDE = 4  # outside (0, FENCE_ALT_MAX]
    DISTANCE = 5  # past FENCE_RADIUS from the takeoff point
    SPEED = 6  # not given: a speed above the airframe's top is flown at it (limits.velocity_capped)
    FRAME = 7  # a coordinate frame the vehicle does not take
    EMPTY = 8  # neither position nor velocity given
    TURN_MOVING = 9  # a velocity with a new heading: the law turns level and still (ORIENT)
    ZONE = 10  # outside the fence's inclusion zones, or in an exclusion zone
    YAW_RATE = 11  # a yaw rate: the law turns to a heading only, level and still (ORIENT)
    TILT = 12  # an attitude past the tilt the outer loop keeps the airframe within
    ATTITUDE = 13  # an attitude setpoint the law cannot follow: body rates, rates only, thrust outside 0..1
    TURN_GROUND = 14  # a new heading on the ground: the law turns in the air (ORIENT)
    OUT_OF_RANGE = 15  # a value past what its field means: a yaw past a turn, a latitude off the Earth


@dataclass
class Answer:
    """A command's outcome: the MAV_RESULT for its acknowledgement, the reason a person reads, and for a
    refused setpoint its cause."""

    result: Result
    text: str
    cause: Refusal = Refusal.NONE
