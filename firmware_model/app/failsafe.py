"""The firmware's sensor and battery monitor: what the real firmware can see of a failing part, once a tick.

From the ATD's codes, the position fix's age and the bus voltage, nothing else (the flight state machine,
`firmware_model.app.flight.failsafes`, decides what to do about it, per the FS_* and BATT_* parameters):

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
from numba import njit

from firmware_model.chip.atd import FULL_SCALE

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
CHANNEL_NAMES = tuple(f"gyro {a}" for a in AXES) + tuple(f"accelerometer {a}" for a in ACCEL_AXES)


@dataclass(frozen=True)
class FailsafeParams:
    gyro_stuck_s: float = 0.25  # FS_GYR_STUCK: a gyro's code unchanged this long with the rotors on (0: off)
    accel_stuck_s: float = 5.0  # FS_ACC_STUCK: the same for an accelerometer
    fix_timeout_s: float = 0.5  # FS_FIX_TIMEOUT
    batt_low_v: float = 10.5  # BATT_LOW_VOLT: 3.5 V a cell of the 3S pack, under load
    batt_low_s: float = 5.0  # BATT_LOW_TIMER


# the monitor's state, one array a compiled tick updates: the previous tick's six sums, whether there is
# one, the seconds each has not moved, the fix's age, the seconds the battery has been low, the z
# accelerometer's expected code (smoothed) and its lowest and highest since the code last moved
S_LAST, S_HAVE, S_SAME, S_FIX_AGE, S_LOW, S_THRUST, S_SPAN_LO, S_SPAN_HI = 0, 6, 7, 13, 14, 15, 16, 17
N_S = 18
P_DT, P_GYRO_STUCK, P_ACC_STUCK, P_FIX_TIMEOUT, P_BATT_LOW_V, P_BATT_LOW_S = 0, 1, 2, 3, 4, 5
# what a channel shows (`why`, one a channel; then the fix and the battery, 1 when lost or low)
WHY_NONE, WHY_RAILED, WHY_STUCK, WHY_MOVED = 0, 1, 2, 3
WHY_FIX, WHY_BATTERY = 6, 7


@njit(cache=True)
def _check(st: np.ndarray, prm: np.ndarray, gyro4: np.ndarray, acc4: np.ndarray, new_fix: bool,
           vbatt: float, rotors: bool, thrust_code: float, why: np.ndarray) -> int:
    """`Monitor.check`'s tick on its state array: what each channel, the fix and the battery show now into
    `why`; returns how many show a fault."""
    dt = prm[P_DT]
    lo, hi = 4 * RAIL_CODES, 4 * (FULL_SCALE - RAIL_CODES)
    for i in range(6):
        v = gyro4[i] if i < 3 else acc4[i - 3]
        if st[S_HAVE] != 0.0 and rotors:
            st[S_SAME + i] = st[S_SAME + i] + dt if v == st[S_LAST + i] else 0.0
        else:
            st[S_SAME + i] = 0.0
        st[S_LAST + i] = v
    st[S_HAVE] = 1.0
    st[S_FIX_AGE] = 0.0 if new_fix else st[S_FIX_AGE] + dt
    moved = False
    if math.isfinite(thrust_code) and st[S_FIX_AGE] <= prm[P_FIX_TIMEOUT]:
        m = st[S_THRUST] if math.isfinite(st[S_THRUST]) else thrust_code
        m = m + dt / ACC_MODEL_TAU_S * (thrust_code - m)
        st[S_THRUST] = m
        if st[S_SAME + 5] > 0.0:
            if m < st[S_SPAN_LO]:  # min and max as Python's take them: the first unless the second beats it
                st[S_SPAN_LO] = m
            if m > st[S_SPAN_HI]:
                st[S_SPAN_HI] = m
            moved = st[S_SPAN_HI] - st[S_SPAN_LO] > ACC_MOVE_CODES and st[S_SAME + 5] >= ACC_STILL_S - 1e-9
        else:
            st[S_SPAN_LO] = st[S_SPAN_HI] = m
    else:  # not known, or no fix: the next span starts afresh (a fix back mid-hold is no old span's)
        st[S_THRUST] = math.nan
        st[S_SPAN_LO], st[S_SPAN_HI] = math.inf, -math.inf
    n = 0
    for i in range(6):
        v = st[S_LAST + i]
        limit = prm[P_GYRO_STUCK] if i < 3 else prm[P_ACC_STUCK]
        if v <= lo or v >= hi:
            why[i] = WHY_RAILED
        elif 0 < limit <= st[S_SAME + i]:
            why[i] = WHY_STUCK
        elif i == 5 and moved and prm[P_ACC_STUCK] > 0:
            why[i] = WHY_MOVED
        else:
            why[i] = WHY_NONE
        n += why[i] != WHY_NONE
    why[WHY_FIX] = st[S_FIX_AGE] > prm[P_FIX_TIMEOUT]
    st[S_LOW] = st[S_LOW] + dt if vbatt < prm[P_BATT_LOW_V] else 0.0
    why[WHY_BATTERY] = st[S_LOW] >= prm[P_BATT_LOW_S]
    return int(n + why[WHY_FIX] + why[WHY_BATTERY])


class Monitor:
    """Per tick: `check` with the tick's ATD sums, whether a new fix came and the bus voltage; the faults
    present are `faults` (name: what it says), the ones new this tick are returned. The tick's numbers are
    one compiled call (`_check`); the words are made only when there is a fault to say."""

    def __init__(self, p: FailsafeParams, dt: float) -> None:
        self.p = p
        self.dt = dt
        self.faults: dict[str, str] = {}
        self.st = np.zeros(N_S)
        self.st[S_THRUST], self.st[S_SPAN_LO], self.st[S_SPAN_HI] = math.nan, math.inf, -math.inf
        self.prm = np.array([dt, p.gyro_stuck_s, p.accel_stuck_s, p.fix_timeout_s, p.batt_low_v,
                             p.batt_low_s])
        self.why = np.zeros(8, dtype=np.int64)

    def check(self, gyro4: np.ndarray, acc4: np.ndarray, new_fix: bool, vbatt: float,
              rotors: bool, thrust_code: float = math.nan) -> tuple[list[str], list[str]]:
        """`thrust_code`: the z accelerometer's code the commanded thrust gives (nan: not known)."""
        if not _check(self.st, self.prm, gyro4, acc4, new_fix, vbatt, rotors, thrust_code, self.why) \
                and not self.faults:
            return [], []
        p, st, why = self.p, self.st, self.why.tolist()
        now: dict[str, str] = {}
        for i, name in enumerate(CHANNEL_NAMES):
            code = int(st[S_LAST + i]) // 4
            if why[i] == WHY_RAILED:
                now[name] = f"{name} railed (ATD code {code})"
            elif why[i] == WHY_STUCK:
                limit = p.gyro_stuck_s if i < 3 else p.accel_stuck_s
                now[name] = f"{name} stuck at code {code} for {limit:g} s"
            elif why[i] == WHY_MOVED:
                now[name] = f"{name} stuck at code {code} as thrust moved"  # <= 50 chars
        if why[WHY_FIX]:
            now["fix"] = f"position fix lost ({st[S_FIX_AGE]:.1f} s old)"
        if why[WHY_BATTERY]:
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
