"""The vehicle link's telemetry framed directly is pymavlink's bytes, and a signed link still signs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from firmware_model.app.link import VehicleLink
from mavdialect import mavlink as ml
from mavdialect.framing import send_fields
from mavdialect.wire import TELEMETRY_HZ, VEHICLE, SendTo
from tests.helpers import decode, vehicle_link


def _both(cls: type[ml.MAVLink_message], args: tuple[Any, ...], seq: int) -> tuple[bytes, bytes]:
    direct: list[bytes] = []
    pym: list[bytes] = []
    a = ml.MAVLink(SendTo(direct.append), srcSystem=VEHICLE.sysid, srcComponent=VEHICLE.compid)
    b = ml.MAVLink(SendTo(pym.append), srcSystem=VEHICLE.sysid, srcComponent=VEHICLE.compid)
    a.seq = b.seq = seq
    send_fields(a, cls, *args)
    b.send(cls(*args))
    assert (a.seq, a.total_packets_sent, a.total_bytes_sent) == (b.seq, b.total_packets_sent,
                                                                 b.total_bytes_sent)
    return b"".join(direct), b"".join(pym)


def test_every_telemetry_message_is_framed_as_pymavlink_frames_it() -> None:
    link, _ = vehicle_link()
    link.fw.flight.booted(0.1, -0.2, 0.0, 0.3)
    rng = np.random.default_rng(3)
    link.fw.meas[:] = rng.integers(-30000, 30000, 12)
    link.fw.atd.results[:] = rng.integers(0, 1024, 16)
    link.fw.duty[:] = rng.integers(2000, 4000, 4)
    link.now_us = 123_456_789
    for seq in (0, 200, 255):
        for mid in TELEMETRY_HZ:
            cls, args = link.telemetry.fields(mid)
            direct, pym = _both(cls, args, seq)
            assert direct == pym, cls.msgname


@pytest.mark.parametrize("args", [(0, 0, 0, 0, 0, 0, 0), (1, 0.0, -0.0, 1e-30, 3.5, -2.0, 7.0),
                                  (0xFFFFFFFF, 1e30, -1e30, 0.0, 0.0, 0.0, 0.0)])
def test_trailing_zeros_and_extremes_as_pymavlink(args: tuple[Any, ...]) -> None:
    direct, pym = _both(ml.MAVLink_attitude_message, args, 9)
    assert direct == pym


def test_a_char_array_message_is_refused_for_direct_framing() -> None:
    with pytest.raises(ValueError, match="char array"):
        _both(ml.MAVLink_statustext_message, (6, b"hello", 0, 0), 0)


def test_a_signed_link_signs_its_telemetry() -> None:
    link: VehicleLink
    link, out = vehicle_link()
    key = bytes(range(32))
    link.signing.set_key(key)
    for k in range(10):
        link.tick(k * 20_000)
    signed = decode(list(out), key)
    assert len(signed) >= 8 and all(m.get_signed() for m in signed)
    assert not decode(out, bytes(32))  # another key verifies none of them


def test_pymavlink_runs_the_compiled_crc_and_it_is_the_pure_python_one() -> None:
    """`fastcrc` is a dependency because every frame's CRC goes through pymavlink's `x25crc`, which takes it
    when installed (its pure-Python loop is ~25x slower; each harness frame is checked at both ends). Both
    give the same CRC of every length a MAVLink 2 frame can have, from any start (a CRC is accumulated in
    parts)."""
    from pymavlink.generator import mavcrc

    assert mavcrc.x25crc is mavcrc.x25crc_fast
    rng = np.random.default_rng(5)
    for n in range(0, 281):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        cut = int(rng.integers(0, n + 1))
        fast, slow = mavcrc.x25crc_fast(data[:cut]), mavcrc.x25crc_slow(data[:cut])
        fast.accumulate(data[cut:])
        slow.accumulate(data[cut:])
        assert fast.crc == slow.crc, n
