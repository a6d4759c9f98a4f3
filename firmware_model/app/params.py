"""The firmware's parameters: MAVLink names (at most 16 characters), ranges, and where each one acts.

Values live in the EEPROM's parameter store, so they survive a restart. A "live" parameter acts at once;
the others are read at boot (the estimator's and the outer loop's constants are built then), as many
autopilots mark some parameters "reboot required". ArduPilot's names are used where one exists.
"""

from __future__ import annotations

import logging
import math
import struct
from dataclasses import dataclass, replace
from pathlib import Path

from autopilot.params import ControllerParams
from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.failsafe import FailsafeParams
from firmware_model.app.flight import CEILING_M, REACH_M, TOP_SPEED_MPS, FlightParams
from firmware_model.chip.eeprom import (
    EEPROM_SIZE,
    HEADER_SIZE,
    SLOT_SIZE,
    Eeprom,
    EepromFullError,
    ParamStore,
    crc16_ccitt_false,
)
from mavdialect.geo import ALT_RANGE_M, MAX_ABS_LAT_DEG, Origin
from mavdialect.wire import ADAPT_CODES, ADAPT_NAMES, VEHICLE

HOME_DEFAULT = (-35.363261, 149.165230, 584.0)  # ArduPilot SITL's default home (CMAC), without its heading


@dataclass(frozen=True)
class Param:
    name: str
    default: float
    lo: float
    hi: float
    integer: bool
    live: bool
    doc: str


