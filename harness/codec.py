"""The two harness messages on the wire, encoded and parsed directly: 400 to 4000 of each cross per second.

pymavlink's generic path costs ~35 us a message (objects, per-field checks); this is the same bytes in a
few us. The framing is `mavdialect.framing`'s (MAVLink 2, unsigned); the parse checks the same header,
length and CRC. Layouts and crc_extras come from the generated dialect, so they cannot drift from
quadsitl.xml; tests check both directions against pymavlink.

The codec speaks the harness's frame types (`SensorFrame`, `ActuatorFrame`, in the paper's frame) and
owns their wire layout, including the fix's conversion to NED: nothing outside it indexes a wire tuple.
"""

from __future__ import annotations

import struct
from typing import Any, NamedTuple

from harness.frames import ActuatorFrame, SensorFrame
from mavdialect import framing, ned
from mavdialect import mavlink as ml

SENSORS = ml.MAVLink_qs_harness_sensors_message
ACTUATORS = ml.MAVLink_qs_harness_actuators_message
_LAYOUT = {SENSORS.id: (SENSORS.unpacker, SENSORS.crc_extra), ACTUATORS.id: (ACTUATORS.unpacker,
                                                                            ACTUATORS.crc_extra)}


def _fields(msg: Any) -> dict[str, slice]:
    """Where each field sits in the message's unpacked tuple (wire order, arrays spread out)."""
    out, k = {}, 0
    for name, n in zip(msg.ordered_fieldnames, msg.lengths, strict=True):
        out[name] = slice(k, k + n)
        k += n
    return out


_S = _fields(SENSORS)
_S_TIME, _S_SEQ, _S_FIX_SEQ = _S["time_usec"].start, _S["seq"].start, _S["fix_seq"].start
_S_VOLTS, _S_FIX_POS = _S["volts"], _S["fix_pos"]
_S_FIX_YAW, _S_BOOT, _S_NONCE = _S["fix_yaw"].start, _S["sim_boot"].start, _S["nonce"].start
_A = _fields(ACTUATORS)
_A_TIME, _A_APPLY, _A_HOLD, _A_SEQ = (_A[n].start for n in ("time_usec", "apply_usec", "hold_usec", "seq"))
_A_CLOCK, _A_DUTY, _A_PERIOD = _A["clock_hz"], _A["duty"], _A["period"]
_A_BOOT, _A_NONCE, _A_OUT = _A["fw_boot"].start, _A["nonce"].start, _A["outputs"].start


class SensorMessage(NamedTuple):
    """A QS_HARNESS_SENSORS as received: the frame, the run number and the run's nonce."""

    frame: SensorFrame
    sim_boot: int
    nonce: int


class ActuatorMessage(NamedTuple):
    """A QS_HARNESS_ACTUATORS as received: the answer, the firmware's boot number, the nonce it echoes."""

    frame: ActuatorFrame
    fw_boot: int
    nonce: int


class SensorWindow(NamedTuple):
    """Several QS_HARNESS_SENSORS in one datagram, in the order sent: a hold window's frames (harness.udp)."""

    messages: tuple[SensorMessage, ...]


# the most frames one datagram carries: a 40 ms tick's, 8 x 114 bytes, within an Ethernet MTU
WINDOW_FRAMES = 8


