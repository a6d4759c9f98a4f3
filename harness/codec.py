"""MAVLink 2 framing of the two harness messages, done directly: 400 to 4000 of each cross per second.

pymavlink's generic path costs ~35 us a message (objects, per-field checks); this is the same bytes in a
few us. The wire format is MAVLink 2's: header 0xFD, payload length, flags, sequence, system, component,
24-bit message id, the payload with trailing zeros truncated, CRC-16/MCRF4XX over all of it after the
magic plus the message's crc_extra. Layouts and crc_extras come from the generated dialect, so they
cannot drift from quadsitl.xml; tests check both directions against pymavlink.
"""

from __future__ import annotations

import struct

from pymavlink.generator.mavcrc import x25crc

from mavdialect import mavlink as ml

_HDR = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sysid, compid, msgid lo16, hi8
SENSORS = ml.MAVLink_qs_harness_sensors_message
ACTUATORS = ml.MAVLink_qs_harness_actuators_message
_LAYOUT = {SENSORS.id: (SENSORS.unpacker, SENSORS.crc_extra), ACTUATORS.id: (ACTUATORS.unpacker,
                                                                            ACTUATORS.crc_extra)}


class Framer:
    """One sender: its system and component ids and its sequence number."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.sysid, self.compid = sysid, compid
        self.seq = 0

    def frame(self, msgid: int, payload: bytes) -> bytes:
        extra = _LAYOUT[msgid][1]
        n = len(payload)
        while n > 1 and payload[n - 1] == 0:  # MAVLink 2 drops the trailing zeros (one byte stays)
            n -= 1
        body = _HDR.pack(0xFD, n, 0, 0, self.seq, self.sysid, self.compid, msgid & 0xFFFF, msgid >> 16)[1:] \
            + payload[:n]
        self.seq = (self.seq + 1) & 0xFF
        crc = x25crc(body)
        crc.accumulate(bytes([extra]))
        return b"\xfd" + body + struct.pack("<H", crc.crc)

    def sensors(self, time_us: int, seq: int, fix_seq: int, volts: tuple[float, ...],
                fix_ned: tuple[float, float, float], fix_yaw: float, sim_boot: int) -> bytes:
        return self.frame(SENSORS.id, SENSORS.unpacker.pack(time_us, seq, fix_seq, *volts, *fix_ned, fix_yaw,
                                                            sim_boot))

    def actuators(self, time_us: int, apply_us: int, hold_us: int, seq: int, clock_hz: tuple[float, ...],
                  duty: tuple[int, ...], period: tuple[int, ...], fw_boot: int) -> bytes:
        return self.frame(ACTUATORS.id, ACTUATORS.unpacker.pack(time_us, apply_us, hold_us, seq, *clock_hz,
                                                                *duty, *period, fw_boot))


def parse(data: bytes) -> tuple[int, tuple[float | int, ...]] | None:
    """(message id, fields in wire order) of a datagram holding one harness message, else None (a
    HEARTBEAT, a bad CRC, anything else: the caller falls back to pymavlink for those)."""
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
    crc = x25crc(data[1:10 + n])
    crc.accumulate(bytes([extra]))
    if crc.crc != data[10 + n] | data[11 + n] << 8:
        return None
    payload = data[10:10 + n]
    if n < unpacker.size:
        payload += bytes(unpacker.size - n)
    elif n > unpacker.size:
        return None
    return msgid, unpacker.unpack(payload)
