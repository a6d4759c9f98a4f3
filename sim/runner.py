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

from harness.frames import ActuatorFrame
from harness.lockstep import Lockstep
from sim.vehicle import Vehicle

FRAME_US = 5000
_NO_FIX = (0.0, 0.0, 0.0, 0.0)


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
        fix = v.position_fix()
        args = (t_us, volts, 0, _NO_FIX) if fix is None else \
            (t_us, volts, fix.seq, (fix.x, fix.y, fix.z, fix.yaw))
        last = self.last
        if last is not None and t_us < last.hold_us:  # this frame cannot change the outputs
            self.lock.post(*args)
            self.k += 1
            return last
        ans = self.lock.step(*args)
        if ans is None:
            return None
        self.k += 1
        self.last = ans
        if flying and ans.apply_us >= self.boot_us and (ans.duty, ans.apply_us) != self._applied:
            v.set_pulses(ans.pulses_us(), max(self.t, (ans.apply_us - self.boot_us) / 1e6))
            self._applied = (ans.duty, ans.apply_us)
        return ans
