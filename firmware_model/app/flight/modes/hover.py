"""Hover (ArduPilot's GUIDED): holding a position; a position setpoint moves it there in a straight line
at WPNAV_SPEED, a velocity setpoint moves it at that velocity until the fence; the GCS failsafe's return
flies it home. Nothing moves while the paper's ORIENT turns (it has no lateral control)."""

from __future__ import annotations

from firmware_model.app.flight.limits import velocity_stop
from firmware_model.app.flight.modes.base import Estimate, Mode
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
        v.sp[2] = min(v.params.max_alt_m, max(0.1, v.sp[2] + vz_sp * v.dt))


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
