"""The command protocol's vehicle end: COMMAND_LONG and COMMAND_INT carried out once and acknowledged
(a refusal also says why in a STATUSTEXT), a retransmission answered with its first result; the flight
modes (DO_SET_MODE, SET_MODE) through the mode table; the commands a mission item carries too."""

from __future__ import annotations

import math
from typing import Any

from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import Answer
from firmware_model.app.link.missions import MissionLink
from firmware_model.app.link.out import Out
from firmware_model.app.link.parameters import ParamProtocol
from firmware_model.app.link.repetition import same
from firmware_model.app.link.telemetry import Telemetry
from harness.frames import RELEASE
from mavdialect import mavlink as ml
from mavdialect import modes
from mavdialect.wire import ADAPT_NAMES, FORCE_DISARM, FlightState, Result

SENDERS_KEPT = 8  # the senders whose last COMMAND_LONG is kept for its retransmissions
# commands that only ask for something: a retransmission asks again (its answer may be what was lost)
QUERIES = frozenset((ml.MAV_CMD_REQUEST_MESSAGE, ml.MAV_CMD_GET_HOME_POSITION,
                     ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, ml.MAV_CMD_SET_MESSAGE_INTERVAL))
# commands that are mission items too (firmware_model.app.mission's ACTION steps)
ACTIONS = frozenset((ml.MAV_CMD_QS_SET_ADAPT, ml.MAV_CMD_QS_SET_LEARNING, ml.MAV_CMD_DO_GRIPPER))
PARAM_FIELDS = ("param1", "param2", "param3", "param4", "param5", "param6", "param7", "x", "y", "z", "frame")


