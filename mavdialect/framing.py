"""MAVLink 2 framing done directly: the bytes pymavlink's `pack` gives, without a message object.

pymavlink builds an object per message, then a header object and a bytearray to pack it: some 30 us a
message in Python. The vehicle link sends 50 telemetry messages a simulated second and the harness 400
frames, so both frame their messages here. The wire format is MAVLink 2's, unsigned: header 0xFD, payload
length, flags, sequence, system, component, 24-bit message id, the payload with trailing zeros truncated
(one byte stays), and CRC-16/MCRF4XX over all of it after the magic plus the message's crc_extra. A signed
link sends through pymavlink, which signs. Layouts and crc_extras come from the generated dialect; tests
compare the bytes with pymavlink's for every message that goes this way.
"""

from __future__ import annotations

import inspect
import struct
from collections.abc import Callable
from typing import Any

from pymavlink.generator.mavcrc import mcrf4xx, x25crc

from mavdialect import mavlink as ml

_HDR = struct.Struct("<BBBBBBHB")  # len, incompat, compat, seq, sysid, compid, msgid lo16, hi8 (after 0xFD)
_CRC = struct.Struct("<H")
BYTE = [bytes((b,)) for b in range(256)]  # a byte as bytes (a crc_extra after a frame's bytes)


def _crc_pure(data: bytes) -> int:
    return int(x25crc(data).crc)


# MAVLink's CRC-16/MCRF4XX of some bytes (from 0xFFFF): fastcrc's, as pymavlink takes it when installed,
# called straight (pymavlink's wrapper object costs more than the CRC), else pymavlink's own
crc: Callable[[bytes], int] = mcrf4xx if mcrf4xx is not None else _crc_pure


def frame(msgid: int, crc_extra: int, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    """One unsigned MAVLink 2 frame of an encoded payload."""
    n = len(payload)
    while n > 1 and payload[n - 1] == 0:  # MAVLink 2 drops the trailing zeros (one byte stays)
        n -= 1
    body = _HDR.pack(n, 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16) + payload[:n]
    return b"\xfd" + body + _CRC.pack(crc(body + BYTE[crc_extra]))  # the CRC runs on into crc_extra


class _Plan:
    """How a message class's constructor arguments go onto the wire: reordered and arrays spread."""

    def __init__(self, cls: type[ml.MAVLink_message]) -> None:
        names = list(cls.fieldnames)
        params = list(inspect.signature(cls.__init__).parameters.values())[1:]
        self.defaults = [p.default for p in params]
        self.order: list[tuple[int, int]] = []  # per wire field: its constructor index, its array length
        for w, name in enumerate(cls.ordered_fieldnames):
            i = names.index(name)
            if cls.fieldtypes[i] == "char":
                raise ValueError(f"{cls.msgname}.{name} is a char array: send it through pymavlink")
            self.order.append((i, cls.array_lengths[w]))
        self.unpacker: struct.Struct = cls.unpacker
        self.msgid, self.crc_extra = cls.id, cls.crc_extra

    def payload(self, args: tuple[Any, ...]) -> bytes:
        if len(args) < len(self.defaults):
            args = args + tuple(self.defaults[len(args):])
        flat: list[Any] = []
        for i, n in self.order:
            if n:
                flat.extend(args[i][:n])
            else:
                flat.append(args[i])
        return self.unpacker.pack(*flat)


_PLANS: dict[type[ml.MAVLink_message], _Plan] = {}


def send_fields(mav: ml.MAVLink, cls: type[ml.MAVLink_message], *args: Any) -> int:
    """What `mav.send(cls(*args))` writes and counts, framed here when the link is unsigned and nothing
    listens for the message object (a signed link, or one with a send callback, goes through pymavlink);
    returns the bytes sent."""
    if mav.signing.sign_outgoing or mav.send_callback is not None:
        msg = cls(*args)
        mav.send(msg)
        return len(msg.get_msgbuf())
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = _Plan(cls)
    buf = frame(plan.msgid, plan.crc_extra, plan.payload(args), mav.seq, mav.srcSystem, mav.srcComponent)
    mav.file.write(buf)
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(buf)
    return len(buf)
