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
from firmware_model.app.mission.items import TURN_DEG
from harness.frames import RELEASE
from mavdialect import geo, modes, ned
from mavdialect import mavlink as ml
from mavdialect.mission_items import GLOBAL_FRAMES, INT32_MAX, global_to_ned, whole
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
            ans = self._takeoff(m, p, p7, est["z"])
        elif c == ml.MAV_CMD_NAV_LAND:
            ans = fl.land()
        elif c == ml.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ans = fl.rtl()
        elif c == ml.MAV_CMD_DO_REPOSITION:
            ans = self._reposition(m, p, p7)
        elif c == ml.MAV_CMD_DO_ORBIT:
            ans = self._orbit(m, p, p7)
        elif c == ml.MAV_CMD_MISSION_START:  # param1: the first item to fly
            ans = self.missions.start(p[0])
        elif c == ml.MAV_CMD_DO_SET_MISSION_CURRENT:
            ans = self._set_current(p[0])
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

    def _set_current(self, seq: float) -> Answer:
        """DO_SET_MISSION_CURRENT's param1: the item flown next (-1 or NaN keeps the current one); one with
        a fraction is no item, refused rather than truncated (0.5 would send the mission back to item 0)."""
        if math.isnan(seq):
            return self.fw.flight.set_current(-1)
        if not whole(seq):
            return Answer(Result.DENIED, f"mission item {seq:g} is not a whole number: no item")
        return self.fw.flight.set_current(int(seq))

    # ---- guided commands: a place on the map
    def _place(self, m: Any, alt: float, msl: bool) -> tuple[tuple[float, float] | None, float, str]:
        """A command's latitude, longitude (COMMAND_INT's x, y in degE7 in its frame, or COMMAND_LONG's
        param5, param6 in degrees) and altitude as the paper's x, y (None: not given, INT32_MAX or NaN) and
        height z (NaN: not given), or why not. The altitude is above mean sea level if `msl` or in
        COMMAND_LONG (MAV_FRAME_GLOBAL, as PX4 reads it), else as COMMAND_INT's frame says."""
        if m.get_type() == "COMMAND_INT" and m.frame not in GLOBAL_FRAMES:
            return None, math.nan, f"frame {m.frame} is not a global frame (use MAV_FRAME_GLOBAL_INT)"
        frame = ml.MAV_FRAME_GLOBAL if msl or m.get_type() == "COMMAND_LONG" else m.frame
        latlon, why = _lat_lon(m)
        if why:
            return None, math.nan, why
        if math.isinf(alt):
            return None, math.nan, "the altitude is infinite"
        lat_e7, lon_e7 = latlon or (0, 0)
        n, e, d = global_to_ned(self.missions.origin, frame, lat_e7, lon_e7, 0.0 if math.isnan(alt) else alt)
        x, y, z = ned.from_ned(n, e, d)
        return (None if latlon is None else (x, y)), (math.nan if math.isnan(alt) else z), ""

    def _takeoff(self, m: Any, p: tuple[float, float, float, float], alt: float, z_now: float) -> Answer:
        """MAV_CMD_NAV_TAKEOFF: straight up from where the aircraft is, to param7 above it; the yaw
        (param4) and the place (param5, param6, or COMMAND_INT's x, y in a global frame) are not flown, but
        one that is no yaw or no place is refused, as an item carrying them is."""
        if not (math.isnan(p[3]) or ned.is_yaw(p[3], TURN_DEG)):  # (common.xml: degrees, as an item's)
            return Answer(Result.DENIED, f"takeoff refused: yaw {p[3]:g} deg is not a heading within one "
                                         "turn (NaN: keep the heading)")
        if m.get_type() == "COMMAND_LONG" or m.frame in GLOBAL_FRAMES:
            _, why = _lat_lon(m)
            if why:
                return Answer(Result.DENIED, f"takeoff refused: {why}")
        return self.fw.flight.takeoff(alt, z_now)

    def _reposition(self, m: Any, p: tuple[float, float, float, float], alt: float) -> Answer:
        """MAV_CMD_DO_REPOSITION (MAVSDK's goto_location, QGroundControl's go to location): param1 the
        ground speed (-1, 0 or NaN: WPNAV_SPEED), param2 the flags (CHANGE_MODE: switch to hover), param4 the
        yaw (NED, rad; NaN keeps the heading); a place not given is the one flown to now. All of them NaN
        stops where the setpoint is, as PX4 pauses."""
        fl = self.fw.flight
        flags = 0.0 if math.isnan(p[1]) else p[1]
        if not (whole(flags) and 0 <= flags < 1 << 16):
            return Answer(Result.DENIED, f"reposition refused: param2 {p[1]:g} is not a flags bitmask")
        if not (math.isfinite(p[0]) or math.isnan(p[0])) or not (math.isfinite(p[3]) or math.isnan(p[3])):
            return Answer(Result.DENIED, "reposition refused: the speed or the yaw is infinite")
        if not (math.isnan(p[3]) or ned.is_yaw(p[3])):
            return Answer(Result.DENIED, f"reposition refused: yaw {p[3]:g} rad is not a heading within one "
                                         "turn (NaN: keep the heading)")
        xy, z, why = self._place(m, alt, msl=False)
        if why:
            return Answer(Result.DENIED, f"reposition refused: {why}")
        pause = xy is None and math.isnan(z) and math.isnan(p[3])
        tx, ty, tz = fl.target_position if fl.state == FlightState.HOVER and not pause else fl.setpoint
        heading = None if math.isnan(p[3]) else ned.yaw_from_ned(p[3])
        return fl.reposition(*(xy or (tx, ty)), tz if math.isnan(z) else z, heading,
                             0.0 if math.isnan(p[0]) else p[0],
                             bool(int(flags) & ml.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE))

    def _orbit(self, m: Any, p: tuple[float, float, float, float], alt: float) -> Answer:
        """MAV_CMD_DO_ORBIT: param1 the radius (positive clockwise), param2 the speed, param3 the yaw
        behaviour, param4 the angle to fly (rad; 0 on until stopped); the centre and its altitude above mean
        sea level in every frame, as PX4 reads param7 (MAVSDK's do_orbit sends an AMSL altitude in
        GLOBAL_RELATIVE_ALT), NaN or INT32_MAX: the orbit's own, or where the aircraft is."""
        xy, z, why = self._place(m, alt, msl=True)
        if why:
            return Answer(Result.DENIED, f"orbit refused: {why}")
        return self.fw.flight.orbit(p[0], p[1], p[2], p[3], xy, z)

    # ---- flight modes
    def _set_mode(self, base: float, custom: float, sub: float) -> Answer:
        """DO_SET_MODE: the custom mode and sub mode through the mode table (mavdialect.modes)."""
        if not (whole(base) and 0 <= base <= 0xFF):
            return Answer(Result.DENIED, f"set mode: base mode {base:g} is not a MAV_MODE_FLAG bitmask")
        if not int(base) & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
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


def _lat_lon(m: Any) -> tuple[tuple[int, int] | None, str]:
    """A command's latitude and longitude in degE7 (COMMAND_INT's x, y; COMMAND_LONG's param5, param6 in
    degrees), None if not given (INT32_MAX or NaN, both), or why they are no place: one given without the
    other, or either off the Earth."""
    if m.get_type() == "COMMAND_INT":
        kept = (m.x == INT32_MAX, m.y == INT32_MAX)
        lat, lon = m.x / 1e7, m.y / 1e7
    else:
        kept = (math.isnan(m.param5), math.isnan(m.param6))
        lat, lon = m.param5, m.param6
    if kept[0] != kept[1]:
        return None, "latitude and longitude: give both, or neither (to keep the place)"
    if kept[0]:
        return None, ""
    if not (geo.is_latitude(lat) and geo.is_longitude(lon)):
        return None, f"latitude {lat:g}, longitude {lon:g} are not on Earth"
    if m.get_type() == "COMMAND_INT":
        return (m.x, m.y), ""
    return (geo.to_e7(lat), geo.to_e7(lon)), ""
