"""The lockstep protocol: the sim sends a sensor frame, the firmware answers it, the sim goes on.

`Lockstep` is the sim's end: it numbers frames, hands them to a transport and checks that the answer
belongs to the frame. A transport moves frames; `InMemoryTransport` calls the firmware directly (one
process, no sockets) and the UDP transport of the multi-process setup has the same two methods.
"""

from __future__ import annotations

import struct
from typing import Protocol

from harness.frames import ActuatorFrame, SensorFrame


class FirmwareEnd(Protocol):
    def on_frame(self, frame: SensorFrame) -> ActuatorFrame: ...


class Transport(Protocol):
    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None: ...


class InMemoryTransport:
    """Frames go straight to the firmware object: lossless and immediate."""

    def __init__(self, firmware: FirmwareEnd) -> None:
        self.firmware = firmware

    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        return self.firmware.on_frame(frame)


class Lockstep:
    """The sim's end of the protocol: sequence numbers, answer checking, counters."""

    def __init__(self, transport: Transport) -> None:
        self.transport = transport
        self.seq = 0
        self.frames = 0
        self.unanswered = 0
        self.mismatched = 0

    def step(self, time_us: int, volts: tuple[float, ...], fix_seq: int,
             fix: tuple[float, float, float, float]) -> ActuatorFrame | None:
        """Send one sampling instant; the firmware's answer, or None if it gave none that fits."""
        self.seq += 1
        # float32, as the wire carries them: an in-memory run and a UDP run see the same numbers
        f = struct.unpack("<20f", struct.pack("<20f", *volts, *fix))
        frame = SensorFrame(self.seq, time_us, f[:16], fix_seq, (f[16], f[17], f[18], f[19]))
        ans = self.transport.exchange(frame)
        self.frames += 1
        if ans is None:
            self.unanswered += 1
            return None
        if ans.seq != frame.seq:
            self.mismatched += 1
            return None
        return ans
