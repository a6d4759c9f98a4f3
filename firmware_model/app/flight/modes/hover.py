"""Hover (ArduPilot's GUIDED): holding a position; a position setpoint moves it there in a straight line
at WPNAV_SPEED, a velocity setpoint moves it at that velocity until the fence, an attitude setpoint tilts
it (as GUIDED takes SET_ATTITUDE_TARGET); the GCS failsafe's return flies it home. Nothing moves while the
paper's ORIENT turns (it has no lateral control)."""

from __future__ import annotations

import math

from firmware_model.app.flight.guidance import FLOOR_M
from firmware_model.app.flight.limits import velocity_stop
from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.params import CEILING_M
from firmware_model.app.flight.vehicle import Vehicle


def follow_velocity(v: Vehicle) -> None:
    """The setpoint one control period along the velocity setpoint; at the fence the velocity stops."""
    assert v.vel is not None
    vx, vy, vz_sp = v.vel
    nx, ny = v.sp[0] + vx * v.dt, v.sp[1] + vy * v.dt
    why = velocity_stop(v, nx, ny)
    if why:
        v.vel = None  # the fence: stop there
        v.say(why)
    else:
        v.sp[0], v.sp[1] = nx, ny
        top = v.params.max_alt_m if v.params.fence else CEILING_M  # FENCE_ALT_MAX, or the ceiling
        v.sp[2] = min(top, max(FLOOR_M, v.sp[2] + vz_sp * v.dt))


def follow_attitude(v: Vehicle, est: Estimate, level: bool = False) -> None:
    """One control period of an attitude setpoint: the tilt flown slewed towards it (level while `level`:
    near the ground), the height setpoint moved at its thrust's climb, x and y where the aircraft is (the
    position is not held, so a hold after it starts there). A stream stopped for COM_OF_LOSS_T holds."""
    assert v.att is not None
    if (v.setpoint_age or 0.0) > v.params.offboard_loss_s:
        v.att = None
        v.sp[0], v.sp[1] = est.x, est.y
        v.say(f"attitude: no setpoint for {v.params.offboard_loss_s:g} s: holding")
        return
    phi, theta, climb = v.att
    if level:
        v.tilt_step(0.0, 0.0)
    else:
        v.tilt_step(phi, theta)
    v.sp[0], v.sp[1] = est.x, est.y
    top = v.params.max_alt_m if v.params.fence else math.inf
    v.sp[2] = min(top, max(FLOOR_M, v.sp[2] + climb * v.dt))


class Hover(Mode):
    def run(self, est: Estimate) -> None:
        v = self.vehicle
        if v.orienting:
            return  # a return waits for a turn to end, as a goto does: ORIENT has no lateral control
        if v.returning:
            if v.return_step(v.home):
                v.returning = False
                v.say("home: holding")
        elif v.goal is not None:
            v.goal_step()
        elif v.vel is not None:
            follow_velocity(v)
        elif v.att is not None:
            follow_attitude(v, est)
