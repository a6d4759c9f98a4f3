"""The firmware's ESC driver: the four motors' RC pulses, set up and written through the PWM module's
registers only (the chip's model is `firmware_model.chip.pwm`; this is code that runs on it)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_model.chip.pwm import PAIR_NAMES, PAIRS, Pwm


@dataclass(frozen=True)
class EscConfig:
    """The ESC frame as set up: clock, period in counts, the actual frame rate and the pulse resolution."""

    clock_hz: float
    period_counts: int
    frame_hz: float
    lsb_us: float


class EscDriver:
    """Firmware driver: four concatenated 16-bit channels as RC ESC outputs, through register writes only.

    Default: 400 Hz frames on clock A = B = 40 MHz / 2^3 = 5 MHz, so PWMPERxy = 12500 counts, one count is
    0.2 us, and 1000-2000 us (zero to full throttle) is PWMDTYxy 5000-10000. Left aligned, PPOL 1, so the
    duty register is the high time.
    """

    def __init__(self, pwm: Pwm) -> None:
        self.pwm = pwm
        self.config: EscConfig | None = None

    def configure_esc(self, frame_hz: float = 400.0, prescaler_exp: int = 3, initial_us: float = 1000.0,
                      max_pulse_us: float = 2000.0, t_us: int | None = None) -> EscConfig:
        """Set up all four outputs and start them together from a clean count.

        Refuses (ValueError) a prescaler outside 0..7, a frame whose period does not fit the 16-bit PWMPERxy,
        and a frame shorter than the full-throttle pulse max_pulse_us.
        """
        e = prescaler_exp
        if isinstance(e, bool) or not isinstance(e, int) or not 0 <= e <= 7:
            raise ValueError(f"prescaler_exp is PWMPRCLK's 3-bit PCKA/PCKB field, 0..7, got {e!r}")
        if not (math.isfinite(frame_hz) and frame_hz > 0):
            raise ValueError(f"frame rate must be a positive number of Hz, got {frame_hz!r}")
        bus = self.pwm.bus_hz
        clock = bus / (1 << prescaler_exp)
        counts = math.floor(clock / frame_hz + 0.5)
        if counts > 0xFFFF:
            fits = [e for e in range(8) if bus / (1 << e) / frame_hz + 0.5 < 0x10000]
            hint = f"use prescaler_exp >= {fits[0]}" if fits else "no prescaler reaches it"
            raise ValueError(f"a {frame_hz:g} Hz frame at {clock / 1e6:g} MHz needs {counts} counts, more "
                             f"than the 16-bit PWMPER's 65535; {hint}")
        if counts < 1:
            raise ValueError(f"a {frame_hz:g} Hz frame is shorter than one {clock / 1e6:g} MHz clock period")
        period_us = counts / clock * 1e6
        if period_us < max_pulse_us:
            raise ValueError(f"a {frame_hz:g} Hz frame ({period_us:g} us) is shorter than the "
                             f"{max_pulse_us:g} us full-throttle pulse")
        w = self.pwm.write_reg
        if t_us is not None:
            self.pwm.advance(t_us)
        w("PWME", 0)
        w("PWMCTL", 0xF0)  # CON01, CON23, CON45, CON67
        w("PWMPRCLK", prescaler_exp << 4 | prescaler_exp)
        w("PWMCLK", 0)  # clocks A and B, not the scaled SA/SB
        w("PWMPOL", 0xFF)  # high at the start of the period: the duty register is the pulse width
        w("PWMCAE", 0)  # left aligned
        self.config = EscConfig(clock, counts, clock / counts, 1e6 / clock)
        for pair in PAIR_NAMES:
            w(f"PWMPER{pair}", counts)
        for k in range(PAIRS):
            self.set_pulse_us(k, initial_us)
        for pair in PAIR_NAMES:
            w(f"PWMCNT{pair}", 0)
        w("PWME", 0xAA)  # the odd (low-byte) channel enables a concatenated pair
        return self.config

    def set_pulse_us(self, ch16: int, us: float, t_us: int | None = None) -> int:
        """Write output ch16's duty as the nearest whole clock period to `us`, saturating at 0 and the
        period; returns the count written. It reaches the pin at the end of the running frame."""
        if self.config is None:
            raise ValueError("configure_esc() first")
        if not math.isfinite(us):
            raise ValueError(f"pulse width must be finite, got {us!r}")
        Pwm.pin(ch16)
        counts = min(max(math.floor(us * self.config.clock_hz / 1e6 + 0.5), 0), self.config.period_counts)
        self.pwm.write_reg(f"PWMDTY{PAIR_NAMES[ch16]}", counts, t_us)
        return counts
