"""The firmware's end of the lockstep in one process: frames one at a time, or a hold window's frames in
one call (the sim posts those without waiting, and only the last can reach the PIT's time-out, so their
ATD sequences are sampled together and only the last frame ticks). `harness.lockstep.InMemoryTransport`
takes it as a batch end; `firmware_model.host.process` does the same over UDP with the link's work."""

from __future__ import annotations

import operator
from collections.abc import Sequence

import numpy as np

from firmware_model.app.firmware import Firmware
from harness.frames import ActuatorFrame, SensorFrame
from harness.lockstep import SensorRows

_TIME_US, _VOLTS = operator.attrgetter("time_us"), operator.attrgetter("volts")  # of a SensorFrame
_FIX_SEQ, _FIX = operator.attrgetter("fix_seq"), operator.attrgetter("fix")


def sample_window(fw: Firmware, frames: Sequence[SensorFrame], times: Sequence[int]) -> ActuatorFrame:
    """`Firmware.sample` of frames that run as one window (`Firmware.takes_window`)."""
    return fw.sample(times, np.array(list(map(_VOLTS, frames))), list(map(_FIX_SEQ, frames)),
                     list(map(_FIX, frames)), frames[-2].seq)


class LockstepEnd:
    """A firmware as a batch end of the lockstep (`harness.lockstep.RowsFirmwareEnd`)."""

    def __init__(self, fw: Firmware) -> None:
        self.fw = fw
        self.on_frame = fw.on_frame

    def on_frames(self, frames: Sequence[SensorFrame]) -> ActuatorFrame:
        """Frames in order, as `on_frame` one after another; the answer to the last. When none but the last
        can reach the PIT's time-out (a hold window: nothing writes the PWM between ticks), their ATD
        sequences are converted in one call and only the last frame ticks; otherwise frame by frame."""
        if not frames:
            raise ValueError("on_frames needs at least one frame")
        return self.on_window(frames)[1] if len(frames) > 1 else self.fw.on_frame(frames[0])

    def on_window(self, frames: Sequence[SensorFrame]) -> tuple[ActuatorFrame, ActuatorFrame]:
        """At least two frames in order, as `on_frame` one after another: the answers to the last two (the
        lockstep checks that the one before the tick kept the outputs it promised). A hold window and the
        frame at its end go in one call, as in `on_frames`."""
        answers = self.window_answers(frames)
        return answers[-2], answers[-1]

    def window_answers(self, frames: Sequence[SensorFrame]) -> list[ActuatorFrame]:
        """`on_window`, with an answer for every frame. Those before the PIT's time-out share one: the
        outputs as they are, numbered as the next-to-last frame (a frame's own seq and time go on when its
        answer is sent)."""
        n = len(frames)
        if n < 2:
            raise ValueError("on_window needs at least two frames")
        times = list(map(_TIME_US, frames))
        if not self.fw.takes_window(times):
            return [self.fw.on_frame(f) for f in frames]
        held = sample_window(self.fw, frames, times)
        last = frames[-1]
        return [held] * (n - 1) + [self.fw.on_pit(last.time_us, last.seq)]

    def on_rows(self, rows: SensorRows) -> tuple[ActuatorFrame, ActuatorFrame]:
        """`on_window` of the frames of `rows` (the lockstep in one process hands a window over as arrays)."""
        times = rows.times
        if not self.fw.takes_window(times):
            answers = [self.fw.on_frame(f) for f in rows.frames()]
            return answers[-2], answers[-1]
        n = len(times)
        held = self.fw.sample(times, rows.volts, rows.fix_seq, rows.fix, rows.seq0 + n - 2)
        return held, self.fw.on_pit(times[-1], rows.seq0 + n - 1)
