"""The vehicle's telemetry: each stream at its rate on the firmware's clock (so the rates hold at any sim
speed), the rates a ground station sets (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM's groups as ArduPilot
maps them), and the messages sent on request (REQUEST_MESSAGE, AUTOPILOT_VERSION, HOME_POSITION,
GPS_GLOBAL_ORIGIN). Positions and angles go out in NED (mavdialect.ned)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from autopilot.law import M_DPHI, M_DPSI, M_DTHETA, M_PHI, M_PSI, M_THETA, M_VX, M_VY, M_VZ, M_X, M_Y, M_Z
from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import Answer
from firmware_model.app.link.out import Out
from firmware_model.app.qformats import measurement_floats
from harness.frames import AN_ACCEL, AN_GYRO, AN_TEMP
from mavdialect import geo, modes, ned
from mavdialect import mavlink as ml
from mavdialect.geo import Origin
from mavdialect.mission_items import whole
from mavdialect.wire import (
    ADAPT_CODES,
    MASK_POSITION,
    MASK_POSITION_VELOCITY,
    TELEMETRY_HZ,
    YAW_IGNORED,
    FlightState,
    Result,
    version_word,
)

Fields = tuple[type[ml.MAVLink_message], tuple[Any, ...]]

# REQUEST_DATA_STREAM's groups, as ArduPilot maps them
STREAMS: dict[int, tuple[int, ...]] = {
    ml.MAV_DATA_STREAM_RAW_SENSORS: (ml.MAVLINK_MSG_ID_RAW_IMU,),
    ml.MAV_DATA_STREAM_EXTENDED_STATUS: (ml.MAVLINK_MSG_ID_SYS_STATUS, ml.MAVLINK_MSG_ID_HOME_POSITION,
                                         ml.MAVLINK_MSG_ID_MISSION_CURRENT, ml.MAVLINK_MSG_ID_GPS_RAW_INT,
                                         ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    ml.MAV_DATA_STREAM_RC_CHANNELS: (ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,),
    ml.MAV_DATA_STREAM_POSITION: (ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                  ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED),
    ml.MAV_DATA_STREAM_EXTRA1: (ml.MAVLINK_MSG_ID_ATTITUDE,),
    ml.MAV_DATA_STREAM_EXTRA2: (ml.MAVLINK_MSG_ID_QS_CMAC_STATUS,),
}
STREAMS[ml.MAV_DATA_STREAM_ALL] = tuple(m for g in STREAMS.values() for m in g)
# the monitor's faults (firmware_model.app.failsafe), by name, and the SYS_STATUS sensor each one is; the
# fix's ("fix") is the sensor of its kind, FIX_SENSOR (MAVSDK's global position health is the GPS bit, its
# local position health the GPS or the vision bit)
FAULT_BITS = {"gyro": ml.MAV_SYS_STATUS_SENSOR_3D_GYRO, "accelerometer": ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
              "battery": ml.MAV_SYS_STATUS_SENSOR_BATTERY}
FIX_SENSOR = {True: ml.MAV_SYS_STATUS_SENSOR_GPS, False: ml.MAV_SYS_STATUS_SENSOR_VISION_POSITION}  # fix_gps
U8_UNKNOWN, U16_UNKNOWN = 0xFF, 0xFFFF  # GPS_RAW_INT's "unknown"
# what AUTOPILOT_VERSION says the vehicle does, exactly: no FTP, no terrain, no attitude targets
CAPABILITIES = (ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | ml.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | ml.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | ml.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | ml.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | ml.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | ml.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)


class Telemetry:
    """The link's streams and the messages it sends on request. `mission_current` gives MISSION_CURRENT's
    fields (the missions' sub-protocol keeps what it last said); `errors` the link's error counts for
    SYS_STATUS: frames that failed here, telemetry dropped at the SCI, messages refused for their
    signature."""

    def __init__(self, out: Out, fw: Firmware, origin: Origin, mission_current: Callable[[], Fields],
                 errors: Callable[[], tuple[int, int, int]]) -> None:
        self.out = out
        self.fw = fw
        self.origin = origin
        self.mission_current = mission_current
        self.errors = errors
        self.interval_us = {m: round(1e6 / hz) for m, hz in TELEMETRY_HZ.items()}
        self.next_us = dict.fromkeys(TELEMETRY_HZ, 0)
        self._due_us = 0  # the earliest of next_us: before it, a tick sends no telemetry

    def tick(self, t_us: int, only: int | None = None) -> None:
        """Every stream whose time has come (only the stream `only`, if given), as the link has room after
        what was asked for (`Out.fits`): one without room waits for the next tick, and each whole period
        it waits through is shed, counted in `out.shed`; when it goes, its period's grid holds."""
        if only is not None:
            self._streams(t_us, (only,))
            return
        self.landed_changed(t_us)
        if t_us >= self._due_us:
            self._due_us = self._streams(t_us, self.interval_us)

    def _streams(self, t_us: int, mids: Iterable[int]) -> int:
        """`tick`'s streams; returns the earliest time one of them is due next."""
        out = self.out
        nxt_due = t_us + 1_000_000_000
        for mid in mids:
            iv, nxt = self.interval_us[mid], self.next_us[mid]
            if iv > 0 and t_us >= nxt:
                if out.fits(ml.mavlink_map[mid]):
                    cls, args = self.fields(mid)
                    out.send_fields(cls, *args)
                    out.deferred.discard(mid)
                    nxt += iv
                    nxt = self.next_us[mid] = nxt if nxt > t_us else t_us + iv
                elif mid in out.deferred and t_us >= nxt + iv:  # waited a whole period: that one is shed
                    out.shed += 1
                    nxt = self.next_us[mid] = nxt + iv
                else:
                    out.deferred.add(mid)
            if iv > 0 and nxt < nxt_due:
                nxt_due = nxt
        return nxt_due

    def send_now(self, mid: int) -> None:
        """A telemetry message now, outside its stream: news (a change), so it goes as an asked-for
        message does, ahead of the streams (`Out.send`)."""
        self.out.send(self.message(mid))

    def message(self, mid: int) -> Any:
        cls, args = self.fields(mid)
        return cls(*args)

    # ---- the rates a ground station sets
    def request_data_stream(self, m: Any) -> None:
        on = m.start_stop and m.req_message_rate > 0
        for mid in STREAMS.get(m.req_stream_id, ()):
            self.interval_us[mid] = round(1e6 / m.req_message_rate) if on else 0
        self._due_us = 0  # the streams' next times are looked at again

    def set_interval(self, mid: float, interval: float) -> Answer:
        if not whole(mid):  # a message id with a fraction is none, not the one below it
            return Answer(Result.DENIED, f"message interval: message {mid:g} is not a message id")
        if int(mid) not in TELEMETRY_HZ:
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
        self.next_us[k] = self.out.now_us
        self._due_us = 0
        return Answer(Result.ACCEPTED, "")

    def request(self, mid: float) -> Answer:
        """REQUEST_MESSAGE: a streamed message now, or one sent only on request."""
        if not whole(mid):  # a message id with a fraction is none, not the one below it
            return Answer(Result.DENIED, f"request message: {mid:g} is not a message id")
        k = int(mid)
        if k == ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.out.send(self.autopilot_version())
        elif k == ml.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            self.out.send(self.gps_global_origin())
        elif k in TELEMETRY_HZ:
            self.out.send(self.message(k))
        else:
            return Answer(Result.UNSUPPORTED, f"request message: {mid:g} is not available")
        return Answer(Result.ACCEPTED, "")

    # ---- the messages
    def fields(self, mid: int) -> Fields:
        """The telemetry message `mid` now: its class and constructor arguments."""
        fw, now_us = self.fw, self.out.now_us
        t_ms = self.out.t_ms
        if mid == ml.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat_fields()
        if mid == ml.MAVLINK_MSG_ID_SYS_STATUS:
            load = fw.cpu_load()[1]
            fix_bit = FIX_SENSOR[fw.cfg.estimator.fix_gps]
            sensors = (ml.MAV_SYS_STATUS_SENSOR_3D_GYRO | ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL | fix_bit
                       | ml.MAV_SYS_STATUS_SENSOR_BATTERY)
            healthy = sensors if fw.calibrated else 0
            if not self.fix_ok():
                healthy &= ~fix_bit
            for key, bit in FAULT_BITS.items():  # the monitor's faults clear the sensor's health bit
                if self.faulty(key):
                    healthy &= ~bit
            # errors_comm: frames that failed their CRC here; errors_count1: telemetry dropped at the full SCI
            # ring; errors_count2: messages refused for their signature
            comm, dropped, refused = self.errors()
            return ml.MAVLink_sys_status_message, (
                sensors, sensors, healthy, min(1000, round(load * 1000)),
                round(fw.est.vbatt_q10 * 1000 / 1024), -1, -1, 0,
                comm & 0xFFFF, dropped & 0xFFFF, refused & 0xFFFF, 0, 0)
        if mid == ml.MAVLINK_MSG_ID_RAW_IMU:
            c = fw.atd.results.tolist()  # raw 10-bit codes: accelerometers, gyros, their temperatures: "mag"
            return ml.MAVLink_raw_imu_message, (now_us, *c[AN_ACCEL:AN_ACCEL + 3],
                                                *c[AN_GYRO:AN_GYRO + 3], *c[AN_TEMP:AN_TEMP + 3], 0, 0)
        if mid == ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            cfg = fw.esc.config
            us = [round(d * 1e6 / cfg.clock_hz) if cfg else 0 for d in fw.duty.tolist()]
            return ml.MAVLink_servo_output_raw_message, (now_us & 0xFFFFFFFF, 0, *us, 0, 0, 0, 0)
        if mid == ml.MAVLINK_MSG_ID_QS_CMAC_STATUS:
            return self._cmac_fields(t_ms)
        if mid == ml.MAVLINK_MSG_ID_GPS_RAW_INT:
            return self._gps_raw_fields(now_us)
        if mid == ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return ml.MAVLink_extended_sys_state_message, (ml.MAV_VTOL_STATE_UNDEFINED, self.landed_state())
        if mid == ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            # the position flown to (the destination of a goto, as ArduPilot reports it), and the velocity
            # the setpoint moves at (a velocity setpoint's, or a goto's WPNAV_SPEED)
            fl = fw.flight
            n, e, d = ned.to_ned(*fl.target_position)
            vel = fl.target_velocity
            vn, ve, vd = ned.to_ned(*vel) if vel is not None else (0.0, 0.0, 0.0)
            mask = MASK_POSITION_VELOCITY if vel is not None else MASK_POSITION  # + velocity while one moves
            return ml.MAVLink_position_target_local_ned_message, (
                t_ms, ml.MAV_FRAME_LOCAL_NED, mask & ~YAW_IGNORED, n, e, d, vn, ve, vd, 0, 0, 0,
                ned.yaw_to_ned(fw.held_heading()), 0)  # the yaw held: what the aircraft does
        m = self.measurement()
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
            return self.mission_current()
        raise KeyError(mid)

    def faulty(self, key: str) -> bool:
        """The monitor holds a fault of this name ("fix", "gyro", ...)."""
        mon = self.fw.monitor
        return mon is not None and any(k.startswith(key) for k in mon.faults)

    def fix_ok(self) -> bool:
        """A position fix has come and is not lost."""
        return self.fw.last_fix_seq != 0 and not self.faulty("fix")

    def landed_state(self) -> int:
        """MAV_LANDED_STATE from the flight state: on the ground until the controller flies (boot, disarmed,
        armed), taking off until it hovers (a takeoff, a mission's climb, offboard rising from the ground),
        landing until the touchdown disarms it (or offboard coming down onto the ground), in the air otherwise
        (hover, mission, return, offboard, orbit)."""
        fl = self.fw.flight
        if not fl.controller_on:
            return int(ml.MAV_LANDED_STATE_ON_GROUND)
        if fl.state == FlightState.LAND or fl.settling:
            return int(ml.MAV_LANDED_STATE_LANDING)
        return int(ml.MAV_LANDED_STATE_IN_AIR if fl.airborne else ml.MAV_LANDED_STATE_TAKEOFF)

    _landed = -1  # the landed state last sent (-1: none yet)

    def landed_changed(self, t_us: int) -> None:
        """EXTENDED_SYS_STATE at once when the landed state changes (its stream's next a period later), unless
        a ground station stopped the stream."""
        mid = ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
        landed = self.landed_state()
        if landed != self._landed and self.interval_us[mid] > 0:
            self._landed = landed
            self.send_now(mid)
            self.next_us[mid] = t_us + self.interval_us[mid]

    def _gps_raw_fields(self, now_us: int) -> Fields:
        """The fix as a GPS receiver reports it (the raw fix, not the estimate): the last fix on the map, its
        accuracy the position system's specified noise (h_acc the horizontal RMS error, sqrt(2) sigma, v_acc
        sigma, rounded up to a mm); no satellites, dilution of precision or velocity to tell, so those are
        "unknown". With the vision kind: no GPS."""
        fw = self.fw
        est = fw.cfg.estimator
        if not est.fix_gps:
            unknown = (U16_UNKNOWN,) * 4  # eph, epv, vel, cog
            return ml.MAVLink_gps_raw_int_message, (now_us, ml.GPS_FIX_TYPE_NO_GPS, 0, 0, 0, *unknown, 0,
                                                    0, 0, 0, 0, 0, 0)
        lat_e7 = lon_e7 = alt_mm = 0
        if fw.last_fix_seq != 0:
            g = 1 << 16
            n, e, d = ned.to_ned(*(v / g for v in fw.fix_g[:3].tolist()))
            lat, lon, alt = geo.to_global(self.origin, n, e, d)
            lat_e7, lon_e7, alt_mm = geo.to_e7(lat), geo.to_e7(lon), round(alt * 1000)
        fix = ml.GPS_FIX_TYPE_3D_FIX if self.fix_ok() else ml.GPS_FIX_TYPE_NO_FIX
        sigma_mm = est.fix_sigma_m * 1000
        h_acc, v_acc = math.ceil(round(math.sqrt(2) * sigma_mm, 6)), math.ceil(round(sigma_mm, 6))
        return ml.MAVLink_gps_raw_int_message, (now_us, fix, lat_e7, lon_e7, alt_mm, *(U16_UNKNOWN,) * 4,
                                                U8_UNKNOWN, 0, h_acc, v_acc, 0, 0, 0)

    def measurement(self) -> list[float]:
        """The estimator's output as floats (MEASURED's order, the paper's frame)."""
        return measurement_floats(self.fw.meas)

    def _heartbeat_fields(self) -> Fields:
        fl = self.fw.flight
        base = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ml.MAV_MODE_FLAG_GUIDED_ENABLED
        if fl.armed:
            base |= ml.MAV_MODE_FLAG_SAFETY_ARMED
        status = (ml.MAV_STATE_BOOT if fl.state == FlightState.BOOT else ml.MAV_STATE_ACTIVE if fl.armed
                  else ml.MAV_STATE_STANDBY)
        return ml.MAVLink_heartbeat_message, (ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC, base,
                                              modes.custom_mode(fl.state), status, 3)

    def _cmac_fields(self, t_ms: int) -> Fields:
        s = self.fw.law.status()
        return ml.MAVLink_qs_cmac_status_message, (t_ms, s.w_norm, s.p_norm, s.tau_norm, s.w_max, s.cells,
                                                   ADAPT_CODES[s.adapt], 1 if s.learning else 0, s.p_max)

    def home_position(self) -> Any:
        """The takeoff point: local NED, and on the map through the home origin (geo)."""
        cls, args = self._home_fields()
        return cls(*args)

    def _home_fields(self) -> Fields:
        n, e, d = ned.to_ned(self.fw.flight.home[0], self.fw.flight.home[1], 0.0)
        lat, lon, alt = geo.to_global(self.origin, n, e, d)
        return ml.MAVLink_home_position_message, (
            geo.to_e7(lat), geo.to_e7(lon), round(alt * 1000), n, e, d, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            self.out.now_us)

    def gps_global_origin(self) -> Any:
        """The local frame's (0, 0, 0) on the map: the home origin's parameters."""
        o = self.origin
        return ml.MAVLink_gps_global_origin_message(geo.to_e7(o.lat), geo.to_e7(o.lon), round(o.alt * 1000),
                                                    self.out.now_us)

    def autopilot_version(self) -> Any:
        """The release (flight_sw_version), and in flight_custom_version the source's revision as PX4 puts
        its git hash there: the hash's first 16 hex digits as a little-endian 64-bit word, so a ground
        station that reads the bytes from the last shows the short hash (zeros where the source is not a
        git checkout: an installed package). No middleware or OS: zeros."""
        none = bytes(8)
        return ml.MAVLink_autopilot_version_message(CAPABILITIES, version_word(), 0, 0, 0, source_revision(),
                                                    none, none, 0, 0, 0x4D433953_31325844, bytes(18))


SOURCE_ROOT = Path(__file__).resolve().parents[3]  # where the project's pyproject.toml is, in a checkout


@functools.cache
def source_revision(root: Path = SOURCE_ROOT) -> bytes:
    """The revision of the source tree this code runs from, as AUTOPILOT_VERSION's flight_custom_version
    carries it (8 bytes; zeros when there is none to read). Read at run time from the checkout's git
    files, as mavdialect.wire reads the release from pyproject.toml: a real firmware has it compiled in
    at its build, and here the build is the source tree. Only a tree that is the project's own (its
    pyproject.toml names it) is asked, never a git repository that merely encloses an installed copy."""
    try:
        if 'name = "quadsitl"' not in (root / "pyproject.toml").read_text():
            return bytes(8)
        git = root / ".git"
        if git.is_file():  # a worktree: "gitdir: <path>"
            git = (root / git.read_text().split(":", 1)[1].strip()).resolve()
        head = (git / "HEAD").read_text().strip()
        if head.startswith("ref:"):
            ref = head[4:].strip()
            common = git / "commondir"
            base = (git / common.read_text().strip()).resolve() if common.is_file() else git
            loose = base / ref
            if loose.is_file():
                head = loose.read_text().strip()
            else:
                packed = (base / "packed-refs").read_text().splitlines()
                head = next(line.split()[0] for line in packed if line.endswith(" " + ref))
        return int(head[:16], 16).to_bytes(8, "little")
    except (OSError, ValueError, IndexError, StopIteration):
        return bytes(8)
