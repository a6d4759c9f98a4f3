"""The firmware's MAVLink 2 vehicle link: telemetry on sim time, commands, the parameter protocol.

Bytes in (`receive`), bytes out (the `send` callable): whatever carries them (a UDP socket, a serial
port, the AC4490 radio model) is not this module's business. Telemetry runs on the firmware's clock, so
its rates hold at any sim speed. Every command gets a COMMAND_ACK; a refusal also gets a STATUSTEXT that
says why. Positions and angles go out in NED (mavdialect.ned).
"""

from __future__ import annotations

import logging
import math
import secrets
import time
from collections.abc import Callable
from typing import Any

from autopilot.law import M_DPHI, M_DPSI, M_DTHETA, M_PHI, M_PSI, M_THETA, M_VX, M_VY, M_VZ, M_X, M_Y, M_Z
from firmware_model.app import mission
from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import Answer, Refusal
from firmware_model.app.mission import MissionStore
from firmware_model.app.mission_protocol import MissionProtocol
from firmware_model.app.params import MISSION_BASE, MISSION_LEN, TABLE, ParamError, Params
from firmware_model.app.qformats import measurement_floats
from harness.frames import AN_ACCEL, AN_GYRO, AN_TEMP, RELEASE
from mavdialect import geo, modes, ned
from mavdialect import mavlink as ml
from mavdialect.framing import send_fields
from mavdialect.mission_items import FENCE, GLOBAL_FRAMES, MISSION, TYPES, global_to_ned
from mavdialect.receiver import VerifyingMAVLink
from mavdialect.wire import (
    ADAPT_CODES,
    ADAPT_NAMES,
    FORCE_DISARM,
    MASK_POSITION,
    MASK_POSITION_VELOCITY,
    POS_IGNORED,
    TELEMETRY_HZ,
    VEHICLE,
    VEL_IGNORED,
    YAW_IGNORED,
    FlightState,
    Result,
    SendTo,
    param_name,
    version_word,
)

log = logging.getLogger(__name__)

# REQUEST_DATA_STREAM's groups, as ArduPilot maps them
STREAMS: dict[int, tuple[int, ...]] = {
    ml.MAV_DATA_STREAM_RAW_SENSORS: (ml.MAVLINK_MSG_ID_RAW_IMU,),
    ml.MAV_DATA_STREAM_EXTENDED_STATUS: (ml.MAVLINK_MSG_ID_SYS_STATUS, ml.MAVLINK_MSG_ID_HOME_POSITION,
                                         ml.MAVLINK_MSG_ID_MISSION_CURRENT),
    ml.MAV_DATA_STREAM_RC_CHANNELS: (ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,),
    ml.MAV_DATA_STREAM_POSITION: (ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                  ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED),
    ml.MAV_DATA_STREAM_EXTRA1: (ml.MAVLINK_MSG_ID_ATTITUDE,),
    ml.MAV_DATA_STREAM_EXTRA2: (ml.MAVLINK_MSG_ID_QS_CMAC_STATUS,),
}
STREAMS[ml.MAV_DATA_STREAM_ALL] = tuple(m for g in STREAMS.values() for m in g)
SIGNING_RESERVE = 100_000  # 1 s of signing timestamp (10 us units): how far the persisted bound leads
EPISODE_GAP_US = 2_000_000  # refused setpoints this far apart are a new episode (a person, not a stream)
SETPOINT_FIELDS = ("coordinate_frame", "type_mask", "x", "y", "z", "lat_int", "lon_int", "alt", "vx", "vy",
                   "vz", "yaw")
SENDERS_KEPT = 8  # the senders whose last COMMAND_LONG is kept for its retransmissions
# commands that only ask for something: a retransmission asks again (its answer may be what was lost)
QUERIES = frozenset((ml.MAV_CMD_REQUEST_MESSAGE, ml.MAV_CMD_GET_HOME_POSITION,
                     ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, ml.MAV_CMD_SET_MESSAGE_INTERVAL))
PARAMS_PER_TICK = 5  # PARAM_VALUE messages per 20 ms tick while a list is streamed: 250/s
# the monitor's faults (firmware_model.app.failsafe), by name, and the SYS_STATUS sensor each one is
FAULT_BITS = {"gyro": ml.MAV_SYS_STATUS_SENSOR_3D_GYRO, "accelerometer": ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
              "fix": ml.MAV_SYS_STATUS_SENSOR_VISION_POSITION, "battery": ml.MAV_SYS_STATUS_SENSOR_BATTERY}