class Framer:
    """One sender: its system and component ids and its sequence number."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.sysid, self.compid = sysid, compid
        self.seq = 0

    def frame(self, msgid: int, payload: bytes) -> bytes:
        buf = framing.frame(msgid, _LAYOUT[msgid][1], payload, self.seq, self.sysid, self.compid)
        self.seq = (self.seq + 1) & 0xFF
        return buf

    def sensors(self, f: SensorFrame, sim_boot: int, nonce: int) -> bytes:
        """The frame on the wire; the fix goes as NED (yaw 0 before the first fix)."""
        n, e, d = ned.to_ned(f.fix[0], f.fix[1], f.fix[2])
        yaw = ned.yaw_to_ned(f.fix[3]) if f.fix_seq else 0.0
        payload = SENSORS.unpacker.pack(f.time_us, f.seq, f.fix_seq, *f.volts, n, e, d, yaw, sim_boot, nonce)
        return self.frame(SENSORS.id, payload)

    def actuators(self, a: ActuatorFrame, fw_boot: int, nonce: int) -> bytes:
        return self.frame(ACTUATORS.id, ACTUATORS.unpacker.pack(a.time_us, a.apply_us, a.hold_us, a.seq,
                                                                *a.clock_hz, *a.duty, *a.period, fw_boot,
                                                                nonce, a.outputs))


def parse_window(data: bytes) -> SensorWindow | None:
    """The frames of a datagram that holds two to WINDOW_FRAMES whole QS_HARNESS_SENSORS messages and
    nothing else, else None. A window of untrimmed messages (the usual: the nonce ends each) is read in
    one unpack, with the same checks as `parse` a message; any other, message by message."""
    n, rest = divmod(len(data), _FULL)
    if not rest and 1 < n <= WINDOW_FRAMES and (window := _full_window(data, n)) is not None:
        return window
    out: list[SensorMessage] = []
    i, end = 0, len(data)
    while i + 12 <= end and len(out) < WINDOW_FRAMES:
        j = i + 12 + data[i + 1]
        m = parse(data[i:j])
        if not isinstance(m, SensorMessage):
            return None
        out.append(m)
        i = j
    return SensorWindow(tuple(out)) if i == end and len(out) > 1 else None


_SIZE = SENSORS.unpacker.size
_FULL = 12 + _SIZE  # a sensor message none of whose trailing zeros were trimmed
_HEAD = bytes((0xFD, _SIZE, 0))  # MAVLink 2, the full length, unsigned
_MSGID = SENSORS.id.to_bytes(3, "little")
_EXTRA = framing.BYTE[SENSORS.crc_extra]
_NF = _S["nonce"].stop  # the fields of one message in the unpacked tuple
# n messages' payloads in one struct: each skips its header (10 bytes) and its CRC (2, checked apart)
_WINDOW = {n: struct.Struct("<" + ("10x" + SENSORS.unpacker.format.lstrip("<") + "2x") * n)
           for n in range(2, WINDOW_FRAMES + 1)}


def _full_window(data: bytes, n: int) -> SensorWindow | None:
    """`parse_window` of n untrimmed messages; None if one is not (its caller then goes message by
    message, which gives None too for a bad CRC or a foreign message)."""
    crc, head, msgid, extra = framing.crc, _HEAD, _MSGID, _EXTRA
    for i in range(0, n * _FULL, _FULL):
        j = i + 10 + _SIZE  # the CRC's two bytes
        if data[i:i + 3] != head or data[i + 7:i + 10] != msgid or \
                crc(data[i + 1:j] + extra) != data[j] | data[j + 1] << 8:
            return None
    f = _WINDOW[n].unpack(data)
    out = []
    v0, v1, p = _S_VOLTS.start, _S_VOLTS.stop, _S_FIX_POS.start
    for b in range(0, n * _NF, _NF):
        x, y, z = ned.from_ned(f[b + p], f[b + p + 1], f[b + p + 2])
        fix = (x, y, z, ned.yaw_from_ned(f[b + _S_FIX_YAW]))
        frame = SensorFrame(f[b + _S_SEQ], f[b + _S_TIME], f[b + v0:b + v1], f[b + _S_FIX_SEQ], fix)
        out.append(SensorMessage(frame, f[b + _S_BOOT], f[b + _S_NONCE]))
    return SensorWindow(tuple(out))


def parse(data: bytes) -> SensorMessage | ActuatorMessage | None:
    """The harness message a datagram holds, else None (a HEARTBEAT, a bad CRC, anything else: the caller
    falls back to pymavlink for those)."""
    if len(data) < 12 or data[0] != 0xFD or data[2] != 0:  # MAVLink 2, unsigned
        return None
    n = data[1]
    if len(data) != 12 + n:
        return None
    msgid = data[7] | data[8] << 8 | data[9] << 16
    lay = _LAYOUT.get(msgid)
    if lay is None:
        return None
    unpacker, extra = lay
    if framing.crc(data[1:10 + n] + framing.BYTE[extra]) != data[10 + n] | data[11 + n] << 8:
        return None
    payload = data[10:10 + n]
    if n < unpacker.size:
        payload += bytes(unpacker.size - n)
    elif n > unpacker.size:
        return None
    f = unpacker.unpack(payload)
    if msgid == SENSORS.id:
        x, y, z = ned.from_ned(*f[_S_FIX_POS])
        return SensorMessage(SensorFrame(int(f[_S_SEQ]), int(f[_S_TIME]), f[_S_VOLTS], int(f[_S_FIX_SEQ]),
                                         (x, y, z, ned.yaw_from_ned(f[_S_FIX_YAW]))), int(f[_S_BOOT]),
                             int(f[_S_NONCE]))
    d, p, c = f[_A_DUTY], f[_A_PERIOD], f[_A_CLOCK]
    answer = ActuatorFrame(int(f[_A_SEQ]), int(f[_A_TIME]), (int(d[0]), int(d[1]), int(d[2]), int(d[3])),
                           (int(p[0]), int(p[1]), int(p[2]), int(p[3])),
                           (float(c[0]), float(c[1]), float(c[2]), float(c[3])), int(f[_A_APPLY]),
                           int(f[_A_HOLD]), int(f[_A_OUT]))
    return ActuatorMessage(answer, int(f[_A_BOOT]), int(f[_A_NONCE]))
