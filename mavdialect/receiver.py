"""How every end of ours reads MAVLink it did not make: one datagram at a time, and signatures first.

A UDP datagram holds whole frames: a parser that kept the tail of one datagram would let two junk bytes
from anyone (``fd ff``: a frame "255 bytes long") swallow the next sender's frames, so `parse_datagram`
starts each datagram from a clean parser state, whoever sent the one before.

`VerifyingMAVLink` fixes the order of pymavlink's signature check, which stores a stream's timestamp before
it has verified the signature: a forged frame with a garbage signature and a timestamp near 2^48 would
then lock the real sender out. Here the signature is verified first, and only a verified frame moves a
stream's timestamp. It also keeps a `floor`: the newest timestamp accepted before a reboot (persisted by
the caller through `on_accept`), below which no frame is accepted on any stream, so a frame captured
before a reboot cannot be replayed after it.
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Callable
from typing import Any

from mavdialect import mavlink as ml

NEW_STREAM_WINDOW = 6_000_000  # a new stream may start at most a minute (10 us units) behind: the spec's


def parse_datagram(mav: Any, data: bytes) -> list[Any]:
    """The messages one datagram holds; what is left of an incomplete frame at its end is dropped (and
    counted in `total_receive_errors`), never carried into the next datagram."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = ml.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False
    try:
        msgs = mav.parse_buffer(data) or []
    except ml.MAVError:
        msgs = []
    if len(mav.buf) - mav.buf_index > 0:
        mav.total_receive_errors += 1
    mav.buf = bytearray()
    mav.buf_index = 0
    return list(msgs)


class DatagramFilter:
    """What of a datagram may go on into a byte stream (a radio, a serial line): its whole, valid frames.

    A link that reads a stream (the vehicle behind its radio) cannot see where one sender's datagram
    ended; so junk never enters the stream, it is dropped (and counted) at the datagram's edge."""

    def __init__(self) -> None:
        self.mav = ml.MAVLink(None)
        self.mav.robust_parsing = True
        self.dropped = 0  # datagrams, or parts of them, that were not whole valid frames

    def frames(self, data: bytes) -> bytes:
        msgs = parse_datagram(self.mav, data)
        good = [bytes(m.get_msgbuf()) for m in msgs if m.get_type() != "BAD_DATA"]
        if len(good) != len(msgs) or not good or sum(map(len, good)) != len(data):
            self.dropped += 1
        return b"".join(good)


class VerifyingMAVLink(ml.MAVLink):  # type: ignore[misc]  # mavgen's module is not typed for mypy
    """A receiving MAVLink whose signature check verifies before it trusts a timestamp."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.floor = 0  # no timestamp at or below this is accepted (the newest before a reboot)
        self.on_accept: Callable[[int], None] = lambda ts: None  # a verified frame's timestamp
        self.last_refusal = ""  # why the last signed frame was refused: "signature", "replay"

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        key = self.signing.secret_key
        assert key is not None
        h = hashlib.sha256()
        h.update(key)
        h.update(msgbuf[:-6])
        if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
            self.last_refusal = "signature"
            return False
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        ts = tlow + (thigh << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(stream)
        if ts <= self.floor or (last is not None and ts <= last) or \
                (last is None and ts + NEW_STREAM_WINDOW < self.signing.timestamp):
            self.last_refusal = "replay"
            return False
        self.signing.stream_timestamps[stream] = ts
        self.signing.timestamp = max(self.signing.timestamp, ts)
        self.on_accept(ts)
        return True
