"""The lockstep protocol: the sim sends a sensor frame, the firmware answers it, the sim goes on.

`Lockstep` is the sim's end: it numbers frames, hands them to a transport and checks that the answer
belongs to the frame. A transport moves frames; `InMemoryTransport` calls the firmware directly (one
process, no sockets) and the UDP transport of the multi-process setup has the same methods.

Lookahead: an answer says until when the firmware's outputs cannot change (`hold_us`, its next control
tick). Frames before that time need no answer before the sim integrates on, so the sim `post`s them and
waits (`step`) only at a frame that can change the outputs; the transport still delivers every frame, in
order, to the firmware, and the wait collects the answers outstanding (over UDP one cumulative answer
covers the frames before it: harness.udp). Three frames in four cross without a round trip, with the same
flight as waiting on each.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from harness.frames import ActuatorFrame, SensorFrame

_F32 = struct.Struct("<20f")  # the sixteen volts and the fix, as the wire's float32


class FirmwareEnd(Protocol):
    def on_frame(self, frame: SensorFrame) -> ActuatorFrame: ...


@runtime_checkable
class BatchFirmwareEnd(FirmwareEnd, Protocol):
    def on_frames(self, frames: Sequence[SensorFrame]) -> ActuatorFrame:
        """Frames in order, as on_frame one after another; the answer to the last."""

    def on_window(self, frames: Sequence[SensorFrame]) -> tuple[ActuatorFrame, ActuatorFrame]:
        """At least two frames in order, as on_frame one after another; the answers to the last two."""


class Transport(Protocol):
    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        """Send the frame; its answer, once every frame posted before it is answered too."""

    def post(self, frame: SensorFrame) -> None:
        """Send the frame; its answer is collected by the next exchange."""

    def post_many(self, frames: Sequence[SensorFrame]) -> None:
        """`post` each, in order."""

    def exchange_many(self, frames: Sequence[SensorFrame]) -> ActuatorFrame | None:
        """`post` all but the last, then `exchange` the last."""

    def flush(self) -> bool:
        """Collect every answer still outstanding; False if the link stopped first."""


class HoldBrokenError(RuntimeError):
    """The firmware changed its outputs before the time it promised not to."""


class InMemoryTransport:
    """Frames go straight to the firmware object: lossless and immediate. A firmware that takes several
    frames in one call (`BatchFirmwareEnd`) gets a hold window's posted frames so, and with `exchange_many`
    the frame at the window's end too, the answer before it still checked against the hold."""

    def __init__(self, firmware: FirmwareEnd) -> None:
        self.firmware = firmware
        self._last: ActuatorFrame | None = None
        self._batch = firmware if isinstance(firmware, BatchFirmwareEnd) else None

    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        self._last = self.firmware.on_frame(frame)
        return self._last

    def flush(self) -> bool:
        return True

    def post(self, frame: SensorFrame) -> None:
        self._held(frame, self.firmware.on_frame(frame))

    def post_many(self, frames: Sequence[SensorFrame]) -> None:
        if self._batch is None or len(frames) < 2:
            for f in frames:
                self.post(f)
            return
        self._held(frames[-1], self._batch.on_frames(frames))  # only a tick changes the outputs: the last's

    def exchange_many(self, frames: Sequence[SensorFrame]) -> ActuatorFrame | None:
        if self._batch is None or len(frames) < 2:
            self.post_many(frames[:-1])
            return self.exchange(frames[-1])
        # a hold window and the frame at its end in one call: the answer before the end keeps the hold
        before, after = self._batch.on_window(frames)
        self._held(frames[-2], before)
        self._last = after
        return after

    def _held(self, frame: SensorFrame, ans: ActuatorFrame) -> None:
        last = self._last
        if last is not None and (ans.duty, ans.apply_us) != (last.duty, last.apply_us):
            raise HoldBrokenError(f"frame {frame.seq} at {frame.time_us} us changed the outputs before "
                             f"{last.hold_us} us")
        self._last = ans


