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
- **fix lost**: no new position fix for FS_FIX_TIMEOUT seconds.
- **battery low**: the bus below BATT_LOW_VOLT for BATT_LOW_TIMER seconds (ArduPilot's names).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_model.atd import FULL_SCALE

RAIL_CODES = 2  # within this many codes of either end of the ATD: at a rail
AXES = ("roll", "pitch", "yaw")
ACCEL_AXES = ("x", "y", "z")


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
        self._last: np.ndarray | None = None  # the previous tick's gyro and accelerometer sums
        self._same = np.zeros(6)  # seconds each channel's sum has not moved
        self._fix_age = 0.0
        self._low_s = 0.0

    def check(self, gyro4: np.ndarray, acc4: np.ndarray, new_fix: bool, vbatt: float,
              rotors: bool) -> tuple[list[str], list[str]]:
        p, dt = self.p, self.dt
        now: dict[str, str] = {}
        sums = np.concatenate([gyro4, acc4])
        lo, hi = 4 * RAIL_CODES, 4 * (FULL_SCALE - RAIL_CODES)
        if self._last is not None and rotors:
            self._same = np.where(sums == self._last, self._same + dt, 0.0)
        else:
            self._same[:] = 0.0
        self._last = sums.copy()
        for i in range(6):
            name = f"gyro {AXES[i]}" if i < 3 else f"accelerometer {ACCEL_AXES[i - 3]}"
            if sums[i] <= lo or sums[i] >= hi:
                now[name] = f"{name} railed (ATD code {int(sums[i]) // 4})"
            elif 0 < (limit := p.gyro_stuck_s if i < 3 else p.accel_stuck_s) <= self._same[i]:
                now[name] = f"{name} stuck at code {int(sums[i]) // 4} for {limit:g} s"
        self._fix_age = 0.0 if new_fix else self._fix_age + dt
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
    def gyros_ok(self) -> bool:
        return not any(k.startswith("gyro") for k in self.faults)

    @property
    def accels_ok(self) -> bool:
        return not any(k.startswith("accelerometer") for k in self.faults)
