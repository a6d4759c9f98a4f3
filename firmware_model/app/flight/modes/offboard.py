"""Offboard: following a setpoint stream, as hover follows one setpoint; the failsafes hold when the stream
stops for COM_OF_LOSS_T. A position waits for a turn (ORIENT has no lateral control).

From the ground, as PX4: entered armed with a stream, it stays on the ground (the controller off, the
rotors idling) until the stream asks it up: a position above the ground (climbed to at TKOFF_SPD, as a
takeoff climbs), an upward velocity, an attitude whose thrust climbs. Until it is LIFT_M up an attitude is
flown level: a tilt at the ground tips the airframe over. A stream that asks it down to the ground (a
position at or below the takeoff point's height: flown to above it at WPNAV_SPEED, then straight down; a
descending velocity or thrust at the lowest setpoint) takes it there as a landing does (LAND_SPEED), and
it stays on the ground, armed, in offboard: the stream may lift it again; a hold stops it there, a land
disarms it. (PX4's land detector would disarm it after COM_DISARM_LAND; this vehicle has no such timer.)"""

from __future__ import annotations

import math

from firmware_model.app.flight.guidance import FLOOR_M
from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.modes.hover import follow_attitude, follow_velocity
from firmware_model.app.flight.vehicle import Vehicle

LIFT_M = 0.3  # rising from the ground: below this height an attitude is flown level
GROUND_M = -0.5  # settling on the ground the height setpoint goes no lower (a landing's floor)


def rises(v: Vehicle) -> bool:
    """The stream asks the aircraft up from the ground."""
    if v.goal is not None:
        return v.goal[2] > FLOOR_M
    if v.vel is not None:
        return v.vel[2] > 0.0
    return v.att is not None and v.att[2] > 0.0


def sinks(v: Vehicle) -> bool:
    """The stream asks the aircraft down to the ground: above a position on it, or at the lowest setpoint
    hover flies descending. Meanwhile it is not `airborne`, as a landing is not: the monitor's thrust
    model holds in the air, not against the ground."""
    if v.goal is not None and v.goal[2] <= 0.0:
        return (v.sp[0], v.sp[1]) == v.goal[:2]
    if v.sp[2] > FLOOR_M:
        return False
    if v.goal is not None:
        return False
    if v.vel is not None:
        return v.vel[2] < 0.0
    if v.att is not None:
        return v.att[2] < 0.0
    return v.sp[2] <= 0.0  # a position on the ground, reached


def _above(v: Vehicle, x: float, y: float) -> None:
    """The setpoint one control period towards above (x, y) at WPNAV_SPEED, its height held."""
    dx, dy = x - v.sp[0], y - v.sp[1]
    d = math.hypot(dx, dy)
    step = v.params.max_speed_mps * v.dt
    if d <= step:
        v.sp[0], v.sp[1] = x, y
    else:
        v.sp[0] += dx / d * step
        v.sp[1] += dy / d * step


class Offboard(Mode):
    def __init__(self, vehicle: Vehicle) -> None:
        super().__init__(vehicle)
        self.still = 0.0  # s settled on the ground, still

    def enter(self) -> None:
        self.still = 0.0

    def exit(self) -> None:
        v = self.vehicle
        if not v.grounded:  # settling on the ground: a hold after it holds hover's lowest setpoint
            v.sp[2] = max(FLOOR_M, v.sp[2])
        v.grounded = v.lifting = v.settling = False
        v.att = None
        v.tilt = (0.0, 0.0)

    def run(self, est: Estimate) -> None:
        v = self.vehicle
        if v.grounded:
            if not rises(v):
                return
            v.grounded, v.lifting = False, True
            v.sp[0], v.sp[1], v.sp[2] = est.x, est.y, max(0.0, est.z)
            v.say("offboard: taking off")
        if v.lifting and v.goal is None and est.z >= LIFT_M:
            v.lifting = False
        v.settling = sinks(v)
        if v.settling:
            self._settle(est)
            return
        self.still = 0.0
        if v.goal is not None:
            if v.orienting:
                return
            if v.goal[2] <= 0.0:  # on the ground: to above it, at the height flown
                _above(v, v.goal[0], v.goal[1])
                return
            v.goal_step(v.params.climb_mps if v.lifting else 0.0)  # from the ground: a takeoff's climb
            if v.goal is None:
                v.lifting = False
        elif v.vel is not None:
            follow_velocity(v)
        elif v.att is not None:
            follow_attitude(v, est, level=v.lifting)

    def _settle(self, est: Estimate) -> None:
        """Down to the ground as a landing goes (LAND_SPEED); still on it for touchdown_s, on the ground."""
        v, p = self.vehicle, self.vehicle.params
        v.lifting = False
        v.tilt_step(0.0, 0.0)
        v.sp[2] = max(GROUND_M, v.sp[2] - p.descend_mps * v.dt)
        if est.z < p.touchdown_alt_m and abs(est.vz) < 0.1:
            self.still += v.dt
        else:
            self.still = 0.0
        if self.still >= p.touchdown_s:
            v.grounded, v.settling = True, False
            self.still = 0.0
            v.say("offboard: on the ground, armed")
