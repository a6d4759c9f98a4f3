"""The ATD converters of the MC9S12XDP512: sixteen 10-bit channels between VRL and VRH.

The ideal transfer function of the S12 ATD for 10-bit right-justified results: 1 LSB = (VRH - VRL) / 1024,
code transitions at odd half LSBs, so code = floor(1024 (V - VRL) / (VRH - VRL) + 1/2), held at 1023 for
the top one and a half LSB. Inputs are clipped to the rails (the pins' clamp diodes hold them there) and
counted. The channel map is the paper's Appendix A (`harness.frames.AN_NAMES`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from harness.frames import AN_NAMES, AN_WIRED, ATD_CHANNELS

CHANNELS = ATD_CHANNELS
FULL_SCALE = 1023
STEPS = 1024

# the wired inputs by name (AN0-AN2 gyro rates, AN3-AN5 their temperatures, AN6-AN8 accelerometers, AN9
# the battery), from the board's wiring in harness.frames
CHANNEL_MAP: dict[str, int] = {name: ch for ch, name in enumerate(AN_NAMES[:AN_WIRED])}


@dataclass
class Atd:
    """Both ATD blocks as one 16-channel converter with result registers."""

    vrl: float = 0.0
    vrh: float = 5.0
    results: np.ndarray = field(default_factory=lambda: np.zeros(CHANNELS, dtype=np.int64))
    clipped: int = 0  # conversions whose input lay outside [VRL, VRH]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.vrl) and math.isfinite(self.vrh) and self.vrh > self.vrl):
            raise ValueError(f"need VRH > VRL, got VRL {self.vrl} V, VRH {self.vrh} V")

    def code(self, volts: float) -> int:
        """One conversion. A non-finite input (a broken wire in the model) reads as VRL and is counted."""
        if not math.isfinite(volts):
            self.clipped += 1
            return 0
        if volts < self.vrl or volts > self.vrh:
            self.clipped += 1
        v = min(max(volts, self.vrl), self.vrh)
        return min(FULL_SCALE, math.floor(STEPS * (v - self.vrl) / (self.vrh - self.vrl) + 0.5))

    def convert(self, volts: Sequence[float] | np.ndarray, length: int = CHANNELS,
                sums: np.ndarray | None = None) -> np.ndarray:
        """A conversion sequence of `length` channels from AN0 into the result registers (ATDCTL3's
        sequence length), each by the transfer function of `code`; with `sums`, each result is also added
        to it (the sequence-complete ISR's accumulation). Compiled: this runs at 200 Hz per channel."""
        if len(volts) != CHANNELS:
            raise ValueError(f"the ATD samples {CHANNELS} channels, got {len(volts)} voltages")
        if not (1 <= length <= CHANNELS):
            raise ValueError(f"a conversion sequence is 1 to {CHANNELS} channels long, got {length}")
        v = np.asarray(volts, dtype=np.float64)
        self.clipped += _sequence(v, length, self.vrl, self.vrh, self.results,
                                  _NO_SUMS if sums is None else sums)
        return self.results

    def convert_rows(self, volts: np.ndarray, length: int, sums: np.ndarray) -> np.ndarray:
        """Several conversion sequences in order, one a row of `volts` (n x 16), in one call: each as
        `convert` with `sums`; the result registers hold the last."""
        if volts.ndim != 2 or volts.shape[1] != CHANNELS:
            raise ValueError(f"the ATD samples {CHANNELS} channels, got an array of shape {volts.shape}")
        if not (1 <= length <= CHANNELS):
            raise ValueError(f"a conversion sequence is 1 to {CHANNELS} channels long, got {length}")
        self.clipped += _sequences(volts, length, self.vrl, self.vrh, self.results, sums)
        return self.results

    def read(self, name: str) -> int:
        return int(self.results[CHANNEL_MAP[name]])

    @property
    def lsb_volts(self) -> float:
        return (self.vrh - self.vrl) / STEPS


_NO_SUMS = np.zeros(0, dtype=np.int64)


@njit(cache=True)
def _sequence(volts: np.ndarray, length: int, lo: float, hi: float, results: np.ndarray,
              sums: np.ndarray) -> int:
    """`Atd.convert`'s conversions (`Atd.code` for each input); returns how many were clipped."""
    k = STEPS / (hi - lo)
    clipped = 0
    add = sums.shape[0] > 0
    for i in range(length):
        v = volts[i]
        if lo <= v <= hi:
            c = int(k * (v - lo) + 0.5)
            if c > FULL_SCALE:
                c = FULL_SCALE
        else:  # outside the rails, or not finite (a broken wire reads VRL): clipped, and counted
            clipped += 1
            c = FULL_SCALE if v > hi and math.isfinite(v) else 0
        results[i] = c
        if add:
            sums[i] += c
    return clipped


@njit(cache=True)
def _sequences(volts: np.ndarray, length: int, lo: float, hi: float, results: np.ndarray,
               sums: np.ndarray) -> int:
    """`_sequence` on each row of volts, in order."""
    clipped = 0
    for r in range(volts.shape[0]):
        clipped += _sequence(volts[r], length, lo, hi, results, sums)
    return clipped
