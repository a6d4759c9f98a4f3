"""The AC4490 radio model against its data-sheet behaviour and what a MAVLink link needs of it."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from firmware_model.devices.ac4490 import Ac4490, RadioParams
from mavdialect import mavlink as ml
from mavdialect.wire import VEHICLE
from tests.helpers import command, decode, encoder

BT = 10 / 57600  # one byte on the 8N1 serial line


def _frames(n: int, payload: str = "x" * 40) -> list[bytes]:
    mav = encoder(VEHICLE)
    return [ml.MAVLink_statustext_message(6, f"{i:04d}{payload}".encode()[:50], 0, 0).pack(mav)
            for i in range(n)]


def _run(radio: Ac4490, chunks: list[bytes], every_s: float, until_s: float) -> tuple[bytes, list[float]]:
    """Chunks from the vehicle, one every `every_s`; collect what reaches the GCS, with delivery times."""
    got, times = bytearray(), []
    t, k = 0.0, 0
    while t <= until_s:
        if k < len(chunks) and t >= k * every_s:
            radio.from_vehicle(chunks[k], t)
            k += 1
        out, _ = radio.advance(t)
        if out:
            got += out
            times.append(t)
        t = round(t + 0.0005, 6)
    return bytes(got), times


def _parse(data: bytes) -> tuple[list[str], int]:
    rx = ml.MAVLink(None)
    rx.robust_parsing = True
    msgs = [m for m in rx.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
    return [m.get_type() + (":" + m.text[:4] if m.get_type() == "STATUSTEXT" else "") for m in msgs], \
        rx.total_receive_errors


def test_a_stream_arrives_whole_and_in_order_with_status_between_frames() -> None:
    frames = _frames(200)  # 58 bytes every 11 ms: 5.3 kB/s, near the line's 5.76, so packets fill up
    radio = Ac4490()
    data, _ = _run(radio, frames, 0.011, 5.0)
    names, errors = _parse(data)
    texts = [n for n in names if n.startswith("STATUSTEXT")]
    assert texts == [f"STATUSTEXT:{i:04d}" for i in range(200)] and errors == 0
    assert names.count("RADIO_STATUS") >= 4  # once a second, always between whole frames
    assert radio.up.sent >= len(b"".join(frames)) // 80


def test_a_short_message_goes_after_the_interface_timeout() -> None:
    """10 bytes: 1.74 ms on the line, the 2 ms timeout, (10 + 12) bytes of air at 76.8 kbps, the hop,
    1.74 ms out of the far radio."""
    p = RadioParams()
    radio = Ac4490(p)
    radio.advance(0.0)  # the first RADIO_STATUS
    msg = bytes(range(10))
    radio.from_gcs(msg, 0.1)
    t = 0.1
    while True:
        _, veh = radio.advance(t)
        if veh:
            break
        t = round(t + 0.0001, 6)
    want = 0.1 + 10 * BT + p.interface_timeout_s + 22 * 8 / p.rf_bps + p.hop_latency_s + 10 * BT
    assert veh == msg and t == pytest.approx(want, abs=2e-4)


def test_both_directions_share_the_air() -> None:
    radio = Ac4490()
    up = b"u" * 800
    down = b"d" * 800
    radio.from_vehicle(up, 0.0 + 800 * BT)
    radio.from_gcs(down, 0.0)
    got_up, got_down = bytearray(), bytearray()
    t = 0.0
    while t < 2.0:
        a, b = radio.advance(t)
        got_up += a
        got_down += b
        t = round(t + 0.001, 6)
    assert got_down == down and got_up.count(b"u") == 800
    # ten packets each way, one at a time: (80 + 12) * 8 bits at 76.8 kbps each, plus acknowledgements
    assert radio.air_busy_s == pytest.approx(20 * 92 * 8 / 76800)


@pytest.mark.parametrize("retries", [0, 4])
def test_loss_is_retried_in_addressed_mode(retries: int) -> None:
    radio = Ac4490(RadioParams(loss=0.2, retries=retries, seed=3))
    frames = _frames(400)
    data, _ = _run(radio, frames, 0.02, 10.0)
    names, _ = _parse(data)
    delivered = sum(1 for n in names if n.startswith("STATUSTEXT"))
    lost, fixed = radio.up.lost, radio.up.fixed
    if retries == 0:
        assert 0.12 < lost / (lost + radio.up.sent) < 0.28 and delivered < 0.9 * 400
    else:
        assert lost <= 1 and delivered >= 399  # 0.2^5: one packet in 3000 is still lost
        assert 0.12 < fixed / radio.up.sent < 0.3
    status = [m for m in ml.MAVLink(None).parse_buffer(data) or [] if m.get_type() == "RADIO_STATUS"]
    assert status and status[-1].rxerrors == lost % 65536 and status[-1].fixed == fixed % 65536
    assert status[-1].rssi < 200


def test_bit_errors_make_frames_fail_their_crc() -> None:
    radio = Ac4490(RadioParams(ber=2e-4, seed=5))
    frames = _frames(300)
    data, _ = _run(radio, frames, 0.02, 10.0)
    names, errors = _parse(data)
    delivered = sum(1 for n in names if n.startswith("STATUSTEXT"))
    assert radio.bit_errors > 0 and errors > 0
    assert 0.5 * 300 < delivered < 300  # the corrupted ones are dropped by the receiver, the rest pass


def test_bad_settings_are_refused() -> None:
    for kw in ({"loss": 1.5}, {"loss": -0.1}, {"ber": 0.5}, {"retries": -1}, {"packet_max": 0}):
        with pytest.raises(ValueError):
            RadioParams(**kw)  # type: ignore[arg-type]


def test_telemetry_beyond_the_link_is_shed_and_counted() -> None:
    """Four streams at 500 Hz want ~85 kB/s of a 5.76 kB/s line: the link sends telemetry only as the SCI
    ring has room (firmware_model/app/link/out.py), so it sheds periods, counts them, and drops nothing at
    the ring; what gets through is intact; SYS_STATUS tells the GCS."""
    from autopilot.params import preset
    from firmware_model.app.estimator import EstimatorParams
    from firmware_model.app.firmware import FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.host.process import FirmwareHost
    from harness import InMemoryTransport, Lockstep
    from sim.runner import SimRunner
    from sim.scenario import Scenario

    out: list[bytes] = []
    cfg = FirmwareConfig(controller=preset("mcu"), estimator=EstimatorParams(), autostart=False)
    host = FirmwareHost(Params(None), cfg, out.append, RadioParams())

    scen = Scenario(start="ground")
    run = SimRunner(scen.build(), Lockstep(InMemoryTransport(host)), 0.0)
    for k in range(200 * 4):
        if k == 10:
            for mid in (ml.MAVLINK_MSG_ID_ATTITUDE, ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                        ml.MAVLINK_MSG_ID_RAW_IMU, ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW):
                host.gcs_in(command(ml.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 2000))
        run.step()
    data = b"".join(out)
    msgs = decode(out)
    assert host.link is not None and host.link.out.shed > 100 and host.sci.messages_dropped == 0
    assert _parse(data)[1] == 0  # what got through is whole
    status = [m for m in msgs if m.get_type() == "SYS_STATUS"]
    assert status and status[-1].errors_count1 > 0


def test_out_of_range_the_link_fades_and_comes_back() -> None:
    p = RadioParams(range_m=100.0, loss=0.1)
    assert p.loss_at(50.0) == p.loss_at(80.0) == 0.1
    assert p.loss_at(90.0) == pytest.approx(0.55) and p.loss_at(100.0) == p.loss_at(500.0) == 1.0
    radio = Ac4490(RadioParams(range_m=100.0, seed=2))
    frames = _frames(300)
    got = bytearray()
    t = 0.0
    held = []
    for k, f in enumerate(frames):  # 2 s in range, 2 s out, 2 s back
        radio.set_distance(150.0 if 2.0 <= t < 4.0 else 10.0)
        if radio.vehicle_room(t) >= len(f):  # CTS: the sender holds (the SCI ring then drops)
            radio.from_vehicle(f, t)
        else:
            held.append(k)
        for _ in range(40):
            t = round(t + 0.0005, 6)
            out, _ = radio.advance(t)
            got += out
    for _ in range(100):  # 50 ms more: the last frame's packet
        t = round(t + 0.0005, 6)
        got += radio.advance(t)[0]
    names, _ = _parse(bytes(got))
    seqs = [int(n.split(":")[1]) for n in names if n.startswith("STATUSTEXT")]
    assert seqs[0] == 0 and seqs[-1] == 299
    missing = sorted(set(range(300)) - set(seqs))
    # what went while it was out, and what the retries still held for 0.3 s after: no more
    assert missing and all(95 <= i <= 215 for i in missing)
    assert held and set(held) <= set(missing) and radio.up.high_water <= 256 + len(frames[0])
    status = [m for m in ml.MAVLink(None).parse_buffer(bytes(got)) or [] if m.get_type() == "RADIO_STATUS"]
    assert min(m.rssi for m in status) == 0 and status[-1].rssi == 200


def _serial_in_per_byte(side: Any, data: bytes, t_last: float, p: RadioParams) -> None:
    """The serial line's rule byte by byte in Python (how the model was written before it was compiled)."""
    bt, to, pm = p.byte_s, p.interface_timeout_s, p.packet_max
    n = len(data)
    for i, b in enumerate(data):
        t = max(t_last - (n - 1 - i) * bt, side.line_free + bt)
        side.line_free = t
        if side.cur and t - side.cur_last > to:
            side.close(side.cur_last + to)
        side.cur.append(b)
        side.cur_last = t
        if len(side.cur) == pm:
            side.close(t)
    side.queued += n


