"""Harness frames: what crosses between the sim and the firmware, and nothing else.

Sim -> firmware: the sixteen ATD input voltages at one sampling instant and the newest position fix.
Firmware -> sim: the four 16-bit PWM outputs as the pins show them (duty and period in counts of the PWM
clock, so the sim sees the real resolution) and when the written values reach the pins, and the digital
outputs (the payload release).
Named tuples, immutable and cheap: 200 of each cross per simulated second.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

# the flight computer's wiring (the paper's Appendix A): what each ATD input carries, index = channel
AN_NAMES: tuple[str, ...] = (
    "gyro_roll", "gyro_pitch", "gyro_yaw",
    "temp_roll", "temp_pitch", "temp_yaw",
    "accel_x", "accel_y", "accel_z",
    "battery",
    "spare10", "spare11", "spare12", "spare13", "spare14", "spare15",
)
AN_GYRO, AN_TEMP, AN_ACCEL = 0, 3, 6  # the first of each three (roll or x, pitch or y, yaw or z)
AN_BATTERY = 9  # the LiPo through its divider
AN_WIRED = AN_BATTERY + 1  # AN0..AN9 carry sensors; AN10..AN15 are spare
ATD_CHANNELS = len(AN_NAMES)  # the inputs the board wires to the ATD, AN0..AN15


class SensorFrame(NamedTuple):
    seq: int  # increments by one per frame; the answer echoes it
    time_us: int  # sim time of the sampling instant
    volts: tuple[float, ...]  # AN0..AN15
    fix_seq: int  # sequence number of the newest position fix, 0 before the first
    fix: tuple[float, float, float, float]  # X0, Y0, Z0 (m), yaw (rad) in the sim's frame


class ActuatorFrame(NamedTuple):
    seq: int  # the sensor frame answered
    time_us: int  # its time
    duty: tuple[int, int, int, int]  # high time of each ESC output, PWM clock counts
    period: tuple[int, int, int, int]  # frame of each output, PWM clock counts (0: no pulses)
    clock_hz: tuple[float, float, float, float]
    apply_us: int  # sim time from which these values are on the pins (double buffering, CPU time)
    hold_us: int = 0  # the outputs cannot change before this sim time (the next control tick)
    outputs: int = 0  # the digital outputs' pins: RELEASE

    def pulses_us(self) -> tuple[float, float, float, float]:
        """Pulse widths in microseconds; an output without a period carries no pulse (0)."""
        d, p, c = self.duty, self.period, self.clock_hz
        return (d[0] / c[0] * 1e6 if p[0] > 0 and c[0] > 0 else 0.0,
                d[1] / c[1] * 1e6 if p[1] > 0 and c[1] > 0 else 0.0,
                d[2] / c[2] * 1e6 if p[2] > 0 and c[2] > 0 else 0.0,
                d[3] / c[3] * 1e6 if p[3] > 0 and c[3] > 0 else 0.0)


RELEASE = 0x01  # the digital outputs: PORTA0 drives the payload release's solenoid (1: open)


# ---- what a frame can carry: the bounds of the hardware on each side (a frame outside them is refused)
FIX_RANGE_M = 200.0  # the position-fix system's coverage per axis; the sim loses the aircraft at 100 m
MAX_TICK_US = 40_000  # the longest control tick the firmware runs (a 25 Hz inner loop): hold_us's reach
FRAME_US = 5000  # the sim process's frame period: the ATD's four samples a tick of the 50 Hz build
# what the ESCs take on their pins: a frame of 0.5 to 50 ms (2 kHz to 20 Hz), a pulse no longer than it
PWM_FRAME_US = (500.0, 50_000.0)


def sensor_fault(f: SensorFrame) -> str | None:
    """Why a sensor frame cannot be a sampling instant of the sim, else None. The volts need no check:
    the ATD clips what lies outside its references, as the chip does."""
    x, y, z, yaw = f.fix
    r, pi = FIX_RANGE_M, math.pi + 1e-6  # the usual frame in one expression (NaN and inf fail it)
    if len(f.volts) == ATD_CHANNELS and f.time_us >= 0 and -r <= x <= r and -r <= y <= r and -r <= z <= r \
            and -pi <= yaw <= pi:
        return None
    if len(f.volts) != ATD_CHANNELS:
        return f"{len(f.volts)} voltages, not {ATD_CHANNELS}"
    if f.time_us < 0:
        return f"time {f.time_us} us"
    if not all(map(math.isfinite, f.fix)):
        return "a position fix that is not finite"
    if max(abs(x), abs(y), abs(z)) > FIX_RANGE_M:
        return f"a position fix outside the +-{FIX_RANGE_M:g} m the fix system covers"
    if abs(yaw) > math.pi + 1e-6:
        return f"a fix yaw of {yaw:g} rad, outside +-pi"
    return None


def actuator_fault(a: ActuatorFrame, time_us: int) -> str | None:
    """Why an answer to the frame of `time_us` cannot be the PWM's outputs, else None."""
    if a.time_us != time_us:
        return f"time {a.time_us} us for the frame of {time_us} us"
    if a.apply_us > time_us + MAX_TICK_US:  # earlier is fine: the outputs of a past tick, still on the pins
        return f"outputs applied from {a.apply_us} us, more than a tick after {time_us} us"
    if a.hold_us > time_us + MAX_TICK_US:
        return f"outputs held to {a.hold_us} us, more than a tick past {time_us} us"
    d, p = a.duty, a.period  # the answer of every tick: its outputs checked at once, the frames once
    if 0 <= d[0] <= (p[0] or 0xFFFF) and 0 <= d[1] <= (p[1] or 0xFFFF) and 0 <= d[2] <= (p[2] or 0xFFFF) \
            and 0 <= d[3] <= (p[3] or 0xFFFF) and _frames_ok(p, a.clock_hz):
        return None
    return output_fault(a)


@lru_cache(maxsize=64)
def _frames_ok(period: tuple[int, int, int, int], clock_hz: tuple[float, float, float, float]) -> bool:
    """The PWM frames `output_fault` allows (a duty within its period is checked beside it): the periods
    and clocks of a flight are a few, so each is worked out once."""
    lo, hi = PWM_FRAME_US
    for p, c in zip(period, clock_hz, strict=True):
        if not 0 <= p <= 0xFFFF:
            return False
        if p and not (math.isfinite(c) and c > 0 and lo <= p / c * 1e6 <= hi):
            return False
    return True


def output_fault(a: ActuatorFrame) -> str | None:
    """Which output of an answer cannot be, and why, one output after another (the rule `actuator_fault`
    checks at once)."""
    lo, hi = PWM_FRAME_US
    for k in range(4):
        d, p, c = a.duty[k], a.period[k], a.clock_hz[k]
        if not 0 <= d <= 0xFFFF or not 0 <= p <= 0xFFFF:
            return f"output {k + 1}: duty {d} or period {p} outside the 16-bit PWM registers"
        if p == 0:
            continue  # no pulses: the output is off
        if not (math.isfinite(c) and c > 0):
            return f"output {k + 1}: a PWM clock of {c} Hz"
        if not lo <= p / c * 1e6 <= hi:
            return f"output {k + 1}: a PWM frame of {p / c * 1e6:.6g} us, outside {lo:g} .. {hi:g} us"
        if d > p:
            return f"output {k + 1}: duty {d} longer than its period {p}"
    return None
