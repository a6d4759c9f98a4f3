"""Fixed-point primitives of the HCS12X core, each charging its bus cycles.

The firmware's controller is written only with these, so its arithmetic is the chip's. Widths follow the
instruction set: EMUL/EMULS multiply 16x16 -> 32, EDIV/EDIVS divide 32/16 -> 16, EMACS accumulates
16x16 into 32. Where the chip would set its overflow flag (V) and leave a result the program must check,
these saturate and count the event in `Cpu.overflows`. Nothing wraps around silently.

Cycle costs at bus clock, from design.md: EMUL/EMULS 3, EDIV 11, EDIVS/IDIV/FDIV 12, EMACS 13, a load or
add 2-3 (we charge 2 for a register add, 3 for a load/store from memory), and a shift of a 32-bit value
2 per bit (two 16-bit register shifts per bit, ASLD/LSRD with ROLA/RORB pairs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
UINT16_MAX = (1 << 16) - 1
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1

CYCLES = {
    "emul": 3, "emuls": 3, "ediv": 11, "edivs": 12, "idiv": 12, "fdiv": 12, "emacs": 13,
    "add": 2, "load": 3, "store": 3, "shift32_per_bit": 2,
}


@dataclass
class Cpu:
    """Cycle and overflow accounting for one emulated HCS12X core."""

    bus_hz: float = 40e6
    cycles: int = 0
    overflows: int = 0
    by_op: dict[str, int] = field(default_factory=dict)

    def charge(self, op: str, n: int = 1) -> None:
        c = CYCLES[op] * n
        self.cycles += c
        self.by_op[op] = self.by_op.get(op, 0) + c

    def seconds(self) -> float:
        return self.cycles / self.bus_hz


def _need(name: str, v: int, lo: int, hi: int) -> None:
    if not (lo <= v <= hi):
        raise ValueError(f"{name} = {v} does not fit the operand width [{lo}, {hi}]")


def sat(v: int, lo: int, hi: int, cpu: Cpu) -> int:
    if v > hi:
        cpu.overflows += 1
        return hi
    if v < lo:
        cpu.overflows += 1
        return lo
    return v


def sat16(v: int, cpu: Cpu) -> int:
    return sat(v, INT16_MIN, INT16_MAX, cpu)


def sat32(v: int, cpu: Cpu) -> int:
    return sat(v, INT32_MIN, INT32_MAX, cpu)


def add16(a: int, b: int, cpu: Cpu) -> int:
    """Saturating signed 16-bit add (ADDD, then a branch on V)."""
    cpu.charge("add")
    return sat16(a + b, cpu)


def add32(a: int, b: int, cpu: Cpu) -> int:
    """Saturating signed 32-bit add: two 16-bit adds with carry."""
    cpu.charge("add", 2)
    return sat32(a + b, cpu)


def emul(a: int, b: int, cpu: Cpu) -> int:
    """EMUL: unsigned 16 x 16 -> 32; the product always fits."""
    _need("emul operand", a, 0, UINT16_MAX)
    _need("emul operand", b, 0, UINT16_MAX)
    cpu.charge("emul")
    return a * b


def emuls(a: int, b: int, cpu: Cpu) -> int:
    """EMULS: signed 16 x 16 -> 32; the product always fits."""
    _need("emuls operand", a, INT16_MIN, INT16_MAX)
    _need("emuls operand", b, INT16_MIN, INT16_MAX)
    cpu.charge("emuls")
    return a * b


def _trunc_div(n: int, d: int) -> tuple[int, int]:
    """Quotient rounded toward zero and its remainder (the sign of the dividend), as the HCS12X does."""
    q = abs(n) // abs(d)
    if (n < 0) != (d < 0):
        q = -q
    return q, n - q * d


def ediv(n: int, d: int, cpu: Cpu) -> tuple[int, int]:
    """EDIV: unsigned 32 / 16 -> 16 quotient, 16 remainder. Divide by zero or a quotient over 16 bits
    sets V on the chip: here the quotient saturates and the overflow is counted."""
    _need("ediv dividend", n, 0, (1 << 32) - 1)
    _need("ediv divisor", d, 0, UINT16_MAX)
    cpu.charge("ediv")
    if d == 0:
        cpu.overflows += 1
        return UINT16_MAX, 0
    q, r = divmod(n, d)
    if q > UINT16_MAX:
        cpu.overflows += 1
        return UINT16_MAX, r
    return q, r


def edivs(n: int, d: int, cpu: Cpu) -> tuple[int, int]:
    """EDIVS: signed 32 / 16 -> 16 quotient (toward zero), 16 remainder; saturates where V would be set."""
    _need("edivs dividend", n, INT32_MIN, INT32_MAX)
    _need("edivs divisor", d, INT16_MIN, INT16_MAX)
    cpu.charge("edivs")
    if d == 0:
        cpu.overflows += 1
        return (INT16_MAX if n >= 0 else INT16_MIN), 0
    q, r = _trunc_div(n, d)
    if q > INT16_MAX or q < INT16_MIN:
        cpu.overflows += 1
        return (INT16_MAX if q > 0 else INT16_MIN), r
    return q, r


def emacs(acc: int, a: int, b: int, cpu: Cpu) -> int:
    """EMACS: acc + a * b, signed 16 x 16 into a 32-bit accumulator, saturating where V would be set."""
    _need("emacs accumulator", acc, INT32_MIN, INT32_MAX)
    _need("emacs operand", a, INT16_MIN, INT16_MAX)
    _need("emacs operand", b, INT16_MIN, INT16_MAX)
    cpu.charge("emacs")
    return sat32(acc + a * b, cpu)


def shift_round(v: int, bits: int, cpu: Cpu) -> int:
    """Arithmetic right shift of a 32-bit value with round-half-up (add half an LSB, then shift)."""
    if bits <= 0:
        return v
    cpu.charge("add", 2)
    cpu.charge("shift32_per_bit", bits)
    return (v + (1 << (bits - 1))) >> bits


def mul_q(a: int, b: int, shift: int, cpu: Cpu) -> int:
    """(a * b) >> shift rounded, saturated to 16 bits: the product of two Q numbers in a Q format."""
    return sat16(shift_round(emuls(a, b, cpu), shift, cpu), cpu)


@dataclass(frozen=True)
class QFormat:
    """A signed Q format of `bits` total bits with `frac` fractional bits: value = raw / 2^frac."""

    frac: int
    bits: int = 16

    def __post_init__(self) -> None:
        if self.bits not in (16, 32):
            raise ValueError("a Q format is 16 or 32 bits wide on this chip")
        if not (0 <= self.frac < self.bits):
            raise ValueError(f"fractional bits must be in [0, {self.bits}), got {self.frac}")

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

    def from_float(self, x: float, cpu: Cpu) -> int:
        """Nearest raw value (half away from zero), saturated; NaN counts as an overflow and gives 0."""
        if x != x:
            cpu.overflows += 1
            return 0
        s = x * (1 << self.frac)
        if s > self.hi + 0.5 or s < self.lo - 0.5:
            cpu.overflows += 1
            return self.hi if s > 0 else self.lo
        r = int(s + 0.5) if s >= 0 else -int(-s + 0.5)
        return max(self.lo, min(self.hi, r))

    def to_float(self, raw: int) -> float:
        return raw * self.resolution

    def describe(self) -> str:
        lo, hi = self.range
        q = f"Q{self.bits - 1 - self.frac}.{self.frac}"
        return f"{q} ({self.bits} bit): [{lo:g}, {hi:g}], LSB {self.resolution:g}"
