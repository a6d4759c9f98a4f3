"""Return to launch: home, or the nearest rally point if one is nearer (as ArduPilot's RTL takes it), at
the return speed and the height flown, then land. It waits for a turn to end, as a goto does."""

from __future__ import annotations

import math

from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.vehicle import Vehicle
from mavdialect.wire import FlightState


def destination(v: Vehicle) -> str:
    """Where the return goes, as said."""
    return "launch" if v.rtl_to == v.home else "the nearest rally point"


class Rtl(Mode):
    def enter(self) -> None:
        """What was flown stops (a goto, a velocity, the fix failsafe's hold); the nearest of home and the
        rally points is where it goes."""
        v = self.vehicle
        v.vel = v.goal = None
        v.returning = False
        v.fix_hold = None
        v.rtl_to = min((v.home, *v.rally), key=lambda p: math.hypot(p[0] - v.sp[0], p[1] - v.sp[1]))

    def run(self, est: Estimate) -> None:
        v = self.vehicle
        if v.orienting:
            return
        if v.return_step(v.rtl_to):
            v.switch(FlightState.LAND)
            v.say("home: landing" if v.rtl_to == v.home else "rally point: landing")
