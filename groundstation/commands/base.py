"""What every command family shares: the command record and table, the two errors, the dispatch of a
line and the helpers that send a command and put its answer in words.

The families are mixins over `Base`, so a handler is a method that the table names, and the helpers
several families use live here once.
"""

from __future__ import annotations

import logging
import math
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

from groundstation.link import Link, Reply
from groundstation.station import Station
from mavdialect import mavlink as ml
from mavdialect import modes
from mavdialect.wire import FlightState, result_name

log = logging.getLogger("quadsitl-gcs")
OK, FAILED, USAGE = 0, 1, 2
CUSTOM_MODE = float(ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
C = TypeVar("C", bound="Base", contravariant=True)  # the family whose method runs a command


class UsageError(Exception):
    """The line is wrong: the message says how, and the usage follows."""


class CommandError(Exception):
    """The command was understood but did not happen: the reason, in words."""


@dataclass(frozen=True)
class Command(Generic[C]):
    name: str
    run: Callable[[C, list[str]], str]  # the handler: its words after the name, its sentence
    usage: str
    help: str
    words: tuple[str, ...] = ()  # what the first argument may be, for tab completion


@dataclass(frozen=True)
class Table:
    """The package's one table, which the dispatch, `help` and Tab read."""

    commands: tuple[Command[Any], ...]  # in the order `help` lists them
    by_name: dict[str, Command[Any]]
    aliases: dict[str, str]
    families: tuple[tuple[str, tuple[Command[Any], ...]], ...]  # `help`'s headings and their commands


def refused(result: int, texts: list[str]) -> CommandError:
    """A refusal in words: the vehicle's MAV_RESULT, then its reason."""
    why = "; ".join(texts)
    return CommandError(result_name(result) + (f": {why}" if why else ""))


def number(s: str, what: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise UsageError(f"{what} must be a number, got '{s}'") from None
    if not math.isfinite(v):
        raise UsageError(f"{what} must be a finite number, got '{s}'")
    if abs(v) > 1e9:  # beyond any setting of this vehicle, and near float32's limits
        raise UsageError(f"{what} {s} is out of range")
    return v


class Base:
    """The command layer over a Station. `say` prints; `tty` says whether a person watches a terminal."""

    table: ClassVar[Table]  # set by the class that puts the families together

    def __init__(self, st: Station, say: Callable[[str], None], tty: bool = False) -> None:
        self.st = st
        self.say = say
        self.tty = tty
        self.quit = False
        self.log_locked = False  # quadsitl fly: the run's own log, which a script may not stop
        self.stopped_at = ""  # the script line that stopped a run of lines ("where> command"), if one did

    def execute(self, line: str) -> int:
        """Run one line (several commands may be separated by ';'); stop at the first that fails."""
        for part in split_commands(line):
            code = self._one(part)
            if code != OK or self.quit:
                return code
        return OK

    def _one(self, line: str) -> int:
        try:
            words = shlex.split(line, comments=True)
        except ValueError as e:
            self.say(f"error: {e}")
            return USAGE
        if not words:
            return OK
        name = self.table.aliases.get(words[0].lower(), words[0].lower())
        cmd = self.table.by_name.get(name)
        if cmd is None:
            close = [c.name for c in self.table.commands if c.name.startswith(name[:2])]
            hint = f"; did you mean {' or '.join(close)}?" if close else ""
            self.say(f"unknown command '{words[0]}'{hint} (`help` lists them)")
            return USAGE
        try:
            with self.st.lock:
                text = cmd.run(self, words[1:])
        except UsageError as e:
            self.say(f"{name}: {e}\nusage: {cmd.usage}")
            return USAGE
        except CommandError as e:
            self.say(f"{name}: {e}")
            return self._then_the_rest(FAILED)
        except KeyboardInterrupt:
            self.say(f"{name}: interrupted")
            return self._then_the_rest(FAILED)
        except Exception as e:  # a fault of ours must not end the shell (and the flight with it)
            log.exception("command %r", line)
            self.say(f"{name}: failed inside the ground station: {type(e).__name__}: {e}")
            return self._then_the_rest(FAILED)
        if text:
            self.say(text)
        return self._then_the_rest(OK)

    def _then_the_rest(self, code: int) -> int:
        """After a command's own words, what else the vehicle said while it ran."""
        with self.st.lock:
            self.st.flush_texts()
        return code

    # ---- helpers
    def _argc(self, a: list[str], lo: int, hi: int | None = None) -> None:
        hi = lo if hi is None else hi
        if not lo <= len(a) <= hi:
            want = f"{lo}" if lo == hi else f"{lo} to {hi}"
            raise UsageError(f"takes {want} argument{'s' if hi != 1 else ''}, got {len(a)}")

    def _bench(self) -> Link:
        if self.st.bench is None:
            raise CommandError("no sim bench link (the ground station was started with --bench none)")
        return self.st.bench

    def _reply(self, what: str, r: Reply, link: Link) -> str:
        texts = "; ".join(r.texts)
        if r.result is None:
            who = "vehicle" if link is self.st.vehicle else "sim"
            down = "" if link.alive else f" (the {who} link is down)"
            raise CommandError(f"no answer{down}")
        if not r.ok:
            raise refused(r.result, r.texts)
        return f"{what}: {result_name(r.result)}" + (f" ({texts})" if texts else "")

    def _vcmd(self, what: str, cmd: int, *p: float, new_state: bool = False) -> str:
        text = self._reply(what, self.st.vehicle.command(cmd, *p), self.st.vehicle)
        if new_state:  # the next HEARTBEAT (at most a second away) tells the new state to the status line
            self.st.vehicle.pump(1.2, "HEARTBEAT")
        return text

    def _bcmd(self, what: str, cmd: int, *p: float) -> str:
        b = self._bench()
        return self._reply(what, b.command(cmd, *p), b)

    def _set_mode(self, what: str, state: FlightState) -> str:
        """DO_SET_MODE in the mode table's own layout (PX4's main and sub mode)."""
        m = modes.BY_STATE[state]
        return self._vcmd(what, ml.MAV_CMD_DO_SET_MODE, CUSTOM_MODE, float(m.main), float(m.sub),
                          new_state=True)

    def _param_link(self, name: str) -> Link:
        return self._bench() if name.startswith("SIM_") else self.st.vehicle

    def _set_param(self, name: str, value: float) -> str:
        link = self._param_link(name)
        known = self.st.sparams if link is self.st.bench else self.st.vparams
        if name not in known:
            known.update(link.params(timeout=10.0))
            if name not in known:
                raise CommandError(f"no parameter {name}" + ("" if link.alive else " (the link is down)"))
        v, texts = link.set_param(name, value, timeout=3.0)
        said = "; ".join(texts)
        if v is None:
            raise CommandError(f"{name}: no answer" + (f" ({said})" if said else ""))
        if not math.isclose(v, value, rel_tol=1e-6, abs_tol=1e-6):
            raise CommandError(f"{name} stays {v:g}" + (f": {said}" if said else ""))
        return f"{name} = {v:g}" + (f" ({said})" if said else "")


def split_commands(line: str) -> list[str]:
    """Commands separated by ';' (outside quotes)."""
    out, cur, quote = [], "", ""
    for ch in line:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == ";":
            out.append(cur)
            cur = ""
            continue
        cur += ch
    out.append(cur)
    return [s for s in out if s.strip()]