TABLE: tuple[Param, ...] = (
    Param("SYSID_THISMAV", VEHICLE.sysid, 1, 255, True, False, "MAVLink system id of the vehicle"),
    Param("CMAC_ADAPT", ADAPT_CODES["alt"], min(ADAPT_NAMES), max(ADAPT_NAMES), True, True,
          "update law: 0 alternate weights (27)-(28), 1 e-mod (21) (QS_ADAPT_LAW)"),
    Param("CMAC_NU", 0.05, 0, 1000, False, True, "e-modification gain nu"),
    Param("CMAC_LEARN", 1, 0, 1, True, True, "1: the weights learn; 0: frozen"),
    Param("OUT_K1", 0.1, 0.01, 2, False, False, "outer loop position gain (5)-(6), rad/m"),
    Param("OUT_K2", 0.14, 0.01, 2, False, False, "outer loop velocity gain, rad/(m/s)"),
    Param("TKOFF_SPD", 0.5, 0.05, 2, False, True, "takeoff climb rate of the setpoint, m/s"),
    Param("MIS_TAKEOFF_ALT", 2.5, 0.2, 100, False, True,
          "takeoff altitude when the command gives none (param7 NaN, as PX4), m"),
    Param("LAND_SPEED", 0.3, 0.05, 1.5, False, True, "landing descent rate of the setpoint, m/s"),
    # the fence is off by default, as on ArduPilot (FENCE_ENABLE 0) and PX4 (GF_MAX_HOR_DIST 0)
    Param("FENCE_ENABLE", 0, 0, 1, True, True,
          "1: the fence (FENCE_ALT_MAX, FENCE_RADIUS, the fence items) is kept to; 0: none"),
    Param("FENCE_ACTION", 1, 0, 1, True, True,
          "the aircraft outside the fence: 0 say so, 1 return (or land)"),
    Param("FENCE_ALT_MAX", 10, 0.5, CEILING_M, False, True,
          "the fence on: highest takeoff or setpoint altitude, m"),
    Param("FENCE_RADIUS", 20, 1, REACH_M, False, True,
          "the fence on: furthest setpoint from the takeoff point, m"),
    Param("WPNAV_SPEED", 2, 0.1, TOP_SPEED_MPS, False, True,
          "a goto's and a mission's speed, m/s (a speed asked above the top is flown at the top)"),
    Param("MPC_THR_HOVER", 0.5, 0.1, 0.9, False, True,
          "attitude setpoints: the thrust that holds the height (above climbs, below descends)"),
    Param("COM_OF_LOSS_T", 1.0, 0.2, 60, False, True, "offboard: s without a setpoint before it holds"),
    Param("FS_GCS_ENABLE", 0, 0, 1, True, True, "GCS failsafe: 1 flies home and holds there"),
    Param("FS_GCS_TIMEOUT", 5, 1, 120, False, True, "GCS failsafe: seconds without a GCS HEARTBEAT"),
    Param("FS_IMU_ACT", 1, 0, 1, True, True,
          "a failed gyro or accelerometer: 0 say so, 1 land (disarm on the ground)"),
    Param("FS_GYR_STUCK", 0.25, 0, 10, False, False,
          "s a gyro's code may stay unchanged, rotors turning, before it counts as stuck (0: never)"),
    Param("FS_ACC_STUCK", 5.0, 0, 60, False, False, "the same for an accelerometer, s"),
    Param("FS_FIX_TIMEOUT", 0.5, 0.1, 5, False, False, "s without a new position fix: lost"),
    Param("FS_FIX_ACT", 1, 0, 1, True, True, "the fix lost: 0 say so, 1 hold on the estimator, then land"),
    Param("FS_FIX_HOLD", 5, 0, 60, False, True, "s to hold on the estimator before landing without a fix"),
    Param("BATT_LOW_VOLT", 10.5, 0, 12.6, False, False, "battery failsafe: bus volts below this ..."),
    Param("BATT_LOW_TIMER", 5, 0.1, 60, False, False, "... for this many s"),
    Param("BATT_FS_LOW_ACT", 1, 0, 1, True, True, "battery low: 0 say so, 1 land (disarm on the ground)"),
    Param("EST_TAU_TILT", 1.0, 0.1, 20, False, False, "fix-aided roll/pitch correction time constant, s"),
    Param("EST_FIX_HZ", 1.0, 0.2, 3, False, False, "position filter pole, Hz"),
    Param("EST_FIX_LAT", 0.02, 0, 0.3, False, False, "age of the position fix the estimator allows for, s"),
    Param("EST_CAL_TIME", 2.0, 0.1, 30, False, False, "gyro calibration at boot, s (keep still)"),
    Param("FIX_TYPE", 1, 0, 1, True, False,
          "the position fix reported as: 0 vision / motion capture, 1 a GPS receiver (GPS_RAW_INT)"),
    # the home origin: where the local frame's (0, 0, 0) is on the map (mavdialect.geo); by default
    # ArduPilot SITL's, the Canberra Model Aircraft Club's field
    Param("HOME_LAT", HOME_DEFAULT[0], -MAX_ABS_LAT_DEG, MAX_ABS_LAT_DEG, False, False,
          "home origin latitude, deg"),
    Param("HOME_LON", HOME_DEFAULT[1], -180, 180, False, False, "home origin longitude, deg"),
    Param("HOME_ALT", HOME_DEFAULT[2], *ALT_RANGE_M, False, False, "home origin altitude, m above sea level"),
)
BY_NAME = {p.name: p for p in TABLE}
# the EEPROM's layout: the parameter store (64 slots: the table's parameters, with room to spare), the
# mission store (firmware_model.app.mission: mission, fence and rally, 75 items in all), the signing
# timestamp's ring, the signing key
KEY_LEN = 32
KEY_BASE = EEPROM_SIZE - 64  # the last 64 bytes: the signing key record
TS_BASE = KEY_BASE - 64  # before it, the signing timestamp's ring: 8 records of 6 bytes and a CRC
PARAM_SLOTS = 64
MISSION_BASE = HEADER_SIZE + PARAM_SLOTS * SLOT_SIZE  # 1544: after the parameter store
MISSION_LEN = TS_BASE - MISSION_BASE
TS_SLOTS, TS_SLOT = 8, 8
assert all(len(p.name) <= 16 for p in TABLE) and len(TABLE) <= PARAM_SLOTS
log = logging.getLogger(__name__)


def _ts_valid(raw: bytes) -> bool:
    """A timestamp record: written (not erased) and its CRC holds."""
    return raw != bytes([0xFF]) * TS_SLOT and crc16_ccitt_false(raw[:6]) == int.from_bytes(raw[6:], "big")


class ParamError(ValueError):
    """A PARAM_SET refused: the reason goes to the GCS."""


