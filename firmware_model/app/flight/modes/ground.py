"""On the ground: boot (calibrating the gyros), disarmed, armed (the rotors idling). The controller does
not run, so nothing moves the setpoint; the firmware drives the ESCs at zero or idle throttle."""

from __future__ import annotations

from firmware_model.app.flight.modes.base import Mode


class Ground(Mode):
    """Boot and armed: waiting for a command (arm, takeoff, a mission)."""


class Disarmed(Ground):
    """Disarmed: landed, forced down, or stopped by a failsafe on the ground; nothing left to fly to."""

    def enter(self) -> None:
        v = self.vehicle
        v.vel = None
        v.goal = None
