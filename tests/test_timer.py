"""PIT channel 0 against its time-out formula, and the 50 Hz / 5 Hz task schedule."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.chip.mcu import BUS_HZ
from firmware_model.chip.pit import INNER_LOOP, OUTER_LOOP, PeriodicTask, Pit, TaskSchedule


def test_twenty_ms_tick_registers() -> None:
    pit = Pit()
    assert pit.configure(20_000) == (15, 49999)
    assert pit.period_cycles == 16 * 50000 == 800_000 and pit.period_us == 20_000
    assert Pit().configure(1) == (0, 39)  # 40 bus cycles
    assert Pit().configure(400_000) == (249, 63999)  # 16e6 = 250 x 64000; 245..249 do not divide it


@given(st.integers(0, 255), st.integers(0, 0xFFFF))
def test_period_is_the_product_of_the_loads_over_the_bus_clock(mtld: int, ld: int) -> None:
    pit = Pit()
    pit.load(mtld, ld)
    assert pit.period_us == pytest.approx((mtld + 1) * (ld + 1) / BUS_HZ * 1e6)
    period = pit.period_us
    if period.denominator == 1:  # a whole number of us: configure() finds registers for it again
        again = Pit()
        again.configure(int(period))
        assert again.period_cycles == pit.period_cycles


def test_unreachable_periods_are_refused_naming_the_closest() -> None:
    with pytest.raises(ValueError, match=r"closest is 419430\.400000 us \(PITMTLD0 255, PITLD0 65535\)"):
        Pit().configure(500_000)
    with pytest.raises(ValueError, match="65537 us"):
        Pit().configure(65_537)  # 40 x a prime above 256: no pair of loads multiplies to it
    with pytest.raises(ValueError, match="positive"):
        Pit().configure(0)
    with pytest.raises(ValueError, match=r"PITMTLD0 holds 0\.\.255"):
        Pit().load(256, 0)
    pit = Pit(bus_hz=2_500_000)
    with pytest.raises(ValueError, match=r"closest is 0\.800000 us"):
        pit.configure(1)  # 2.5 bus cycles: not a whole number
    assert pit.configure(2) == (0, 4)


def test_ticks_fall_at_exact_multiples_of_the_period() -> None:
    pit = Pit()
    pit.configure(20_000)
    pit.enable(t_us=0)
    assert pit.expired(19_999) == []
    assert pit.expired(20_000) == [0]
    assert pit.expired(39_999) == []
    assert pit.expired(40_000) == [1]
    assert pit.expired(105_000) == [2, 3, 4]  # a late call reports every tick it missed, in order
    assert [pit.timeout_us(i) for i in range(4)] == [20_000, 40_000, 60_000, 80_000]


def test_enable_time_and_phase_offset() -> None:
    pit = Pit()
    pit.configure(20_000)
    pit.enable(t_us=7_000)
    assert pit.timeout_us(0) == 27_000 and pit.expired(27_000) == [0]
    pit.disable()
    assert pit.expired(50_000) == []
    pit.enable(t_us=60_000, phase_us=5_000)
    assert pit.expired(84_999) == [] and pit.expired(85_000) == [0]
    pit.disable()
    pit.enable(t_us=100_000, phase_us=-20_000)  # tick 0 at the enable instant
    assert pit.expired(100_000) == [0] and pit.expired(120_000) == [1]
    with pytest.raises(ValueError, match="before the enable time"):
        pit.enable(t_us=200_000, phase_us=-20_001)
    with pytest.raises(ValueError, match="backwards"):
        pit.expired(110_000)
    with pytest.raises(ValueError, match="disable"):
        pit.configure(10_000)


def test_no_drift_over_a_hundred_thousand_ticks() -> None:
    pit = Pit()
    pit.configure(20_000)
    pit.enable(t_us=0)
    ticks: list[int] = []
    t = 0
    for _ in range(100_000):
        t += 20_000
        got = pit.expired(t)
        assert got == [len(ticks)]
        ticks += got
    assert pit.timeout_us(99_999) == 2_000_000_000 and t == 2_000_000_000


@given(st.lists(st.integers(1, 5_000), min_size=1, max_size=50))
def test_no_drift_with_a_period_that_is_not_a_whole_number_of_us(steps: list[int]) -> None:
    pit = Pit()
    pit.load(0, 12)  # 13 cycles = 0.325 us
    pit.enable(t_us=0)
    seen: list[int] = []
    t = 0
    for dt in steps:
        t += dt
        seen += pit.expired(t)
    assert seen == list(range(40 * t // 13))  # every timeout once, in order, however the calls fall


def test_schedule_runs_the_outer_loop_every_tenth_tick_before_the_inner_loop() -> None:
    sched = TaskSchedule()
    assert sched.due(0) == [OUTER_LOOP, INNER_LOOP]
    assert sched.due(1) == [INNER_LOOP] and sched.due(9) == [INNER_LOOP]
    assert sched.due(10) == [OUTER_LOOP, INNER_LOOP] and sched.due(20) == [OUTER_LOOP, INNER_LOOP]
    outer = [k for k in range(1000) if OUTER_LOOP in sched.due(k)]
    assert outer == list(range(0, 1000, 10))
    assert sched.rate_hz(INNER_LOOP) == 50.0 and sched.rate_hz(OUTER_LOOP) == 5.0
    pit = Pit()
    pit.configure(sched.tick_us)
    pit.enable(t_us=0)
    assert sched.dispatch(pit.expired(45_000)) == [(0, OUTER_LOOP), (0, INNER_LOOP), (1, INNER_LOOP)]


def test_schedule_validation() -> None:
    with pytest.raises(ValueError, match="unique"):
        TaskSchedule((PeriodicTask("a"), PeriodicTask("a", every=2)))
    with pytest.raises(ValueError, match="phase"):
        PeriodicTask("b", every=10, phase=10)
    with pytest.raises(ValueError, match=">= 0"):
        TaskSchedule().due(-1)
    late = TaskSchedule((PeriodicTask(OUTER_LOOP, every=10, phase=5), PeriodicTask(INNER_LOOP)))
    assert late.due(5) == [OUTER_LOOP, INNER_LOOP] and late.due(0) == [INNER_LOOP]
