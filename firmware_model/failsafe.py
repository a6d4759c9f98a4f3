"""The firmware's sensor and battery monitor: what the real firmware can see of a failing part, once a tick.

From the ATD's codes, the position fix's age and the bus voltage, nothing else (the flight state machine,
`firmware_model.flight`, decides what to do about it, per the FS_* and BATT_* parameters):

- **railed**: an analog output at either end of the ATD (within 2 codes of 0 or 1023) on all four
  samples of a tick. A gyro or accelerometer that works never reads there: the ADXRS150-class gyro spans
  0.25-4.75 V and saturates at its range, not at its supply.
- **stuck**: a channel's tick sum unchanged, while the rotors turn, for FS_GYR_STUCK (gyros) or
  FS_ACC_STUCK (accelerometers) seconds. A live analog sensor's noise moves its code; a dead one reads the
  same code for ever. Measured in hover with the sim's real sensors (60 s, calm and in the paper's
  disturbance, two seeds): a gyro's sum never stayed for more than 0.08 s, an accelerometer's for up to
  1.1 s (their noise is below one LSB), hence 0.25 s and 5 s. (The sim's `--sensors ideal` has no noise: a
  still aircraft's codes may not move at all; set both to 0 there.)
  An accelerometer is also stuck when, with a fix, its code has not moved for ACC_STILL_S while the
  thrust the rotors were commanded moved its expected code by more than ACC_MOVE_CODES (the z axis):
  the airframe model tells a still sensor from a dead one within a fraction of a second in gusts, where
  the 5 s rule alone comes too late (a stuck z accelerometer loses the height loop in ~1 s). Without a
  fix the rule waits: the controller then holds exactly what the accelerometer reads, so a live part's
  code stays while the thrust works against the buffeting.
- **fix lost**: no new position fix for FS_FIX_TIMEOUT seconds.
- **battery low**: the bus below BATT_LOW_VOLT for BATT_LOW_TIMER seconds (ArduPilot's names).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_model.atd import FULL_SCALE

RAIL_CODES = 2  # within this many codes of either end of the ATD: at a rail
# the z accelerometer's expected code, smoothed over ACC_MODEL_TAU_S (the commanded thrust chatters more
# than the airframe's), moved this far since the code last changed: a live part would have read it.
ACC_MOVE_CODES = 6.0  # about 0.29 m/s^2
ACC_MODEL_TAU_S = 0.1
# ... with the code still for at least this long: a live part's code stays put while thrust moves when the
# controller cancels an external force (the paper's buffeting on Z0 is one: the accelerometer reads the
# thrust minus it). Measured in hover with the sim's real sensors (six seeds, calm and in the paper's
# disturbance, 24 s with a fix and 12 s without): spans over 6 codes come with the code still for at
# most 0.14 s, and still for 0.16 s or more the span is at most 4.7 codes. A stuck part is found
# 0.19-0.27 s after it sticks (six seeds, three instants each)
ACC_STILL_S = 0.2
AXES = ("roll", "pitch", "yaw")
ACCEL_AXES = ("x", "y", "z")
_CHANNEL_NAMES = tuple(f"gyro {a}" for a in AXES) + tuple(f"accelerometer {a}" for a in ACCEL_AXES)


@dataclass(frozen=True)
class FailsafeParams:
    gyro_stuck_s: float = 0.25  # FS_GYR_STUCK: a gyro's code unchanged this long with the rotors on (0: off)
    accel_stuck_s: float = 5.0  # FS_ACC_STUCK: the same for an accelerometer
    fix_timeout_s: float = 0.5  # FS_FIX_TIMEOUT
    batt_low_v: float = 10.5  # BATT_LOW_VOLT: 3.5 V a cell of the 3S pack, under load
    batt_low_s: float = 5.0  # BATT_LOW_TIMER


class Monitor:
    """Per tick: `check` with the tick's ATD sums, whether a new fix came and the bus voltage; the faults
    present are `faults` (name: what it says), the ones new this tick are returned."""

    def __init__(self, p: FailsafeParams, dt: float) -> None:
        self.p = p
        self.dt = dt
        self.faults: dict[str, str] = {}
        self._last: list[int] | None = None  # the previous tick's gyro and accelerometer sums
        self._same = [0.0] * 6  # seconds each channel's sum has not moved
        self._fix_age = 0.0
        self._low_s = 0.0
        self._thrust = math.nan  # the z accelerometer's expected code, smoothed
        self._thrust_span = (math.inf, -math.inf)  # its lowest and highest since the code last moved

    def check(self, gyro4: np.ndarray, acc4: np.ndarray, new_fix: bool, vbatt: float,
              rotors: bool, thrust_code: float = math.nan) -> tuple[list[str], list[str]]:
        """`thrust_code`: the z accelerometer's code the commanded thrust gives (nan: not known)."""
        p, dt = self.p, self.dt
        now: dict[str, str] = {}
        sums = gyro4.tolist() + acc4.tolist()  # (plain numbers: six channels a tick, numpy costs more)
        lo, hi = 4 * RAIL_CODES, 4 * (FULL_SCALE - RAIL_CODES)
        last, same = self._last, self._same
        if last is not None and rotors:
            self._same = same = [s + dt if v == w else 0.0 for v, w, s in zip(sums, last, same, strict=True)]
        else:
            self._same = same = [0.0] * 6
        self._last = sums
        self._fix_age = 0.0 if new_fix else self._fix_age + dt
        moved = False
        if math.isfinite(thrust_code) and self._fix_age <= p.fix_timeout_s:
            m = self._thrust if math.isfinite(self._thrust) else thrust_code
            self._thrust = m = m + dt / ACC_MODEL_TAU_S * (thrust_code - m)
            if same[5] > 0.0:
                a, b = self._thrust_span
                self._thrust_span = (min(a, m), max(b, m))
                moved = (self._thrust_span[1] - self._thrust_span[0] > ACC_MOVE_CODES
                         and same[5] >= ACC_STILL_S - 1e-9)
            else:
                self._thrust_span = (m, m)
        else:  # not known, or no fix: the next span starts afresh (a fix back mid-hold is no old span's)
            self._thrust = math.nan
            self._thrust_span = (math.inf, -math.inf)
        for i, name in enumerate(_CHANNEL_NAMES):
            if sums[i] <= lo or sums[i] >= hi:
                now[name] = f"{name} railed (ATD code {int(sums[i]) // 4})"
            elif 0 < (limit := p.gyro_stuck_s if i < 3 else p.accel_stuck_s) <= same[i]:
                now[name] = f"{name} stuck at code {int(sums[i]) // 4} for {limit:g} s"
            elif i == 5 and moved and p.accel_stuck_s > 0:
                now[name] = f"{name} stuck at code {int(sums[i]) // 4} as thrust moved"  # <= 50 chars
        if self._fix_age > p.fix_timeout_s:
            now["fix"] = f"position fix lost ({self._fix_age:.1f} s old)"
        self._low_s = self._low_s + dt if vbatt < p.batt_low_v else 0.0
        if self._low_s >= p.batt_low_s:
            now["battery"] = f"battery low: {vbatt:.2f} V, under {p.batt_low_v:g} V for {p.batt_low_s:g} s"
        new = [k for k in now if k not in self.faults]
        cleared = [k for k in self.faults if k == "fix" and k not in now]  # a fix comes back; parts latch
        for k in cleared:
            del self.faults[k]
        self.faults.update({k: now[k] for k in new})
        return new, cleared

    @property
    def accels_ok(self) -> bool:
        return not any(k.startswith("accelerometer") for k in self.faults)