class Params:
    """The table's values, backed by the EEPROM's parameter store (a file, or memory with path None)."""

    def __init__(self, eeprom_path: Path | None, overrides: dict[str, float] | None = None) -> None:
        self.eeprom = Eeprom(eeprom_path)
        self.problems: list[str] = []  # what the EEPROM held that could not be used: logged, said at boot
        try:
            self.store = ParamStore(self.eeprom, 0, MISSION_BASE)
        except ValueError:  # an image that is not ours: start afresh rather than refuse to fly, keep a copy
            self.store = ParamStore(self.eeprom, 0, MISSION_BASE, reformat=True)
            kept = ""
            if eeprom_path is not None:
                bad = Path(f"{eeprom_path}.bad")
                bad.write_bytes(self.store.reformatted)
                kept = f"; what it held is kept in {bad}"
            self._problem(f"EEPROM held no parameter store: reformatted, each parameter at its default{kept}")
        self.values = self.defaults()
        for rec in self.store.corrupt_names:
            self._problem(f"EEPROM parameter record {rec} fails its check: its default is used")
        for name, v in self.store.items():
            if name not in BY_NAME:
                continue
            why = self._valid(BY_NAME[name], v)
            if why is None:
                self.values[name] = v
            else:
                self._problem(f"EEPROM: {why}: the default {BY_NAME[name].default:g} is used")
        if self.key_state() == "corrupt":
            self._problem("EEPROM signing key record fails its check: signing stays required, no key "
                          "verifies; set a key with --signing-passphrase or over a trusted link")
        for name, v in (overrides or {}).items():  # command-line values win for this run, not stored
            self.values[name] = self.check(name, v)

    def _problem(self, text: str) -> None:
        log.warning("%s", text)
        self.problems.append(text)

    @staticmethod
    def defaults() -> dict[str, float]:
        return {p.name: float(p.default) for p in TABLE}

    def use_defaults(self) -> None:
        """Every parameter at its default for this boot (the EEPROM keeps what it holds)."""
        self.values = self.defaults()
        self._problem("booted on the default parameters")

    @staticmethod
    def _valid(p: Param, v: float) -> str | None:
        if not math.isfinite(v):
            return f"{p.name} must be a finite number, got {v}"
        if not p.lo <= v <= p.hi:
            return f"{p.name} = {v:g} is outside {p.lo:g} .. {p.hi:g}"
        if p.integer and v != round(v):
            return f"{p.name} takes whole numbers, got {v:g}"
        return None

    def check(self, name: str, v: float) -> float:
        p = BY_NAME.get(name)
        if p is None:
            raise ParamError(f"no parameter named {name!r}")
        why = self._valid(p, v)
        if why:
            raise ParamError(why)
        return float(v)

    def set(self, name: str, v: float) -> float:
        """Check, store in the EEPROM, and return the value as stored (float32)."""
        v = self.check(name, v)
        try:
            stored = self.store.set(name, v)
        except EepromFullError as e:
            raise ParamError(str(e)) from None
        self.values[name] = stored
        return stored

    # ---- the MAVLink 2 signing key, in its own EEPROM record (32 bytes and a CRC)
    def key_state(self) -> str:
        """"off" (never set, or set to zeros), "key", or "corrupt" (the record fails its CRC)."""
        raw = self.eeprom.read(KEY_BASE, KEY_LEN + 2)
        if raw == bytes([0xFF]) * len(raw):
            return "off"
        key, crc = raw[:KEY_LEN], int.from_bytes(raw[KEY_LEN:], "big")
        if crc != crc16_ccitt_false(key):
            return "corrupt"
        return "off" if key == bytes(KEY_LEN) else "key"

    def signing_key(self) -> bytes | None:
        """The key, when the record holds a valid one (see key_state for why not)."""
        return self.eeprom.read(KEY_BASE, KEY_LEN) if self.key_state() == "key" else None

    def signing_floor(self) -> int:
        """The newest signing timestamp the vehicle may have accepted before it restarted (0: none)."""
        best = 0
        for k in range(TS_SLOTS):
            raw = self.eeprom.read(TS_BASE + k * TS_SLOT, TS_SLOT)
            if _ts_valid(raw):
                best = max(best, int.from_bytes(raw[:6], "big"))
        return best

    def store_signing_floor(self, ts: int) -> None:
        """Persist a timestamp no accepted one exceeds, in the ring's oldest record (wear spread over 8)."""
        olds = []
        for k in range(TS_SLOTS):
            raw = self.eeprom.read(TS_BASE + k * TS_SLOT, TS_SLOT)
            olds.append(int.from_bytes(raw[:6], "big") if _ts_valid(raw) else -1)
        k = olds.index(min(olds))
        body = (ts & (1 << 48) - 1).to_bytes(6, "big")
        self.eeprom.write(TS_BASE + k * TS_SLOT, body + crc16_ccitt_false(body).to_bytes(2, "big"))

    def set_signing_key(self, key: bytes | None) -> None:
        """Store the key (None or all zeros: signing off)."""
        k = bytes(KEY_LEN) if key is None else key
        if len(k) != KEY_LEN:
            raise ParamError(f"a signing key is {KEY_LEN} bytes, got {len(k)}")
        self.eeprom.write(KEY_BASE, k + crc16_ccitt_false(k).to_bytes(2, "big"))

    def index(self, name: str) -> int:
        return [p.name for p in TABLE].index(name)

    # ---- what the firmware is built with at boot
    def controller(self, base: ControllerParams) -> ControllerParams:
        v = self.values
        return base.with_(adapt=ADAPT_NAMES[int(v["CMAC_ADAPT"])], nu=v["CMAC_NU"], K1=v["OUT_K1"],
                          K2=v["OUT_K2"])

    def estimator(self, base: EstimatorParams) -> EstimatorParams:
        v = self.values
        return replace(base, tau_tilt_s=v["EST_TAU_TILT"], tau_gbias_s=2 * v["EST_TAU_TILT"],
                       fix_hz=v["EST_FIX_HZ"], fix_latency_s=v["EST_FIX_LAT"], calib_s=v["EST_CAL_TIME"],
                       fix_gps=v["FIX_TYPE"] == 1.0)

    def flight(self) -> FlightParams:
        v = self.values
        return FlightParams(climb_mps=v["TKOFF_SPD"], descend_mps=v["LAND_SPEED"],
                            fence=v["FENCE_ENABLE"] == 1.0, fence_action=int(v["FENCE_ACTION"]),
                            max_alt_m=v["FENCE_ALT_MAX"], max_dist_m=v["FENCE_RADIUS"],
                            takeoff_alt_m=v["MIS_TAKEOFF_ALT"],
                            max_speed_mps=v["WPNAV_SPEED"], gcs_failsafe=v["FS_GCS_ENABLE"] == 1.0,
                            gcs_timeout_s=v["FS_GCS_TIMEOUT"], imu_act=int(v["FS_IMU_ACT"]),
                            fix_act=int(v["FS_FIX_ACT"]), fix_hold_s=v["FS_FIX_HOLD"],
                            batt_act=int(v["BATT_FS_LOW_ACT"]), offboard_loss_s=v["COM_OF_LOSS_T"],
                            hover_thrust=v["MPC_THR_HOVER"])

    def origin(self) -> Origin:
        """The home origin as its float32 parameters hold it: within half a float32 step of what was set,
        at most 0.42 m in latitude (|lat| >= 64 deg) and 0.85 m in longitude (|lon| >= 128 deg, at the
        equator); every position is converted about this same value."""
        v = self.values
        return Origin(*(float(struct.unpack(">f", struct.pack(">f", v[name]))[0])
                        for name in ("HOME_LAT", "HOME_LON", "HOME_ALT")))

    def failsafe(self) -> FailsafeParams:
        v = self.values
        return FailsafeParams(gyro_stuck_s=v["FS_GYR_STUCK"], accel_stuck_s=v["FS_ACC_STUCK"],
                              fix_timeout_s=v["FS_FIX_TIMEOUT"],
                              batt_low_v=v["BATT_LOW_VOLT"], batt_low_s=v["BATT_LOW_TIMER"])
