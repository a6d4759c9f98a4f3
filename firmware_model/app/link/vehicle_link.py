"""The vehicle link: bytes in (`receive`), bytes out (the `send` callable, paced by the `room` the host's
transmit path has: `out.Out`), each message handed to its sub-protocol by a table keyed by message id.
Whatever carries the bytes (a UDP socket, a serial port, the AC4490 radio model) is not this package's
business."""

from __future__ import annotations

import logging
from collections.abc import Callable
from enum import IntEnum
from typing import Any

from firmware_model.app.firmware import Firmware
from firmware_model.app.link.commands import Commands
from firmware_model.app.link.missions import MESSAGES as MISSION_MESSAGES
from firmware_model.app.link.missions import MissionLink
from firmware_model.app.link.out import Out
from firmware_model.app.link.parameters import ParamProtocol, apply_live
from firmware_model.app.link.setpoints import Setpoints
from firmware_model.app.link.signing import Signing
from firmware_model.app.link.telemetry import Telemetry
from firmware_model.app.params import Params
from mavdialect import mavlink as ml
from mavdialect.receiver import VerifyingMAVLink
from mavdialect.wire import VEHICLE, Result

log = logging.getLogger(__name__)


class To(IntEnum):
    """Whom a message must be addressed to for the vehicle to act on it."""

    ANYONE = 0  # a broadcast by nature (HEARTBEAT)
    SYSTEM = 1  # this system, any component (SET_MODE has no target component)
    VEHICLE = 2  # this system and the autopilot component (or 0 for either)


