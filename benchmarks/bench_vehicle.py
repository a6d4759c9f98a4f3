"""Cost of one lockstep frame of the sim's Vehicle: advance(t + 5 ms), adc_voltages(), position_fix().

    python benchmarks/bench_vehicle.py [--frames N] [--repeat R]

The harness does this 200 times per simulated second; the firmware engine's 50x real-time target leaves
the sim well under 100 us of it per frame. Prints microseconds per frame (real and ideal sensors) and per
call of each of the three, after a warm-up that loads the compiled kernel.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

# this checkout's packages, not an installed copy (a non-editable install would be timed instead)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import QuadParams, SensorParams, Vehicle

FRAME_S = 0.005


def _hovering(sensors: SensorParams) -> Vehicle:
    w_h = QuadParams().hover_speed
    v = Vehicle(sensors=sensors, w0=w_h, seed=1)
    v.set_pulses([v.esc.pulse_for_speed(w_h, v.battery_voltage)] * 4, 0.0)
    return v


def frame_us(sensors: SensorParams, frames: int) -> float:
    v = _hovering(sensors)
    t0 = time.perf_counter()
    for _ in range(frames):
        v.advance(v.t + FRAME_S)
        v.adc_voltages()
        v.position_fix()
    return (time.perf_counter() - t0) / frames * 1e6


def parts_us(frames: int) -> dict[str, float]:
    v = _hovering(SensorParams())
    out: dict[str, float] = {"advance": 0.0, "adc_voltages": 0.0, "position_fix": 0.0}
    for _ in range(frames):
        t0 = time.perf_counter()
        v.advance(v.t + FRAME_S)
        t1 = time.perf_counter()
        v.adc_voltages()
        t2 = time.perf_counter()
        v.position_fix()
        t3 = time.perf_counter()
        out["advance"] += t1 - t0
        out["adc_voltages"] += t2 - t1
        out["position_fix"] += t3 - t2
    return {k: s / frames * 1e6 for k, s in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    frame_us(SensorParams(), 200)  # warm-up: load the compiled kernels
    for label, sp in (("real", SensorParams()), ("ideal", SensorParams.ideal())):
        runs = [frame_us(sp, a.frames) for _ in range(a.repeat)]
        med = statistics.median(runs)
        print(f"{label:5s} sensors: {med:6.1f} us per frame (median of {a.repeat}, best {min(runs):.1f}); "
              f"{FRAME_S * 1e6 / med:.0f}x real time for the sim alone")
    parts = parts_us(a.frames)
    print("per call (real): " + ", ".join(f"{k} {v:.1f} us" for k, v in parts.items()))


if __name__ == "__main__":
    main()
