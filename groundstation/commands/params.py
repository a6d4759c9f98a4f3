"""Parameters (the vehicle's, and the sim's SIM_*), telemetry rates and the link's statistics.

Parameter files are NAME VALUE lines as MAVProxy writes them, so the two read each other's. A file is
read within groundstation.files' bounds and to at most MAX_PARAMS parameters, each line checked before
any is set.
"""

from __future__ import annotations

import fnmatch
import math
import time
from pathlib import Path

from groundstation.commands.base import Base, Command, CommandError, UsageError, number
from groundstation.files import FileError, read_text
from mavdialect import mavlink as ml
from mavdialect.wire import TELEMETRY

# A parameter file's parameters: the ground station's own bound, far above the vehicle's parameter store
# and the sim's parameters together, and above a whole ArduPilot list as MAVProxy saves it
MAX_PARAMS = 4000


class Params(Base):
    def c_param(self, a: list[str]) -> str:
        if not a:
            raise UsageError("what: list, get, set, save or load")
        sub, rest = a[0].lower(), a[1:]
        if sub == "list":
            self._argc(rest, 0, 1)
            pat = rest[0].upper() if rest else "*"
            if not any(ch in pat for ch in "*?["):
                pat += "*"
            vals = self._all_params()
            shown = [f"{k:<16} {v:g}" for k, v in vals.items() if fnmatch.fnmatchcase(k, pat)]
            if not shown:
                raise CommandError(f"no parameter matches {pat}")
            return "\n".join(shown)
        if sub == "get":
            self._argc(rest, 1)
            name = _pname(rest[0])
            link = self._param_link(name)
            v = link.get_param(name, timeout=3.0)
            if v is None:
                raise CommandError(f"no parameter {name}" + ("" if link.alive else " (the link is down)"))
            return f"{name} = {v:g}"
        if sub == "set":
            self._argc(rest, 2)
            return self._set_param(_pname(rest[0]), number(rest[1], "VALUE"))
        if sub == "save":
            self._argc(rest, 1)
            vals = self.st.vehicle.params(timeout=20.0)
            if not vals:
                raise CommandError("the vehicle sent no parameters")
            path = Path(rest[0])
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text("# quadsitl vehicle parameters: NAME VALUE\n"
                                + "".join(f"{k:<16} {v:.9g}\n" for k, v in vals.items()))
            except OSError as e:
                raise CommandError(f"cannot write {path}: {e.strerror}") from None
            return f"saved {len(vals)} parameters to {path}"
        if sub == "load":
            self._argc(rest, 1)
            return self._load_params(Path(rest[0]))
        raise UsageError(f"unknown param command '{a[0]}'")

    def _all_params(self) -> dict[str, float]:
        vals = self.st.vehicle.params(timeout=20.0)
        if not vals:
            raise CommandError("the vehicle sent no parameters" + ("" if self.st.vehicle.alive else
                                                              " (the vehicle link is down)"))
        if self.st.bench is not None and self.st.bench.alive:
            vals.update(self.st.bench.params(timeout=5.0))
        return vals

    def _load_params(self, path: Path) -> str:
        try:
            lines = read_text(path, "a parameter file").splitlines()
        except FileError as e:
            raise CommandError(str(e)) from None
        todo: list[tuple[str, float]] = []
        for k, raw in enumerate(lines, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            if len(todo) == MAX_PARAMS:
                raise UsageError(f"{path}:{k}: more than {MAX_PARAMS} parameters (no vehicle this ground "
                                 f"station flies has that many); none set")
            parts = line.replace(",", " ").split()
            if len(parts) != 2:
                raise UsageError(f"{path}:{k}: expected NAME VALUE, got '{raw.strip()[:40]}'")
            try:
                todo.append((_pname(parts[0]), number(parts[1], "the value")))
            except UsageError as e:
                raise UsageError(f"{path}:{k}: {e}") from None
        current = self._all_params()
        changed, same, refused = 0, 0, []
        for name, value in todo:
            if name not in current:  # refused here: not asked for the whole list again, name by name
                refused.append(f"no parameter {name}")
                continue
            if math.isclose(current[name], value, rel_tol=1e-6, abs_tol=1e-6):
                same += 1
                continue
            try:
                self._set_param(name, value)
                changed += 1
            except CommandError as e:
                refused.append(str(e))
        text = f"loaded {path}: {changed} set, {same} unchanged"
        if refused:
            raise CommandError(f"{text}, {len(refused)} refused: " + "; ".join(refused))
        return text

    def c_stream(self, a: list[str]) -> str:
        self._argc(a, 2)
        name = a[0].upper()
        mid = int(name) if name.isascii() and name.isdigit() else getattr(ml, f"MAVLINK_MSG_ID_{name}", None)
        if mid is None:
            raise UsageError(f"no message {a[0]} (streamed: {', '.join(TELEMETRY)})")
        hz = number(a[1], "RATE")
        if hz != 0 and not 1 / 60 <= hz <= 500:  # the vehicle's intervals: 2 ms to 60 s
            raise UsageError("RATE is 0 (off) or 0.0167 to 500 Hz")
        interval = -1.0 if hz == 0 else 1e6 / hz
        what = f"stream {name} {'off' if hz == 0 else f'at {hz:g} Hz'}"
        return self._vcmd(what, ml.MAV_CMD_SET_MESSAGE_INTERVAL, float(mid), interval)

    def c_link(self, a: list[str]) -> str:
        self._argc(a, 0)
        st, v = self.st, self.st.vehicle
        hb_age = f"{time.monotonic() - v.heard_at:.1f} s ago" if v.heard_at is not None else "never"
        lines = [f"vehicle  {v.url}: {'up' if v.alive else 'DOWN'}, last HEARTBEAT {hb_age}; "
                 f"{st.loss.received} packets, {st.loss.lost} lost by sequence"
                 f" ({100 * st.loss.lost / max(1, st.loss.lost + st.loss.received):.2f}%), "
                 f"{v.c.mav.total_receive_errors} bad frames"]
        r = v.last.get("RADIO_STATUS")
        if r is not None:
            lines.append(f"radio    rssi {r.rssi} remrssi {r.remrssi}, tx buffer {r.txbuf}% free, noise "
                         f"{r.noise}/{r.remnoise}, rx errors {r.rxerrors}, corrected {r.fixed}")
        s = v.last.get("SYS_STATUS")
        if s is not None:
            lines.append(f"vehicle  bad frames received {s.errors_comm}, telemetry dropped at the SCI "
                         f"{s.errors_count1}, refused for signing {s.errors_count2}")
        b = st.bench
        ls = b.last.get("QS_LOCKSTEP_STATUS") if b is not None else None
        if b is None:
            lines.append("sim      no bench link")
        elif ls is None:
            lines.append(f"sim      {b.url}: silent")
        else:
            lines.append(f"lockstep {ls.frames} frames, {ls.resent} resent, {ls.duplicates} duplicates, "
                         f"{ls.stale} stale; firmware {'answering' if ls.fw_connected else 'NOT answering'}; "
                         f"speed {ls.speed:.2f}x (target {ls.speed_target:g})")
        return "\n".join(lines)


def _pname(name: str) -> str:
    n = name.upper()
    if len(n) > 16 or not n.isascii() or not n.replace("_", "").isalnum():
        raise UsageError(f"'{name[:40]}' is not a parameter name (letters, digits and _, at most 16)")
    return n


COMMANDS: tuple[Command[Params], ...] = (
    Command("param", Params.c_param,
            "param list [PATTERN] | get NAME | set NAME VALUE | save FILE | load FILE",
            "vehicle parameters (SIM_* are the sim's); files are NAME VALUE lines as MAVProxy writes them",
            ("list", "get", "set", "save", "load")),
    Command("stream", Params.c_stream, "stream MSG RATE",
            "the rate of a telemetry message in Hz (0 stops it)", TELEMETRY),
    Command("link", Params.c_link, "link", "radio, MAVLink sequence and lockstep statistics"),
)
