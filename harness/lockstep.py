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
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numba import njit

from harness.frames import ATD_CHANNELS, ActuatorFrame, SensorFrame

_WIRE_ROW = ATD_CHANNELS + 4  # a frame's floats: the sixteen volts and the fix
_F32 = struct.Struct(f"<{_WIRE_ROW}f")  # as the wire's float32


class SensorRows(NamedTuple):
    """Consecutive sensor frames as arrays, as a transport in one process hands a hold window over: frame
    i is number seq0 + i at times[i], with the volts of row i of `volts` (n x 16), fix_seq[i] and the fix
    of row i of `fix` (n x 4: x, y, z, yaw); float32 numbers, as the wire carries them."""

    seq0: int
    times: Sequence[int]
    volts: np.ndarray
    fix_seq: list[int]
    fix: np.ndarray

    def frames(self) -> list[SensorFrame]:
        """The frames one by one."""
        v, f = self.volts.tolist(), self.fix.tolist()
        return [SensorFrame(self.seq0 + i, t, tuple(v[i]), self.fix_seq[i],
                            (f[i][0], f[i][1], f[i][2], f[i][3])) for i, t in enumerate(self.times)]


@njit(cache=True)
def _wire32(volts: np.ndarray, fixes: np.ndarray, n: int, out: np.ndarray) -> bool:
    """n rows of volts and fixes (fix_seq, x, y, z, yaw) into `out` (n x 20: volts, then the fix) through
    float32, as the wire packs them (round to nearest); False if one is not finite there."""
    for i in range(n):
        for j in range(_WIRE_ROW):
            x = np.float32(volts[i, j] if j < ATD_CHANNELS else fixes[i, j - ATD_CHANNELS + 1])
            if not np.isfinite(x):
                return False
            out[i, j] = x
    return True


class FirmwareEnd(Protocol):
    def on_frame(self, frame: SensorFrame) -> ActuatorFrame: ...


@runtime_checkable
class BatchFirmwareEnd(FirmwareEnd, Protocol):
    def on_frames(self, frames: Sequence[SensorFrame]) -> ActuatorFrame:
        """Frames in order, as on_frame one after another; the answer to the last."""

    def on_window(self, frames: Sequence[SensorFrame]) -> tuple[ActuatorFrame, ActuatorFrame]:
        """At least two frames in order, as on_frame one after another; the answers to the last two."""


@runtime_checkable
class RowsFirmwareEnd(BatchFirmwareEnd, Protocol):
    def on_rows(self, rows: SensorRows) -> tuple[ActuatorFrame, ActuatorFrame]:
        """`on_window` of `rows.frames()`, from the arrays."""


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
        self._rows = firmware if isinstance(firmware, RowsFirmwareEnd) else None

    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        self._last = self.firmware.on_frame(frame)
        return self._last

    def flush(self) -> bool:
        return True

    def post(self, frame: SensorFrame) -> None:
        self._held(frame.seq, frame.time_us, self.firmware.on_frame(frame))

    def post_many(self, frames: Sequence[SensorFrame]) -> None:
        if self._batch is None or len(frames) < 2:
            for f in frames:
                self.post(f)
            return
        last = frames[-1]  # only a tick changes the outputs: the last's
        self._held(last.seq, last.time_us, self._batch.on_frames(frames))

    def exchange_many(self, frames: Sequence[SensorFrame]) -> ActuatorFrame | None:
        if self._batch is None or len(frames) < 2:
            self.post_many(frames[:-1])
            return self.exchange(frames[-1])
        # a hold window and the frame at its end in one call: the answer before the end keeps the hold
        before, after = self._batch.on_window(frames)
        self._held(frames[-2].seq, frames[-2].time_us, before)
        self._last = after
        return after

    def exchange_rows(self, rows: SensorRows) -> ActuatorFrame | None:
        """`exchange_many` of `rows.frames()`: to a firmware that takes arrays (`RowsFirmwareEnd`) as they
        are."""
        if self._rows is None or len(rows.times) < 2:
            return self.exchange_many(rows.frames())
        before, after = self._rows.on_rows(rows)
        self._held(rows.seq0 + len(rows.times) - 2, rows.times[-2], before)
        self._last = after
        return after

    def _held(self, seq: int, time_us: int, ans: ActuatorFrame) -> None:
        last = self._last
        if last is not None and (ans.duty, ans.apply_us) != (last.duty, last.apply_us):
            raise HoldBrokenError(f"frame {seq} at {time_us} us changed the outputs before {last.hold_us} us")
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
        self._in_process = isinstance(transport, InMemoryTransport)  # it takes a window as arrays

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
        self._check_rows(n, volts, fixes)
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

    @staticmethod
    def _check_rows(n: int, volts: np.ndarray, fixes: np.ndarray) -> None:
        if volts.ndim != 2 or volts.shape[0] < n or volts.shape[1] != ATD_CHANNELS or fixes.ndim != 2 \
                or fixes.shape[0] < n or fixes.shape[1] != 5:
            raise ValueError(f"a window needs a row of {ATD_CHANNELS} volts and a row of fix_seq, x, y, z, "
                             f"yaw for each of {n} times, got {volts.shape} and {fixes.shape}")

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
        return self._checked(self.transport.exchange(frame), frame.seq, 1)

    def exchange_many(self, frames: Sequence[SensorFrame]) -> ActuatorFrame | None:
        """Post all but the last of these frames (`frames_of`) and exchange the last: a hold window and the
        frame at its end, which a transport may hand a firmware in one call."""
        return self._checked(self.transport.exchange_many(frames), frames[-1].seq, len(frames))

    def exchange_window(self, times: Sequence[int], volts: np.ndarray,
                        fixes: np.ndarray) -> ActuatorFrame | None:
        """`exchange_many(frames_of(times, volts, fixes))`. The in-memory transport takes the window as
        arrays (`SensorRows`), the same float32 numbers without a frame object each."""
        n = len(times)
        if not self._in_process or n < 2:
            return self.exchange_many(self.frames_of(times, volts, fixes))
        self._check_rows(n, volts, fixes)
        wire = np.empty((n, _WIRE_ROW))
        if not _wire32(volts, fixes, n, wire):  # not finite in float32: frames_of's way, as the wire
            return self.exchange_many(self.frames_of(times, volts, fixes))
        seq0 = self.seq + 1
        self.seq += n
        rows = SensorRows(seq0, times, wire[:, :ATD_CHANNELS], fixes[:n, 0].astype(np.int64).tolist(),
                          wire[:, ATD_CHANNELS:])
        assert isinstance(self.transport, InMemoryTransport)
        return self._checked(self.transport.exchange_rows(rows), seq0 + n - 1, n)

    def _checked(self, ans: ActuatorFrame | None, seq: int, sent: int) -> ActuatorFrame | None:
        self.frames += sent
        if ans is None:
            self.unanswered += 1
            return None
        if ans.seq != seq:
            self.mismatched += 1
            return None
        return ans
