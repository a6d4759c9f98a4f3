"""The lockstep over UDP on 127.0.0.1: the same flight as in memory, whatever the link loses.

The firmware end runs in a thread here (the process-level tests start real processes); every byte goes
through real sockets as MAVLink 2.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.app.firmware import Firmware
from firmware_model.host.lockstep import LockstepEnd
from harness import ActuatorFrame, SensorFrame
from harness.codec import WINDOW_FRAMES, Framer, SensorMessage, SensorWindow, parse, parse_window
from harness.frames import RELEASE
from harness.lockstep import HoldBrokenError, InMemoryTransport, Lockstep, Transport
from harness.udp import UdpFirmwareEnd, UdpSimEnd
from quadsitl.engines.config import RunConfig
from quadsitl.engines.firmware import fly
from tests.helpers import serving

CFG = RunConfig(engine="firmware", duration=8.0, boot_s=0.5, window_s=5.0)


@contextmanager
def _udp(loss: float = 0.0, windows: bool = False,
         ) -> Iterator[tuple[Callable[[Firmware], Transport], dict[str, Any]]]:
    """A transport factory for `fly`: sim end here, firmware end served by a thread (`windows`: a
    window's datagram run in one call, as quadsitl-fw runs it)."""
    stop = threading.Event()
    ends: dict[str, Any] = {}
    threads: list[threading.Thread] = []
    fw_ends: list[UdpFirmwareEnd] = []

    def factory(fw: Firmware) -> Transport:
        sim = UdpSimEnd(port=0, loss=loss, seed=11)
        fw_end = UdpFirmwareEnd(fw.on_frame, port=sim.address[1], loss=loss, seed=12)
        if windows:
            fw_end.on_window = LockstepEnd(fw).window_answers
        ends["sim"], ends["fw"] = sim, fw_end
        fw_ends.append(fw_end)

        def serve() -> None:
            while not stop.is_set():
                fw_end.poll(0.05)

        th = threading.Thread(target=serve, daemon=True)
        th.start()
        threads.append(th)
        return sim

    try:
        yield factory, ends
    finally:
        stop.set()
        for th in threads:
            th.join(timeout=5)
        for e in fw_ends:
            e.close()
        if "sim" in ends:
            ends["sim"].close()


def _trace_of(transport: Callable[[Firmware], Transport] | None = None) -> np.ndarray:
    if transport is None:
        return fly(CFG)[1]
    return fly(CFG, 0.0, transport)[1]


@pytest.fixture(scope="module")
def in_memory() -> np.ndarray:
    return _trace_of()


def test_udp_flight_is_the_in_memory_flight(in_memory: np.ndarray) -> None:
    with _udp() as (factory, ends):
        tr = _trace_of(factory)
        st, fw = ends["sim"].stats, ends["fw"].stats
    assert np.array_equal(tr, in_memory)
    # every frame answered once; a resend (a 5 ms timeout on a busy machine) may happen and changes nothing
    n = round((CFG.boot_s + CFG.duration) * 200)
    assert st.frames == fw.frames == n
    # cumulative answers: one datagram for the frame of each control tick the sim waits on (the boot's
    # calibration frames, waited on one by one, and the odd resend's answer from the cache on top)
    ticks = round(CFG.duration * 50)
    assert ticks <= fw.sent - fw.duplicates < ticks + round(CFG.boot_s * 200) + 10, (fw.sent, ticks)


def test_a_window_crosses_in_one_datagram_and_runs_in_one_call(in_memory: np.ndarray) -> None:
    """The frames up to the firmware's hold go in one datagram, and the firmware end runs them in one
    call (`LockstepEnd.window_answers`): the same flight, a datagram a control tick each way."""
    calls = {"windows": 0}
    with _udp(windows=True) as (factory, ends):
        def counted(fw: Firmware) -> Transport:
            sim = factory(fw)
            run = LockstepEnd(fw).window_answers

            def window(frames: Any) -> Any:
                calls["windows"] += 1
                return run(frames)
            ends["fw"].on_window = window
            return sim
        tr = _trace_of(counted)
        st, fw = ends["sim"].stats, ends["fw"].stats
    assert np.array_equal(tr, in_memory)
    n, ticks = round((CFG.boot_s + CFG.duration) * 200), round(CFG.duration * 50)
    boot = round(CFG.boot_s * 200)
    assert st.frames == fw.frames == n
    assert ticks - 2 <= calls["windows"] <= ticks  # every tick of flight but the first (the release's)
    assert st.sent - st.resent < ticks + boot + 10, (st.sent, ticks)  # not a datagram a frame
    assert ticks <= fw.sent - fw.duplicates < ticks + boot + 10, (fw.sent, ticks)


@pytest.mark.parametrize("windows", [False, True])
def test_five_percent_loss_each_way_changes_nothing(in_memory: np.ndarray, windows: bool) -> None:
    with _udp(loss=0.05, windows=windows) as (factory, ends):
        tr = _trace_of(factory)
        st = ends["sim"].stats
    assert np.array_equal(tr, in_memory)  # the firmware never ran a frame twice, nor skipped one
    n = round((CFG.boot_s + CFG.duration) * 200)
    assert st.frames == n
    # every lost frame or answer was resent, with the frames after it (go back N over the up to four
    # frames of a control tick in flight): between the 10% lost and four times that
    assert 0.06 * n < st.resent < 0.4 * n
    assert st.dropped > 0


def _frame(seq: int, t_us: int) -> SensorFrame:
    return SensorFrame(seq, t_us, tuple([2.5] * 16), 0, (0.0, 0.0, 0.0, 0.0))


def test_duplicates_and_restarts_are_detected() -> None:
    runs: list[int] = []

    def on_frame(f: SensorFrame) -> ActuatorFrame:
        runs.append(f.seq)
        return ActuatorFrame(f.seq, f.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, f.time_us)

    sim = UdpSimEnd(port=0, sim_boot=1, timeout_s=1.0)  # the one duplicate counted is the test's own
    fw = UdpFirmwareEnd(on_frame, port=sim.address[1])
    restarts: list[str] = []
    fw.on_restart = restarts.append
    with serving(fw, sim):
        lock = Lockstep(sim)
        for k in range(5):
            assert lock.step(k * 5000, tuple([2.5] * 16), 0, (0.0, 0.0, 0.0, 0.0)) is not None
        # a resent frame (the sim's answer lost): answered from the cache, the firmware not run again
        assert sim.exchange(_frame(5, 20000)) is not None
        assert runs == [1, 2, 3, 4, 5] and fw.stats.duplicates == 1
        # the sim restarts on its port: a new run number and nonce, time from 0
        sim.close()
        sim2 = UdpSimEnd(port=sim.address[1], sim_boot=2)
        lock2 = Lockstep(sim2)
        ans = lock2.step(0, tuple([2.5] * 16), 0, (0.0, 0.0, 0.0, 0.0))
        assert ans is not None and restarts and "restarted" in restarts[0] and fw.fw_boot == 1
        sim2.close()


def test_a_missing_firmware_makes_the_sim_wait_and_say_so(caplog: pytest.LogCaptureFixture) -> None:
    sim = UdpSimEnd(port=0, say_every_s=0.2)
    t0 = [0]

    def stop() -> bool:
        t0[0] += 1
        return sim.stats.waits >= 2

    sim.stop = stop
    with caplog.at_level("WARNING"):
        assert sim.exchange(_frame(1, 0)) is None
    sim.close()
    assert sim.stats.waits == 2 and "waiting for the firmware" in caplog.text


def test_the_fast_codec_is_pymavlink_s_wire_format() -> None:
    from harness.codec import ActuatorMessage, Framer, SensorMessage, parse
    from mavdialect import mavlink as ml
    from mavdialect.wire import SIM, VEHICLE

    f = Framer(*SIM)
    volts = tuple(0.25 * i for i in range(16))
    sent = SensorFrame(42, 123456789, volts, 7, (1.0, 2.0, 0.5, -0.25))  # paper frame: Y0 west, Z0 up
    buf = f.sensors(sent, 3, 77)
    rx = ml.MAVLink(None)
    m = rx.parse_buffer(buf)[0]
    assert m.get_type() == "QS_HARNESS_SENSORS" and m.seq == 42 and list(m.volts) == list(volts)
    assert list(m.fix_pos) == [1.0, -2.0, -0.5] and m.fix_yaw == 0.25 and m.sim_boot == 3  # NED on the wire
    assert (m.get_srcSystem(), m.get_srcComponent()) == SIM
    assert m.nonce == 77
    assert parse(buf) == SensorMessage(sent, 3, 77)
    tx = ml.MAVLink(None, srcSystem=VEHICLE.sysid, srcComponent=VEHICLE.compid)
    ref = ml.MAVLink_qs_harness_actuators_message(10, 2500, 20000, 42, [5e6] * 4, [7500, 0, 0, 0],
                                                  [0] * 4, 0).pack(tx)
    ans = ActuatorFrame(42, 10, (7500, 0, 0, 0), (0,) * 4, (5e6,) * 4, 2500, 20000)
    mine = Framer(*VEHICLE).actuators(ans, 0, 0)
    assert mine == bytes(ref)  # the same bytes, trailing-zero truncation included
    assert parse(mine) == ActuatorMessage(ans, 0, 0)
    bad = bytearray(mine)
    bad[12] ^= 1
    assert parse(bytes(bad)) is None  # CRC
    released = ans._replace(outputs=RELEASE)  # the payload release's pin, the extension after the nonce
    ref = ml.MAVLink_qs_harness_actuators_message(10, 2500, 20000, 42, [5e6] * 4, [7500, 0, 0, 0],
                                                  [0] * 4, 0, 9, RELEASE).pack(tx)
    mine = Framer(*VEHICLE).actuators(released, 0, 9)
    assert mine[10:] == bytes(ref)[10:] and parse(mine) == ActuatorMessage(released, 0, 9)


def test_a_firmware_end_that_starts_mid_run_answers_the_frames_before_its_first() -> None:
    """Frames 101-103 in flight, 101 lost: the fresh end runs 102 first, and the sim must not wait for 101
    forever. The answer to 103 acknowledges every frame before it (cumulative), 101 too, which this end
    never runs (it started after it); a resend of 101 that comes anyway gets the outputs as they are."""
    runs: list[int] = []

    def on_frame(f: SensorFrame) -> ActuatorFrame:
        runs.append(f.seq)
        return ActuatorFrame(f.seq, f.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, f.time_us,
                             f.time_us + 20000)

    sim = UdpSimEnd(port=0, sim_boot=9)
    fw = UdpFirmwareEnd(on_frame, port=sim.address[1])
    with serving(fw, sim):
        fw.hello()
        sim.fw_addr = sim._to = fw.sock.getsockname()
        sim._outstanding[101] = (500000, sim._encode(_frame(101, 500000)))  # posted, its datagram lost
        sim.post(_frame(102, 505000))
        ans = sim.exchange(_frame(103, 510000))
        assert ans is not None and ans.seq == 103 and not sim._outstanding
        assert runs == [102, 103]
        sim._outstanding[101] = (500000, sim._encode(_frame(101, 500000)))  # its resend, late
        assert sim.flush() and not sim._outstanding  # answered: the outputs as they are, not run
        assert runs == [102, 103] and fw.stats.stale == 1


def test_an_answer_that_breaks_the_hold_is_sent_and_the_hold_stays_the_sims() -> None:
    """Frame 1 waited on, its hold at 20 ms; frames 2 and 3 posted. Frame 2's outputs change (a rebooted
    firmware's, promising its own tick at 25 ms): those answers are sent, but the sim's hold is still
    frame 1's, so at 20 ms the sim waits on frame 5, and its answer must come at once, not after a
    resend."""
    def on_frame(f: SensorFrame) -> ActuatorFrame:
        if f.seq >= 2:  # the rebooted firmware: outputs off until its first tick, at 25 ms
            return ActuatorFrame(f.seq, f.time_us, (0,) * 4, (12500,) * 4, (5e6,) * 4, 25000, 25000)
        return ActuatorFrame(f.seq, f.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, f.time_us, 20000)

    sim = UdpSimEnd(port=0, sim_boot=4, timeout_s=5.0)  # a resend would show as a 5 s wait
    fw = UdpFirmwareEnd(on_frame, port=sim.address[1])
    with serving(fw, sim):
        fw.hello()
        sim.fw_addr = sim._to = fw.sock.getsockname()
        first = sim.exchange(_frame(1, 0))
        assert first is not None and first.hold_us == 20000
        for seq, t in ((2, 5000), (3, 10000), (4, 15000)):
            sim.post(_frame(seq, t))
        t0 = time.monotonic()
        ans = sim.exchange(_frame(5, 20000))
        assert ans is not None and ans.seq == 5 and time.monotonic() - t0 < 2.0
        assert sim.stats.resent == 0 and not sim._outstanding
        assert fw.stats.frames == 5 and fw.stats.duplicates == 0


def test_a_window_of_frames_is_numbered_and_rounded_as_frames_one_at_a_time() -> None:
    """`Lockstep.frames_of` (a hold window's frames, float32 as one array) gives the frames `post` makes
    one at a time, bit for bit, numbers included."""

    class Keep:
        def __init__(self) -> None:
            self.got: list[SensorFrame] = []

        def post(self, frame: SensorFrame) -> None:
            self.got.append(frame)

        def post_many(self, frames: Any) -> None:
            self.got.extend(frames)

        def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
            return None

        def flush(self) -> bool:
            return True

    rng = np.random.default_rng(8)
    a, b = Keep(), Keep()
    la, lb = Lockstep(a), Lockstep(b)
    for _ in range(50):
        n = int(rng.integers(1, 6))
        volts = rng.uniform(-1.0, 6.0, (n, 16)) * rng.choice([1.0, 1e-30, 1e3], (n, 16))
        fixes = np.array([(int(rng.integers(0, 9)), float(rng.normal(0, 50)), float(rng.normal()), 1e-40,
                           3.1415926) for _ in range(n)])
        times = [int(t) for t in rng.integers(0, 10**9, n)]
        for i in range(n):
            f = fixes[i].tolist()
            la.post(times[i], volts[i].tolist(), int(f[0]), (f[1], f[2], f[3], f[4]))
        lb.post_many(lb.frames_of(times, volts, fixes))
    assert b.got == a.got and la.seq == lb.seq and la.frames == lb.frames
    assert all(type(f.fix_seq) is int for f in b.got)
    # out of float32's range: refused as the wire's struct refuses it one frame at a time
    big = np.full((1, 16), 1e39)
    with pytest.raises(OverflowError):
        la.post(0, big[0].tolist(), 0, (0.0, 0.0, 0.0, 0.0))
    with pytest.raises(OverflowError):
        lb.frames_of([0], big, np.zeros((1, 5)))
    with pytest.raises(OverflowError):
        lb.frames_of([0, 5000], np.zeros((2, 16)), np.array([[0.0] * 5, [1.0, 0.0, 1e39, 0.0, 0.0]]))
    inf = lb.frames_of([0], np.full((1, 16), np.inf), np.array([[0.0, np.nan, 0.0, 0.0, 0.0]]))[0]
    assert inf.volts == (np.inf,) * 16 and np.isnan(inf.fix[0])
    # a fix row of other than seq and four numbers, or too few rows: refused, nothing numbered
    seq = lb.seq
    for fixes in (np.zeros((2, 4)), np.zeros((1, 5)), np.zeros(10)):
        with pytest.raises(ValueError, match="for each of 2 times"):
            lb.frames_of([0, 5000], np.zeros((2, 16)), fixes)
    assert lb.seq == seq


def test_the_in_memory_transport_refuses_a_firmware_that_breaks_its_hold() -> None:
    """A firmware end whose outputs change before the time its last answer promised (hold_us) raises
    HoldBrokenError, whether a window's frames are posted in one call or handed over with the frame at
    the window's end (`exchange_many`: the answer before that frame is the one checked)."""

    class Breaks:  # a batch firmware end whose duty moves on every frame
        def __init__(self) -> None:
            self.k = 0

        def on_frame(self, f: SensorFrame) -> ActuatorFrame:
            self.k += 1
            return ActuatorFrame(f.seq, f.time_us, (5000 + self.k,) * 4, (12500,) * 4, (5e6,) * 4, f.time_us,
                                 f.time_us + 20000)

        def on_frames(self, frames: Any) -> ActuatorFrame:
            return [self.on_frame(f) for f in frames][-1]

        def on_window(self, frames: Any) -> tuple[ActuatorFrame, ActuatorFrame]:
            answers = [self.on_frame(f) for f in frames]
            return answers[-2], answers[-1]

    for handed in ("posted", "with the frame at the end"):
        lock = Lockstep(InMemoryTransport(Breaks()))
        first = lock.frames_of([0], np.zeros((1, 16)), np.zeros((1, 5)))[0]
        assert lock.exchange(first) is not None  # its promise
        window = lock.frames_of([5000, 10000, 15000, 20000], np.zeros((4, 16)), np.zeros((4, 5)))
        with pytest.raises(HoldBrokenError, match="changed the outputs before 20000 us"):
            if handed == "posted":
                lock.post_many(window[:3])
            else:
                lock.exchange_many(window)


def test_a_window_datagram_is_two_to_eight_whole_sensor_frames_and_nothing_else() -> None:
    fr = Framer(1, 1)
    bufs = [fr.sensors(_frame(k + 1, k * 5000), 3, 77) for k in range(WINDOW_FRAMES + 1)]
    for n in range(2, WINDOW_FRAMES + 1):
        w = parse_window(b"".join(bufs[:n]))
        assert isinstance(w, SensorWindow) and [m.frame for m in w.messages] == [_frame(k + 1, k * 5000)
                                                                                for k in range(n)]
        assert all(isinstance(m, SensorMessage) and (m.sim_boot, m.nonce) == (3, 77) for m in w.messages)
    answer = fr.actuators(ActuatorFrame(1, 0, (1,) * 4, (2,) * 4, (5e6,) * 4, 0), 0, 77)
    bad = bytearray(bufs[1])
    bad[20] ^= 0xFF  # a CRC that fails
    for data in (bufs[0],  # one frame: `parse`'s
                 b"".join(bufs),  # more than a datagram carries
                 bufs[0] + answer,  # not all sensor frames
                 bufs[0] + bufs[1] + b"\xfd\x00",  # a tail that is no frame
                 bufs[0] + bytes(bad),
                 bufs[0] + bufs[1][:-1]):
        assert parse_window(data) is None
    assert parse(bufs[0]) is not None and parse(bufs[0] + bufs[1]) is None  # a window is not one message


# what a float32 field carries (NaN apart: it equals nothing)
_F32 = st.floats(width=32, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def _one_by_one(data: bytes) -> SensorWindow | None:
    """A datagram's window as its messages parsed one at a time, each by its own length byte."""
    out, i = [], 0
    while i + 12 <= len(data) and len(out) < WINDOW_FRAMES:
        m = parse(data[i:i + 12 + data[i + 1]])
        if not isinstance(m, SensorMessage):
            return None
        out.append(m)
        i += 12 + data[i + 1]
    return SensorWindow(tuple(out)) if i == len(data) and len(out) > 1 else None


@settings(deadline=None, max_examples=300)
@given(st.integers(2, WINDOW_FRAMES), st.integers(0, 0xFFFFFFFF), st.integers(0, 0xFFFF),
       st.lists(_F32, min_size=20, max_size=20), st.integers(0, 3), st.integers(0, 10_000),
       st.integers(0, 255))
def test_a_window_reads_as_its_messages_one_by_one_whatever_its_bytes(
        n: int, nonce: int, boot: int, values: list[float], fix_seq: int, at: int, flip: int) -> None:
    """`parse_window` reads a window of untrimmed messages (the usual one: a random nonce ends each) in
    one unpack: the same messages as parsing them one at a time, trimmed ones and a window with a byte
    changed anywhere (a CRC, a length, a header) included."""
    fr = Framer(1, 1)
    frames = [SensorFrame(k + 1, k * 5000, tuple(values[:16]), fix_seq, (values[16], values[17], values[18],
                                                                       values[19] % 3.0)) for k in range(n)]
    data = b"".join(fr.sensors(f, boot, nonce) for f in frames)
    w = parse_window(data)
    assert w == _one_by_one(data)
    assert w is not None and [m.frame.seq for m in w.messages] == list(range(1, n + 1))
    bad = bytearray(data)
    bad[at % len(data)] ^= flip or 0x40
    assert parse_window(bytes(bad)) == _one_by_one(bytes(bad))


def test_a_window_with_a_resend_or_another_run_in_it_runs_frame_by_frame() -> None:
    """The firmware end runs a window in one call only when all its frames are new and in order, of the
    run it serves: a window that repeats a frame already run (a go-back-N resend), or that comes from a
    restarted sim, goes through the frame-by-frame rules, so nothing runs twice and the restart reboots."""
    runs: list[int] = []
    windows: list[list[int]] = []
    restarts: list[str] = []

    def on_frame(f: SensorFrame) -> ActuatorFrame:
        runs.append(f.seq)
        return ActuatorFrame(f.seq, f.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, f.time_us,
                             f.time_us + 20000)

    def on_window(frames: Any) -> list[ActuatorFrame]:
        windows.append([f.seq for f in frames])
        return [on_frame(f) for f in frames]

    # a second before a resend (the default is 5 ms): the duplicates counted are the two the test sends,
    # not one a loaded machine's late answer drew
    sim = UdpSimEnd(port=0, sim_boot=5, timeout_s=1.0)
    fw = UdpFirmwareEnd(on_frame, port=sim.address[1])
    fw.on_window = on_window
    fw.on_restart = restarts.append
    with serving(fw, sim):
        fw.hello()
        sim.fw_addr = sim._to = fw.sock.getsockname()
        assert sim.exchange(_frame(1, 0)) is not None
        ans = sim.exchange_many([_frame(k, (k - 1) * 5000) for k in (2, 3, 4, 5)])
        assert ans is not None and ans.seq == 5 and windows == [[2, 3, 4, 5]]
        # 4 and 5 again (their answers lost, say) with 6 to 9 new: 4 and 5 from the cache, 6 on, one by one
        ans = sim.exchange_many([_frame(k, (k - 1) * 5000) for k in range(4, 10)])
        assert ans is not None and ans.seq == 9 and windows == [[2, 3, 4, 5]]
        assert runs == list(range(1, 10)) and fw.stats.duplicates == 2
        # a frame out of the fix system's range in a window: refused, the frames after it wait for it
        sim2 = UdpSimEnd(port=0, sim_boot=6, timeout_s=0.05)
        sim2.stop = lambda: sim2.stats.resent > 0
        sim2.fw_addr = sim2._to = fw.sock.getsockname()
        fw.sim_addr = sim2.address  # (the same socket would refuse another sender: the test moves it)
        fw.sock.connect(sim2.address)
        far = _frame(2, 5000)._replace(fix=(500.0, 0.0, 0.0, 0.0))
        assert sim2.exchange(_frame(1, 0)) is not None  # another run: the firmware end restarts
        assert restarts and "restarted" in restarts[0]
        assert sim2.exchange_many([far, _frame(3, 10000)]) is None
        assert fw.stats.refused >= 1 and windows == [[2, 3, 4, 5]]
        sim2.close()
