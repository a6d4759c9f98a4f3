"""A flight state's handler (`Mode`), as ArduCopter's modes are: entered when the state machine switches
to its state, run once a control period while in it, exited when it switches away; and the estimate it
runs on (`Estimate`)."""

from __future__ import annotations

from typing import NamedTuple

from firmware_model.app.flight.vehicle import Vehicle


class Estimate(NamedTuple):
    """The estimator's state a control period flies on (paper frame, Z0 up, m and m/s): the position, the
    vertical speed, what the z accelerometer reads beyond the commanded thrust (m/s^2; nan: not known) and
    the horizontal speed."""

    x: float
    y: float
    z: float
    vz: float
    excess: float
    vxy: float


class Mode:
    """One flight state's handler, bound to the state machine (`vehicle`). A mode that does nothing in a
    part leaves it to this class."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle

    def enter(self) -> None:
        """The state machine has switched to this state."""

    def run(self, est: Estimate) -> None:
        """One control period in this state: move the setpoint, switch when the state is over."""

    def exit(self) -> None:
        """The state machine is switching away from this state."""
