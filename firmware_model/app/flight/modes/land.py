"""Land: the height setpoint descends at LAND_SPEED; still on the ground for touchdown_s, it disarms.
Without a position fix the height estimate drifts, so the setpoint leads the estimate down by at most
land_lead_m, and ground contact (the z accelerometer reading more than the thrust gives) lands it."""

from __future__ import annotations

import math

from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.vehicle import Vehicle
from mavdialect.wire import FlightState


class Land(Mode):
    def __init__(self, vehicle: Vehicle) -> None:
        super().__init__(vehicle)
        self.still = 0.0  # s on the ground, still (or in contact, without a fix)

    def enter(self) -> None:
        """A landing stops whatever was flown: a goto, a velocity, a return home, the fix failsafe's hold."""
        v = self.vehicle
        v.vel = None
        v.goal = None
        v.returning = False
        v.fix_hold = None
        self.still = 0.0

    def run(self, est: Estimate) -> None:
        v, p = self.vehicle, self.vehicle.params
        blind = "fix" in v.faults and math.isfinite(est.excess)  # no height: ground contact lands it
        floor = est.z - p.land_lead_m if blind else -0.5
        v.sp[2] = max(floor, v.sp[2] - p.descend_mps * v.dt)
        down = (est.excess > p.contact_mps2) if blind else (est.z < p.touchdown_alt_m and abs(est.vz) < 0.1)
        if down:
            self.still += v.dt
        else:
            self.still = 0.0
        if self.still >= p.touchdown_s:
            v.switch(FlightState.DISARMED)
            v.say("landed: disarmed")
