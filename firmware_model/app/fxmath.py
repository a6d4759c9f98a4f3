"""Fixed-point maths of the firmware: constants as mantissa and exponent, the G format and its functions.

G is the general 32-bit format Q15.16 the 5 Hz outer loop computes in (range +-32768, LSB 1.5e-5): it has
the room for the accelerations, jerks and secants of (5)-(6) without a Q format per intermediate, and at
5 Hz its 32-bit routines cost little. sin, asin are 257-entry flash tables with linear interpolation
(error below 2e-5, about one LSB of G, input rounding included);
tan, sec and 1/sqrt are divisions and the integer square root. Every function charges its cycles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_model.chip.cpu import (
    OP_ADD,
    OP_BRANCH,
    OP_EDIV,
    OP_LOAD,
    OP_SHIFT,
    charge,
    isqrt32,
    isqrt_bits,
    mul32x16,
    mul32x32,
    sat32,
)

G_FRAC = 16
G_ONE = 1 << G_FRAC
TABLE_N = 256
SIN_TABLE = np.array([round(math.sin(i * (math.pi / 2) / TABLE_N) * G_ONE) for i in range(TABLE_N + 1)],
                     dtype=np.int64)
ASIN_TABLE = np.array([round(math.asin(i / TABLE_N) * G_ONE) for i in range(TABLE_N + 1)], dtype=np.int64)
HALF_PI_G = round(math.pi / 2 * G_ONE)
# index scale of the sine table: TABLE_N / (pi/2) as Q?.16 (~163)
_SIN_IDX = round(TABLE_N / (math.pi / 2) * (1 << 16))


TWO_PI_G = 411775  # 2 pi in G


@njit(cache=True)
def gwrap(a: int) -> int:
    """An angle in G into (-pi, pi]: the estimator's yaw, and every yaw error of the controller (the rule
    of autopilot.law.wrap_angle)."""
    while a > TWO_PI_G // 2:
        a -= TWO_PI_G
    while a < -TWO_PI_G // 2:
        a += TWO_PI_G
    return a


def const(x: float) -> tuple[int, int]:
    """A non-negative constant as (mantissa in [16384, 32767], exponent): x = mantissa * 2^-exponent.

    Fifteen significant bits whatever the size of x, which a single Q format cannot give the wide spread
    of gains in the controller (dt * beta ~ 1e-2, 1 / b_hat ~ 4e5)."""
    if not (x >= 0.0 and math.isfinite(x)):
        raise ValueError(f"a firmware constant must be finite and non-negative, got {x}")
    if x == 0.0:
        return 0, 0
    e = 14 - math.floor(math.log2(x))
    m = round(x * 2.0**e)
    if m > 32767:  # rounded up to 2^15
        e -= 1
        m = round(x * 2.0**e)
    return m, e


@njit(cache=True)
def scale(v: int, m: int, sh: int, ctr: np.ndarray) -> int:
    """v * m * 2^-sh, rounded, saturated to 32 bits; sh may be negative (a left shift)."""
    if sh >= 0:
        return mul32x16(v, m, sh, ctr)
    r = mul32x16(v, m, 0, ctr)
    charge(ctr, OP_SHIFT, -sh)
    return sat32(r << (-sh), ctr)


@njit(cache=True)
def gmul(a: int, b: int, ctr: np.ndarray) -> int:
    return mul32x32(a, b, G_FRAC, ctr)


@njit(cache=True)
def gdiv(a: int, b: int, ctr: np.ndarray) -> int:
    """a / b in G, rounded: a 48/32 long division (three EDIVs with normalisation)."""
    charge(ctr, OP_EDIV, 3)
    charge(ctr, OP_ADD, 10)
    if b == 0:
        ctr[1] += 1
        return 2147483647 if a >= 0 else -2147483648
    n = a << G_FRAC
    neg = (n < 0) != (b < 0)
    q = (abs(n) + abs(b) // 2) // abs(b)
    return sat32(-q if neg else q, ctr)


@njit(cache=True)
def _interp(table: np.ndarray, pos: int, ctr: np.ndarray) -> int:
    """Linear interpolation in a table at pos (index in Q?.16)."""
    i = pos >> 16
    if i >= TABLE_N:
        return int(table[TABLE_N])
    f = pos & 0xFFFF
    charge(ctr, OP_LOAD, 2)
    a = int(table[i])
    return a + mul32x16(table[i + 1] - a, f >> 1, 15, ctr)


@njit(cache=True)
def gsin(x: int, ctr: np.ndarray) -> int:
    """sin of a G angle, |x| <= pi (quarter-wave table)."""
    charge(ctr, OP_BRANCH, 3)
    neg = x < 0
    a = -x if neg else x
    if a > HALF_PI_G:
        a = 2 * HALF_PI_G - a
        if a < 0:
            a = 0
    r = _interp(SIN_TABLE, mul32x32(a, _SIN_IDX, 16, ctr), ctr)
    return -r if neg else r


@njit(cache=True)
def gcos(x: int, ctr: np.ndarray) -> int:
    charge(ctr, OP_ADD, 2)
    a = x if x >= 0 else -x
    return gsin(HALF_PI_G - a, ctr)


@njit(cache=True)
def gasin(x: int, ctr: np.ndarray) -> int:
    """asin of a G value in [-1, 1] (table over [0, 1])."""
    charge(ctr, OP_BRANCH, 2)
    neg = x < 0
    a = -x if neg else x
    if a > G_ONE:
        ctr[1] += 1
        a = G_ONE
    r = _interp(ASIN_TABLE, a * TABLE_N, ctr)
    return -r if neg else r


@njit(cache=True)
def gsqrt(x: int, ctr: np.ndarray) -> int:
    """sqrt of a non-negative G value: isqrt(x << 16) (a 48-bit root, two isqrt passes on the chip)."""
    if x <= 0:
        return 0
    v = x << G_FRAC
    if v <= 0xFFFFFFFF:
        return isqrt32(v, ctr)
    isqrt32(0xFFFFFFFF, ctr)  # the second pass: charge it
    return isqrt_bits(v)
