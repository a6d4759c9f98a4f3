"""What the firmware's tasks cost the CPU: the ATD interrupt's cycles, and every tick's cycles per task
(worst case and mean), booked by a compiled call so that the accounting costs the flight little."""

from __future__ import annotations

import numpy as np
from numba import njit

from firmware_model.chip.atd import check_bits
from harness.frames import AN_WIRED

TASKS = ("atd", "estimator", "outer+inner", "inner", "mixer")
ATD_SEQUENCE = AN_WIRED  # ATDCTL3 sequence length: AN0..AN9, the wired channels (AN10-15 are spare)
# the sequence-complete ISR: per channel a load, an add, an add with carry and a store; entry and RTI
ATD_ISR_CYCLES = ATD_SEQUENCE * (3 + 2 + 2 + 3) + 12
ATD_ALIGN_CYCLES = 2  # per channel at 8 bits: two ASLD put the result in the 10-bit scale of the sums


def atd_isr_cycles(bits: int) -> int:
    """The sequence-complete ISR's cycles at the ATD's resolution."""
    return ATD_ISR_CYCLES + (ATD_SEQUENCE * ATD_ALIGN_CYCLES if check_bits(bits) == 8 else 0)


_ROW = {task: i for i, task in enumerate(TASKS)}  # TaskStats' rows: one a task, then whole ticks
_ROW_ATD, _ROW_ESTIMATOR, _ROW_MIXER = _ROW["atd"], _ROW["estimator"], _ROW["mixer"]
_TICK_ROW = len(TASKS)
_WORST, _TOTAL, _RUNS = 0, 1, 2


@njit(cache=True)
def _book(rows: np.ndarray, i: int, cycles: int) -> None:
    if cycles > rows[i, _WORST]:
        rows[i, _WORST] = cycles
    rows[i, _TOTAL] += cycles
    rows[i, _RUNS] += 1


@njit(cache=True)
def _book_tick(rows: np.ndarray, atd: int, c_start: int, c0: int, c1: int, c_law: int, law_row: int,
               c_end: int) -> None:
    """A tick's bookings in one call: the ATD ISR's cost, the estimator (c0 to c1), the law (c1 to c_law,
    on its row; -1: it did not run, and the mixer starts at c1), the mixer (to c_end), the whole tick."""
    _book(rows, _ROW_ATD, atd)
    _book(rows, _ROW_ESTIMATOR, c1 - c0)
    if law_row >= 0:
        _book(rows, law_row, c_law - c1)
    _book(rows, _ROW_MIXER, c_end - c_law)
    _book(rows, _TICK_ROW, c_end - c_start)


class TaskStats:
    """Cycles per task per tick: worst case and mean (a row a task, then whole ticks: worst, total, runs;
    booked by a compiled call every tick)."""

    def __init__(self, atd_cycles: int = ATD_ISR_CYCLES) -> None:
        self.rows = np.zeros((len(TASKS) + 1, 3), dtype=np.int64)
        self.atd_cycles = atd_cycles  # the sequence-complete ISR's, the same every sample

    def add(self, task: str, cycles: int) -> None:
        _book(self.rows, _ROW[task], cycles)

    def add_tick(self, cycles: int) -> None:
        _book(self.rows, _TICK_ROW, cycles)

    def tick(self, c_start: int, c0: int, c1: int, c_law: int, law: str | None, c_end: int) -> None:
        """A tick from c_start to c_end: the ATD, the estimator from c0 to c1, the law's task (None: it did
        not run) to c_law, the mixer after it."""
        _book_tick(self.rows, self.atd_cycles, c_start, c0, c1, c_law, -1 if law is None else _ROW[law],
                   c_end)

    def _column(self, col: int) -> dict[str, int]:
        return {task: int(self.rows[i, col]) for i, task in enumerate(TASKS)}

    @property
    def worst(self) -> dict[str, int]:
        return self._column(_WORST)

    @property
    def total(self) -> dict[str, int]:
        return self._column(_TOTAL)

    @property
    def runs(self) -> dict[str, int]:
        return self._column(_RUNS)

    @property
    def tick_worst(self) -> int:
        return int(self.rows[_TICK_ROW, _WORST])

    @property
    def tick_total(self) -> int:
        return int(self.rows[_TICK_ROW, _TOTAL])

    @property
    def ticks(self) -> int:
        return int(self.rows[_TICK_ROW, _RUNS])
