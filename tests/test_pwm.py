"""S12XPWM against the reference manual: clocks, alignment, polarity, concatenation, double buffering."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from firmware_model.app.esc import EscDriver
from firmware_model.chip.mcu import BUS_HZ
from firmware_model.chip.pwm import Pwm


def pair01(pwm: Pwm, per: int, dty: int, *, pol: int = 1, cae: int = 0, pcka: int = 0) -> None:
    """Channels 0 and 1 as one 16-bit channel, disabled, with the given registers."""
    pwm.write_reg("PWMCTL", 0x10)
    pwm.write_reg("PWMPRCLK", pcka)
    pwm.write_reg("PWMPOL", pol << 1)
    pwm.write_reg("PWMCAE", cae << 1)
    pwm.write_reg("PWMPER01", per)
    pwm.write_reg("PWMDTY01", dty)


def test_reset_state_and_register_names() -> None:
    pwm = Pwm()
    assert [pwm.read_reg(f"PWMPER{i}") for i in range(8)] == [0xFF] * 8
    assert [pwm.read_reg(f"PWMDTY{i}") for i in range(8)] == [0xFF] * 8
    assert pwm.read_reg("PWME") == 0 and pwm.read_reg("PWMCTL") == 0 and pwm.read_reg("PWMPRCLK") == 0
    regs = pwm.registers()
    assert regs.duty == [0] * 4 and regs.period == [0] * 4 and regs.clock_hz == [float(BUS_HZ)] * 4
    pwm.write_reg("PWMPRCLK", 0xFF)
    pwm.write_reg("PWMCTL", 0xFF)
    assert pwm.read_reg("PWMPRCLK") == 0x77 and pwm.read_reg("PWMCTL") == 0xFC  # reserved bits read 0
    with pytest.raises(ValueError, match="no PWM register"):
        pwm.write_reg("PWMPER8", 1)
    with pytest.raises(ValueError, match="8-bit"):
        pwm.write_reg("PWMDTY3", 256)
    with pytest.raises(ValueError, match="16-bit"):
        pwm.write_reg("PWMDTY23", 0x10000)
    with pytest.raises(ValueError, match=r"0\.\.3"):
        pwm.pulse_s(4)


def test_concatenation_joins_the_bytes_and_the_odd_channel_rules() -> None:
    pwm = Pwm()
    pwm.write_reg("PWMCTL", 0x10)
    pwm.write_reg("PWMPER0", 0x30)  # high byte in the even channel
    pwm.write_reg("PWMPER1", 0xD4)  # low byte in the odd one
    assert pwm.read_reg("PWMPER01") == 0x30D4 == 12500
    pwm.write_reg("PWMDTY01", 0x1388)
    assert pwm.read_reg("PWMDTY0") == 0x13 and pwm.read_reg("PWMDTY1") == 0x88
    pwm.write_reg("PWMPOL", 0x01)  # the even channel's polarity, enable, clock and alignment are ignored
    pwm.write_reg("PWMCAE", 0x01)
    pwm.write_reg("PWMCLK", 0x01)
    pwm.write_reg("PWME", 0x01)
    assert pwm.pulse_s(0) == 0.0  # not enabled: the pair is enabled by PWME1
    pwm.write_reg("PWME", 0x02)
    assert pwm.period_s(0) == pytest.approx(12500 / BUS_HZ)  # left aligned, clock A, despite CAE0/PCLK0
    assert pwm.pulse_s(0) == pytest.approx((12500 - 5000) / BUS_HZ)  # PPOL1 = 0
    pwm.write_reg("PWMPOL", 0x02)
    assert pwm.pulse_s(0) == pytest.approx(5000 / BUS_HZ)
    assert pwm.registers().duty[0] == 5000 and pwm.registers().period[0] == 12500


def test_eight_bit_channel_on_the_odd_pin_without_concatenation() -> None:
    pwm = Pwm()
    pwm.write_reg("PWMPOL", 0x02)
    pwm.write_reg("PWMPER1", 200)
    pwm.write_reg("PWMDTY1", 50)
    pwm.write_reg("PWME", 0x02)
    assert pwm.period_s(0) == pytest.approx(200 / BUS_HZ) and pwm.pulse_s(0) == pytest.approx(50 / BUS_HZ)


def test_prescaler_and_scaled_clocks() -> None:
    pwm = Pwm()
    for k in range(8):
        pwm.write_reg("PWMPRCLK", k << 4 | k)
        assert pwm.clock_hz(0) == BUS_HZ / 2**k and pwm.clock_hz(1) == BUS_HZ / 2**k
    pwm.write_reg("PWMPRCLK", 0x21)  # A = bus/2, B = bus/4
    assert pwm.clock_hz(0) == BUS_HZ / 2 and pwm.clock_hz(1) == BUS_HZ / 4  # pair 23 counts B
    assert pwm.clock_hz(2) == BUS_HZ / 2 and pwm.clock_hz(3) == BUS_HZ / 4  # 45 counts A, 67 counts B
    pwm.write_reg("PWMSCLA", 5)
    pwm.write_reg("PWMSCLB", 0)  # 0 means 256
    pwm.write_reg("PWMCLK", 0x02 | 0x08)  # SA for channel 1, SB for channel 3
    assert pwm.clock_hz(0) == BUS_HZ / 2 / 10
    assert pwm.clock_hz(1) == BUS_HZ / 4 / 512
    pwm.write_reg("PWMCLK", 0x01 | 0x04)  # the even channels' selects do not move the odd pins
    assert pwm.clock_hz(0) == BUS_HZ / 2 and pwm.clock_hz(1) == BUS_HZ / 4


def test_left_and_centre_aligned_pulse_width_and_polarity() -> None:
    pwm = Pwm()
    pair01(pwm, 1000, 300, pcka=2)
    pwm.write_reg("PWME", 0x02)
    clk = BUS_HZ / 4
    assert pwm.period_s(0) == pytest.approx(1000 / clk) and pwm.pulse_s(0) == pytest.approx(300 / clk)
    pwm.write_reg("PWMPOL", 0)
    assert pwm.pulse_s(0) == pytest.approx(700 / clk)  # low first: the high time is PER - DTY
    pwm.write_reg("PWME", 0)
    pwm.write_reg("PWMCAE", 0x02)
    pwm.write_reg("PWMPOL", 0x02)
    pwm.write_reg("PWME", 0x02)
    assert pwm.period_s(0) == pytest.approx(2000 / clk) and pwm.pulse_s(0) == pytest.approx(600 / clk)
    pwm.write_reg("PWMPOL", 0)
    assert pwm.pulse_s(0) == pytest.approx(1400 / clk)
    assert pwm.registers().duty[0] == 1400 and pwm.registers().period[0] == 2000


def test_centre_aligned_counter_counts_up_then_down() -> None:
    pwm = Pwm()
    pair01(pwm, 100, 10, cae=1)
    pwm.write_reg("PWMCNT01", 0)
    pwm.write_reg("PWME", 0x02, t_us=0)
    # 40 ticks per us at bus clock: up to 100 at 2.5 us, back to 0 at 5 us
    assert pwm.read_reg("PWMCNT01", 1) == 40 and pwm.read_reg("PWMCNT01", 2) == 80
    assert pwm.read_reg("PWMCNT01", 3) == 80 and pwm.read_reg("PWMCNT01", 4) == 40
    assert pwm.read_reg("PWMCNT01", 5) == 0 and pwm.read_reg("PWMCNT01", 6) == 40


def test_boundary_cases_duty_at_or_above_period_and_zero() -> None:
    pwm = Pwm()
    pair01(pwm, 500, 500)
    pwm.write_reg("PWME", 0x02)
    assert pwm.pulse_s(0) == pytest.approx(pwm.period_s(0))  # DTY = PER: 100 %
    pwm.write_reg("PWME", 0)
    pwm.write_reg("PWMDTY01", 60000)
    pwm.write_reg("PWME", 0x02)
    assert pwm.pulse_s(0) == pytest.approx(pwm.period_s(0))  # DTY > PER: 100 %
    pwm.write_reg("PWMPOL", 0)
    assert pwm.pulse_s(0) == 0.0  # the reverse polarity: never high
    pwm.write_reg("PWMPOL", 0x02)
    pwm.write_reg("PWME", 0)
    pwm.write_reg("PWMDTY01", 0)
    pwm.write_reg("PWME", 0x02)
    assert pwm.pulse_s(0) == 0.0
    pwm.write_reg("PWME", 0)
    pwm.write_reg("PWMPER01", 0)  # no period: a constant level, no pulse
    pwm.write_reg("PWME", 0x02)
    assert pwm.pulse_s(0) == 0.0 and pwm.period_s(0) == 0.0 and pwm.registers().period[0] == 0


def test_writes_to_an_enabled_channel_latch_at_the_end_of_the_period() -> None:
    pwm = Pwm()
    pair01(pwm, 12500, 5000, pcka=3)  # 2.5 ms frame at 5 MHz
    pwm.write_reg("PWME", 0x02, t_us=1000)
    pwm.write_reg("PWMDTY01", 7500, t_us=1700)
    assert pwm.read_reg("PWMDTY01") == 7500  # reads return the buffer ...
    assert pwm.pulse_s(0, 1700) == pytest.approx(1e-3)  # ... the pin still the old duty
    assert pwm.next_latch_us(0, 1700) == 3500
    assert pwm.pulse_s(0, 3499) == pytest.approx(1e-3)
    assert pwm.pulse_s(0, 3500) == pytest.approx(1.5e-3)
    assert pwm.registers(3499).duty[0] == 5000 and pwm.registers(3500).duty[0] == 7500
    # a period change moves the following boundaries
    pwm.write_reg("PWMPER01", 6250, t_us=3600)
    assert pwm.period_s(0, 5999) == pytest.approx(2.5e-3) and pwm.period_s(0, 6000) == pytest.approx(1.25e-3)
    assert pwm.next_latch_us(0, 6000) == 7250 and pwm.next_latch_us(0, 7250) == 8500
    assert pwm.next_latch_us(0, 7249) == 7250


def test_writes_to_a_disabled_channel_or_a_counter_write_take_effect_at_once() -> None:
    pwm = Pwm()
    pair01(pwm, 12500, 5000, pcka=3)
    assert pwm.next_latch_us(0, 40) == 40
    pwm.write_reg("PWME", 0x02, t_us=0)
    pwm.write_reg("PWMDTY01", 9000, t_us=100)
    pwm.write_reg("PWMCNT01", 0)  # any write to the counter restarts the period and loads the buffers
    assert pwm.pulse_s(0) == pytest.approx(1.8e-3) and pwm.next_latch_us(0) == 2600
    pwm.write_reg("PWMDTY01", 6000, t_us=200)
    pwm.write_reg("PWME", 0, t_us=300)  # disabling loads the buffers too
    assert pwm.read_reg("PWMDTY01") == 6000 and pwm.pulse_s(0) == 0.0
    pwm.write_reg("PWME", 0x02, t_us=400)
    assert pwm.pulse_s(0) == pytest.approx(1.2e-3)


def test_counter_holds_while_disabled_and_resumes() -> None:
    pwm = Pwm()
    pair01(pwm, 12500, 5000, pcka=3)
    pwm.write_reg("PWME", 0x02, t_us=0)
    pwm.write_reg("PWME", 0, t_us=1000)
    assert pwm.read_reg("PWMCNT01", 5000) == 5000  # 1000 us of 5 MHz counts, frozen
    pwm.write_reg("PWME", 0x02, t_us=5000)
    assert pwm.next_latch_us(0) == 6500  # the remaining 1500 us of the period
    pwm.write_reg("PWME", 0, t_us=6000)
    pwm.write_reg("PWMCNT01", 0)  # a clean start
    pwm.write_reg("PWME", 0x02, t_us=7000)
    assert pwm.next_latch_us(0) == 9500


def test_clock_change_on_a_running_channel_keeps_the_count() -> None:
    pwm = Pwm()
    pair01(pwm, 1000, 500, pcka=0)  # 25 us frame
    pwm.write_reg("PWME", 0x02, t_us=0)
    pwm.write_reg("PWMPRCLK", 1, t_us=10)  # 400 counts done, 600 left at half the rate: 30 us
    assert pwm.next_latch_us(0) == 40 and pwm.read_reg("PWMCNT01") == 400
    assert pwm.period_s(0, 40) == pytest.approx(50e-6)


def test_alignment_and_concatenation_refused_while_enabled_and_time_monotone() -> None:
    pwm = Pwm()
    pair01(pwm, 1000, 500)
    pwm.write_reg("PWME", 0x02, t_us=10)
    with pytest.raises(ValueError, match="PWMCAE bit 1"):
        pwm.write_reg("PWMCAE", 0x02)
    with pytest.raises(ValueError, match="CON01"):
        pwm.write_reg("PWMCTL", 0)
    pwm.write_reg("PWMCAE", 0x01)  # the even channel's bit is not in use: allowed
    with pytest.raises(ValueError, match="backwards"):
        pwm.write_reg("PWMDTY01", 1, t_us=5)
    with pytest.raises(ValueError, match="before"):
        pwm.pulse_s(0, 9)


@settings(deadline=None)  # the first example compiles the PWM's kernels
@given(per=st.integers(1, 0xFFFF), dty=st.integers(0, 0xFFFF), pcka=st.integers(0, 7),
       scaled=st.booleans(), scl=st.integers(0, 255), cae=st.integers(0, 1), pol=st.integers(0, 1),
       pair=st.integers(0, 3))
def test_pulse_width_is_duty_over_clock_for_any_registers(per: int, dty: int, pcka: int, scaled: bool,
                                                          scl: int, cae: int, pol: int, pair: int) -> None:
    pwm = Pwm()
    odd = 2 * pair + 1
    names = ("01", "23", "45", "67")[pair]
    pwm.write_reg("PWMCTL", 0xF0)
    pwm.write_reg("PWMPRCLK", pcka << 4 | pcka)
    pwm.write_reg("PWMSCLA", scl)
    pwm.write_reg("PWMSCLB", scl)
    pwm.write_reg("PWMCLK", int(scaled) << odd)
    pwm.write_reg("PWMCAE", cae << odd)
    pwm.write_reg("PWMPOL", pol << odd)
    pwm.write_reg(f"PWMPER{names}", per)
    pwm.write_reg(f"PWMDTY{names}", dty)
    pwm.write_reg("PWME", 1 << odd)
    clock = BUS_HZ / 2**pcka / ((2 * (scl or 256)) if scaled else 1)
    d = min(dty, per)
    high = (d if pol else per - d) * (1 + cae)
    assert pwm.clock_hz(pair) == pytest.approx(clock, rel=1e-15)
    assert pwm.pulse_s(pair) == pytest.approx(high / clock, rel=1e-12)
    assert pwm.period_s(pair) == pytest.approx(per * (1 + cae) / clock, rel=1e-12)
    regs = pwm.registers()
    assert regs.duty[pair] / regs.clock_hz[pair] == pytest.approx(pwm.pulse_s(pair), rel=1e-12)


@settings(deadline=None)  # the first example compiles the PWM's kernels
@given(st.lists(st.tuples(st.integers(0, 20_000), st.integers(0, 12_500)), max_size=30))
def test_the_pin_shows_the_last_duty_written_before_its_period_began(writes: list[tuple[int, int]]) -> None:
    pwm = Pwm()
    pair01(pwm, 12500, 0, pcka=3)  # 2500 us frames from t = 0
    pwm.write_reg("PWME", 0x02, t_us=0)
    done: list[tuple[int, int]] = []
    for t, dty in sorted(writes, key=lambda w: w[0]):
        start = t // 2500 * 2500
        expect = ([d for w, d in done if w < start] or [0])[-1]
        assert pwm.registers(t).duty[0] == expect
        pwm.write_reg("PWMDTY01", dty, t_us=t)
        done.append((t, dty))


def test_esc_driver_defaults() -> None:
    pwm = Pwm()
    esc = EscDriver(pwm)
    cfg = esc.configure_esc(t_us=0)
    assert (cfg.clock_hz, cfg.period_counts, cfg.frame_hz, cfg.lsb_us) == (5e6, 12500, 400.0, 0.2)
    assert pwm.read_reg("PWMPRCLK") == 0x33 and pwm.read_reg("PWMCTL") == 0xF0
    assert pwm.registers().duty == [5000] * 4 and pwm.registers().period == [12500] * 4
    assert [pwm.pulse_s(k) for k in range(4)] == pytest.approx([1e-3] * 4)
    assert esc.set_pulse_us(1, 2000.0, t_us=10) == 10000
    assert esc.set_pulse_us(2, 1500.1) == 7501 and esc.set_pulse_us(3, 1500.09) == 7500  # nearest count
    assert pwm.pulse_s(1, 2500) == pytest.approx(2e-3) and pwm.pulse_s(1, 2499) == pytest.approx(1e-3)
    assert esc.set_pulse_us(0, 99999.0) == 12500 and esc.set_pulse_us(0, -5.0) == 0  # saturated


def test_esc_driver_refuses_what_the_registers_cannot_hold() -> None:
    esc = EscDriver(Pwm())
    with pytest.raises(ValueError, match="configure_esc"):
        esc.set_pulse_us(0, 1000.0)
    with pytest.raises(ValueError, match=r"100000 counts.*65535.*prescaler_exp >= 4"):
        esc.configure_esc(frame_hz=50.0)
    cfg = esc.configure_esc(frame_hz=50.0, prescaler_exp=4)
    assert cfg.period_counts == 50000 and cfg.lsb_us == 0.4
    with pytest.raises(ValueError, match="shorter than the 2000 us"):
        esc.configure_esc(frame_hz=1000.0)
    with pytest.raises(ValueError, match=r"0\.\.7"):
        esc.configure_esc(prescaler_exp=8)
    with pytest.raises(ValueError, match="positive"):
        esc.configure_esc(frame_hz=0.0)
    with pytest.raises(ValueError, match="finite"):
        esc.set_pulse_us(0, float("nan"))


@settings(deadline=None)  # the first example compiles the PWM's kernels
@given(st.integers(0, 0xF0), st.integers(0, 0xFF), st.lists(st.tuples(
    st.integers(0, 30_000), st.sampled_from(["PER", "DTY"]),
    st.lists(st.integers(0, 0xFFFF), min_size=4, max_size=4)), min_size=1, max_size=6))
def test_word_writes_are_four_register_writes(ctl: int, pwme: int,
                                              writes: list[tuple[int, str, list[int]]]) -> None:
    """`write_words` (the mixer's duty stores) leaves the chip as four `write_reg` word writes do, on any
    concatenation and enable pattern, running or not, and its latch times with it."""
    a, b = Pwm(), Pwm()
    for pwm in (a, b):
        pwm.write_reg("PWMCTL", ctl & 0xF0)
        for i, (name, v) in enumerate((("PWMPER01", 2000), ("PWMPER23", 3000), ("PWMPER45", 2500),
                                       ("PWMPER67", 1)), start=1):
            pwm.write_reg(name, v * i)
        pwm.write_reg("PWME", pwme)
    t = 0
    for dt, kind, vals in writes:
        t += dt
        a.write_words(kind, vals, t)
        for pair, v in zip(("01", "23", "45", "67"), vals, strict=True):
            b.write_reg(f"PWM{kind}{pair}", v, t)
        for k in range(4):
            assert a.next_latch_us(k, t + 7) == b.next_latch_us(k, t + 7)
        assert a.registers(t + 9) == b.registers(t + 9)
        assert [a.read_reg(f"PWMCNT{ch}", t + 9) for ch in range(8)] == \
            [b.read_reg(f"PWMCNT{ch}", t + 9) for ch in range(8)]
        assert [a.read_reg(f"PWM{r}{ch}") for r in ("PER", "DTY") for ch in range(8)] == \
            [b.read_reg(f"PWM{r}{ch}") for r in ("PER", "DTY") for ch in range(8)]


_CONTROL_WRITES = st.tuples(st.sampled_from(["PWME", "PWMPOL", "PWMCLK", "PWMPRCLK", "PWMCAE", "PWMCTL",
                                             "PWMSCLA", "PWMSCLB"]), st.integers(0, 0xFF))


@settings(deadline=None)  # the first example compiles the PWM's kernels
@given(st.lists(st.tuples(st.integers(0, 20_000), st.one_of(
    _CONTROL_WRITES, st.tuples(st.sampled_from(["PER", "DTY"]),
                               st.lists(st.integers(0, 0xFFFF), min_size=4, max_size=4)))),
    min_size=1, max_size=12))
def test_word_writes_follow_the_control_registers(ops: list[tuple[int, tuple[str, Any]]]) -> None:
    """Between word writes the control registers change (enables, clocks, alignment, concatenation): the
    word writes' fast path, derived from them, still leaves the chip as `write_reg` does, refusals
    included (CAE and CON may change only while disabled)."""
    a, b = Pwm(), Pwm()
    t = 0
    for dt, op in ops:
        t += dt
        assert _apply(a, op, t, "words") == _apply(b, op, t, "reg")
        _same_chip(a, b, t)


def _apply(pwm: Pwm, op: tuple[str, Any], t: int, how: str, cpu_us: int = 0) -> tuple[str, int | None]:
    """A control write, or four words at t written `how`: "reg" as four write_reg calls, "words" by
    write_words, "latch" by write_words_latch; then (the refusal's message or "", the words' latch time
    at t + cpu_us)."""
    name, value = op
    try:
        if name not in ("PER", "DTY"):
            pwm.write_reg(name, value, t)
            return "", None
        if how == "latch":
            return "", pwm.write_words_latch(name, np.array(value, dtype=np.int64), t, t + cpu_us)
        if how == "words":
            pwm.write_words(name, value, t)
        else:
            for pair, v in zip(("01", "23", "45", "67"), value, strict=True):
                pwm.write_reg(f"PWM{name}{pair}", v, t)
        return "", pwm.next_latch_us(0, t + cpu_us)
    except ValueError as e:
        return str(e), None


def _same_chip(a: Pwm, b: Pwm, t: int) -> None:
    for k in range(4):
        assert a.next_latch_us(k, t + 3) == b.next_latch_us(k, t + 3)
    assert a.registers(t + 5) == b.registers(t + 5)
    assert [a.read_reg(f"PWM{r}{ch}") for r in ("PER", "DTY") for ch in range(8)] == \
        [b.read_reg(f"PWM{r}{ch}") for r in ("PER", "DTY") for ch in range(8)]


@pytest.mark.parametrize(("bad", "as_array"), [(True, False), (1.5, False), ("7", False), (0x10000, False),
                                               (-1, False), (0x10000, True), (-1, True)])
def test_a_refused_word_leaves_the_words_before_it_written(bad: Any, as_array: bool) -> None:
    """`write_words` checks each value as it writes it, as four `write_reg` calls would: the first bad one
    raises write_reg's message and the pairs before it are written; from the mixer's int64 array too."""
    a, b = Pwm(), Pwm()
    for pwm in (a, b):
        EscDriver(pwm).configure_esc(t_us=0)
    vals: Any = [6000, 7000, bad, 8000]
    if as_array:
        vals = np.array(vals, dtype=np.int64)
    with pytest.raises(ValueError, match="PWMDTY45 is a 16-bit register"):
        a.write_words("DTY", vals, 1000)
    b.write_reg("PWMDTY01", 6000, 1000)
    b.write_reg("PWMDTY23", 7000, 1000)
    assert [a.read_reg(f"PWMDTY{p}") for p in ("01", "23", "45", "67")] == \
        [b.read_reg(f"PWMDTY{p}") for p in ("01", "23", "45", "67")] == [6000, 7000, 5000, 5000]
    for k in range(4):
        assert a.next_latch_us(k, 1200) == b.next_latch_us(k, 1200)
    assert a.registers(4000) == b.registers(4000)


@settings(deadline=None)  # the first example compiles the PWM's kernels
@given(st.lists(st.tuples(st.integers(0, 20_000), st.integers(0, 3_000), st.one_of(
    _CONTROL_WRITES, st.tuples(st.just("DTY"), st.lists(st.integers(0, 0xFFFF), min_size=4, max_size=4)))),
    min_size=1, max_size=12))
@example([(0, 0, ("PWME", 0)), (10, 0, ("PWMCAE", 0xFF)), (10, 0, ("PWME", 0xAA)),  # centre aligned
          (3000, 400, ("DTY", [6000, 7000, 8000, 9000])), (5000, 400, ("DTY", [6100, 7100, 8100, 9100]))])
@example([(0, 0, ("PWMCTL", 0x70)), (1000, 300, ("DTY", [6000, 7000, 8000, 9000]))])  # refused: enabled
@example([(0, 0, ("PWME", 0x2A)), (1000, 300, ("DTY", [6000, 7000, 8000, 9000]))])  # pair 01 disabled
def test_the_mixer_s_stores_and_their_latch_time_in_one_call(ops: list[tuple[int, int, tuple[str, Any]]],
                                                             ) -> None:
    """`write_words_latch` (the firmware's duty stores, from its int64 array) leaves the chip as four
    `write_reg` word writes do and returns `next_latch_us(0, ...)` at the write's end, on any control
    registers (its compiled path or the general one)."""
    a, b = Pwm(), Pwm()
    EscDriver(a).configure_esc(t_us=0)
    EscDriver(b).configure_esc(t_us=0)
    t = 0
    for dt, cpu_us, op in ops:
        t += dt
        assert _apply(a, op, t, "latch", cpu_us) == _apply(b, op, t, "reg", cpu_us)
        _same_chip(a, b, t)


def test_word_writes_take_the_values_write_reg_takes() -> None:
    """A word that `write_reg` refuses (a numpy integer, not a Python int) `write_words` refuses too, from a
    list; the mixer's int64 array is the one array it takes."""
    pwm = Pwm()
    EscDriver(pwm).configure_esc(t_us=0)
    with pytest.raises(ValueError, match="PWMDTY01 is a 16-bit register"):
        pwm.write_reg("PWMDTY01", np.int64(6000), 10)
    with pytest.raises(ValueError, match="PWMDTY01 is a 16-bit register"):
        pwm.write_words("DTY", [np.int64(6000), 7000, 7000, 7000], 10)
    with pytest.raises(ValueError, match="PWMDTY01 is a 16-bit register"):
        pwm.write_words("DTY", np.array([6000, 7000, 7000, 7000], dtype=np.int32), 10)
    pwm.write_words("DTY", np.array([6000, 7000, 7000, 7000], dtype=np.int64), 10)
    assert pwm.read_reg("PWMDTY01") == 6000
