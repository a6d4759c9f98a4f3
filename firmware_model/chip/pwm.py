"""The S12XPWM module of the MC9S12XDP512 (S12PWM8B8CV1): eight 8-bit channels, four 16-bit ESC outputs.

Register-level, so the firmware drives it as it would drive the chip and the sim sees the chip's resolution.
What the model keeps from the reference manual:

- Clocks: A = bus / 2^PCKA and B = bus / 2^PCKB (PWMPRCLK), SA = A / (2 PWMSCLA), SB = B / (2 PWMSCLB),
  PWMSCLx = 0 meaning 256. PWMCLK picks A or SA for channels 0, 1, 4, 5 and B or SB for 2, 3, 6, 7.
- Left aligned (PWMCAE bit 0): period PER clock periods, duty DTY. Centre aligned: 2 PER and 2 DTY.
  PWMPOL 1: high at the start of the period, low after DTY; 0: the reverse. Boundary cases: DTY >= PER is a
  constant level (100 % high with PPOL 1), DTY 0 the other constant level, PER 0 "no period": a constant level
  (high with PPOL 1) that carries no pulse; pulse_s and period_s report it as 0.
- PWMCTL CONxy joins channel x (high byte) and y = x + 1 (low byte) into a 16-bit channel; the odd channel's
  PWME, PPOL, PCLK and CAE bits rule it and its pin carries the output; the even channel's bits are ignored.
- Double buffering: PER and DTY writes to an enabled channel wait in a buffer until the running period ends
  (or the counter is written, or the channel is disabled); to a disabled channel they latch at once. Reads
  return the buffer, as on the chip.
- Counters count only while enabled and resume where they stopped (write PWMCNTx before PWME for a clean
  start, as the manual advises). The one-clock enable synchronisation is not modelled.

Model decisions: time is integer microseconds of firmware time and never goes backwards (ValueError);
counters run in whole bus cycles, so nothing drifts. PWMCAE and PWMCTL CONxy may only change while the
channels concerned are disabled (the manual says so; the model refuses instead of guessing). A clock
change on an enabled channel keeps its count and runs on at the new rate (the manual's "truncated or
stretched pulse"). A counter held beyond a new, shorter period restarts at 0 on enable. Writes to reserved
bits are ignored. Wait and freeze modes (PSWAI, PFRZ) are stored but have no effect.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from firmware_model.chip.mcu import BUS_HZ

CHANNELS = 8
PAIRS = 4

_CONTROL = ("PWME", "PWMPOL", "PWMCLK", "PWMPRCLK", "PWMCAE", "PWMCTL", "PWMSCLA", "PWMSCLB")
_MASK = {"PWMPRCLK": 0x77, "PWMCTL": 0xFC}  # bits 7 and 3 / bits 1 and 0 are reserved
_CLOCK_REGS = ("PWMCLK", "PWMPRCLK", "PWMSCLA", "PWMSCLB")
PAIR_NAMES = ("01", "23", "45", "67")  # the concatenated 16-bit pairs


class PwmRegisters(NamedTuple):
    """What a harness frame sends the sim for the four 16-bit outputs (pins PWM1, 3, 5, 7).

    duty and period are in clock periods of clock_hz, as the pin shows them: polarity, alignment and the
    boundary cases are applied, so duty / clock_hz is the high time and period / clock_hz the frame for any
    register setting (with the ESC setup they equal PWMDTYxy and PWMPERxy). A disabled output, or one with
    PER 0, has duty and period 0: no pulses, which an ESC takes as a lost signal.
    """

    duty: list[int]
    period: list[int]
    clock_hz: list[float]


def _register_table() -> dict[str, tuple[str, tuple[int, ...], int]]:
    """Every PWMCNT/PER/DTY name: (kind, channels, width), looked up once per access."""
    t: dict[str, tuple[str, tuple[int, ...], int]] = {}
    for kind in ("PWMCNT", "PWMPER", "PWMDTY"):
        for ch in range(CHANNELS):
            t[f"{kind}{ch}"] = (kind, (ch,), 8)
        for pair in PAIR_NAMES:
            t[f"{kind}{pair}"] = (kind, (int(pair[0]), int(pair[1])), 16)
    return t


_REGISTERS = _register_table()


@njit(cache=True)
def _period(hi: int, o: int, div: int, align: int, cyc: int, per_buf: np.ndarray, dty_buf: np.ndarray,
            per_lat: np.ndarray, dty_lat: np.ndarray, origin: np.ndarray, pending: np.ndarray,
            ) -> tuple[int, int, int, bool]:
    """(start cycle, PER, DTY, buffer latched on the way) of the period of enabled output o (its high byte
    in channel hi, -1 for an 8-bit output) running at cycle cyc: the double buffering's one rule. Pure, so
    queries about the future change nothing."""
    if hi >= 0:
        per, dty = per_lat[hi] << 8 | per_lat[o], dty_lat[hi] << 8 | dty_lat[o]
    else:
        per, dty = per_lat[o], dty_lat[o]
    p = max(per * align, 1) * div  # a PER of 0 restarts on every tick
    start = origin[o]
    latched = pending[o] and cyc >= start + p
    if latched:
        start += p
        if hi >= 0:
            per, dty = per_buf[hi] << 8 | per_buf[o], dty_buf[hi] << 8 | dty_buf[o]
        else:
            per, dty = per_buf[o], dty_buf[o]
        p = max(per * align, 1) * div
    start += (cyc - start) // p * p
    return start, per, dty, latched


@njit(cache=True)
def _word_writes(vals: np.ndarray, cyc: int, word16: np.ndarray, buf: np.ndarray, per_buf: np.ndarray,
                 dty_buf: np.ndarray, per_lat: np.ndarray, dty_lat: np.ndarray, origin: np.ndarray,
                 pending: np.ndarray) -> int:
    """The word writes of `Pwm.write_words` into `buf` (per_buf or dty_buf) while each goes to an enabled
    16-bit output with a 16-bit value: what `_write_bytes` does for its two bytes. Returns how many pairs
    it wrote; the caller writes the rest (or refuses the value) the general way."""
    for k in range(vals.shape[0]):
        v = vals[k]
        hi, o = word16[k, 0], word16[k, 1]
        if hi < 0 or v < 0 or v > 0xFFFF:
            return k
        start, _, _, latched = _period(hi, o, word16[k, 2], word16[k, 3], cyc, per_buf, dty_buf, per_lat,
                                       dty_lat, origin, pending)
        if latched:  # the running period ended: the buffer latched then
            per_lat[hi], dty_lat[hi] = per_buf[hi], dty_buf[hi]
            per_lat[o], dty_lat[o] = per_buf[o], dty_buf[o]
        origin[o] = start
        buf[hi], buf[o] = v >> 8, v & 0xFF
        pending[o] = True
    return len(vals)


@njit(cache=True)
def _word_writes_latch(vals: np.ndarray, cyc: int, at: int, word16: np.ndarray, per_buf: np.ndarray,
                       dty_buf: np.ndarray, per_lat: np.ndarray, dty_lat: np.ndarray, origin: np.ndarray,
                       pending: np.ndarray) -> int:
    """The four duty words of `_word_writes` at cycle cyc, then the end of output 01's period running at
    cycle `at`: the bus cycle from which they are on its pin (`Pwm.next_latch_us`). -1, having written
    nothing, unless every pair is an enabled 16-bit output and every value a 16-bit word."""
    for k in range(4):
        if word16[k, 0] < 0 or vals[k] < 0 or vals[k] > 0xFFFF:
            return -1
    _word_writes(vals, cyc, word16, dty_buf, per_buf, dty_buf, per_lat, dty_lat, origin, pending)
    start, per, _, _ = _period(word16[0, 0], word16[0, 1], word16[0, 2], word16[0, 3], at, per_buf, dty_buf,
                               per_lat, dty_lat, origin, pending)
    return int(start + max(1, per * word16[0, 3]) * word16[0, 2])


def _check_byte(name: str, value: int, bits: int = 8) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < (1 << bits):
        raise ValueError(f"{name} is a {bits}-bit register, got {value!r}")
    return value


class Pwm:
    """The eight-channel PWM block with its double-buffered period and duty registers."""

    def __init__(self, bus_hz: int = BUS_HZ) -> None:
        if isinstance(bus_hz, bool) or not isinstance(bus_hz, int) or bus_hz <= 0:
            raise ValueError(f"bus clock must be a positive whole number of Hz, got {bus_hz!r}")
        self.bus_hz = bus_hz
        self.now_us = 0
        self._ctl = dict.fromkeys(_CONTROL, 0)
        # the registers' buffers and latches as arrays, which the compiled word writes take as they are
        self._per_buf = np.full(CHANNELS, 0xFF, dtype=np.int64)  # reset value of PWMPERx and PWMDTYx: 0xFF
        self._dty_buf = np.full(CHANNELS, 0xFF, dtype=np.int64)
        self._per_lat = np.full(CHANNELS, 0xFF, dtype=np.int64)
        self._dty_lat = np.full(CHANNELS, 0xFF, dtype=np.int64)
        # per output (indexed by the channel whose control bits rule it): start of the running period in
        # bus cycles while enabled, counter ticks into the period while disabled, a buffered write waiting
        self._origin = np.zeros(CHANNELS, dtype=np.int64)
        self._held = [0] * CHANNELS
        self._pending = np.zeros(CHANNELS, dtype=np.bool_)
        # derived from the control registers, recomputed when one is written: per output its register
        # bytes, bus cycles per clock tick and 2 if centre aligned else 1; per channel its owner; per
        # output whether it is enabled
        self._geo: list[tuple[tuple[int, ...], int, int]] = []
        self._own: list[int] = []
        self._en: list[bool] = []
        self._word16 = np.full((PAIRS, 4), -1, dtype=np.int64)
        self._derive()

    # --- time -------------------------------------------------------------------------------------------

    def advance(self, t_us: int) -> None:
        """Move the firmware clock on; the counters keep running by themselves."""
        if t_us < self.now_us:
            raise ValueError(f"firmware time went backwards ({t_us} us < {self.now_us} us)")
        self.now_us = t_us

    def _cycle(self, t_us: int | None) -> int:
        t = self.now_us if t_us is None else t_us
        if t < self.now_us:
            raise ValueError(f"t_us {t} lies before the model's time {self.now_us} us")
        return t * self.bus_hz // 1_000_000

    def _us_ceil(self, cycle: int) -> int:
        return -(-cycle * 1_000_000 // self.bus_hz)

    # --- channel geometry -------------------------------------------------------------------------------

    def _concat(self, pair: int) -> bool:
        return bool(self._ctl["PWMCTL"] >> (4 + pair) & 1)

    def _owner(self, ch: int) -> int:
        """The output whose control bits govern channel ch."""
        return ch | 1 if self._concat(ch // 2) else ch

    def _outputs(self) -> list[int]:
        return [o for k in range(PAIRS) for o in ((2 * k + 1,) if self._concat(k) else (2 * k, 2 * k + 1))]

    def _bit(self, reg: str, o: int) -> int:
        return self._ctl[reg] >> o & 1

    def _enabled(self, o: int) -> bool:
        return bool(self._bit("PWME", o))

    def _div(self, o: int, ctl: dict[str, int] | None = None) -> int:
        """Bus cycles per tick of the clock that output o selects."""
        c = self._ctl if ctl is None else ctl
        b = o in (2, 3, 6, 7)
        exp = c["PWMPRCLK"] >> (4 if b else 0) & 7
        div = 1 << exp
        if c["PWMCLK"] >> o & 1:
            scl = c["PWMSCLB" if b else "PWMSCLA"] or 256
            div *= 2 * scl
        return div

    def _bytes_of(self, o: int) -> tuple[int, ...]:
        return self._geom(o)[0]

    def _geom(self, o: int) -> tuple[tuple[int, ...], int, int]:
        return self._geo[o]

    def _derive(self) -> None:
        self._geo = [((o - 1, o) if o & 1 and self._concat(o // 2) else (o,), self._div(o),
                      2 if self._bit("PWMCAE", o) else 1) for o in range(CHANNELS)]
        self._own = [self._owner(ch) for ch in range(CHANNELS)]
        self._en = [self._enabled(o) for o in range(CHANNELS)]
        # per pair: (high channel, output, cycles per tick, alignment factor: 2 centre aligned) where it is
        # an enabled 16-bit output (the ESCs'), the compiled word writes' path; else -1s
        none = (-1, -1, -1, -1)
        self._word16 = np.array([(2 * k, 2 * k + 1, self._geo[2 * k + 1][1], self._geo[2 * k + 1][2])
                                 if self._own[2 * k] == 2 * k + 1 and self._en[2 * k + 1] else none
                                 for k in range(PAIRS)], dtype=np.int64)

    def _value(self, regs: np.ndarray, o: int) -> int:
        b = self._geom(o)[0]
        return int(regs[b[0]] << 8 | regs[b[1]] if len(b) == 2 else regs[b[0]])

    def _ticks(self, o: int, per: int) -> int:
        """Counter ticks in one period (a PER of 0 restarts on every tick)."""
        return max(1, per * (2 if self._bit("PWMCAE", o) else 1))

    # --- the running period -----------------------------------------------------------------------------

    def _view(self, o: int, cyc: int) -> tuple[int, int, int, bool]:
        """(start cycle, PER, DTY, buffer latched on the way) of the period of enabled output o running at
        cycle cyc (`_period`); pure, so queries about the future change nothing."""
        b, div, k = self._geo[o]
        return _period(b[0] if len(b) == 2 else -1, o, div, k, cyc, self._per_buf, self._dty_buf,
                       self._per_lat, self._dty_lat, self._origin, self._pending)

    def _latch(self, o: int) -> None:
        for ch in self._bytes_of(o):
            self._per_lat[ch], self._dty_lat[ch] = self._per_buf[ch], self._dty_buf[ch]
        self._pending[o] = False

    def _settle(self, o: int, cyc: int) -> None:
        """Bring output o's state to cycle cyc before a write changes it."""
        if self._enabled(o):
            origin, _, _, latched = self._view(o, cyc)
            if latched:
                self._latch(o)
            self._origin[o] = origin

    def _settle_all(self, cyc: int) -> None:
        for o in self._outputs():
            self._settle(o, cyc)

    # --- register access --------------------------------------------------------------------------------

    def write_reg(self, name: str, value: int, t_us: int | None = None) -> None:
        """Write a register as the CPU would, at t_us (default: the model's time).

        Names are the reference manual's: PWME ... PWMSCLB, PWMCNTx, PWMPERx, PWMDTYx (x = 0..7), and the
        16-bit word accesses PWMCNTxy, PWMPERxy, PWMDTYxy (xy = 01, 23, 45, 67; high byte to channel x).
        """
        if t_us is not None:
            if t_us < self.now_us:
                raise ValueError(f"firmware time went backwards ({t_us} us < {self.now_us} us)")
            self.now_us = t_us
        cyc = self.now_us * self.bus_hz // 1_000_000
        if name in _CONTROL:
            self._write_control(name, _check_byte(name, value) & _MASK.get(name, 0xFF), cyc)
            return
        kind, chans, bits = self._parse(name)
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < (1 << bits):
            _check_byte(name, value, bits)  # raises with the message
        parts = (value >> 8, value & 0xFF) if bits == 16 else (value,)
        if kind == "PWMCNT":
            for o in dict.fromkeys(self._owner(ch) for ch in chans):
                self._latch(o)
                if self._enabled(o):
                    self._origin[o] = cyc
                else:
                    self._held[o] = 0
            return
        self._write_bytes(kind == "PWMPER", chans, parts, cyc)

    def write_words(self, kind: str, values: Sequence[int] | np.ndarray, t_us: int) -> None:
        """Word writes to PWM{kind}01, 23, 45 and 67 at one instant, in that order (kind "PER" or "DTY"):
        what four `write_reg` calls give, the time and the access checked once (the mixer's four duty
        stores of every tick, from its int64 duty array). Each value is checked as it is written: a bad one
        leaves the ones before it written."""
        if kind not in ("PER", "DTY") or len(values) != PAIRS:
            raise ValueError(f"write_words takes PER or DTY and {PAIRS} values, got {kind!r}, {values!r}")
        if t_us < self.now_us:
            raise ValueError(f"firmware time went backwards ({t_us} us < {self.now_us} us)")
        self.now_us = t_us
        cyc = t_us * self.bus_hz // 1_000_000
        per = kind == "PER"
        if isinstance(values, np.ndarray) and values.dtype == np.int64:
            vals = values
        else:  # not a register value (a bool, a float, out of range): -1, where the compiled writes stop
            vals = np.array([v if type(v) is int and 0 <= v <= 0xFFFF else -1 for v in list(values)],
                            dtype=np.int64)
        done = _word_writes(vals, cyc, self._word16, self._per_buf if per else self._dty_buf, self._per_buf,
                            self._dty_buf, self._per_lat, self._dty_lat, self._origin, self._pending)
        for k in range(done, PAIRS):  # not an enabled 16-bit output, or a value refused
            v = int(values[k]) if vals is values else values[k]  # (as write_reg takes it: an int)
            _check_byte(f"PWM{kind}{PAIR_NAMES[k]}", v, 16)  # raises with write_reg's message
            self._write_bytes(per, (2 * k, 2 * k + 1), (v >> 8, v & 0xFF), cyc)

    def write_words_latch(self, kind: str, values: Sequence[int] | np.ndarray, t_us: int, at_us: int) -> int:
        """`write_words` at t_us, then `next_latch_us(0, at_us)`: when words written by at_us (the write
        finishes after the CPU time of the tick) reach output 01's pin. One compiled call for the mixer's
        stores when every pair is an enabled 16-bit output."""
        if at_us < t_us:
            raise ValueError(f"the write cannot finish ({at_us} us) before it starts ({t_us} us)")
        if kind == "DTY" and t_us >= self.now_us and isinstance(values, np.ndarray) and \
                values.dtype == np.int64 and len(values) == PAIRS:
            self.now_us = t_us
            bus = self.bus_hz
            latch = _word_writes_latch(values, t_us * bus // 1_000_000, at_us * bus // 1_000_000,
                                       self._word16, self._per_buf, self._dty_buf, self._per_lat,
                                       self._dty_lat, self._origin, self._pending)
            if latch >= 0:
                return self._us_ceil(latch)
            # a pair the compiled writes do not take (nothing written): the general way
        self.write_words(kind, values, t_us)
        return self.next_latch_us(0, at_us)

    def _write_bytes(self, per: bool, chans: tuple[int, ...], parts: tuple[int, ...], cyc: int) -> None:
        """PER or DTY bytes into their channels' buffers (latched at once on a disabled output)."""
        buf, lat = (self._per_buf, self._per_lat) if per else (self._dty_buf, self._dty_lat)
        settled = -1
        for ch, byte in zip(chans, parts, strict=True):
            o = self._own[ch]
            if self._en[o]:
                if o != settled:  # both bytes of a 16-bit channel: one output, brought up to date once
                    origin, _, _, latched = self._view(o, cyc)
                    if latched:
                        self._latch(o)
                    self._origin[o] = origin
                    settled = o
                buf[ch] = byte
                self._pending[o] = True
            else:
                buf[ch] = lat[ch] = byte
                if per and self._value(self._per_buf, o) == 0:
                    self._held[o] = 0  # a PER of 0 written while disabled resets the counter

    def read_reg(self, name: str, t_us: int | None = None) -> int:
        """Read a register: PER and DTY read back the buffer (the last value written), PWMCNT the count."""
        if name in _CONTROL:
            return self._ctl[name]
        kind, chans, _ = self._parse(name)
        if kind == "PWMPER":
            return self._join(self._per_buf, chans)
        if kind == "PWMDTY":
            return self._join(self._dty_buf, chans)
        cyc = self._cycle(t_us)
        vals = []
        for ch in chans:
            o = self._owner(ch)
            cnt = self._counter(o, cyc)
            if o != ch:  # the even half of a 16-bit counter is its high byte
                cnt >>= 8
            elif len(self._bytes_of(o)) == 2:
                cnt &= 0xFF
            vals.append(cnt)
        return int(vals[0] if len(vals) == 1 else vals[0] << 8 | vals[1])

    def _counter(self, o: int, cyc: int) -> int:
        if self._enabled(o):
            origin, per, _, _ = self._view(o, cyc)
            ticks = (cyc - origin) // self._div(o)
        else:
            per = self._value(self._per_lat, o)
            ticks = self._held[o]
        if self._bit("PWMCAE", o) and ticks > per:
            ticks = 2 * per - ticks  # counting back down in the second half of a centre-aligned period
        return ticks

    @staticmethod
    def _join(regs: np.ndarray, chans: tuple[int, ...]) -> int:
        return int(regs[chans[0]] if len(chans) == 1 else regs[chans[0]] << 8 | regs[chans[1]])

    @staticmethod
    def _parse(name: str) -> tuple[str, tuple[int, ...], int]:
        r = _REGISTERS.get(name)
        if r is None:
            raise ValueError(f"no PWM register named {name!r}")
        return r

    def _write_control(self, name: str, value: int, cyc: int) -> None:
        old = self._ctl[name]
        self._settle_all(cyc)
        if name == "PWMCAE":
            for o in self._outputs():
                if (old ^ value) >> o & 1 and self._enabled(o):
                    raise ValueError(f"PWMCAE bit {o} may change only while channel {o} is disabled")
        elif name == "PWMCTL":
            for k in range(PAIRS):
                if (old ^ value) >> (4 + k) & 1:
                    if self._ctl["PWME"] >> (2 * k) & 3:
                        raise ValueError(f"CON{PAIR_NAMES[k]} may change only while PWM channels "
                                         f"{2 * k} and {2 * k + 1} are disabled")
                    for ch in (2 * k, 2 * k + 1):
                        self._held[ch], self._pending[ch] = 0, False
        elif name == "PWME":
            self._switch(old, value, cyc)
        elif name in _CLOCK_REGS:
            new = dict(self._ctl)
            new[name] = value
            for o in self._outputs():
                if self._enabled(o):
                    ticks = (cyc - self._origin[o]) // self._div(o)
                    self._origin[o] = cyc - ticks * self._div(o, new)
        self._ctl[name] = value
        self._derive()

    def _switch(self, old: int, new: int, cyc: int) -> None:
        for o in self._outputs():
            was, now = old >> o & 1, new >> o & 1
            if now and not was:
                held = self._held[o]
                if held >= self._ticks(o, self._value(self._per_lat, o)):
                    held = 0
                self._origin[o] = cyc - held * self._div(o)
            elif was and not now:
                self._held[o] = (cyc - self._origin[o]) // self._div(o)
                self._latch(o)

    # --- what the pins show -----------------------------------------------------------------------------

    @staticmethod
    def pin(ch16: int) -> int:
        """The odd channel that carries 16-bit output ch16 (ValueError outside 0..3)."""
        if isinstance(ch16, bool) or not isinstance(ch16, int) or not 0 <= ch16 < PAIRS:
            raise ValueError(f"16-bit PWM output must be 0..3 (pairs 01, 23, 45, 67), got {ch16!r}")
        return 2 * ch16 + 1

    def _wave(self, o: int, cyc: int) -> tuple[int, int]:
        """(high ticks, period ticks) of output o in the period running at cyc; (0, 0) if no waveform."""
        if not self._enabled(o):
            return 0, 0
        _, per, dty, _ = self._view(o, cyc)
        if per == 0:
            return 0, 0
        d = min(dty, per)
        high = d if self._bit("PWMPOL", o) else per - d
        k = 2 if self._bit("PWMCAE", o) else 1
        return high * k, per * k

    def pulse_s(self, ch16: int, t_us: int | None = None) -> float:
        """High time of 16-bit output ch16 (0..3 = pairs 01, 23, 45, 67) in the period running at t_us."""
        o = self.pin(ch16)
        return self._wave(o, self._cycle(t_us))[0] * self._div(o) / self.bus_hz

    def period_s(self, ch16: int, t_us: int | None = None) -> float:
        """Frame of output ch16 in the period running at t_us (0 for PER 0, which has no period)."""
        o = self.pin(ch16)
        return self._wave(o, self._cycle(t_us))[1] * self._div(o) / self.bus_hz

    def clock_hz(self, ch16: int) -> float:
        """The channel clock (A, SA, B or SB) that output ch16 counts."""
        return self.bus_hz / self._div(self.pin(ch16))

    def registers(self, t_us: int | None = None) -> PwmRegisters:
        """Duty, period and clock of the four 16-bit outputs as latched at t_us (default: now)."""
        cyc = self._cycle(t_us)
        waves = [self._wave(self.pin(k), cyc) for k in range(PAIRS)]
        return PwmRegisters([w[0] for w in waves], [w[1] for w in waves],
                            [self.clock_hz(k) for k in range(PAIRS)])

    def next_latch_us(self, ch16: int, t_us: int | None = None) -> int:
        """When a PER/DTY write made at t_us takes effect: at once if disabled, else at the period's end."""
        o = self.pin(ch16)
        t = self.now_us if t_us is None else t_us
        cyc = self._cycle(t)
        if not self._en[o]:
            return t
        origin, per, _, _ = self._view(o, cyc)
        _, div, k = self._geo[o]
        return self._us_ceil(origin + max(1, per * k) * div)  # `_ticks`, with the alignment derived once
