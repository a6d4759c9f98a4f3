"""Logs, plots and phases: a tlog recorded, its CSV and plot, and the marks the summary splits it by.

Reading and drawing a long log is slow, so it runs beside the links, which must go on being read.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from groundstation import record
from groundstation.commands.base import Base, Command, CommandError, UsageError, number

T = TypeVar("T")
PHASE_NAME = re.compile(r"[A-Za-z0-9_+.\-]{1,24}")  # one ASCII word: it is a mark in the log


class Logs(Base):
    def c_log(self, a: list[str]) -> str:
        if not a:
            raise UsageError("start FILE or stop")
        sub = a[0].lower()
        if self.log_locked and sub in ("start", "stop"):
            raise CommandError("this run keeps its own log (quadsitl fly): phases mark it")
        if sub == "start":
            self._argc(a[1:], 1)
            path = Path(a[1])
            if not path.name:
                raise CommandError(f"{a[1]} is not a file name")
            if path.exists():
                raise CommandError(f"{path} exists: logs are not overwritten, give another name")
            try:
                self.st.start_log(path)
            except RuntimeError as e:
                raise CommandError(str(e)) from None
            except OSError as e:
                raise CommandError(f"cannot write {path}: {e.strerror}") from None
            return f"logging to {path}"
        if sub == "stop":
            self._argc(a[1:], 0)
            done = self.st.stop_log()
            if done is None:
                raise CommandError("no log is being written")
            return self._export(done)
        raise UsageError(f"unknown log command '{a[0]}'")

    def c_plot(self, a: list[str]) -> str:
        if not a or len(a) not in (1, 3) or (len(a) == 3 and a[1] != "--out"):
            raise UsageError("a LOG, and optionally --out PNG")
        log = Path(a[0])
        if len(a) == 3 and Path(a[2]).suffix.lower() != ".png":
            raise UsageError(f"the plot is a PNG: --out {a[2]} should end in .png")
        if not log.is_file():
            raise CommandError(f"{log} is not a file" if log.exists() else f"no file {log}")
        if self.st.log is not None and self.st.log.path.resolve() == log.resolve():
            raise CommandError(f"{log} is still being written: `log stop` first")
        out = Path(a[2]) if len(a) == 3 else log.with_suffix(".png")
        from groundstation.plot import plot

        rec = self._background(lambda: record.load(log), f"cannot read {log}")
        if not len(rec.pos):
            raise CommandError(f"{log} has no position telemetry to plot")
        self._background(lambda: plot(rec, out, title=str(log)), f"cannot write {out}")
        return f"plot: {out}"

    def _export(self, path: Path) -> str:
        """The CSV beside a finished tlog (its name with .csv)."""
        csv = path.with_suffix(".csv") if path.suffix != ".csv" else path.with_name(path.name + ".csv")
        rec = self._background(lambda: record.load(path), f"cannot read {path}")
        self._background(lambda: rec.write_csv(csv), f"the log {path} is kept, but its CSV cannot be "
                                                     f"written to {csv}")
        return f"log stopped: {path} ({len(rec.pos)} position samples), CSV {csv}"

    def _background(self, work: Callable[[], T], failure: str) -> T:
        """Slow work (reading a long log, drawing) in a thread while this one keeps both links read and
        the heartbeat going: the vehicle's GCS failsafe must not see a silent ground station."""
        box: list[Any] = []

        def run() -> None:
            try:
                box.append((True, work()))
            except Exception as e:  # handed back to the command's thread
                box.append((False, e))

        t = threading.Thread(target=run, daemon=True)
        t.start()
        while t.is_alive():
            self.st.pump(0.05)
        ok, value = box[0]
        if not ok:
            e = value
            why = e.strerror if isinstance(e, OSError) and e.strerror else f"{type(e).__name__}: {e}"
            raise CommandError(f"{failure}: {why}")
        return value  # type: ignore[no-any-return]

    def c_phase(self, a: list[str]) -> str:
        self._argc(a, 1, 3)
        if a[0] == "end":
            self._argc(a, 1)
            self.st.mark("end")
            return "phase ended"
        settle = 0.0
        if len(a) == 3:
            if a[1] != "settle":
                raise UsageError(f"expected 'settle S', got '{a[1]}'")
            settle = number(a[2], "settle S")
        elif len(a) == 2:
            raise UsageError("expected 'settle S'")
        if not PHASE_NAME.fullmatch(a[0]) or a[0] == "end":
            raise UsageError(f"NAME is one word of at most 24 letters, digits and _+-., got '{a[0]}'")
        if settle < 0:
            raise UsageError("settle S must be at least 0")
        t = f" at t {self.st.vtime:.1f} s" if not math.isnan(self.st.vtime) else ""
        if self.st.log is None:  # a script run without a log still runs
            return f"phase {a[0]}{t} (not logging: the phase is not recorded)"
        self.st.mark(record.phase_mark(a[0], settle))
        return f"phase {a[0]}{t}"


COMMANDS: tuple[Command[Logs], ...] = (
    Command("log", Logs.c_log, "log start FILE | stop",
            "record a tlog (MAVProxy's format) to a new FILE; stop also writes its CSV (the name with .csv)",
            ("start", "stop")),
    Command("plot", Logs.c_plot, "plot LOG [--out PNG]",
            "draw a tlog: position error, max |w| and |p|, PWM, link; wind periods shaded"),
    Command("phase", Logs.c_phase, "phase NAME [settle S] | phase end",
            "mark the start of a phase in the log (for the summary); its first S seconds are not in the RMS"),
)
