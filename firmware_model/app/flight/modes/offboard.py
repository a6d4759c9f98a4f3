"""Offboard: following a setpoint stream, as hover follows one setpoint; the failsafes hold when the stream
stops for COM_OF_LOSS_T. A position waits for a turn (ORIENT has no lateral control)."""

from __future__ import annotations

from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.modes.hover import follow_velocity


class Offboard(Mode):
    def run(self, est: Estimate) -> None:
        v = self.vehicle
        if v.goal is not None:
            if not v.orienting:
                v.goal_step()
        elif v.vel is not None:
            follow_velocity(v)
