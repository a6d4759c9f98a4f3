"""Orbit (MAV_CMD_DO_ORBIT, PX4's Orbit mode): a circle about a centre at a radius, a speed and a height.
The setpoint flies in a straight line to the circle's point nearest it at WPNAV_SPEED, then round the
circle at the orbit's speed, for the angle asked or until a new mode, a landing or a return ends it.

The heading is held through the orbit: in HOVER the paper's law holds the yaw of its flying frame, and a
new heading is only its ORIENT, which turns level and still with no lateral control. So the yaw behaviours
that turn the aircraft round the circle (facing the centre, the tangent, the pilot's) are flown holding
the heading, and the vehicle says so; holding the initial heading, and uncontrolled, are flown as asked.

ORBIT_RATE_MAX_RAD_S and ORBIT_ACC_MAX are what the law flies a circle at (measured with the fixed-point
firmware, its real sensors and the paper's disturbance, docs/modes.md): the aircraft lags its setpoint by
about 1.7 s, which cuts a circle inside by 0.5% of its radius at 0.2 rad/s (10 m at 2 m/s), by 3.7% at
0.4 rad/s (32% at 1 rad/s), and by 6% at 0.4 rad/s and 4.8 m/s^2 (30 m at 12 m/s, the tilt near its
clip). A faster speed asked is flown at the fastest within both, and said, as PX4 slows an orbit on a
small radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from firmware_model.app.flight.answers import Answer
from firmware_model.app.flight.limits import position_refused
from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.params import TOP_SPEED_MPS
from firmware_model.app.flight.vehicle import AIRBORNE, Vehicle
from mavdialect import mavlink as ml
from mavdialect.wire import FlightState, Result

ORBIT_RATE_MAX_RAD_S = 0.4  # the fastest turn round a circle flown (the speed over the radius)
ORBIT_ACC_MAX = 2.0  # m/s^2, the largest centripetal acceleration flown (the speed squared over the radius)
ORBIT_MIN_RADIUS_M = 1.0  # as PX4's smallest orbit
FENCE_POINTS = 36  # the circle is checked against the fence at this many points (every 10 deg)
YAW_NAMES = {ml.ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TO_CIRCLE_CENTER: "facing the centre",
             ml.ORBIT_YAW_BEHAVIOUR_HOLD_INITIAL_HEADING: "holding the initial heading",
             ml.ORBIT_YAW_BEHAVIOUR_UNCONTROLLED: "uncontrolled",
             ml.ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TANGENT_TO_CIRCLE: "facing the tangent",
             ml.ORBIT_YAW_BEHAVIOUR_RC_CONTROLLED: "the pilot's yaw"}
FLOWN_AS_ASKED = frozenset((ml.ORBIT_YAW_BEHAVIOUR_HOLD_INITIAL_HEADING, ml.ORBIT_YAW_BEHAVIOUR_UNCONTROLLED))


@dataclass(frozen=True)
class Circle:
    """An orbit (paper frame: x north, y west, z up): its centre, height, radius (m), the rate its angle
    atan2(y, x) turns at (rad/s; negative is clockwise seen from above), the angle to fly (rad, inf: on
    until stopped) and the yaw behaviour asked (ORBIT_YAW_BEHAVIOUR)."""

    cx: float
    cy: float
    z: float
    radius: float
    rate: float
    angle: float
    yaw: int

    @property
    def speed(self) -> float:
        return abs(self.rate) * self.radius

    def point(self, phase: float) -> tuple[float, float]:
        return self.cx + self.radius * math.cos(phase), self.cy + self.radius * math.sin(phase)

    def nearest(self, x: float, y: float) -> float:
        """The phase of the circle's point nearest (x, y) (north of the centre from the centre itself)."""
        return math.atan2(y - self.cy, x - self.cx) if (x, y) != (self.cx, self.cy) else 0.0


def _given(value: float) -> bool:
    return not math.isnan(value)


