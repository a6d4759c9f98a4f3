"""The ATD converters of the MC9S12XDP512: sixteen channels between VRL and VRH, 10 or 8 bits.

The ideal transfer function of the S12 ATD for an n-bit result (ATDCTL4's SRES8 picks 8 or 10 bits):
1 LSB = (VRH - VRL) / 2^n, code transitions at odd half LSBs, so code = floor(2^n (V - VRL) / (VRH - VRL)
+ 1/2), held at 2^n - 1 for the top one and a half LSB. The firmware reads right-justified results (DJM = 1:
the code in the low bits of ATDDRn), as the result registers here hold them. Inputs are clipped to the rails
(the pins' clamp diodes hold them there) and counted. The channel map is the paper's Appendix A
(`harness.frames.AN_NAMES`).

Conversion time, from the data sheet's ATD characteristics: an n-bit conversion takes 2 ATD clocks of the
first sample phase, the final sample period (2 clocks at SMP = 00) and n clocks of successive
approximation (NCONV10 = 14, NCONV8 = 12 clocks), at an ATD clock of at most 2 MHz (the prescaler set to
40 MHz / 20): a sequence of the ten wired channels takes 70 us at 10 bits, 60 us at 8. The model samples a
sequence's channels at the frame's instant (70 us is far inside the sim's frame) and refuses a frame
period the sequence does not fit in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from harness.frames import AN_NAMES, AN_WIRED, ATD_CHANNELS

CHANNELS = ATD_CHANNELS
RESOLUTIONS = (8, 10)  # ATDCTL4 SRES8 = 1 or 0
FULL_SCALE = 1023  # of the 10-bit mode, the scale the firmware's sums are kept in
ATD_CLOCK_HZ = 2_000_000  # the ATD clock's highest, 40 MHz bus / (2 (PRS + 1)) with PRS = 9
SAMPLE_CLOCKS = 2 + 2  # the first sample phase and the final sample period (SMP = 00)


def check_bits(bits: int) -> int:
    """The ATD's resolution, refused outside the two the S12 ATD has."""
    if isinstance(bits, bool) or bits not in RESOLUTIONS:
        raise ValueError(f"the MC9S12XDP512's ATD converts 8 or 10 bits (ATDCTL4 SRES8), not {bits!r}")
    return bits


def conversion_us(bits: int) -> float:
    """One n-bit conversion: NCONV = 4 + n ATD clocks (14 at 10 bits, 12 at 8)."""
    return (SAMPLE_CLOCKS + check_bits(bits)) * 1e6 / ATD_CLOCK_HZ


# the wired inputs by name (AN0-AN2 gyro rates, AN3-AN5 their temperatures, AN6-AN8 accelerometers, AN9
# the battery), from the board's wiring in harness.frames
CHANNEL_MAP: dict[str, int] = {name: ch for ch, name in enumerate(AN_NAMES[:AN_WIRED])}


@dataclass
class Atd:
    """Both ATD blocks as one 16-channel converter with result registers."""

    vrl: float = 0.0
    vrh: float = 5.0
    bits: int = 10
    results: np.ndarray = field(default_factory=lambda: np.zeros(CHANNELS, dtype=np.int64))
    clipped: int = 0  # conversions whose input lay outside [VRL, VRH]
    steps: int = field(init=False)
    full_scale: int = field(init=False)
    align: int = field(init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.vrl) and math.isfinite(self.vrh) and self.vrh > self.vrl):
            raise ValueError(f"need VRH > VRL, got VRL {self.vrl} V, VRH {self.vrh} V")
        check_bits(self.bits)
        self.steps = 1 << self.bits
        self.full_scale = self.steps - 1
        # the sums are kept in the 10-bit scale: an 8-bit result goes in shifted two left (two ASLD)
        self.align = 10 - self.bits

    def sequence_us(self, length: int) -> float:
        """A conversion sequence of `length` channels, one after another."""
        return length * conversion_us(self.bits)

    def code(self, volts: float) -> int:
        """One conversion. A non-finite input (a broken wire in the model) reads as VRL and is counted."""
        if not math.isfinite(volts):
            self.clipped += 1
            return 0
        if volts < self.vrl or volts > self.vrh:
            self.clipped += 1
        v = min(max(volts, self.vrl), self.vrh)
        return min(self.full_scale, math.floor(self.steps * (v - self.vrl) / (self.vrh - self.vrl) + 0.5))

    def convert(self, volts: Sequence[float] | np.ndarray, length: int = CHANNELS,
                sums: np.ndarray | None = None) -> np.ndarray:
        """A conversion sequence of `length` channels from AN0 into the result registers (ATDCTL3's
        sequence length), each by the transfer function of `code`; with `sums`, each result is also added
        to it in the 10-bit scale (the sequence-complete ISR's accumulation). Compiled: this runs at the
        sim's frame rate per channel."""
        if len(volts) != CHANNELS:
            raise ValueError(f"the ATD samples {CHANNELS} channels, got {len(volts)} voltages")
        if not (1 <= length <= CHANNELS):
            raise ValueError(f"a conversion sequence is 1 to {CHANNELS} channels long, got {length}")
        v = np.asarray(volts, dtype=np.float64)
        self.clipped += _sequence(v, length, self.vrl, self.vrh, self.bits, self.results,
                                  _NO_SUMS if sums is None else sums)
        return self.results

    def convert_rows(self, volts: np.ndarray, length: int, sums: np.ndarray) -> np.ndarray:
        """Several conversion sequences in order, one a row of `volts` (n x 16), in one call: each as
        `convert` with `sums`; the result registers hold the last."""
        if volts.ndim != 2 or volts.shape[1] != CHANNELS:
            raise ValueError(f"the ATD samples {CHANNELS} channels, got an array of shape {volts.shape}")
        if not (1 <= length <= CHANNELS):
            raise ValueError(f"a conversion sequence is 1 to {CHANNELS} channels long, got {length}")
        self.clipped += _sequences(volts, length, self.vrl, self.vrh, self.bits, self.results, sums)
        return self.results

    def read(self, name: str) -> int:
        return int(self.results[CHANNEL_MAP[name]])

    @property
    def lsb_volts(self) -> float:
        return (self.vrh - self.vrl) / self.steps


_NO_SUMS = np.zeros(0, dtype=np.int64)


@njit(cache=True)
def _sequence(volts: np.ndarray, length: int, lo: float, hi: float, bits: int, results: np.ndarray,
              sums: np.ndarray) -> int:
    """`Atd.convert`'s conversions (`Atd.code` for each input) at `bits`; returns how many were clipped."""
    top = (1 << bits) - 1
    k = (1 << bits) / (hi - lo)
    align = 10 - bits
    clipped = 0
    add = sums.shape[0] > 0
    for i in range(length):
        v = volts[i]
        if lo <= v <= hi:
            c = int(k * (v - lo) + 0.5)
            if c > top:
                c = top
        else:  # outside the rails, or not finite (a broken wire reads VRL): clipped, and counted
            clipped += 1
            c = top if v > hi and math.isfinite(v) else 0
        results[i] = c
        if add:
            sums[i] += c << align
    return clipped


@njit(cache=True)
def _sequences(volts: np.ndarray, length: int, lo: float, hi: float, bits: int, results: np.ndarray,
               sums: np.ndarray) -> int:
    """`_sequence` on each row of volts, in order."""
    clipped = 0
    for r in range(volts.shape[0]):
        clipped += _sequence(volts[r], length, lo, hi, bits, results, sums)
    return clipped
