"""What a position or velocity setpoint must keep to, and the fence a velocity stops at: a finite number,
a state that takes setpoints, a position fix, a height above the takeoff point; with FENCE_ENABLE 1,
FENCE_ALT_MAX, FENCE_RADIUS about the takeoff point and the fence's zones, at the point and along the way
to it. A refusal is an `Answer` with its `Refusal` cause; the first rule broken is the one said. A
velocity faster than the airframe's top speed is flown at it, and said (`velocity_capped`); the aircraft
found outside the fence is a breach (`breach`)."""

from __future__ import annotations

import math

from firmware_model.app.flight.answers import Answer, Refusal
from firmware_model.app.flight.params import CEILING_M, REACH_M, TOP_SPEED_MPS, TOP_VZ_MPS, FlightParams
from firmware_model.app.flight.vehicle import TAKES_SETPOINTS, Vehicle
from firmware_model.app.mission import crossing, outside
from mavdialect.wire import FlightState, Result


def setpoint_refused(v: Vehicle, what: str, vals: tuple[float, ...]) -> Answer | None:
    """What refuses any setpoint, position or velocity: not a number, a state that takes none (a
    mission, a return or an orbit still sees the stream, for offboard), no position fix."""
    if not all(math.isfinite(x) for x in vals):
        return Answer(Result.DENIED, f"{what} refused: not a finite number", Refusal.NOT_FINITE)
    if v.state not in TAKES_SETPOINTS and v.state != FlightState.ARMED:  # armed: a stream for offboard
        if v.state in (FlightState.MISSION, FlightState.RTL, FlightState.ORBIT):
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
    if why := altitude_refused(p, z):
        return Answer(Result.DENIED, f"setpoint refused: {why}", Refusal.ALTITUDE)
    if math.hypot(x - v.home[0], y - v.home[1]) > REACH_M:
        return Answer(Result.DENIED, f"setpoint refused: more than {REACH_M:g} m from the takeoff point, "
                                     "past the aircraft's reach", Refusal.DISTANCE)
    if p.fence and math.hypot(x - v.home[0], y - v.home[1]) > p.max_dist_m:
        return Answer(Result.DENIED, f"setpoint refused: more than {p.max_dist_m:g} m from the "
                                     "takeoff point", Refusal.DISTANCE)
    if why := outside(v.zones, x, y):
        return Answer(Result.DENIED, f"setpoint refused: {why}", Refusal.ZONE)
    if why := crossing(v.zones, v.sp[0], v.sp[1], x, y):
        return Answer(Result.DENIED, f"setpoint refused: the way there is {why}", Refusal.ZONE)
    return None


def altitude_refused(p: FlightParams, z: float) -> str:
    """Why a height above the takeoff point is not flown to ("" if it is): not above it, above the
    aircraft's CEILING_M, or, with the fence on, above FENCE_ALT_MAX."""
    if p.fence and not 0.0 < z <= p.max_alt_m:
        return f"altitude {z:.2f} m is outside (0, {p.max_alt_m:g}] m"
    if not z > 0.0:
        return f"altitude {z:.2f} m is not above the ground"
    if z > CEILING_M:
        return f"altitude {z:.2f} m is above the aircraft's ceiling, {CEILING_M:g} m"
    return ""


def radius(p: FlightParams) -> tuple[float, str]:
    """How far from the takeoff point a velocity may take the setpoint, and what that edge is called:
    FENCE_RADIUS with the fence on, else the aircraft's reach."""
    return (p.max_dist_m, f"the {p.max_dist_m:g} m fence") if p.fence else \
        (REACH_M, f"the aircraft's {REACH_M:g} m reach")


def velocity_capped(vx: float, vy: float, vz: float) -> tuple[tuple[float, float, float], str]:
    """The velocity flown: as asked, or, faster than the airframe's top speeds, horizontally at most
    TOP_SPEED_MPS in the same direction and vertically at most TOP_VZ_MPS, and what to say about it (PX4
    caps at MPC_XY_VEL_MAX and MPC_Z_VEL_MAX_UP likewise, rather than refuse)."""
    said = []
    h = math.hypot(vx, vy)
    if h > TOP_SPEED_MPS:
        k = TOP_SPEED_MPS / h
        vx, vy = vx * k, vy * k
        said.append(f"horizontal {h:.1f} m/s capped at {TOP_SPEED_MPS:g} m/s")
    if abs(vz) > TOP_VZ_MPS:
        said.append(f"vertical {abs(vz):.1f} m/s capped at {TOP_VZ_MPS:g} m/s")
        vz = math.copysign(TOP_VZ_MPS, vz)
    return (vx, vy, vz), ("velocity " + " and ".join(said) + ", the airframe's top speed" if said else "")


