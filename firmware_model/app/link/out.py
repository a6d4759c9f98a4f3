"""What every sub-protocol of the vehicle link sends through: the vehicle's MAVLink identity, the count of
messages sent, STATUSTEXT in chunks, the link's clock (the last control tick's time), and the pacing of
what goes out by the room the transmit path has (as ArduPilot's GCS_MAVLINK paces by the UART's free
space).

Two kinds of message go out. What a ground station asked for, or must be told (PARAM_VALUE, MISSION_*,
COMMAND_ACK, STATUSTEXT, a requested message: `send`), goes at once if the path has room, else waits in
a bounded queue in RAM, in order, and goes first at the next tick (`flush`). The periodic telemetry
(`send_fields`) goes only when nothing waits and the path has room for the message at its longest
(`fits`); the telemetry decides what to do when it has none (it waits a tick, then sheds). So telemetry
sheds first and never pushes out an answer; only a flood of asked-for messages beyond the queue is
dropped, and counted (`asked_dropped`). Without a ring in front of the wire (`room` infinite: UDP without
the radio model) everything goes at once, as before."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

from mavdialect import mavlink as ml
from mavdialect.framing import send_fields
from mavdialect.wire import SendTo

# The asked-for messages' queue, in the MCU's RAM: with the SCI's TX ring (firmware_model/host/process.py
# gives it the rest) it is the TX side's SCI_TX_BYTES (firmware_model/app/resources.py). It holds a
# COMMAND_ACK with a three-chunk STATUSTEXT (220 bytes) at the longest.
QUEUE_BYTES = 256
_FRAME_BYTES = 12  # MAVLink 2's header and CRC around a payload
_SIGNATURE_BYTES = 13


class Out:
    """The link's output side, shared by its sub-protocols. `send` is the host's (bytes to the wire);
    `room` says how many bytes the transmit path takes now (the SCI's TX ring; infinite without one)."""

    def __init__(self, send: Callable[[bytes], None], sysid: int, compid: int,
                 room: Callable[[], float] | None = None) -> None:
        self.mav = ml.MAVLink(SendTo(self._emit), srcSystem=sysid, srcComponent=compid)
        self._wire = send
        self.room: Callable[[], float] = room or (lambda: math.inf)
        self.now_us = 0  # the firmware's clock at the last tick: telemetry and timeouts run on it
        self.tx_messages = 0
        self.shed = 0  # telemetry periods not sent for want of room (the telemetry counts them here)
        self.asked_dropped = 0  # asked-for messages that found the queue full
        self.queue_high_water = 0  # most bytes ever waiting in the queue
        self.deferred: set[int] = set()  # telemetry streams due that wait for room (the telemetry's)
        self._queue: deque[bytes] = deque()
        self._queued = 0  # bytes in the queue
        self._asked = False  # the frame being packed is an asked-for one
        self._longest: dict[type[ml.MAVLink_message], int] = {}
        self._status_seq = 0

    # ---- asked for: at once, or queued in order
    def send(self, msg: Any) -> None:
        """An asked-for message: on the wire now if the path has room and nothing waits, else queued."""
        self._asked = True
        try:
            self.mav.send(msg)
        finally:
            self._asked = False
        self.tx_messages += 1

    def _emit(self, data: bytes) -> None:
        if not self._asked:  # telemetry, which `fits` let through
            self._wire(data)
        elif not self._queue and self.room() >= len(data):
            self._wire(data)
        elif self._queued + len(data) <= QUEUE_BYTES:
            self._queue.append(data)
            self._queued += len(data)
            self.queue_high_water = max(self.queue_high_water, self._queued)
        else:
            self.asked_dropped += 1

    def flush(self) -> None:
        """What waits, in order, as far as the path has room: first thing in each tick."""
        q = self._queue
        while q and self.room() >= len(q[0]):
            data = q.popleft()
            self._queued -= len(data)
            self._wire(data)

    @property
    def backlogged(self) -> bool:
        """Asked-for messages wait: the link's own sources (the parameter list, the flight's texts) hold
        back, and the telemetry waits."""
        return bool(self._queue)

    @property
    def queued_bytes(self) -> int:
        return self._queued

    # ---- telemetry: only where it fits
    def fits(self, cls: type[ml.MAVLink_message]) -> bool:
        """Whether a telemetry message of `cls` may go now: nothing asked for waits, and the path has room
        for it at its longest (its payload whole, signed if the link signs)."""
        if self._queue:
            return False
        n = self._longest.get(cls)
        if n is None:
            n = self._longest[cls] = _FRAME_BYTES + cls.unpacker.size
        return self.room() >= n + (_SIGNATURE_BYTES if self.mav.signing.sign_outgoing else 0)

    def send_fields(self, cls: type[ml.MAVLink_message], *args: Any) -> None:
        """`send(cls(*args))` for telemetry (`fits` said it may go), without the message object where the
        link is unsigned."""
        send_fields(self.mav, cls, *args)
        self.tx_messages += 1

    # ---- texts
    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-byte chunks with an id when longer (MAVLink 2's extension)."""
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            self.send(ml.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._status_seq = (self._status_seq % 0xFFFF) + 1
        for k in range(0, len(data), 50):
            self.send(ml.MAVLink_statustext_message(severity, data[k:k + 50], self._status_seq, k // 50))

    def warn(self, text: str) -> None:
        self.statustext(ml.MAV_SEVERITY_WARNING, text)

    @property
    def t_ms(self) -> int:
        """The clock as MAVLink's time_boot_ms fields carry it."""
        return (self.now_us // 1000) & 0xFFFFFFFF
