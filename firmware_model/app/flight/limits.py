"""What a position or velocity setpoint must keep to, and the fence a velocity stops at: a finite number,
a state that takes setpoints, a position fix; FENCE_ALT_MAX, FENCE_RADIUS about the takeoff point and the
fence's zones, at the point and along the way to it; WPNAV_SPEED. A refusal is an `Answer` with its
`Refusal` cause; the first rule broken is the one said."""

from __future__ import annotations

import math

from firmware_model.app.flight.answers import Answer, Refusal
from firmware_model.app.flight.vehicle import TAKES_SETPOINTS, Vehicle
from firmware_model.app.mission import crossing, outside
from mavdialect.wire import FlightState, Result


def setpoint_refused(v: Vehicle, what: str, vals: tuple[float, ...]) -> Answer | None:
    """What refuses any setpoint, position or velocity: not a number, a state that takes none (a
    mission or a return still sees the stream, for offboard), no position fix."""
    if not all(math.isfinite(x) for x in vals):
        return Answer(Result.DENIED, f"{what} refused: not a finite number", Refusal.NOT_FINITE)
    if v.state not in TAKES_SETPOINTS:
        if v.state in (FlightState.MISSION, FlightState.RTL):
            v.setpoint_age = 0.0
        return Answer(Result.DENIED, f"{what} refused: not hovering or offboard ({v.name})",
                      Refusal.NOT_HOVERING)
    if "fix" in v.faults:
        return Answer(Result.DENIED, f"{what} refused: the position fix is lost", Refusal.NO_FIX)
    return None


def position_refused(v: Vehicle, x: float, y: float, z: float) -> Answer | None:
    """A position outside the fence: its height, its distance from the takeoff point, the zones at it and
    on the straight way there from the setpoint."""
    p = v.params
    if not (0.0 < z <= p.max_alt_m):
        return Answer(Result.DENIED, f"setpoint refused: altitude {z:.2f} m is outside "
                                     f"(0, {p.max_alt_m:g}] m", Refusal.ALTITUDE)
    if math.hypot(x - v.home[0], y - v.home[1]) > p.max_dist_m:
        return Answer(Result.DENIED, f"setpoint refused: more than {p.max_dist_m:g} m from the "
                                     "takeoff point", Refusal.DISTANCE)
    if why := outside(v.zones, x, y):
        return Answer(Result.DENIED, f"setpoint refused: {why}", Refusal.ZONE)
    if why := crossing(v.zones, v.sp[0], v.sp[1], x, y):
        return Answer(Result.DENIED, f"setpoint refused: the way there is {why}", Refusal.ZONE)
    return None


def velocity_refused(v: Vehicle, vx: float, vy: float, vz: float, heading: float | None) -> Answer | None:
    """A velocity faster than WPNAV_SPEED, with a new heading (the law turns level and still), or whose
    first step leaves the fence."""
    p = v.params
    if math.sqrt(vx * vx + vy * vy + vz * vz) > p.max_speed_mps:
        return Answer(Result.DENIED, f"velocity refused: faster than {p.max_speed_mps:g} m/s",
                      Refusal.SPEED)
    if v.new_heading(heading):
        return Answer(Result.DENIED, "velocity refused: a new heading while moving (the law turns "
                                     "level and still: give a position with the heading)",
                      Refusal.TURN_MOVING)
    nx, ny = v.sp[0] + vx * v.dt, v.sp[1] + vy * v.dt
    if (vx or vy) and math.hypot(nx - v.home[0], ny - v.home[1]) > p.max_dist_m:
        return Answer(Result.DENIED, f"velocity refused: at the {p.max_dist_m:g} m fence",
                      Refusal.DISTANCE)
    if (vx or vy) and (why := outside(v.zones, nx, ny)):
        return Answer(Result.DENIED, f"velocity refused: {why}", Refusal.ZONE)
    return None


def velocity_stop(v: Vehicle, nx: float, ny: float) -> str:
    """Why a velocity setpoint's next step to (nx, ny) stops at the fence, as said ("" if it does not)."""
    if math.hypot(nx - v.home[0], ny - v.home[1]) > v.params.max_dist_m:
        return f"velocity stopped at the {v.params.max_dist_m:g} m fence"
    if v.zones and (why := outside(v.zones, nx, ny)):
        return f"velocity stopped: {why}"
    return ""
