"""The firmware's MAVLink 2 vehicle link, by sub-protocol as ArduPilot's GCS_MAVLink is cut:
`vehicle_link` (bytes in and out, the dispatch), `telemetry`, `commands`, `parameters`, `signing`,
`setpoints`, `missions` (with the mission protocol's transfers, `mission_protocol`), `out`, what they all
send through, and `repetition`, how a message sent again is recognised. Telemetry runs on the firmware's
clock, so its rates hold at any sim speed; every command gets a COMMAND_ACK, and a refusal also a
STATUSTEXT that says why."""

from firmware_model.app.link.vehicle_link import VehicleLink

__all__ = ["VehicleLink"]
