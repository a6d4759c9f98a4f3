"""The sim's frame loop, the same in one process and over UDP: the sim is the time master.

Every `frame_us` (the ATD's 200 Hz sampling) the runner integrates the vehicle to the frame time with the
pulses in force, samples the sixteen ATD voltages and the position fix, sends the frame through the
lockstep and applies the answer's pulses from the time the firmware says they reach the pins.

For the first `boot_s` the aircraft is held still at its initial state (the firmware calibrates its
gyros) with the rotors at their initial speed; flight time 0 is the release. Answers whose pulses reach
the pins before the release are not applied: they are the firmware's boot outputs, and the held aircraft
keeps its rotors turning as the paper's initial condition has them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from harness.frames import FRAME_US, RELEASE, ActuatorFrame
from harness.lockstep import Lockstep
from sim.sensors import N_ADC, Fix
from sim.vehicle import Vehicle

_NO_FIX = (0.0, 0.0, 0.0, 0.0)


@njit(cache=True)
def even_gap(step: int, k: int, n: int, frame_us: int, boot_us: int, dt: float) -> int:
    """The physics steps from `step` (the vehicle's now) to frame k and between frames k to k + n - 1 in
    flight, if they are all the same and positive, else 0 (the window needs an even grid). A frame's step
    is its flight time rounded to the step grid, as `Vehicle.advance` rounds it."""
    gap = 0
    for i in range(n):
        s = round(((k + i) * frame_us - boot_us) / 1e6 / dt)
        if i == 0:
            gap = s - step
        elif s - step != gap:
            return 0
        step = s
    return gap if gap > 0 else 0


def _fix_args(fix: Fix | None) -> tuple[int, tuple[float, float, float, float]]:
    """A frame's fix_seq and fix: the newest fix, or 0 and zeros before the first."""
    return (0, _NO_FIX) if fix is None else (fix.seq, (fix.x, fix.y, fix.z, fix.yaw))


class SimRunner:
    """One vehicle, one lockstep; `step` runs one frame and returns the answer (None: the link stopped)."""

    def __init__(self, vehicle: Vehicle, lock: Lockstep, boot_s: float = 0.0,
                 frame_us: int = FRAME_US) -> None:
        if frame_us <= 0:
            raise ValueError(f"frame period must be positive, got {frame_us} us")
        self.vehicle = vehicle
        self.lock = lock
        self.frame_us = frame_us
        self.boot_frames = round(boot_s * 1e6 / frame_us)
        self.boot_us = self.boot_frames * frame_us
        self.k = 0
        self.t = 0.0  # flight time (s since the release)
        self.last: ActuatorFrame | None = None
        self._applied: tuple[tuple[int, ...], int] = ((), -1)
        self._released = False  # the payload release's pin, as the last answer had it
        self.released_kg: list[float] = []  # each opening of the release: what fell (the bench says it)
        self._rows = np.zeros((4, N_ADC))  # a window's ATD samples
        self._fixes = np.zeros((4, 5))  # and its fixes (seq, x, y, z, yaw)

    @property
    def time_us(self) -> int:
        """Sim time of the next frame (boot included)."""
        return self.k * self.frame_us

    @property
    def flying(self) -> bool:
        return self.k >= self.boot_frames

    def step(self) -> ActuatorFrame | None:
        v = self.vehicle
        t_us = self.k * self.frame_us
        flying = self.k >= self.boot_frames
        if flying:
            self.t = (t_us - self.boot_us) / 1e6
            v.advance(self.t)
            volts = v.adc_voltages()
        else:
            volts = v.held_adc_voltages(self.frame_us / 1e6)
        return self._send(t_us, volts, v.position_fix())

    def run_to(self, k_stop: int) -> ActuatorFrame | None:
        """Frames until the next is frame k_stop; the last answer (None: the link stopped). In flight the
        frames up to the next that can change the outputs are made in one compiled call
        (`Vehicle.frames`): the frames `step` makes one at a time, with the same answers. Returns early
        after a frame that loses the aircraft."""
        ans = self.last
        v = self.vehicle
        while self.k < k_stop:
            last = self.last
            m = None
            if last is not None and self.k >= self.boot_frames:
                # the frames before the hold (posted), then the one at it (its answer awaited)
                before = max(0, -(-(last.hold_us - self.k * self.frame_us) // self.frame_us))
                n = min(k_stop - self.k, before + 1)
                if n > 1 and (gap := even_gap(v.step_index, self.k, n, self.frame_us, self.boot_us, v.dt)):
                    if self._rows.shape[0] < n:
                        self._rows, self._fixes = np.zeros((n, N_ADC)), np.zeros((n, 5))
                    m = v.frames(gap, n, self._rows, self._fixes)
            if m is None:
                ans = self.step()
                if ans is None:
                    return None
                if self.k > self.boot_frames and v.lost():
                    return ans
                continue
            assert last is not None  # the window path runs on an answer's hold
            times = range(self.k * self.frame_us, (self.k + m) * self.frame_us, self.frame_us)
            if times[-1] < last.hold_us:  # the window ends before the hold: all posted
                self.lock.post_many(self.lock.frames_of(times, self._rows, self._fixes))
                self.k += m
                self.t = (times[-1] - self.boot_us) / 1e6
            else:  # those before the hold posted, the one at it exchanged
                self.k += m - 1
                self.t = (times[-1] - self.boot_us) / 1e6
                ans = self._answered(self.lock.exchange_window(times, self._rows, self._fixes))
                if ans is None:
                    return None
            if m < n or v.lost():  # a frame lost the aircraft (the last of the window, or one before it)
                return ans
        return ans

    def _send(self, t_us: int, volts: Sequence[float], fix: Fix | None) -> ActuatorFrame | None:
        """The frame through the lockstep: posted if it cannot change the outputs, else its answer awaited
        and applied."""
        fix_seq, fix_now = _fix_args(fix)
        last = self.last
        if last is not None and t_us < last.hold_us:  # this frame cannot change the outputs
            self.lock.post(t_us, volts, fix_seq, fix_now)
            self.k += 1
            return last
        return self._answered(self.lock.step(t_us, volts, fix_seq, fix_now))

    def _answered(self, ans: ActuatorFrame | None) -> ActuatorFrame | None:
        """The answer to the frame the sim waited on: its pulses on the ESCs from when they reach the pins."""
        if ans is None:
            return None
        self.k += 1
        self.last = ans
        applied = (ans.duty, ans.apply_us)
        if self.k > self.boot_frames and ans.apply_us >= self.boot_us and applied != self._applied:
            self.vehicle.set_pulses(ans.pulses_us(), max(self.t, (ans.apply_us - self.boot_us) / 1e6))
            self._applied = applied
        if ans.outputs & RELEASE and not self._released:  # the release's solenoid pulled: the payload falls
            self.released_kg.append(self.vehicle.release_payload())
        self._released = bool(ans.outputs & RELEASE)
        return ans
