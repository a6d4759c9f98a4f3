"""SCI into the AC4490: 8N1 byte timing, a bounded TX ring that drops whole messages, the RX ring."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.chip.mcu import BUS_HZ
from firmware_model.chip.sci import Sci


def test_n_bytes_take_n_times_ten_bit_times() -> None:
    sci = Sci()
    assert sci.byte_time_s == pytest.approx(10 / 57600)
    assert sci.send(bytes(range(100)), t_us=1_000)
    end = 1_000 + 100 * 10 * 1_000_000 / 57600  # 17361.1 us later
    assert sci.idle_at_us() == 18_362
    assert sci.drain(18_361) == bytes(range(99))  # the last stop bit is still on the line
    assert sci.drain(int(end) + 1) == bytes([99]) and sci.idle_at_us() is None
    assert sci.bytes_sent == 100
    one = Sci()  # one byte: 173.6 us
    one.send(b"x", t_us=0)
    assert one.drain(173) == b"" and one.drain(174) == b"x"


def test_timing_is_continuous_across_messages_and_restarts_when_idle() -> None:
    sci = Sci()
    sci.send(b"a" * 10, t_us=0)  # 1736.1 us
    sci.send(b"b" * 10, t_us=500)  # queued behind: timed from t = 0, not from 500
    assert len(sci.drain(3_472)) == 19 and len(sci.drain(3_473)) == 1  # 20 bytes = 3472.2 us
    sci.send(b"c", t_us=10_000)  # the line was idle: this byte starts at 10 ms
    assert sci.drain(10_173) == b"" and sci.drain(10_174) == b"c"


def test_a_message_that_does_not_fit_is_dropped_whole_and_counted() -> None:
    sci = Sci(tx_ring=64)
    assert sci.send(bytes(40), t_us=0)  # 1 byte to the data register, 39 in the ring
    assert sci.tx_free(0) == 25
    assert not sci.send(bytes(26), t_us=0)
    assert sci.messages_dropped == 1 and sci.bytes_dropped == 26
    assert sci.send(bytes(25), t_us=0) and sci.tx_free(0) == 0 and sci.high_water == 64
    assert not sci.send(b"z", t_us=0) and sci.messages_dropped == 2 and sci.bytes_dropped == 27
    assert not Sci(tx_ring=16).send(bytes(17), t_us=0)  # can never fit: dropped, not raised
    # room comes back as bytes leave: after 10 byte times 10 more fit
    assert sci.tx_free(1_737) == 10
    assert sci.messages_sent == 2 and sci.tx_queued == 55


@given(st.lists(st.tuples(st.integers(0, 3_000), st.binary(max_size=120)), max_size=60))
def test_queued_bytes_all_arrive_in_order_and_the_ring_never_overflows(
        sends: list[tuple[int, bytes]]) -> None:
    sci = Sci(tx_ring=256)
    t = 0
    expected = bytearray()
    got = bytearray()
    for dt, msg in sends:
        t += dt
        if sci.send(msg, t):
            expected += msg
        assert sci.tx_ring - sci.tx_free(t) <= 256
        got += sci.drain(t)
    got += sci.drain(t + 10_000_000)
    assert bytes(got) == bytes(expected)
    assert sci.bytes_sent == len(expected)
    assert sci.bytes_dropped == sum(len(m) for _, m in sends) - len(expected)
    assert sci.messages_sent + sci.messages_dropped == len(sends)
    assert sci.high_water <= 256


def test_receive_ring_overrun_and_read() -> None:
    sci = Sci(rx_ring=8)
    assert sci.receive(b"hello", t_us=0) == 5
    assert sci.receive(b"world", t_us=10) == 3 and sci.rx_overruns == 2 and sci.rx_high_water == 8
    assert sci.read(4) == b"hell" and sci.read() == b"owor" and sci.read() == b""
    assert sci.receive(b"!", t_us=20) == 1 and sci.rx_bytes == 9
    with pytest.raises(ValueError, match="backwards"):
        sci.receive(b"?", t_us=5)


def test_counters_ram_and_the_chip_divider() -> None:
    sci = Sci()
    assert sci.ram_bytes == 512 + 256 + 8
    assert sci.sbr == 43 and sci.baud_error == pytest.approx(BUS_HZ / (16 * 43) / 57600 - 1)
    assert abs(sci.baud_error) < 0.01
    sci.send(b"", t_us=0)
    assert sci.messages_sent == 1 and sci.idle_at_us() is None
    sci.drain(100)
    with pytest.raises(ValueError, match="backwards"):
        sci.send(b"x", t_us=99)
    with pytest.raises(ValueError, match="positive"):
        Sci(baud=0)
