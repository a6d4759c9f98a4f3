"""The periodic interrupt timer (S12PIT24B4CV1) channel 0 and the task schedule it drives.

PIT channel 0 counts micro time base 0: an 8-bit down-counter reloaded from PITMTLD0 divides the bus clock,
a 16-bit down-counter reloaded from PITLD0 counts its underflows, and the time-out period is
(PITMTLD0 + 1)(PITLD0 + 1) / f_bus (max 256 * 65536 / 40 MHz = 419.43 ms). Timeouts are computed from
their index in whole bus cycles, timeout i at start + (i + 1) * period, so none drifts however long the
flight. By default the first timeout comes one period after enable (the counters load on enable);
`phase_us` shifts every timeout (a negative phase of up to one period makes tick 0 fire sooner, down to
the enable instant, as if the timer had been started earlier). Only channel 0 is modelled; the firmware
needs one tick. Reloading while the timer runs is refused: the firmware configures it once at boot.

The schedule: the inner loop runs on every 20 ms tick (50 Hz, PITMTLD0 = 15, PITLD0 = 49999 at 40 MHz;
another rate with `--inner-hz`), the outer loop on ticks 0, 10, 20, ... (5 Hz) and before the inner loop,
so the inner loop of that tick already tracks the outer loop's new reference.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction

from firmware_model.chip.mcu import BUS_HZ

MTLD_MAX = 0xFF
LD_MAX = 0xFFFF
TICK_US = 20_000
INNER_LOOP = "inner_loop"
OUTER_LOOP = "outer_loop"


class Pit:
    """PIT channel 0 on micro time base 0, with the time-outs reported by index."""

    def __init__(self, bus_hz: int = BUS_HZ) -> None:
        if isinstance(bus_hz, bool) or not isinstance(bus_hz, int) or bus_hz <= 0:
            raise ValueError(f"bus clock must be a positive whole number of Hz, got {bus_hz!r}")
        self.bus_hz = bus_hz
        self.PITMTLD0 = 0  # reset values
        self.PITLD0 = 0
        self._period = 1  # bus cycles a time-out: of the load registers, set when they are loaded
        self.enabled = False
        self._start = 0  # bus cycle of the (virtual) load; timeout i at _start + (i + 1) * period
        self._last = 0  # bus cycle up to which timeouts were reported

    @property
    def period_cycles(self) -> int:
        return self._period

    @property
    def period_us(self) -> Fraction:
        return Fraction(self.period_cycles * 1_000_000, self.bus_hz)

    def _cycle(self, t_us: int) -> int:
        return t_us * self.bus_hz // 1_000_000

    def load(self, PITMTLD0: int, PITLD0: int) -> None:
        """Write both load registers (8-bit micro timer, 16-bit timer)."""
        if self.enabled:
            raise ValueError("disable the PIT before reloading it")
        for name, v, top in (("PITMTLD0", PITMTLD0, MTLD_MAX), ("PITLD0", PITLD0, LD_MAX)):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= top:
                raise ValueError(f"{name} holds 0..{top}, got {v!r}")
        self.PITMTLD0, self.PITLD0 = PITMTLD0, PITLD0
        self._period = (PITMTLD0 + 1) * (PITLD0 + 1)

    def configure(self, period_us: int) -> tuple[int, int]:
        """Load the registers for exactly period_us and return (PITMTLD0, PITLD0).

        Of the exact factorisations the smallest micro-timer divisor is taken, so PITCNT counts in the
        finest steps. A period no register pair gives exactly is refused, naming the closest one.
        """
        if isinstance(period_us, bool) or not isinstance(period_us, int) or period_us <= 0:
            raise ValueError(f"PIT period must be a positive whole number of us, got {period_us!r}")
        want = Fraction(period_us * self.bus_hz, 1_000_000)
        if want.denominator == 1:
            n = want.numerator
            for m in range(1, MTLD_MAX + 2):
                if n % m == 0 and n // m <= LD_MAX + 1:
                    self.load(m - 1, n // m - 1)
                    return self.PITMTLD0, self.PITLD0
        best = min(((m, min(max(round(want / m), 1), LD_MAX + 1)) for m in range(1, MTLD_MAX + 2)),
                   key=lambda ml: abs(ml[0] * ml[1] - want))
        best_us = float(Fraction(best[0] * best[1] * 1_000_000, self.bus_hz))
        raise ValueError(f"no PITMTLD0/PITLD0 gives {period_us} us at {self.bus_hz / 1e6:g} MHz; the closest "
                         f"is {best_us:.6f} us (PITMTLD0 {best[0] - 1}, PITLD0 {best[1] - 1})")

    def enable(self, t_us: int, phase_us: int = 0) -> None:
        """Start counting at t_us; timeout i then falls at t_us + phase_us + (i + 1) * period.

        phase_us = -period puts tick 0 at the enable instant itself (an expired(t_us) call reports it).
        """
        if -phase_us > self.period_us:
            raise ValueError(f"phase {phase_us} us would put the first timeout before the enable time")
        self.enabled = True
        self._start = self._cycle(t_us) + phase_us * self.bus_hz // 1_000_000
        self._last = self._cycle(t_us) - 1

    def disable(self) -> None:
        self.enabled = False

    def _count_by(self, cyc: int) -> int:
        """How many timeouts fell at or before bus cycle cyc."""
        return max(0, (cyc - self._start) // self._period)

    def timeout_us(self, i: int) -> int:
        """The first whole microsecond at which timeout i has happened."""
        cyc = self._start + (i + 1) * self._period
        return -(-cyc * 1_000_000 // self.bus_hz)

    def next_timeout_us(self, t_us: int) -> int:
        """The first timeout after t_us (the next tick), in whole microseconds."""
        return self.timeout_us(self._count_by(self._cycle(t_us)))

    def expired(self, t_us: int) -> list[int]:
        """Indices of the timeouts in (previous call, t_us], in order; empty while disabled."""
        cyc = self._cycle(t_us)
        if cyc < self._last:
            raise ValueError(f"PIT time went backwards (to {t_us} us)")
        first, self._last = self._last, cyc
        if not self.enabled:
            return []
        return list(range(self._count_by(first), self._count_by(cyc)))


@dataclass(frozen=True)
class PeriodicTask:
    """A task that runs on the PIT ticks with tick % every == phase."""

    name: str
    every: int = 1
    phase: int = 0

    def __post_init__(self) -> None:
        if self.every < 1 or not 0 <= self.phase < self.every:
            raise ValueError(f"task {self.name!r}: need every >= 1 and 0 <= phase < every, "
                             f"got every {self.every}, phase {self.phase}")

    def runs_on(self, tick: int) -> bool:
        return tick % self.every == self.phase


def _default_tasks() -> tuple[PeriodicTask, ...]:
    return (PeriodicTask(OUTER_LOOP, every=10), PeriodicTask(INNER_LOOP, every=1))


@dataclass(frozen=True)
class TaskSchedule:
    """Which tasks a PIT tick runs, in the order they run (the order of `tasks`)."""

    tasks: tuple[PeriodicTask, ...] = field(default_factory=_default_tasks)
    tick_us: int = TICK_US

    def __post_init__(self) -> None:
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"task names must be unique, got {names}")
        if self.tick_us <= 0:
            raise ValueError(f"tick must be positive, got {self.tick_us} us")

    def due(self, tick: int) -> list[str]:
        """The tasks tick `tick` runs, in order."""
        if tick < 0:
            raise ValueError(f"tick index must be >= 0, got {tick}")
        return [t.name for t in self.tasks if t.runs_on(tick)]

    def dispatch(self, ticks: Iterable[int]) -> list[tuple[int, str]]:
        """(tick, task) in run order for the ticks a Pit reported."""
        return [(k, name) for k in ticks for name in self.due(k)]

    def rate_hz(self, name: str) -> float:
        for t in self.tasks:
            if t.name == name:
                return 1e6 / (self.tick_us * t.every)
        raise KeyError(name)