def test_the_compiled_serial_line_forms_the_packets_the_per_byte_rule_forms() -> None:
    import random

    rng = random.Random(5)
    p = RadioParams(packet_max=17)
    fast, slow = Ac4490(p), Ac4490(p)
    t = 0.0
    for _ in range(400):
        data = bytes(rng.randrange(256) for _ in range(rng.choice((1, 5, 16, 17, 18, 40, 120, 300))))
        t += rng.choice((0.0, 0.5 * BT, 3 * BT, 0.0015, 0.0021, 0.01))
        fast.from_vehicle(data, t)
        _serial_in_per_byte(slow.up, data, t, p)
        a, b = fast.up, slow.up
        assert (list(a.packets), bytes(a.cur), a.cur_last, a.line_free, a.queued) == \
            (list(b.packets), bytes(b.cur), b.cur_last, b.line_free, b.queued)
    assert len(fast.up.packets) > 100
    tiny = Ac4490(RadioParams(interface_timeout_s=1e-5))  # shorter than a byte: a packet per byte
    tiny.from_vehicle(bytes(1024), 1.0)
    assert len(tiny.up.packets) == 1023 and len(tiny.up.cur) == 1


def test_skipping_the_air_until_something_is_due_changes_nothing() -> None:
    """`advance` returns at once before `_next_due`: the same deliveries, at the same times, as a radio
    that works through every call (loss, bit errors and retries included)."""
    rng = np.random.default_rng(3)
    p = RadioParams(loss=0.3, ber=1e-4, seed=5)
    a, b = Ac4490(p), Ac4490(p)
    t = 0.0
    skipped = 0
    for _ in range(3000):
        t += 0.005
        if rng.random() < 0.3:
            data = bytes(rng.integers(0, 256, int(rng.integers(1, 120))))
            a.from_vehicle(data, t - 0.001)
            b.from_vehicle(data, t - 0.001)
        if rng.random() < 0.05:
            data = bytes(rng.integers(0, 256, int(rng.integers(1, 60))))
            a.from_gcs(data, t)
            b.from_gcs(data, t)
        skipped += t < a._due
        b._due = -np.inf  # no skipping
        assert a.advance(t) == b.advance(t)
    assert a.stats() == b.stats() and skipped > 100