class Commands:
    """The link's commands; `command` for each COMMAND_LONG or COMMAND_INT addressed to the vehicle."""

    def __init__(self, out: Out, fw: Firmware, telemetry: Telemetry, parameters: ParamProtocol,
                 missions: MissionLink) -> None:
        self.out = out
        self.fw = fw
        self.telemetry = telemetry
        self.parameters = parameters
        self.missions = missions
        self._unsupported_said: set[int] = set()
        # each sender's last COMMAND_LONG executed (command and parameters) and its result: a
        # retransmission of it (confirmation > 0: its ACK was lost on the radio) gets that result again
        self._last: dict[tuple[int, int], tuple[tuple[Any, ...], int]] = {}

    def ack(self, cmd: int, ans: Answer) -> None:
        self.out.send(ml.MAVLink_command_ack_message(cmd, ans.result, 0, 0, 0, 0))
        if ans.result != Result.ACCEPTED:
            self.out.statustext(ml.MAV_SEVERITY_WARNING, ans.text)

    def command(self, m: Any) -> None:
        """A command, carried out once: the command protocol retransmits a COMMAND_LONG whose ACK it did
        not get with its confirmation counted up, and the first one may have been carried out (a takeoff
        that completed, a land that disarmed); the retransmission of one accepted is answered ACCEPTED,
        not run again into a refusal of what the vehicle already did. A refused one did nothing and a
        query only asks, so those run again (the reason, or the answer, is said again). A sender
        retransmits only the command it last sent, so no clock is needed (the ground station's retry
        timeout is its own time, which at `--speed 0` runs slower than the vehicle's)."""
        sender = (m.get_srcSystem(), m.get_srcComponent())
        key = (m.get_type(), m.command, *(same(getattr(m, f)) for f in PARAM_FIELDS if hasattr(m, f)))
        last = self._last.get(sender)
        if getattr(m, "confirmation", 0) > 0 and last is not None and last[0] == key:
            self.out.send(ml.MAVLink_command_ack_message(m.command, last[1], 0, 0, 0, 0))
            return
        result = self._execute(m)
        self._last.pop(sender, None)
        if result != Result.ACCEPTED or m.command in QUERIES:
            return  # nothing to answer from: a retransmission runs again
        self._last[sender] = (key, result)
        while len(self._last) > SENDERS_KEPT:  # the longest-silent sender goes first
            del self._last[next(iter(self._last))]

    def _execute(self, m: Any) -> int:
        """Carry out a command and ACK it; its MAV_RESULT."""
        c = m.command
        p = (m.param1, m.param2, m.param3, m.param4)
        p7 = m.param7 if m.get_type() == "COMMAND_LONG" else float(m.z)
        fl = self.fw.flight
        est = self.fw.est.state_float()
        if c == ml.MAV_CMD_COMPONENT_ARM_DISARM:
            ans = fl.arm(p[0] == 1.0, force=p[1] == FORCE_DISARM) if p[0] in (0.0, 1.0) else \
                Answer(Result.DENIED, f"arm/disarm: param1 must be 0 or 1, got {p[0]}")
        elif c == ml.MAV_CMD_NAV_TAKEOFF:
            ans = fl.takeoff(p7, est["z"])
        elif c == ml.MAV_CMD_NAV_LAND:
            ans = fl.land()
        elif c == ml.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ans = fl.rtl()
        elif c == ml.MAV_CMD_MISSION_START:  # param1: the first item to fly
            ans = self.missions.start(p[0])
        elif c == ml.MAV_CMD_DO_SET_MISSION_CURRENT:
            ans = fl.set_current(int(p[0]) if math.isfinite(p[0]) else -1)
            self.telemetry.send_now(ml.MAVLINK_MSG_ID_MISSION_CURRENT)
        elif c == ml.MAV_CMD_DO_SET_MODE:
            ans = self._set_mode(p[0], p[1], p[2])
        elif c == ml.MAV_CMD_SET_MESSAGE_INTERVAL:
            ans = self.telemetry.set_interval(p[0], p[1])
        elif c == ml.MAV_CMD_REQUEST_MESSAGE:
            ans = self.telemetry.request(p[0])
        elif c == ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.out.send(self.telemetry.autopilot_version())
            ans = Answer(Result.ACCEPTED, "")
        elif c == ml.MAV_CMD_GET_HOME_POSITION:  # MAVProxy and MAVSDK ask for it
            self.out.send(self.telemetry.home_position())
            ans = Answer(Result.ACCEPTED, "")
        elif c in ACTIONS:
            ans = self.action(c, p[0], p[1])
        else:
            ans = Answer(Result.UNSUPPORTED, f"command {c} is not supported by this vehicle")
            if c in self._unsupported_said:  # ACK every time, say why once
                self.out.send(ml.MAVLink_command_ack_message(c, ans.result, 0, 0, 0, 0))
                return int(ans.result)
            self._unsupported_said.add(c)
        self.ack(c, ans)
        return int(ans.result)

    # ---- flight modes
    def _set_mode(self, base: float, custom: float, sub: float) -> Answer:
        """DO_SET_MODE: the custom mode and sub mode through the mode table (mavdialect.modes)."""
        if not math.isfinite(base) or not int(base) & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return Answer(Result.DENIED, "set mode: only custom modes (base mode flag 1)")
        state = modes.selected(custom, sub)
        if state is None:
            return Answer(Result.DENIED, f"set mode {custom:g}/{sub:g}: not a mode this vehicle selects "
                                         f"({modes.help_text()})")
        return self._select(state)

    def set_mode_message(self, m: Any) -> None:
        """SET_MODE (no acknowledgement of its own: as ArduPilot does, a COMMAND_ACK for DO_SET_MODE)."""
        state = modes.selected_by_set_mode(m.custom_mode) \
            if m.base_mode & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
        ans = self._select(state) if state is not None else Answer(
            Result.DENIED, f"set mode {m.custom_mode}: not a mode this vehicle selects ({modes.help_text()})")
        self.ack(ml.MAV_CMD_DO_SET_MODE, ans)

    def _select(self, state: FlightState) -> Answer:
        """A flight mode selected: what the flight state machine does with it."""
        fl = self.fw.flight
        if state == FlightState.HOVER:
            e = self.fw.est.state_float()
            return fl.hold(e["x"], e["y"], e["z"])
        if state == FlightState.LAND:
            return fl.land()
        if state == FlightState.RTL:
            return fl.rtl()
        if state == FlightState.OFFBOARD:
            return fl.offboard()
        return self.missions.fly()

    # ---- what a mission item may carry too
    def action(self, c: int, p1: float, p2: float) -> Answer:
        """The update law (and nu), learning, the payload release."""
        if c == ml.MAV_CMD_QS_SET_ADAPT:
            return self._set_adapt(p1, p2)
        if c == ml.MAV_CMD_QS_SET_LEARNING:
            return self.parameters.set_live("CMAC_LEARN", p1, "learning")
        return self._gripper(p1, p2)

    def _gripper(self, instance: float, action: float) -> Answer:
        """MAV_CMD_DO_GRIPPER: the payload release on PORTA0 (instance 1, or 0: this aircraft has one),
        opened (GRIPPER_ACTION_RELEASE) or closed (GRAB)."""
        if instance not in (0.0, 1.0):
            return Answer(Result.DENIED, f"gripper {instance:g}: this aircraft has one payload release (1)")
        if action not in (ml.GRIPPER_ACTION_RELEASE, ml.GRIPPER_ACTION_GRAB):
            return Answer(Result.DENIED, f"gripper action {action:g}: 0 release or 1 grab")
        fw = self.fw
        if action == ml.GRIPPER_ACTION_RELEASE:
            fw.porta |= RELEASE
            return Answer(Result.ACCEPTED, "payload release open")
        fw.porta &= ~RELEASE
        return Answer(Result.ACCEPTED, "payload release closed")

    def _set_adapt(self, law: float, nu: float) -> Answer:
        if law not in ADAPT_NAMES:
            return Answer(Result.DENIED,
                          f"adaptation law must be 0 (alternate weights) or 1 (e-mod), got {law}")
        if not math.isnan(nu):
            a = self.parameters.set_live("CMAC_NU", nu, "nu")
            if a.result != Result.ACCEPTED:
                return a
        return self.parameters.set_live("CMAC_ADAPT", law, "adaptation law")