def velocity_refused(v: Vehicle, vx: float, vy: float, vz: float, heading: float | None) -> Answer | None:
    """A velocity with a new heading (the law turns level and still), or whose first step leaves the
    fence."""
    p = v.params
    if v.new_heading(heading):
        return Answer(Result.DENIED, "velocity refused: a new heading while moving (the law turns "
                                     "level and still: give a position with the heading)",
                      Refusal.TURN_MOVING)
    nx, ny = v.sp[0] + vx * v.dt, v.sp[1] + vy * v.dt
    far, edge = radius(p)
    if (vx or vy) and math.hypot(nx - v.home[0], ny - v.home[1]) > far:
        return Answer(Result.DENIED, f"velocity refused: at {edge}", Refusal.DISTANCE)
    if (vx or vy) and (why := outside(v.zones, nx, ny)):
        return Answer(Result.DENIED, f"velocity refused: {why}", Refusal.ZONE)
    return None


TILT_TOL_RAD = 1e-4  # a roll or pitch this close to the tilt limit is at it (a quaternion's float32 rounding)


def attitude_refused(v: Vehicle, phi: float, theta: float, heading: float, thrust: float,
                     tilt_max: float) -> Answer | None:
    """An attitude setpoint the law cannot fly: a thrust outside 0..1, a roll or pitch past the outer loop's
    clip (`tilt_max`: what (5)-(6) keep the airframe within), a new yaw while tilted (the law turns level
    and still)."""
    if not 0.0 <= thrust <= 1.0:
        return Answer(Result.DENIED, f"attitude refused: thrust {thrust:g} is outside 0..1", Refusal.ATTITUDE)
    for name, a in (("roll", phi), ("pitch", theta)):
        if abs(a) > tilt_max + TILT_TOL_RAD:
            return Answer(Result.DENIED, f"attitude refused: {name} {math.degrees(abs(a)):.1f} deg is past "
                                         f"the {math.degrees(tilt_max):.0f} deg the controller keeps within",
                          Refusal.TILT)
    if v.new_heading(heading) and (phi or theta):
        return Answer(Result.DENIED, "attitude refused: a new yaw while tilted (the law turns level and "
                                     "still: give the yaw with roll and pitch 0)", Refusal.TURN_MOVING)
    return None


def velocity_stop(v: Vehicle, nx: float, ny: float) -> str:
    """Why a velocity setpoint's next step to (nx, ny) stops at the fence, as said ("" if it does not)."""
    far, edge = radius(v.params)
    if math.hypot(nx - v.home[0], ny - v.home[1]) > far:
        return f"velocity stopped at {edge}"
    if v.zones and (why := outside(v.zones, nx, ny)):
        return f"velocity stopped: {why}"
    return ""


BREACH_MARGIN_M = 1.0  # the aircraft this far outside the fence has breached it: a setpoint held at the
#                        fence keeps the aircraft within centimetres of it (docs/envelope.md), a gust does not


def breach(v: Vehicle, x: float, y: float, z: float) -> str:
    """Why the aircraft at (x, y, z) (the estimate) is outside the fence by more than BREACH_MARGIN_M
    ("" if it is not, or the fence is off): above FENCE_ALT_MAX, past FENCE_RADIUS, outside the zones."""
    p = v.params
    if not p.fence:
        return ""
    if z > p.max_alt_m + BREACH_MARGIN_M:
        return f"{z:.1f} m up, above FENCE_ALT_MAX {p.max_alt_m:g} m"
    far = math.hypot(x - v.home[0], y - v.home[1])
    if far > p.max_dist_m + BREACH_MARGIN_M:
        return f"{far:.1f} m from the takeoff point, past FENCE_RADIUS {p.max_dist_m:g} m"
    if v.zones and outside(v.zones, x, y):
        near = [(x + BREACH_MARGIN_M * math.cos(a), y + BREACH_MARGIN_M * math.sin(a))
                for a in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)]
        if all(outside(v.zones, nx, ny) for nx, ny in near):
            return outside(v.zones, x, y)
    return ""