class Lockstep:
    """The sim's end of the protocol: sequence numbers, answer checking, counters."""

    def __init__(self, transport: Transport) -> None:
        self.transport = transport
        self.seq = 0
        self.frames = 0
        self.unanswered = 0
        self.mismatched = 0
        # frames_of's struct and array of wire rows (volts, fix), by the number of frames
        self._wire: dict[int, tuple[struct.Struct, np.ndarray]] = {}

    def _frame(self, time_us: int, volts: Sequence[float], fix_seq: int,
               fix: tuple[float, float, float, float]) -> SensorFrame:
        self.seq += 1
        # float32, as the wire carries them: an in-memory run and a UDP run see the same numbers
        f = _F32.unpack(_F32.pack(*volts, *fix))
        return SensorFrame(self.seq, time_us, f[:16], fix_seq, f[16:])

    def post(self, time_us: int, volts: Sequence[float], fix_seq: int,
             fix: tuple[float, float, float, float]) -> None:
        """Send one sampling instant that cannot change the outputs (before the last answer's hold_us)."""
        self.transport.post(self._frame(time_us, volts, fix_seq, fix))
        self.frames += 1

    def frames_of(self, times: Sequence[int], volts: np.ndarray, fixes: np.ndarray) -> list[SensorFrame]:
        """Several sampling instants as numbered frames (rows of volts; rows of fixes: fix_seq, then the
        fix's x, y, z, yaw), as `_frame` makes them one at a time: float32 on the wire, the window's numbers
        through one struct."""
        n = len(times)
        if volts.shape[0] < n or fixes.ndim != 2 or fixes.shape[0] < n or fixes.shape[1] != 5:
            raise ValueError(f"frames_of needs a row of volts and a row of fix_seq, x, y, z, yaw for each of "
                             f"{n} times, got {volts.shape} and {fixes.shape}")
        wire = self._wire.get(n)
        if wire is None:
            wire = self._wire[n] = (struct.Struct(f"<{20 * n}f"), np.zeros((n, 20)))
        s, rows = wire
        rows[:, :16] = volts[:n]
        rows[:, 16:] = fixes[:n, 1:]
        seqs = fixes[:n, 0].astype(np.int64).tolist()
        try:
            v = s.unpack(s.pack(*rows.ravel().tolist()))
        except OverflowError:  # out of float32's range: one at a time, which refuses it as the wire does
            return [self._frame(times[i], volts[i].tolist(), seqs[i], (fixes[i, 1], fixes[i, 2], fixes[i, 3],
                                                                       fixes[i, 4])) for i in range(n)]
        seq = self.seq
        self.seq += n
        return [SensorFrame(seq + i + 1, times[i], v[20 * i:20 * i + 16], seqs[i], v[20 * i + 16:20 * i + 20])
                for i in range(n)]

    def post_many(self, frames: Sequence[SensorFrame]) -> None:
        """Send frames (from `frames_of`) that cannot change the outputs."""
        self.transport.post_many(frames)
        self.frames += len(frames)

    def flush(self) -> bool:
        """The end of a run: wait for the answers to the frames posted last."""
        return self.transport.flush()

    def step(self, time_us: int, volts: Sequence[float], fix_seq: int,
             fix: tuple[float, float, float, float]) -> ActuatorFrame | None:
        """Send one sampling instant; the firmware's answer, or None if it gave none that fits."""
        return self.exchange(self._frame(time_us, volts, fix_seq, fix))

    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        """Send a frame made here (`frames_of`); the firmware's answer, or None if it gave none that fits."""
        return self._checked(self.transport.exchange(frame), frame, 1)

    def exchange_many(self, frames: Sequence[SensorFrame]) -> ActuatorFrame | None:
        """Post all but the last of these frames (`frames_of`) and exchange the last: a hold window and the
        frame at its end, which a transport may hand a firmware in one call."""
        return self._checked(self.transport.exchange_many(frames), frames[-1], len(frames))

    def _checked(self, ans: ActuatorFrame | None, frame: SensorFrame, sent: int) -> ActuatorFrame | None:
        self.frames += sent
        if ans is None:
            self.unanswered += 1
            return None
        if ans.seq != frame.seq:
            self.mismatched += 1
            return None
        return ans