class Orbit(Mode):
    def __init__(self, vehicle: Vehicle) -> None:
        super().__init__(vehicle)
        self.circle: Circle | None = None
        self.phase: float | None = None  # the angle on the circle; None while flying to it
        self.flown = 0.0  # rad flown round the circle

    def start(self, radius: float, speed: float, yaw: float, angle: float,
              centre: tuple[float, float] | None, z: float) -> Answer:
        """DO_ORBIT's parameters (NaN: the orbit's own while orbiting, else the vehicle's default: the
        radius through where the aircraft is, WPNAV_SPEED, the heading held, on until stopped; no centre
        is where the aircraft is, NaN z its height); checked, then flown. A refusal changes nothing."""
        v = self.vehicle
        if (v.state != FlightState.TAKEOFF and v.state not in AIRBORNE) or v.on_ground:
            return Answer(Result.DENIED, f"orbit refused: not flying ({v.name})")
        if "fix" in v.faults:
            return Answer(Result.DENIED, "orbit refused: the position fix is lost")
        now = self.circle if v.state == FlightState.ORBIT else None
        if not all(math.isfinite(p) or math.isnan(p) for p in (radius, speed, yaw, angle, z)):
            return Answer(Result.DENIED, "orbit refused: a parameter is infinite")
        if _given(yaw) and yaw not in YAW_NAMES:
            return Answer(Result.DENIED,
                          f"orbit refused: yaw behaviour {yaw:g} is not an ORBIT_YAW_BEHAVIOUR (0 .. 4)")
        if _given(angle) and angle < 0.0:
            return Answer(Result.DENIED, f"orbit refused: {angle:g} rad to orbit is negative (0: on until "
                                         "stopped)")
        if _given(speed) and speed == 0.0:
            return Answer(Result.DENIED, "orbit refused: speed 0 (give a speed, or NaN for the default)")
        cx, cy = centre if centre is not None else (now.cx, now.cy) if now else (v.sp[0], v.sp[1])
        if _given(radius):
            r, cw = abs(radius), radius > 0.0
        elif now is not None:
            r, cw = now.radius, now.rate < 0.0
        else:  # through where the aircraft is, clockwise
            r, cw = math.hypot(v.sp[0] - cx, v.sp[1] - cy), True
        if r < ORBIT_MIN_RADIUS_M:
            given = "" if _given(radius) else " (no radius given: the aircraft is near the centre)"
            return Answer(Result.DENIED, f"orbit refused: radius {r:.2f} m is under {ORBIT_MIN_RADIUS_M:g} m"
                                         + given)
        vmps = speed if _given(speed) else now.speed if now else v.params.max_speed_mps
        cw = cw != (vmps < 0.0)  # a negative speed turns the other way, as PX4 takes it
        caps = {TOP_SPEED_MPS: "the airframe's top speed",
                math.sqrt(ORBIT_ACC_MAX * r): f"{ORBIT_ACC_MAX:g} m/s^2 round a {r:g} m radius",
                ORBIT_RATE_MAX_RAD_S * r: f"{ORBIT_RATE_MAX_RAD_S:g} rad/s round a {r:g} m radius"}
        top = min(caps)
        said = []
        if abs(vmps) > top:
            said.append(f"orbit speed {abs(vmps):g} m/s flown at {top:.2f} m/s ({caps[top]})")
        vmps = min(abs(vmps), top)
        kind = int(yaw) if _given(yaw) else now.yaw if now else ml.ORBIT_YAW_BEHAVIOUR_HOLD_INITIAL_HEADING
        if kind not in FLOWN_AS_ASKED:
            said.append(f"orbit yaw {YAW_NAMES[kind]} flown holding the heading (the paper's law turns only "
                        "level and still)")
        height = z if _given(z) else now.z if now else v.sp[2]
        left = (angle or math.inf) if _given(angle) else now.angle - self.flown if now else math.inf
        c = Circle(cx, cy, height, r, -vmps / r if cw else vmps / r, left, kind)
        refused = self._fence(c)
        if refused is not None:
            return refused
        if v.state == FlightState.TAKEOFF:  # the climb stops: the orbit flies to its height
            v.target_z = v.sp[2]
        v.switch(FlightState.ORBIT)
        v.vel = None
        v.returning = False
        self.circle, self.phase, self.flown = c, None, 0.0
        v.goal = (*c.point(c.nearest(v.sp[0], v.sp[1])), c.z)
        text = (f"orbit: radius {r:.1f} m {'clockwise' if cw else 'counter-clockwise'} at {vmps:.2f} m/s, "
                f"{c.z:.1f} m up" + ("" if math.isinf(c.angle) else f", for {math.degrees(c.angle):.0f} deg"))
        for t in (text, *said):
            v.say(t)
        return Answer(Result.ACCEPTED, "; ".join((text, *said)))

    def _fence(self, c: Circle) -> Answer | None:
        """The circle's nearest point (and the way to it) and FENCE_POINTS round it, each checked as a
        setpoint is."""
        v = self.vehicle
        phases = [c.nearest(v.sp[0], v.sp[1]), *(2 * math.pi * k / FENCE_POINTS for k in range(FENCE_POINTS))]
        for phase in phases:
            refused = position_refused(v, *c.point(phase), c.z)
            if refused is not None:
                why = refused.text.removeprefix("setpoint refused: ")
                return replace(refused, text=f"orbit refused: {why}")
        return None

    def run(self, est: Estimate) -> None:
        v, c = self.vehicle, self.circle
        if c is None or v.orienting:
            return
        if self.phase is None:  # flying to the circle
            if v.goal is not None:
                v.goal_step()
            if v.goal is None:
                self.phase = c.nearest(v.sp[0], v.sp[1])
                v.say("on the circle: orbiting")
            return
        step = c.rate * v.dt
        done = self.flown + abs(step) >= c.angle
        if done:
            step = math.copysign(c.angle - self.flown, c.rate)
        self.phase += step
        self.flown += abs(step)
        v.sp[0], v.sp[1] = c.point(self.phase)
        v.sp[2] = c.z
        r_rate = c.radius * c.rate
        v.vel = (-r_rate * math.sin(self.phase), r_rate * math.cos(self.phase), 0.0)  # what it reports
        if done:
            v.switch(FlightState.HOVER)
            v.say(f"orbit done ({math.degrees(self.flown):.0f} deg): holding")

    def exit(self) -> None:
        """What the orbit moved stops with it."""
        v = self.vehicle
        v.vel = v.goal = None
        self.circle, self.phase = None, None
