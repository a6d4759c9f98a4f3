"""The flight state machine (`Flight`, in `machine`): its states' handlers, one per state (`modes`), what
a setpoint must keep to (`limits`), what is done about a fault (`failsafes`), its parameters and its
answers. A mission's items are flown by `firmware_model.app.mission.execution`."""

from firmware_model.app.flight.answers import Answer, Refusal
from firmware_model.app.flight.guidance import HEADING_TOL_RAD
from firmware_model.app.flight.machine import Flight
from firmware_model.app.flight.params import CEILING_M, REACH_M, TOP_SPEED_MPS, FlightParams
from firmware_model.app.flight.vehicle import AIRBORNE, TAKES_SETPOINTS, Vehicle
from firmware_model.app.mission import STILL_MPS, ZONE_STEP_M

__all__ = ["AIRBORNE", "CEILING_M", "HEADING_TOL_RAD", "REACH_M", "STILL_MPS", "TAKES_SETPOINTS",
           "TOP_SPEED_MPS", "ZONE_STEP_M", "Answer", "Flight", "FlightParams", "Refusal", "Vehicle"]