class VehicleLink:
    """One GCS link of the firmware. `tick(t_us)` after every control tick; `receive(bytes)` as they come.

    Its sub-protocols, as ArduPilot's GCS_MAVLink has them: `telemetry`, `commands`, `parameters`,
    `signing`, `setpoints`, `missions`; each reaches the firmware through its public surface only."""

    def __init__(self, fw: Firmware, params: Params, send: Callable[[bytes], None],
                 apply: Callable[[str, float], None] | None = None, setup_signing: bool = False,
                 room: Callable[[], float] | None = None) -> None:
        self.fw = fw
        self.params = params
        self.origin = params.origin()  # read at boot, as the HOME_* parameters say
        self.sysid = int(params.values["SYSID_THISMAV"])
        self.out = Out(send, self.sysid, VEHICLE.compid, room)
        self.rx = VerifyingMAVLink(None)
        self.rx.robust_parsing = True
        self.rx_messages = 0
        self.rx_errors = 0  # bytes that did not make a valid frame (bad CRC, garbage)
        self.gcs_seen_us: int | None = None
        self.gcs_heartbeats = 0  # GCS HEARTBEATs taken (the host sees one arrive and be taken)
        self.gcs_gap_us: int | None = None  # between the last two of them, vehicle time
        self.tx_dropped: Callable[[], int] = lambda: 0  # the host's SCI: messages dropped at its TX ring
        self.rx_dropped: Callable[[], int] = lambda: 0  # the host's datagram filter: datagrams not whole
        self._events_sent = 0
        self._alerts_sent = 0
        self.signing = Signing(self.out, self.rx, params, setup_signing)
        self.missions = MissionLink(self.out, fw, params, self.origin)
        self.telemetry = Telemetry(self.out, fw, self.origin, self.missions.current_fields, self._errors)
        self.parameters = ParamProtocol(self.out, params,
                                        apply or (lambda name, v: apply_live(fw, params, name, v)))
        self.setpoints = Setpoints(self.out, fw, self.origin)
        self.commands = Commands(self.out, fw, self.telemetry, self.parameters, self.missions)
        commands = (ml.MAVLINK_MSG_ID_COMMAND_LONG, ml.MAVLINK_MSG_ID_COMMAND_INT)
        setpoints = (ml.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                     ml.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT)
        handlers: tuple[tuple[tuple[int, ...], Callable[[Any], None], To], ...] = (
            ((ml.MAVLINK_MSG_ID_HEARTBEAT,), self._heartbeat, To.ANYONE),
            (commands, self.commands.command, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,), self.parameters.request_list, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_PARAM_REQUEST_READ,), self.parameters.read, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_PARAM_SET,), self.parameters.set, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_SETUP_SIGNING,), self.signing.setup, To.VEHICLE),
            (setpoints, self.setpoints.position_target, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,), self.setpoints.attitude_target, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_SET_MODE,), self.commands.set_mode_message, To.SYSTEM),
            (MISSION_MESSAGES, self.missions.handle, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_MISSION_SET_CURRENT,), self._mission_set_current, To.VEHICLE),
            ((ml.MAVLINK_MSG_ID_REQUEST_DATA_STREAM,), self.telemetry.request_data_stream, To.VEHICLE),
        )
        self._handlers = {mid: (run, to) for mids, run, to in handlers for mid in mids}

    # ---- what the host and the tests see
    @property
    def now_us(self) -> int:
        return self.out.now_us

    @now_us.setter
    def now_us(self, t_us: int) -> None:
        self.out.now_us = t_us

    @property
    def tx_messages(self) -> int:
        return self.out.tx_messages

    def statustext(self, severity: int, text: str) -> None:
        self.out.statustext(severity, text)

    def _errors(self) -> tuple[int, int, int]:
        """SYS_STATUS's: frames that failed here; telemetry shed for want of room and messages dropped on
        the way out (the queue's, the SCI's); messages refused for their signature."""
        out = self.out
        return (self.rx_errors + self.rx_dropped(), out.shed + out.asked_dropped + self.tx_dropped(),
                self.signing.refused_unsigned)

    # ---- out
    def tick(self, t_us: int) -> None:
        """A control tick's output, in the order the link's room goes: what waits from before, the
        HEARTBEAT, the flight's texts and the parameter list (each only while nothing waits: the flight's
        lists and the list's cursor hold the rest), the missions' and the commands' messages, then the
        other telemetry with the room that is left."""
        out = self.out
        out.now_us = t_us
        self.signing.tick(t_us)
        out.flush()
        self.telemetry.tick(t_us, ml.MAVLINK_MSG_ID_HEARTBEAT)
        fl = self.fw.flight
        ev = fl.events
        while self._events_sent < len(ev) and not out.backlogged:
            out.statustext(ml.MAV_SEVERITY_INFO, ev[self._events_sent])
            self._events_sent += 1
        al = fl.alerts
        while self._alerts_sent < len(al) and not out.backlogged:
            out.statustext(ml.MAV_SEVERITY_CRITICAL, al[self._alerts_sent])
            self._alerts_sent += 1
        self.parameters.tick()
        self.missions.tick(t_us)
        for cmd, p1, p2 in fl.take_actions():  # the mission's DO items: the update law, learning, the payload
            ans = self.commands.action(cmd, p1, p2)
            severity = ml.MAV_SEVERITY_INFO if ans.result == Result.ACCEPTED else ml.MAV_SEVERITY_WARNING
            out.statustext(severity, f"mission: {ans.text}")
        if self.missions.current_changed():  # MISSION_CURRENT when it changes, besides its stream
            self.telemetry.send_now(ml.MAVLINK_MSG_ID_MISSION_CURRENT)
        self.telemetry.tick(t_us)

    # ---- in
    def receive(self, data: bytes) -> None:
        before = self.rx.total_receive_errors
        try:
            msgs = self.rx.parse_buffer(data) or []
        except ml.MAVError:
            msgs = []
        self.rx_errors += self.rx.total_receive_errors - before
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.signing.refused(m)
                continue
            self.rx_messages += 1
            try:
                self._handle(m)
            except Exception as e:  # one bad message must not take the link down
                log.exception("handling %s", m.get_type())
                if m.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                    self.out.send(ml.MAVLink_command_ack_message(m.command, Result.FAILED, 0, 0, 0, 0))
                self.out.statustext(ml.MAV_SEVERITY_ERROR, f"{m.get_type()} failed: {type(e).__name__}")

    def _handle(self, m: Any) -> None:
        handler = self._handlers.get(m.get_msgId())
        if handler is None:
            return
        run, to = handler
        if to == To.ANYONE or (m.target_system in (0, self.sysid) and (
                to == To.SYSTEM or getattr(m, "target_component", 0) in (0, VEHICLE.compid))):
            run(m)

    def _heartbeat(self, m: Any) -> None:
        if m.type == ml.MAV_TYPE_GCS:
            if self.gcs_seen_us is not None:
                self.gcs_gap_us = self.out.now_us - self.gcs_seen_us
            self.gcs_seen_us = self.out.now_us
            self.gcs_heartbeats += 1
            self.fw.flight.gcs_seen()

    def _mission_set_current(self, m: Any) -> None:
        self.missions.set_current(m)
        self.telemetry.send_now(ml.MAVLINK_MSG_ID_MISSION_CURRENT)
