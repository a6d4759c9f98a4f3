"""Fixed-point primitives of the HCS12X core, each charging its bus cycles.

The firmware's controller is written only with these, so its arithmetic is the chip's. Widths follow the
instruction set: EMUL/EMULS multiply 16x16 -> 32, EDIV/EDIVS divide 32/16 -> 16, EMACS accumulates
16x16 into 32. Wider operations are the routines a compiler's runtime builds from them (a 32x16 multiply is
two EMULs and the adds that join the halves) and charge exactly that; their result is the exact integer
the routine would leave. Where the chip would set its overflow flag (V) and leave a result the program
must check, these saturate and count the event. Nothing wraps around silently.

Cycle costs at bus clock (the HCS12X instruction set; docs/firmware.md): EMUL/EMULS 3, EDIV 11,
EDIVS/IDIV/FDIV 12, EMACS 13, a load or add 2-3 (2 for a register add or compare, 3 for a load/store from
memory), a branch on V 1. A right shift of a 32-bit value costs 2 per bit below a byte and 2 per whole
byte moved (ASRA/RORB pairs, byte moves).

The kernels are numba-compiled and take `ctr`, an int64 counter array (see `Cpu`): ctr[0] cycles,
ctr[1] overflows, ctr[2 + op] cycles per operation class, so compiled controller code can charge them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from firmware_model.chip.mcu import BUS_HZ

INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
UINT16_MAX = (1 << 16) - 1
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1

CYCLES = {
    "emul": 3, "emuls": 3, "ediv": 11, "edivs": 12, "idiv": 12, "fdiv": 12, "emacs": 13,
    "add": 2, "load": 3, "store": 3, "branch": 1, "shift": 2,
}
OPS = tuple(CYCLES)
OP_EMUL, OP_EMULS, OP_EDIV, OP_EDIVS, OP_IDIV, OP_FDIV, OP_EMACS, OP_ADD, OP_LOAD, OP_STORE, OP_BRANCH, \
    OP_SHIFT = range(len(OPS))
CYC, OVF = 0, 1
N_COUNTERS = 2 + len(OPS)
_C = np.array([CYCLES[o] for o in OPS], dtype=np.int64)


@njit(cache=True)
def charge(ctr: np.ndarray, op: int, n: int) -> None:
    c = _C[op] * n
    ctr[0] += c
    ctr[2 + op] += c


class Cpu:
    """Cycle and overflow accounting for one emulated HCS12X core (a view on the counter array)."""

    def __init__(self, bus_hz: float = BUS_HZ) -> None:
        self.bus_hz = bus_hz
        self.ctr = np.zeros(N_COUNTERS, dtype=np.int64)

    @property
    def cycles(self) -> int:
        return int(self.ctr[CYC])

    @property
    def overflows(self) -> int:
        return int(self.ctr[OVF])

    @property
    def by_op(self) -> dict[str, int]:
        return {o: int(self.ctr[2 + i]) for i, o in enumerate(OPS) if self.ctr[2 + i]}

    def seconds(self) -> float:
        return self.cycles / self.bus_hz


@njit(cache=True)
def sat(v: int, lo: int, hi: int, ctr: np.ndarray) -> int:
    """Clamp, charging the branch on V and counting the overflow when it clamps."""
    charge(ctr, OP_BRANCH, 1)
    if v > hi:
        ctr[1] += 1
        return hi
    if v < lo:
        ctr[1] += 1
        return lo
    return v


@njit(cache=True)
def sat16(v: int, ctr: np.ndarray) -> int:
    return sat(v, INT16_MIN, INT16_MAX, ctr)


@njit(cache=True)
def sat32(v: int, ctr: np.ndarray) -> int:
    return sat(v, INT32_MIN, INT32_MAX, ctr)


@njit(cache=True)
def add16(a: int, b: int, ctr: np.ndarray) -> int:
    """Saturating signed 16-bit add (ADDD, then a branch on V)."""
    charge(ctr, OP_ADD, 1)
    return sat16(a + b, ctr)


@njit(cache=True)
def add32(a: int, b: int, ctr: np.ndarray) -> int:
    """Saturating signed 32-bit add: two 16-bit adds with carry."""
    charge(ctr, OP_ADD, 2)
    return sat32(a + b, ctr)


@njit(cache=True)
def emul(a: int, b: int, ctr: np.ndarray) -> int:
    """EMUL: unsigned 16 x 16 -> 32; the product always fits."""
    if a < 0 or a > UINT16_MAX or b < 0 or b > UINT16_MAX:
        raise ValueError("emul operand does not fit the operand width [0, 65535]")
    charge(ctr, OP_EMUL, 1)
    return a * b


@njit(cache=True)
def emuls(a: int, b: int, ctr: np.ndarray) -> int:
    """EMULS: signed 16 x 16 -> 32; the product always fits."""
    if a < INT16_MIN or a > INT16_MAX or b < INT16_MIN or b > INT16_MAX:
        raise ValueError("emuls operand does not fit the operand width [-32768, 32767]")
    charge(ctr, OP_EMULS, 1)
    return a * b


@njit(cache=True)
def _trunc_div(n: int, d: int) -> tuple[int, int]:
    """Quotient rounded toward zero and its remainder (the sign of the dividend), as the HCS12X does."""
    q = abs(n) // abs(d)
    if (n < 0) != (d < 0):
        q = -q
    return q, n - q * d


@njit(cache=True)
def ediv(n: int, d: int, ctr: np.ndarray) -> tuple[int, int]:
    """EDIV: unsigned 32 / 16 -> 16 quotient, 16 remainder. Divide by zero or a quotient over 16 bits
    sets V on the chip: here the quotient saturates and the overflow is counted."""
    if n < 0 or n > (1 << 32) - 1 or d < 0 or d > UINT16_MAX:
        raise ValueError("ediv operand does not fit the operand width (32-bit / 16-bit unsigned)")
    charge(ctr, OP_EDIV, 1)
    if d == 0:
        ctr[1] += 1
        return UINT16_MAX, 0
    q = n // d
    r = n - q * d
    if q > UINT16_MAX:
        ctr[1] += 1
        return UINT16_MAX, r
    return q, r


@njit(cache=True)
def edivs(n: int, d: int, ctr: np.ndarray) -> tuple[int, int]:
    """EDIVS: signed 32 / 16 -> 16 quotient (toward zero), 16 remainder; saturates where V would be set."""
    if n < INT32_MIN or n > INT32_MAX or d < INT16_MIN or d > INT16_MAX:
        raise ValueError("edivs operand does not fit the operand width (32-bit / 16-bit signed)")
    charge(ctr, OP_EDIVS, 1)
    if d == 0:
        ctr[1] += 1
        return (INT16_MAX if n >= 0 else INT16_MIN), 0
    q, r = _trunc_div(n, d)
    if q > INT16_MAX or q < INT16_MIN:
        ctr[1] += 1
        return (INT16_MAX if q > 0 else INT16_MIN), r
    return q, r


@njit(cache=True)
def emacs(acc: int, a: int, b: int, ctr: np.ndarray) -> int:
    """EMACS: acc + a * b, signed 16 x 16 into a 32-bit accumulator, saturating where V would be set."""
    if acc < INT32_MIN or acc > INT32_MAX or a < INT16_MIN or a > INT16_MAX or b < INT16_MIN \
            or b > INT16_MAX:
        raise ValueError("emacs operand does not fit the operand width")
    charge(ctr, OP_EMACS, 1)
    return sat32(acc + a * b, ctr)


@njit(cache=True)
def charge_shift(bits: int, ctr: np.ndarray) -> None:
    charge(ctr, OP_SHIFT, (bits & 7) + (bits >> 3))


@njit(cache=True)
def shift_round(v: int, bits: int, ctr: np.ndarray) -> int:
    """Arithmetic right shift with round-half-up (add half an LSB, then shift)."""
    if bits <= 0:
        return v
    charge(ctr, OP_ADD, 2)
    charge_shift(bits, ctr)
    return (v + (1 << (bits - 1))) >> bits


@njit(cache=True)
def mul_q(a: int, b: int, shift: int, ctr: np.ndarray) -> int:
    """(a * b) >> shift rounded, saturated to 16 bits: the product of two Q numbers in a Q format."""
    return sat16(shift_round(emuls(a, b, ctr), shift, ctr), ctr)


@njit(cache=True)
def mul32x16(a: int, b: int, shift: int, ctr: np.ndarray) -> int:
    """Signed 32 x 16 -> 48-bit product, >> shift rounded, saturated to 32 bits.

    The routine: EMUL of the low word, EMULS of the high word, three adds to join them, the shift."""
    if a < INT32_MIN or a > INT32_MAX or b < INT16_MIN or b > INT16_MAX:
        raise ValueError("mul32x16 operand does not fit the operand width")
    charge(ctr, OP_EMUL, 1)
    charge(ctr, OP_EMULS, 1)
    charge(ctr, OP_ADD, 3)
    return sat32(shift_round(a * b, shift, ctr), ctr)


@njit(cache=True)
def mul32x32(a: int, b: int, shift: int, ctr: np.ndarray) -> int:
    """Signed 32 x 32 -> 64-bit product, >> shift rounded, saturated to 32 bits (four EMULs, six adds)."""
    if a < INT32_MIN or a > INT32_MAX or b < INT32_MIN or b > INT32_MAX:
        raise ValueError("mul32x32 operand does not fit the operand width")
    charge(ctr, OP_EMUL, 3)
    charge(ctr, OP_EMULS, 1)
    charge(ctr, OP_ADD, 6)
    p = a * b  # |p| < 2^62: exact in int64
    if shift > 0:
        charge(ctr, OP_ADD, 2)
        charge_shift(shift, ctr)
        p = (p + (1 << (shift - 1))) >> shift
    return sat32(p, ctr)


@njit(cache=True)
def div32(n: int, d: int, ctr: np.ndarray) -> int:
    """Signed 32 / 32 -> 32, rounded to nearest: the runtime's long division (two EDIVs with
    normalisation when the divisor has more than 16 bits). Divide by zero saturates and counts."""
    charge(ctr, OP_EDIV, 2)
    charge(ctr, OP_ADD, 8)
    if d == 0:
        ctr[1] += 1
        return INT32_MAX if n >= 0 else INT32_MIN
    neg = (n < 0) != (d < 0)
    an, ad = abs(n), abs(d)
    q = (an + ad // 2) // ad
    return sat32(-q if neg else q, ctr)


@njit(cache=True)
def isqrt32(v: int, ctr: np.ndarray) -> int:
    """floor(sqrt(v)) of an unsigned 32-bit value: the 16-step restoring bitwise algorithm."""
    charge(ctr, OP_ADD, 16 * 3)
    charge(ctr, OP_SHIFT, 16 * 2)
    charge(ctr, OP_BRANCH, 16)
    if v <= 0:
        return 0
    if v > (1 << 32) - 1:
        ctr[1] += 1
        return UINT16_MAX
    return isqrt_bits(v)


@njit(cache=True)
def isqrt_bits(v: int) -> int:
    """floor(sqrt(v)) of a non-negative value below 2^62, bit by bit (the cost is the caller's to charge)."""
    r = 0
    bit = 1 << 62
    x = v
    while bit > x:
        bit >>= 2
    while bit != 0:
        if x >= r + bit:
            x -= r + bit
            r = (r >> 1) + bit
        else:
            r >>= 1
        bit >>= 2
    return r


@dataclass(frozen=True)
class QFormat:
    """A signed Q format of `bits` total bits with `frac` fractional bits: value = raw / 2^frac."""

    frac: int
    bits: int = 16

    def __post_init__(self) -> None:
        if self.bits not in (16, 32):
            raise ValueError("a Q format is 16 or 32 bits wide on this chip")
        if not (0 <= self.frac < self.bits + 16):
            raise ValueError(f"fractional bits must be in [0, {self.bits + 16}), got {self.frac}")

    @property
    def lo(self) -> int:
        return -(1 << (self.bits - 1))

    @property
    def hi(self) -> int:
        return (1 << (self.bits - 1)) - 1

    @property
    def resolution(self) -> float:
        return 1.0 / (1 << self.frac)

    @property
    def range(self) -> tuple[float, float]:
        return self.lo * self.resolution, self.hi * self.resolution

    def from_float(self, x: float, ctr: np.ndarray | None = None) -> int:
        """Nearest raw value (half away from zero), saturated; NaN counts as an overflow and gives 0."""
        if x != x:
            if ctr is not None:
                ctr[OVF] += 1
            return 0
        s = x * (1 << self.frac)
        if s > self.hi + 0.5 or s < self.lo - 0.5:
            if ctr is not None:
                ctr[OVF] += 1
            return self.hi if s > 0 else self.lo
        r = int(s + 0.5) if s >= 0 else -int(-s + 0.5)
        return max(self.lo, min(self.hi, r))

    def to_float(self, raw: int) -> float:
        return raw * self.resolution

    @property
    def name(self) -> str:
        return f"Q{self.bits - 1 - self.frac}.{self.frac}"

    def describe(self) -> str:
        lo, hi = self.range
        return f"{self.name} ({self.bits} bit): [{lo:g}, {hi:g}], LSB {self.resolution:g}"
