"""The sim's frame loop: what decides that a hold window's frames go to the vehicle in one call."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from harness import ActuatorFrame, InMemoryTransport, Lockstep, SensorFrame
from harness.lockstep import SensorRows
from sim.runner import even_gap


def _steps_one_at_a_time(step: int, k: int, n: int, frame_us: int, boot_us: int, dt: float) -> int:
    """The rule as a list: each frame's step as `Vehicle.advance` rounds its flight time."""
    steps = [step] + [round(((k + i) * frame_us - boot_us) / 1e6 / dt) for i in range(n)]
    gaps = {steps[i + 1] - steps[i] for i in range(n)}
    return gaps.pop() if len(gaps) == 1 and min(gaps) > 0 else 0


@settings(deadline=None, max_examples=2000)
@given(k=st.integers(0, 10**8), n=st.integers(2, 8), frame_us=st.sampled_from([5000, 4000, 2500, 5001, 3333]),
       boot_us=st.sampled_from([0, 2_000_000, 1_995_000, 1_234_567]),
       dt=st.sampled_from([0.001, 0.0005, 0.002, 0.0007, 1 / 3000]), behind=st.integers(-3, 10))
def test_a_window_needs_the_same_positive_number_of_steps_before_each_frame(
        k: int, n: int, frame_us: int, boot_us: int, dt: float, behind: int) -> None:
    step = round((k * frame_us - boot_us) / 1e6 / dt) - behind  # the vehicle's now, before frame k
    want = _steps_one_at_a_time(step, k, n, frame_us, boot_us, dt)
    assert even_gap(step, k, n, frame_us, boot_us, dt) == want


def test_an_uneven_grid_has_no_window() -> None:
    assert even_gap(0, 1, 4, 5000, 0, 0.001) == 5
    assert even_gap(0, 1, 4, 5000, 0, 0.003) == 0  # 5 ms frames on a 3 ms grid: 2, 3, 2, 2 steps
    assert even_gap(5, 1, 4, 5000, 0, 0.001) == 0  # the vehicle already at frame 1's step


class _Recorder:
    """A firmware end that answers every frame with the same outputs, held to the next 20 ms, and keeps
    the frames it was handed (as frames, or as arrays)."""

    def __init__(self, rows: bool) -> None:
        self.seen: list[SensorFrame] = []
        self.arrays = 0
        if rows:
            self.on_rows = self._on_rows

    def on_frame(self, f: SensorFrame) -> ActuatorFrame:
        self.seen.append(f)
        return ActuatorFrame(f.seq, f.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, 0, 20_000)

    def on_frames(self, frames: Sequence[SensorFrame]) -> ActuatorFrame:
        return [self.on_frame(f) for f in frames][-1]

    def on_window(self, frames: Sequence[SensorFrame]) -> tuple[ActuatorFrame, ActuatorFrame]:
        a = [self.on_frame(f) for f in frames]
        return a[-2], a[-1]

    def _on_rows(self, rows: SensorRows) -> tuple[ActuatorFrame, ActuatorFrame]:
        self.arrays += 1
        return self.on_window(rows.frames())


_VALUE = st.one_of(st.floats(-1e30, 1e30), st.sampled_from([math.nan, math.inf, -math.inf, 1e-45, 3.4e38]))


@settings(deadline=None, max_examples=200)
@given(st.integers(2, 8), st.lists(_VALUE, min_size=8 * 20, max_size=8 * 20),
       st.lists(st.integers(0, 9), min_size=8, max_size=8))
def test_a_window_in_one_process_crosses_as_arrays_with_the_numbers_the_wire_gives(
        n: int, values: list[float], fix_seq: list[int]) -> None:
    """`Lockstep.exchange_window` hands the in-memory firmware a window as arrays (`SensorRows`): the same
    frames, numbered and rounded to float32, as `frames_of` makes for the wire; a window with a number
    float32 cannot carry goes as frames (the wire's own refusal of a finite overflow included)."""
    v = np.array(values).reshape(8, 20)
    fixes = np.column_stack([np.array(fix_seq, dtype=float), v[:, 16:]])
    times = range(0, n * 5000, 5000)
    got, want = _Recorder(rows=True), _Recorder(rows=False)
    outcomes = []
    for fw, send in ((got, "window"), (want, "frames")):
        lock = Lockstep(InMemoryTransport(fw))
        lock.seq = 41
        try:
            if send == "window":
                ans = lock.exchange_window(times, v[:, :16], fixes)
            else:
                ans = lock.exchange_many(lock.frames_of(times, v[:, :16], fixes))
            outcomes.append((ans, lock.seq, lock.frames))
        except OverflowError:
            outcomes.append(("overflow", lock.seq, lock.frames))
    assert outcomes[0] == outcomes[1]
    assert [struct.pack("<qq16d4d", f.seq, f.fix_seq, *f.volts, *f.fix) for f in got.seen] == \
        [struct.pack("<qq16d4d", f.seq, f.fix_seq, *f.volts, *f.fix) for f in want.seen]  # bit for bit
    assert [(f.seq, f.time_us) for f in got.seen] == [(f.seq, f.time_us) for f in want.seen]
    assert got.arrays == int(bool(np.isfinite(v[:n]).all()))  # every finite value here fits float32
