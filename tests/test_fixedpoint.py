"""HCS12X fixed-point primitives against exact rational arithmetic."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.chip.cpu import (
    INT16_MAX,
    INT16_MIN,
    INT32_MAX,
    Cpu,
    QFormat,
    add16,
    div32,
    ediv,
    edivs,
    emacs,
    emul,
    emuls,
    isqrt32,
    mul32x16,
    mul32x32,
    mul_q,
)

i16 = st.integers(INT16_MIN, INT16_MAX)
u16 = st.integers(0, 0xFFFF)
i32 = st.integers(-(1 << 31), (1 << 31) - 1)


@given(i16, i16)
@settings(max_examples=300, deadline=None)
def test_emuls_is_the_exact_32_bit_product(a: int, b: int) -> None:
    cpu = Cpu()
    p = emuls(a, b, cpu.ctr)
    assert p == a * b and -(1 << 31) <= p < (1 << 31)
    assert cpu.cycles == 3 and cpu.overflows == 0


@given(u16, u16)
def test_emul_unsigned(a: int, b: int) -> None:
    assert emul(a, b, Cpu().ctr) == a * b < (1 << 32)


@given(i32, i16.filter(lambda d: d != 0))
@settings(max_examples=500, deadline=None)
def test_edivs_truncates_toward_zero_or_saturates(n: int, d: int) -> None:
    cpu = Cpu()
    q, r = edivs(n, d, cpu.ctr)
    exact = Fraction(n, d)
    tq = int(exact)  # int() of a Fraction truncates toward zero
    if INT16_MIN <= tq <= INT16_MAX:
        assert q == tq and n == q * d + r and abs(r) < abs(d)
        assert cpu.overflows == 0
    else:
        assert q == (INT16_MAX if exact > 0 else INT16_MIN)  # saturated, not wrapped
        assert cpu.overflows == 1
    assert cpu.cycles == 12


def test_divide_by_zero_is_counted_not_raised() -> None:
    cpu = Cpu()
    assert edivs(-5, 0, cpu.ctr)[0] == INT16_MIN
    assert ediv(5, 0, cpu.ctr)[0] == 0xFFFF
    assert cpu.overflows == 2 and cpu.cycles == 12 + 11


@given(st.integers(0, (1 << 32) - 1), u16.filter(lambda d: d != 0))
def test_ediv_unsigned(n: int, d: int) -> None:
    cpu = Cpu()
    q, r = ediv(n, d, cpu.ctr)
    if n // d <= 0xFFFF:
        assert (q, r) == divmod(n, d)
    else:
        assert q == 0xFFFF and cpu.overflows == 1


def test_saturation_instead_of_wraparound() -> None:
    cpu = Cpu()
    assert add16(INT16_MAX, 1, cpu.ctr) == INT16_MAX
    assert add16(INT16_MIN, -1, cpu.ctr) == INT16_MIN
    assert emacs(INT32_MAX - 1, 100, 100, cpu.ctr) == INT32_MAX
    assert cpu.overflows == 3


@given(i16, i16, st.integers(1, 15))
@settings(max_examples=500, deadline=None)
def test_mul_q_rounds_to_nearest_half_up(a: int, b: int, shift: int) -> None:
    cpu = Cpu()
    got = mul_q(a, b, shift, cpu.ctr)
    exact = Fraction(a * b, 1 << shift)
    if INT16_MIN <= exact <= INT16_MAX:
        assert abs(Fraction(got) - exact) <= Fraction(1, 2)
        if exact - int(exact) == Fraction(1, 2) or exact - int(exact) == Fraction(-1, 2):
            assert Fraction(got) == exact + Fraction(1, 2)  # ties go up
    elif exact > INT16_MAX + 1:
        assert got == INT16_MAX and cpu.overflows == 1


@given(st.floats(-200.0, 200.0, allow_nan=False), st.integers(0, 14))
def test_qformat_round_trip_within_half_lsb(x: float, frac: int) -> None:
    q = QFormat(frac)
    cpu = Cpu()
    raw = q.from_float(x, cpu.ctr)
    lo, hi = q.range
    if lo <= x <= hi:
        assert abs(q.to_float(raw) - x) <= q.resolution / 2 + 1e-12
    else:
        assert raw in (q.lo, q.hi) and cpu.overflows == 1


def test_qformat_describes_itself_and_refuses_bad_widths() -> None:
    assert QFormat(12).describe().startswith("Q3.12 (16 bit): [-8, 7.99976]")
    assert QFormat(16, 32).resolution == pytest.approx(1.0 / 65536)
    with pytest.raises(ValueError):
        QFormat(32)
    with pytest.raises(ValueError):
        QFormat(3, bits=8)
    with pytest.raises(ValueError, match="operand width"):
        emuls(40000, 1, Cpu().ctr)


@given(i32, i16, st.integers(0, 30))
@settings(max_examples=400, deadline=None)
def test_mul32x16_is_the_rounded_48_bit_product_or_saturates(a: int, b: int, shift: int) -> None:
    cpu = Cpu()
    got = mul32x16(a, b, shift, cpu.ctr)
    exact = Fraction(a * b, 1 << shift)
    if -(1 << 31) <= exact <= INT32_MAX:
        assert abs(Fraction(got) - exact) <= Fraction(1, 2)
        assert cpu.overflows == 0
    else:
        assert got == (INT32_MAX if exact > 0 else -(1 << 31)) and cpu.overflows == 1
    assert cpu.by_op["emul"] == 3 and cpu.by_op["emuls"] == 3  # two multiplies: the two halves


@given(i32, i32, st.integers(16, 40))
@settings(max_examples=300, deadline=None)
def test_mul32x32_rounds_and_saturates(a: int, b: int, shift: int) -> None:
    cpu = Cpu()
    got = mul32x32(a, b, shift, cpu.ctr)
    exact = Fraction(a * b, 1 << shift)
    if -(1 << 31) <= exact <= INT32_MAX:
        assert abs(Fraction(got) - exact) <= Fraction(1, 2)
    else:
        assert got in (INT32_MAX, -(1 << 31)) and cpu.overflows == 1


@given(i32, i32.filter(lambda d: d != 0))
@settings(max_examples=300, deadline=None)
def test_div32_rounds_to_nearest(n: int, d: int) -> None:
    cpu = Cpu()
    got = div32(n, d, cpu.ctr)
    exact = Fraction(n, d)
    if abs(exact) <= INT32_MAX:
        assert abs(Fraction(got) - exact) <= Fraction(1, 2)


@given(st.integers(0, (1 << 32) - 1))
@settings(max_examples=500, deadline=None)
def test_isqrt32_is_the_floor_of_the_root(v: int) -> None:
    r = isqrt32(v, Cpu().ctr)
    assert r * r <= v < (r + 1) * (r + 1)
