"""The flight state machine as its parts see it: which states are which, and `Vehicle`, what a mode, the
limits and the failsafes read and move (`firmware_model.app.flight.machine.Flight` is one)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from firmware_model.app.flight.answers import Answer
from firmware_model.app.flight.params import FlightParams
from firmware_model.app.mission import MissionRun, Pilot
from mavdialect.wire import FlightState

# in the air holding a setpoint the controller flies: where position and velocity setpoints act (hover,
# offboard), a mission flies its items, a return flies home, an orbit flies its circle
AIRBORNE = frozenset((FlightState.HOVER, FlightState.MISSION, FlightState.RTL, FlightState.OFFBOARD,
                      FlightState.ORBIT))
TAKES_SETPOINTS = frozenset((FlightState.HOVER, FlightState.OFFBOARD))


class Vehicle(Pilot, Protocol):
    """The state and the setpoint (paper frame) the modes share, and the transitions they make. Besides a
    mission's `Pilot`: the state, the velocity a setpoint moves at, an attitude setpoint (phi, theta, the
    climb its thrust asks) and the tilt flown towards it, offboard's ground (armed on it, rising from it),
    the return home (the GCS failsafe's), the height a takeoff climbs to, the fix failsafe's hold, the age
    of the last setpoint taken, where a return goes, and the STATUSTEXT said."""

    state: FlightState
    vel: tuple[float, float, float] | None
    att: tuple[float, float, float] | None
    tilt: tuple[float, float]
    grounded: bool
    lifting: bool
    settling: bool
    returning: bool
    target_z: float
    fix_hold: float | None
    setpoint_age: float | None
    rtl_to: tuple[float, float]
    events: list[str]
    mission: MissionRun

    @property
    def params(self) -> FlightParams: ...

    @property
    def home(self) -> tuple[float, float]: ...

    @property
    def rally(self) -> Sequence[tuple[float, float]]: ...

    @property
    def faults(self) -> dict[str, str]: ...

    @property
    def on_ground(self) -> bool: ...

    @property
    def name(self) -> str: ...

    def switch(self, state: FlightState) -> None: ...

    def return_step(self, to: tuple[float, float]) -> bool: ...

    def tilt_step(self, phi: float, theta: float) -> None: ...

    def goal_step(self, speed: float = ...) -> None: ...

    def land(self) -> Answer: ...

    def rtl(self) -> Answer: ...
