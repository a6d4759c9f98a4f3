"""The flight states' handlers, one per state (`MODES`, keyed by `mavdialect.wire.FlightState`): the
ground states, takeoff, hover, land, mission, rtl, offboard and orbit. The state machine dispatches its
control period to the handler of its state."""

from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.modes.ground import Disarmed, Ground
from firmware_model.app.flight.modes.hover import Hover
from firmware_model.app.flight.modes.land import Land
from firmware_model.app.flight.modes.mission import Mission
from firmware_model.app.flight.modes.offboard import Offboard
from firmware_model.app.flight.modes.orbit import Orbit
from firmware_model.app.flight.modes.rtl import Rtl
from firmware_model.app.flight.modes.takeoff import Takeoff
from mavdialect.wire import FlightState

MODES: dict[FlightState, type[Mode]] = {
    FlightState.BOOT: Ground,
    FlightState.DISARMED: Disarmed,
    FlightState.ARMED: Ground,
    FlightState.TAKEOFF: Takeoff,
    FlightState.HOVER: Hover,
    FlightState.LAND: Land,
    FlightState.MISSION: Mission,
    FlightState.RTL: Rtl,
    FlightState.OFFBOARD: Offboard,
    FlightState.ORBIT: Orbit,
}

__all__ = ["MODES", "Disarmed", "Estimate", "Ground", "Hover", "Land", "Mission", "Mode", "Offboard", "Orbit",
           "Rtl", "Takeoff"]
