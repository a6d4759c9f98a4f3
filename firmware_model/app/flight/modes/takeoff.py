"""Takeoff: the height setpoint climbs at TKOFF_SPD to the altitude asked, then hover holds it."""

from __future__ import annotations

from firmware_model.app.flight.modes.base import Estimate, Mode
from mavdialect.wire import FlightState


class Takeoff(Mode):
    def run(self, est: Estimate) -> None:
        v = self.vehicle
        v.sp[2] = min(v.target_z, v.sp[2] + v.params.climb_mps * v.dt)
        if v.sp[2] >= v.target_z:
            v.switch(FlightState.HOVER)
            v.say(f"takeoff complete: holding {v.target_z:.2f} m")