# what AUTOPILOT_VERSION says the vehicle does, exactly: no FTP, no terrain, no attitude targets
CAPABILITIES = (ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | ml.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | ml.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | ml.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | ml.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | ml.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | ml.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
# commands that are mission items too (firmware_model.app.mission's ACTION steps)
ACTIONS = frozenset((ml.MAV_CMD_QS_SET_ADAPT, ml.MAV_CMD_QS_SET_LEARNING, ml.MAV_CMD_DO_GRIPPER))
MISSION_MESSAGES = frozenset(("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST",
                              "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL",
                              "MISSION_ACK", "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST"))


def _same(v: float) -> float | str:
    """A parameter as the retransmission check compares it: NaN (a "leave as is" parameter, as ground
    stations send it) is the same as NaN."""
    return "nan" if v != v else v


class VehicleLink:
    """One GCS link of the firmware. `tick(t_us)` after every control tick; `receive(bytes)` as they come."""

    def __init__(self, fw: Firmware, params: Params, send: Callable[[bytes], None],
                 apply_live: Callable[[str, float], None] | None = None, setup_signing: bool = False) -> None:
        self.fw = fw
        self.params = params
        self.origin = params.origin()  # read at boot, as the HOME_* parameters say
        self.sysid = int(params.values["SYSID_THISMAV"])
        self.mav = ml.MAVLink(SendTo(send), srcSystem=self.sysid, srcComponent=VEHICLE.compid)
        self.rx = VerifyingMAVLink(None)
        self.rx.robust_parsing = True
        # the newest timestamp accepted before this boot: nothing at or below it is accepted again
        self._reserved = self.rx.floor = params.signing_floor()
        self.rx.on_accept = self._accepted
        self.setup_signing = setup_signing  # SETUP_SIGNING unsigned: only where the operator allows it
        self.key_corrupt = False
        self.apply_live = apply_live or self._apply_live
        self.interval_us = {m: round(1e6 / hz) for m, hz in TELEMETRY_HZ.items()}
        self.next_us = dict.fromkeys(TELEMETRY_HZ, 0)
        self._due_us = 0  # the earliest of next_us: before it, a tick sends no telemetry
        self._param_queue: list[int] = []
        self._events_sent = 0
        self._alerts_sent = 0
        self.now_us = 0
        self.rx_messages = 0
        self.rx_errors = 0  # bytes that did not make a valid frame (bad CRC, garbage)
        self.tx_messages = 0
        self.gcs_seen_us: int | None = None
        self._status_seq = 0
        self._unsupported_said: set[int] = set()
        # the refused setpoints' episode (its cause, the flight state, the setpoint's fields) and its
        # latest refusal: a client streaming a setpoint into a refusal hears why once, until a setpoint is
        # taken, the cause, the state or the setpoint changes, or the refusals pause
        self._setpoint_said: tuple[tuple[Any, ...], int] | None = None
        # each sender's last COMMAND_LONG executed (command and parameters) and its result: a
        # retransmission of it (confirmation > 0: its ACK was lost on the radio) gets that result again
        self._last_command: dict[tuple[int, int], tuple[tuple[Any, ...], int]] = {}
        self.tx_dropped: Callable[[], int] = lambda: 0  # the host's SCI: messages dropped at its TX ring
        self.rx_dropped: Callable[[], int] = lambda: 0  # the host's datagram filter: datagrams not whole
        self.refused_unsigned = 0  # messages refused for a missing or wrong signature (signing on)
        self._refused_said = 0
        self._refused_said_s = -1  # the second of sim time in which the refusals were last said
        self.set_key(params.signing_key())
        if params.key_state() == "corrupt":  # fail closed: signing stays required and no key verifies
            self.key_corrupt = True
            self.set_key(secrets.token_bytes(32))
        # the mission, fence and rally lists: kept in the EEPROM, flown by the flight state machine
        self.missions = MissionStore(params.eeprom, MISSION_BASE, MISSION_LEN)
        self.mission = MissionProtocol(self.missions, self._send, self._warn, self.mission_limits,
                                       self._mission_changed, self._may_change)
        for t in TYPES:
            self._mission_changed(t)
        self._current_sent: tuple[int, int, int, int] | None = None

    def _apply_live(self, name: str, v: float) -> None:
        """A parameter that acts at once: into the running firmware."""
        fw, vals = self.fw, self.params.values
        if name in ("CMAC_ADAPT", "CMAC_NU"):
            fw.law.set_law(ADAPT_NAMES[int(vals["CMAC_ADAPT"])], vals["CMAC_NU"])
        elif name == "CMAC_LEARN":
            fw.law.set_learning(v == 1.0)
        else:
            fw.flight.set_params(self.params.flight())

    # ---- MAVLink 2 signing
    @property
    def signing(self) -> bool:
        return self.rx.signing.secret_key is not None

    def set_key(self, key: bytes | None) -> None:
        """Signing on with this 32-byte key (telemetry signed, unsigned commands refused), or off (None)."""
        for m in (self.mav, self.rx):
            m.signing.secret_key = key
            m.signing.sign_outgoing = key is not None
        # the spec's timestamp: 10 us units since 2015-01-01, from the host's clock (it must only increase,
        # across restarts too; MAVLink counts on it, not on sim time)
        now = max(int((time.time() - 1420070400) * 1e5), self.rx.floor + 1)  # the spec: max(clock, stored)
        self.mav.signing.timestamp = max(self.mav.signing.timestamp, now)
        # incoming: a stream the link has not seen may be at most a minute old (pymavlink's rule, against
        # replays, measured from this clock)
        self.rx.signing.timestamp = max(self.rx.signing.timestamp, now)
        # unsigned, still accepted: heartbeats and the local radio's RADIO_STATUS, as ArduPilot does
        # on a trusted link (setup_signing), SETUP_SIGNING too: a key record that failed closed is mended
        # there, as the operator can with --signing-passphrase
        unsigned = {ml.MAVLINK_MSG_ID_HEARTBEAT, ml.MAVLINK_MSG_ID_RADIO_STATUS}
        if self.setup_signing:
            unsigned.add(ml.MAVLINK_MSG_ID_SETUP_SIGNING)
        self.rx.signing.allow_unsigned_callback = lambda mav, msgid: msgid in unsigned

    def _accepted(self, ts: int) -> None:
        """A verified frame's timestamp: the EEPROM keeps a bound above every one accepted, a second ahead
        (so it is written about once a second of timestamps, not once a message)."""
        if ts > self._reserved:
            self._reserved = ts + SIGNING_RESERVE
            self.params.store_signing_floor(self._reserved)

    # ---- out
    def _send(self, msg: Any) -> None:
        self.mav.send(msg)
        self.tx_messages += 1

    def _send_fields(self, cls: type[ml.MAVLink_message], *args: Any) -> None:
        """`_send(cls(*args))`, without the message object where the link is unsigned (telemetry)."""
        send_fields(self.mav, cls, *args)
        self.tx_messages += 1

    def _warn(self, text: str) -> None:
        self.statustext(ml.MAV_SEVERITY_WARNING, text)

    def _send_telemetry(self, mid: int) -> None:
        """A telemetry message now, outside its stream."""
        cls, args = self._fields(mid)
        self._send_fields(cls, *args)

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-byte chunks with an id when longer (MAVLink 2's extension)."""
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            self._send(ml.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._status_seq = (self._status_seq % 0xFFFF) + 1
        for k in range(0, len(data), 50):
            self._send(ml.MAVLink_statustext_message(severity, data[k:k + 50], self._status_seq, k // 50))

    def tick(self, t_us: int) -> None:
        self.now_us = t_us
        if self.refused_unsigned != self._refused_said:  # say so, at most once a second
            if t_us // 1_000_000 != self._refused_said_s:
                self._refused_said_s = t_us // 1_000_000
                self.statustext(ml.MAV_SEVERITY_WARNING,
                                f"signing: refused {self.refused_unsigned} unsigned/badly signed/replayed")
                self._refused_said = self.refused_unsigned
        ev = self.fw.flight.events
        while self._events_sent < len(ev):
            self.statustext(ml.MAV_SEVERITY_INFO, ev[self._events_sent])
            self._events_sent += 1
        al = self.fw.flight.alerts
        while self._alerts_sent < len(al):
            self.statustext(ml.MAV_SEVERITY_CRITICAL, al[self._alerts_sent])
            self._alerts_sent += 1
        if t_us >= self._due_us:
            nxt_due = t_us + 1_000_000_000
            for mid, iv in self.interval_us.items():
                nxt = self.next_us[mid]
                if iv > 0 and t_us >= nxt:
                    cls, args = self._fields(mid)
                    self._send_fields(cls, *args)
                    nxt += iv
                    nxt = self.next_us[mid] = nxt if nxt > t_us else t_us + iv
                if iv > 0 and nxt < nxt_due:
                    nxt_due = nxt
            self._due_us = nxt_due
        for _ in range(min(PARAMS_PER_TICK, len(self._param_queue))):
            self._send(self._param_value(self._param_queue.pop(0)))
        self.mission.tick(t_us)
        fl = self.fw.flight
        for seq in fl.take_reached():
            self._send(ml.MAVLink_mission_item_reached_message(seq))
        for cmd, p1, p2 in fl.take_actions():  # the mission's DO items: the update law, learning, the payload
            ans = self._action(cmd, p1, p2)
            ok = ans.result == Result.ACCEPTED
            self.statustext(ml.MAV_SEVERITY_INFO if ok else ml.MAV_SEVERITY_WARNING, f"mission: {ans.text}")
        now = self._mission_current_key()
        if now != self._current_sent:  # MISSION_CURRENT when it changes, besides its stream
            self._send_telemetry(ml.MAVLINK_MSG_ID_MISSION_CURRENT)

    # ---- telemetry
    def _meas(self) -> list[float]:
        return measurement_floats(self.fw.meas)

    def _heartbeat_fields(self) -> tuple[type[ml.MAVLink_message], tuple[Any, ...]]:
        fl = self.fw.flight
        base = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ml.MAV_MODE_FLAG_GUIDED_ENABLED
        if fl.armed:
            base |= ml.MAV_MODE_FLAG_SAFETY_ARMED
        status = (ml.MAV_STATE_BOOT if fl.state == FlightState.BOOT else ml.MAV_STATE_ACTIVE if fl.armed
                  else ml.MAV_STATE_STANDBY)
        return ml.MAVLink_heartbeat_message, (ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC, base,
                                              modes.custom_mode(fl.state), status, 3)

    def _message(self, mid: int) -> Any:
        cls, args = self._fields(mid)
        return cls(*args)

    def _fields(self, mid: int) -> tuple[type[ml.MAVLink_message], tuple[Any, ...]]:
        """The telemetry message `mid` now: its class and constructor arguments."""
        fw = self.fw
        t_ms = (self.now_us // 1000) & 0xFFFFFFFF
        if mid == ml.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat_fields()
        if mid == ml.MAVLINK_MSG_ID_SYS_STATUS:
            load = fw.cpu_load()[1]
            sensors = (ml.MAV_SYS_STATUS_SENSOR_3D_GYRO | ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                       | ml.MAV_SYS_STATUS_SENSOR_VISION_POSITION | ml.MAV_SYS_STATUS_SENSOR_BATTERY)
            healthy = sensors if fw.calibrated else 0
            for key, bit in FAULT_BITS.items():  # the monitor's faults clear the sensor's health bit
                if fw.monitor is not None and any(k.startswith(key) for k in fw.monitor.faults):
                    healthy &= ~bit
            # errors_comm: frames that failed their CRC here; errors_count1: telemetry dropped at the full SCI
            # ring; errors_count2: messages refused for their signature
            return ml.MAVLink_sys_status_message, (
                sensors, sensors, healthy, min(1000, round(load * 1000)),
                round(fw.est.vbatt_q10 * 1000 / 1024), -1, -1, 0,
                (self.rx_errors + self.rx_dropped()) & 0xFFFF,
                self.tx_dropped() & 0xFFFF, self.refused_unsigned & 0xFFFF, 0, 0)
        if mid == ml.MAVLINK_MSG_ID_RAW_IMU:
            c = fw.atd.results.tolist()  # raw 10-bit codes: accelerometers, gyros, their temperatures: "mag"
            return ml.MAVLink_raw_imu_message, (self.now_us, *c[AN_ACCEL:AN_ACCEL + 3],
                                                *c[AN_GYRO:AN_GYRO + 3], *c[AN_TEMP:AN_TEMP + 3], 0, 0)
        if mid == ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            cfg = fw.esc.config
            us = [round(d * 1e6 / cfg.clock_hz) if cfg else 0 for d in fw.duty.tolist()]
            return ml.MAVLink_servo_output_raw_message, (self.now_us & 0xFFFFFFFF, 0, *us, 0, 0, 0, 0)
        if mid == ml.MAVLINK_MSG_ID_QS_CMAC_STATUS:
            return self._cmac_fields(t_ms)
        if mid == ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            # the position flown to (the destination of a goto, as ArduPilot reports it), and the velocity
            # the setpoint moves at (a velocity setpoint's, or a goto's WPNAV_SPEED)
            fl = self.fw.flight
            n, e, d = ned.to_ned(*fl.target_position)
            vel = fl.target_velocity
            vn, ve, vd = ned.to_ned(*vel) if vel is not None else (0.0, 0.0, 0.0)
            mask = MASK_POSITION_VELOCITY if vel is not None else MASK_POSITION  # + velocity while one moves
            return ml.MAVLink_position_target_local_ned_message, (
                t_ms, ml.MAV_FRAME_LOCAL_NED, mask & ~YAW_IGNORED, n, e, d, vn, ve, vd, 0, 0, 0,
                ned.yaw_to_ned(self.fw.held_heading()), 0)  # the yaw held: what the aircraft does
        m = self._meas()
        if mid == ml.MAVLINK_MSG_ID_ATTITUDE:
            r, p, y = ned.attitude_to_ned(m[M_PHI], m[M_THETA], m[M_PSI])
            pr, qr, rr = ned.attitude_to_ned(m[M_DPHI], m[M_DTHETA], m[M_DPSI])
            return ml.MAVLink_attitude_message, (t_ms, r, p, ned.wrap_pi(y), pr, qr, rr)
        if mid == ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            n, e, d = ned.to_ned(m[M_X], m[M_Y], m[M_Z])
            vn, ve, vd = ned.to_ned(m[M_VX], m[M_VY], m[M_VZ])
            return ml.MAVLink_local_position_ned_message, (t_ms, n, e, d, vn, ve, vd)
        if mid == ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:  # the estimate on the map, through the origin
            n, e, d = ned.to_ned(m[M_X], m[M_Y], m[M_Z])
            vn, ve, vd = ned.to_ned(m[M_VX], m[M_VY], m[M_VZ])
            lat, lon, alt = geo.to_global(self.origin, n, e, d)
            hdg = round(math.degrees(ned.yaw_to_ned(m[M_PSI])) * 100) % 36000
            return ml.MAVLink_global_position_int_message, (
                t_ms, geo.to_e7(lat), geo.to_e7(lon), round(alt * 1000), round(-d * 1000),
                round(vn * 100), round(ve * 100), round(vd * 100), hdg)
        if mid == ml.MAVLINK_MSG_ID_HOME_POSITION:
            return self._home_fields()
        if mid == ml.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self._mission_current_fields()
        raise KeyError(mid)

    def _mission_current_key(self) -> tuple[int, int, int, int]:
        fl = self.fw.flight
        seq, total, started = fl.mission_progress
        if not total:
            state = ml.MISSION_STATE_NO_MISSION
        elif seq >= total:
            state = ml.MISSION_STATE_COMPLETE
        elif fl.state == FlightState.MISSION:
            state = ml.MISSION_STATE_ACTIVE
        else:
            state = ml.MISSION_STATE_PAUSED if started else ml.MISSION_STATE_NOT_STARTED
        mode = 1 if fl.state == FlightState.MISSION else 2
        return min(seq, max(total - 1, 0)), total, state, mode

    def _mission_current_fields(self) -> tuple[type[ml.MAVLink_message], tuple[Any, ...]]:
        """MISSION_CURRENT: the item flown next (the last one once the mission is complete), the count, the
        mission's state, and whether the vehicle is in the mission mode (1) or not (2)."""
        key = self._current_sent = self._mission_current_key()
        return ml.MAVLink_mission_current_message, key

    # ---- missions
    def mission_limits(self) -> mission.Limits:
        """What a mission item is checked against now: the fence (FENCE_RADIUS, FENCE_ALT_MAX, the zones),
        WPNAV_SPEED, the home origin and the takeoff point, the update law's codes and CMAC_NU's range."""
        fl = self.fw.flight
        nu = TABLE[self.params.index("CMAC_NU")]
        p = fl.params
        return mission.Limits(self.origin, fl.home, p.max_dist_m, p.max_alt_m, p.max_speed_mps,
                              fl.zones, (nu.lo, nu.hi), tuple(float(k) for k in ADAPT_NAMES))

    def _mission_changed(self, mtype: int) -> None:
        """A list stored (or read at boot): into the flight state machine, in the local frame."""
        items, fl = self.missions.lists[mtype], self.fw.flight
        if mtype == MISSION:
            fl.set_mission([mission.to_step(it, self.origin) for it in items])
        elif mtype == FENCE:
            fl.set_fence(mission.zones(items, self.origin))
        else:
            fl.set_rally(mission.rally_points(items, self.origin))

    def _may_change(self, mtype: int) -> str:
        if mtype == MISSION and self.fw.flight.state == FlightState.MISSION:
            return "mission upload refused: it is being flown (select hover first)"
        return ""

    def _mission_start(self, first: float) -> Answer:
        """MAV_CMD_MISSION_START: from item `first`; the current item stays as it was if the start is
        refused."""
        total = self.fw.flight.mission_progress.total
        if not (math.isfinite(first) and first == int(first) and 0 <= first < max(total, 1)):
            return Answer(Result.DENIED, f"mission start: item {first:g} does not exist (the mission has "
                                         f"{total})")
        return self._start_mission(int(first))

    def _start_mission(self, first: int | None = None) -> Answer:
        """The mission mode (from item `first`, or the current one): the stored items checked again
        against the fence and limits of now (a parameter may have changed since the upload), then flown."""
        lim = self.mission_limits()
        for seq, it in enumerate(self.missions.lists[MISSION]):
            bad = mission.check_item(MISSION, seq, it, lim)
            if bad is not None:
                return Answer(Result.DENIED, f"mission refused: {bad.text}")
        return self.fw.flight.start_mission(self.fw.est.state_float()["z"], first)

    def _cmac_fields(self, t_ms: int) -> tuple[type[ml.MAVLink_message], tuple[Any, ...]]:
        s = self.fw.law.status()
        return ml.MAVLink_qs_cmac_status_message, (t_ms, s.w_norm, s.p_norm, s.tau_norm, s.w_max, s.cells,
                                                   ADAPT_CODES[s.adapt], 1 if s.learning else 0, s.p_max)

    def home_position(self) -> Any:
        """The takeoff point: local NED, and on the map through the home origin (geo)."""
        cls, args = self._home_fields()
        return cls(*args)

    def _home_fields(self) -> tuple[type[ml.MAVLink_message], tuple[Any, ...]]:
        n, e, d = ned.to_ned(self.fw.flight.home[0], self.fw.flight.home[1], 0.0)
        lat, lon, alt = geo.to_global(self.origin, n, e, d)
        return ml.MAVLink_home_position_message, (
            geo.to_e7(lat), geo.to_e7(lon), round(alt * 1000), n, e, d, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            self.now_us)

    def gps_global_origin(self) -> Any:
        """The local frame's (0, 0, 0) on the map: the home origin's parameters."""
        o = self.origin
        return ml.MAVLink_gps_global_origin_message(geo.to_e7(o.lat), geo.to_e7(o.lon), round(o.alt * 1000),
                                                    self.now_us)

    def autopilot_version(self) -> Any:
        none = b"\0" * 8
        return ml.MAVLink_autopilot_version_message(CAPABILITIES, version_word(), 0, 0, 0, none, none, none,
                                                    0, 0, 0x4D433953_31325844, b"\0" * 18)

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
                if self.signing and "signature" in str(getattr(m, "reason", "")):
                    self.refused_unsigned += 1
                continue
            self.rx_messages += 1
            try:
                self._handle(m)
            except Exception as e:  # one bad message must not take the link down
                log.exception("handling %s", m.get_type())
                if m.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                    self._send(ml.MAVLink_command_ack_message(m.command, Result.FAILED, 0, 0, 0, 0))
                self.statustext(ml.MAV_SEVERITY_ERROR, f"{m.get_type()} failed: {type(e).__name__}")

    def _for_us(self, m: Any) -> bool:
        return m.target_system in (0, self.sysid) and getattr(m, "target_component", 0) in (0, VEHICLE.compid)

    def _handle(self, m: Any) -> None:
        t = m.get_type()
        if t == "HEARTBEAT":
            if m.type == ml.MAV_TYPE_GCS:
                self.gcs_seen_us = self.now_us
                self.fw.flight.gcs_seen()
        elif t in ("COMMAND_LONG", "COMMAND_INT") and self._for_us(m):
            self._command(m)
        elif t == "PARAM_REQUEST_LIST" and self._for_us(m):
            self._param_queue = list(range(len(TABLE)))
        elif t == "PARAM_REQUEST_READ" and self._for_us(m):
            self._param_read(m)
        elif t == "PARAM_SET" and self._for_us(m):
            self._param_set(m)
        elif t == "SETUP_SIGNING" and self._for_us(m):
            self._setup_signing(m)
        elif t in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT") and self._for_us(m):
            self._position_target(m)
        elif t == "SET_MODE" and m.target_system in (0, self.sysid):
            self._set_mode_message(m)
        elif t in MISSION_MESSAGES and self._for_us(m):
            self.mission.handle(m)
        elif t == "MISSION_SET_CURRENT" and self._for_us(m):
            ans = self.fw.flight.set_current(m.seq)
            if ans.result != Result.ACCEPTED:
                self._warn(ans.text)
            self._send_telemetry(ml.MAVLINK_MSG_ID_MISSION_CURRENT)
        elif t == "REQUEST_DATA_STREAM" and self._for_us(m):
            on = m.start_stop and m.req_message_rate > 0
            for mid in STREAMS.get(m.req_stream_id, ()):
                self.interval_us[mid] = round(1e6 / m.req_message_rate) if on else 0
            self._due_us = 0  # the streams' next times are looked at again

    def _setup_signing(self, m: Any) -> None:
        """A new key: taken when the message was signed with the current key (the key's holder changes
        it), or, unsigned, only on a link the operator trusts (`setup_signing`: a cable, or the
        command line's say-so); over the radio an unsigned SETUP_SIGNING is refused. All zeros turn
        signing off."""
        if not m.get_signed() and not self.setup_signing:
            self.statustext(ml.MAV_SEVERITY_WARNING, "SETUP_SIGNING refused: not on a trusted link "
                                                     "(quadsitl-fw --signing-setup allow)")
            return
        key = bytes(m.secret_key)
        off = key == bytes(len(key))
        self.params.set_signing_key(None if off else key)
        self.key_corrupt = False
        self.set_key(None if off else key)
        self.statustext(ml.MAV_SEVERITY_NOTICE, "signing off" if off else "signing on: unsigned commands "
                                                                          "are refused")

    def _ack(self, cmd: int, ans: Answer) -> None:
        self._send(ml.MAVLink_command_ack_message(cmd, ans.result, 0, 0, 0, 0))
        if ans.result != Result.ACCEPTED:
            self.statustext(ml.MAV_SEVERITY_WARNING, ans.text)

    def _command(self, m: Any) -> None:
        """A command, carried out once: the command protocol retransmits a COMMAND_LONG whose ACK it did
        not get with its confirmation counted up, and the first one may have been carried out (a takeoff
        that completed, a land that disarmed); the retransmission of one accepted is answered ACCEPTED,
        not run again into a refusal of what the vehicle already did. A refused one did nothing and a
        query only asks, so those run again (the reason, or the answer, is said again). A sender
        retransmits only the command it last sent, so no clock is needed (the ground station's retry
        timeout is its own time, which at `--speed 0` runs slower than the vehicle's)."""
        sender = (m.get_srcSystem(), m.get_srcComponent())
        key = (m.get_type(), m.command,
               *(_same(getattr(m, f)) for f in ("param1", "param2", "param3", "param4", "param5", "param6",
                                                "param7", "x", "y", "z", "frame") if hasattr(m, f)))
        last = self._last_command.get(sender)
        if getattr(m, "confirmation", 0) > 0 and last is not None and last[0] == key:
            self._send(ml.MAVLink_command_ack_message(m.command, last[1], 0, 0, 0, 0))
            return
        result = self._execute(m)
        self._last_command.pop(sender, None)
        if result != Result.ACCEPTED or m.command in QUERIES:
            return  # nothing to answer from: a retransmission runs again
        self._last_command[sender] = (key, result)
        while len(self._last_command) > SENDERS_KEPT:  # the longest-silent sender goes first
            del self._last_command[next(iter(self._last_command))]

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
            ans = self._mission_start(p[0])
        elif c == ml.MAV_CMD_DO_SET_MISSION_CURRENT:
            ans = fl.set_current(int(p[0]) if math.isfinite(p[0]) else -1)
            self._send_telemetry(ml.MAVLINK_MSG_ID_MISSION_CURRENT)
        elif c == ml.MAV_CMD_DO_SET_MODE:
            ans = self._set_mode(p[0], p[1], p[2])
        elif c == ml.MAV_CMD_SET_MESSAGE_INTERVAL:
            ans = self._set_interval(p[0], p[1])
        elif c == ml.MAV_CMD_REQUEST_MESSAGE:
            ans = self._request_message(p[0])
        elif c == ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send(self.autopilot_version())
            ans = Answer(Result.ACCEPTED, "")
        elif c == ml.MAV_CMD_GET_HOME_POSITION:  # MAVProxy and MAVSDK ask for it
            self._send(self.home_position())
            ans = Answer(Result.ACCEPTED, "")
        elif c in ACTIONS:
            ans = self._action(c, p[0], p[1])
        else:
            ans = Answer(Result.UNSUPPORTED, f"command {c} is not supported by this vehicle")
            if c in self._unsupported_said:  # ACK every time, say why once
                self._send(ml.MAVLink_command_ack_message(c, ans.result, 0, 0, 0, 0))
                return int(ans.result)
            self._unsupported_said.add(c)
        self._ack(c, ans)
        return int(ans.result)

    def _set_mode(self, base: float, custom: float, sub: float) -> Answer:
        """DO_SET_MODE: the custom mode and sub mode through the mode table (mavdialect.modes)."""
        if not math.isfinite(base) or not int(base) & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return Answer(Result.DENIED, "set mode: only custom modes (base mode flag 1)")
        state = modes.selected(custom, sub)
        if state is None:
            return Answer(Result.DENIED, f"set mode {custom:g}/{sub:g}: not a mode this vehicle selects "
                                         f"({modes.help_text()})")
        return self._select(state)

    def _set_mode_message(self, m: Any) -> None:
        """SET_MODE (no acknowledgement of its own: as ArduPilot does, a COMMAND_ACK for DO_SET_MODE)."""
        state = modes.selected_by_set_mode(m.custom_mode) \
            if m.base_mode & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
        ans = self._select(state) if state is not None else Answer(
            Result.DENIED, f"set mode {m.custom_mode}: not a mode this vehicle selects ({modes.help_text()})")
        self._ack(ml.MAV_CMD_DO_SET_MODE, ans)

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
        return self._start_mission()

    def _action(self, c: int, p1: float, p2: float) -> Answer:
        """A command a mission item may carry too: the update law (and nu), learning, the payload release."""
        if c == ml.MAV_CMD_QS_SET_ADAPT:
            return self._set_adapt(p1, p2)
        if c == ml.MAV_CMD_QS_SET_LEARNING:
            return self._set_param_live("CMAC_LEARN", p1, "learning")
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
            a = self._set_param_live("CMAC_NU", nu, "nu")
            if a.result != Result.ACCEPTED:
                return a
        return self._set_param_live("CMAC_ADAPT", law, "adaptation law")

    def _set_param_live(self, name: str, value: float, what: str) -> Answer:
        try:
            v = self.params.set(name, value)
        except ParamError as e:
            return Answer(Result.DENIED, f"{what} refused: {e}")
        self.apply_live(name, v)
        self._send(self._param_value(self.params.index(name)))
        return Answer(Result.ACCEPTED, f"{what} {v:g}")

    def _set_interval(self, mid: float, interval: float) -> Answer:
        if not (math.isfinite(mid) and int(mid) in TELEMETRY_HZ):
            return Answer(Result.DENIED, f"message interval: message {mid:g} is not streamed by this vehicle")
        k = int(mid)
        if interval == -1:
            self.interval_us[k] = 0
        elif interval == 0:
            self.interval_us[k] = round(1e6 / TELEMETRY_HZ[k])
        elif math.isfinite(interval) and 2000 <= interval <= 60e6:
            self.interval_us[k] = round(interval)
        else:
            return Answer(Result.DENIED, f"message interval {interval:g} us: -1, 0 or 2000 .. 6e7 us")
        self.next_us[k] = self.now_us
        self._due_us = 0
        return Answer(Result.ACCEPTED, "")

    def _request_message(self, mid: float) -> Answer:
        k = int(mid) if math.isfinite(mid) else -1
        if k == ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._send(self.autopilot_version())
        elif k == ml.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            self._send(self.gps_global_origin())
        elif k in TELEMETRY_HZ:
            self._send(self._message(k))
        else:
            return Answer(Result.UNSUPPORTED, f"request message: {mid:g} is not available")
        return Answer(Result.ACCEPTED, "")

    def _param_value(self, i: int) -> Any:
        p = TABLE[i]
        return ml.MAVLink_param_value_message(p.name.encode(), self.params.values[p.name],
                                              ml.MAV_PARAM_TYPE_REAL32, len(TABLE), i)

    def _param_read(self, m: Any) -> None:
        name = param_name(m.param_id)
        if m.param_index >= 0:
            if m.param_index < len(TABLE):
                self._send(self._param_value(m.param_index))
            else:
                self.statustext(ml.MAV_SEVERITY_WARNING, f"param read: no index {m.param_index}")
            return
        names = [p.name for p in TABLE]
        if name in names:
            self._send(self._param_value(names.index(name)))
        else:
            self.statustext(ml.MAV_SEVERITY_WARNING, f"param read: no parameter named {name}")

    def _param_set(self, m: Any) -> None:
        name = param_name(m.param_id)
        try:
            v = self.params.set(name, float(m.param_value))
        except ParamError as e:
            self.statustext(ml.MAV_SEVERITY_WARNING, f"param set refused: {e}")
            if name in self.params.values:  # the GCS learns the value that stands
                self._send(self._param_value(self.params.index(name)))
            return
        spec = TABLE[self.params.index(name)]
        if spec.live:
            self.apply_live(name, v)
        else:
            self.statustext(ml.MAV_SEVERITY_INFO, f"{name} stored: takes effect at the next boot")
        self._send(self._param_value(self.params.index(name)))

    def _position_target(self, m: Any) -> None:
        """A setpoint. SET_POSITION_TARGET_LOCAL_NED has no acknowledgement of its own: one taken shows in
        POSITION_TARGET_LOCAL_NED, one refused is answered by QS_SETPOINT_ACK with its MAV_RESULT, and the
        first of an episode of refusals for one cause by a STATUSTEXT that says why (nothing for the taken
        ones: clients stream setpoints, and the radio is 57.6 kbps)."""
        fl = self.fw.flight
        mask = m.type_mask
        heading = None if mask & YAW_IGNORED else ned.yaw_from_ned(m.yaw)  # NaN if not finite: refused
        pos = self._setpoint_ned(m)
        if pos is None:
            use = f"LOCAL_NED ({ml.MAV_FRAME_LOCAL_NED})" if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" \
                else "GLOBAL_*_INT"
            ans = Answer(Result.DENIED, f"setpoint refused: frame {m.coordinate_frame}, use {use}",
                         Refusal.FRAME)
        elif not mask & POS_IGNORED:
            x, y, z = ned.from_ned(*pos)
            ans = fl.goto(x, y, z, heading)
        elif not mask & VEL_IGNORED:
            vx, vy, vz = ned.from_ned(m.vx, m.vy, m.vz)
            ans = fl.velocity(vx, vy, vz, heading)
        else:
            ans = Answer(Result.DENIED, "setpoint refused: neither position nor velocity given",
                         Refusal.EMPTY)
        if ans.result == Result.ACCEPTED:
            self._setpoint_said = None  # the refusals' episode is over
            return
        t_ms = (self.now_us // 1000) & 0xFFFFFFFF
        self._send(ml.MAVLink_qs_setpoint_ack_message(t_ms, ans.result, m.coordinate_frame & 0xFF,
                                                      mask & 0xFFFF))
        episode = (ans.cause, fl.state, *(_same(getattr(m, f, 0.0)) for f in SETPOINT_FIELDS))
        said = self._setpoint_said
        if said is None or said[0] != episode or self.now_us - said[1] > EPISODE_GAP_US:
            self.statustext(ml.MAV_SEVERITY_WARNING, ans.text)  # a stream refused for one cause: said once
        self._setpoint_said = (episode, self.now_us)

    def _setpoint_ned(self, m: Any) -> tuple[float, float, float] | None:
        """A setpoint's position in local NED, m (None: a frame not taken). A global one goes through the
        home origin; its altitude is above mean sea level (GLOBAL), or above home (RELATIVE_ALT), which on
        the sim's flat ground at home's height is also above the terrain (TERRAIN_ALT)."""
        f = m.coordinate_frame
        if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            return (m.x, m.y, m.z) if f == ml.MAV_FRAME_LOCAL_NED else None
        return global_to_ned(self.origin, f, m.lat_int, m.lon_int, m.alt) if f in GLOBAL_FRAMES else None
