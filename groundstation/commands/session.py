"""The shell itself: help, quit, and Tab's completion of every command's words."""

from __future__ import annotations

from pathlib import Path

from groundstation.commands.base import Base, Command, UsageError
from groundstation.commands.waits import WAIT_VARS
from mavdialect.wire import STATE_LABELS

ALIASES = {"exit": "quit", "?": "help"}


class Session(Base):
    def c_help(self, a: list[str]) -> str:
        self._argc(a, 0, 1)
        if a:
            c = self.table.by_name.get(self.table.aliases.get(a[0].lower(), a[0].lower()))
            if c is None:
                raise UsageError(f"no command '{a[0]}'")
            return f"usage: {c.usage}\n  {c.help}"
        width = max(len(c.usage) for c in self.table.commands if len(c.usage) < 40)
        lines = ["commands (`help COMMAND` for one):"]
        for title, family in self.table.families:
            lines.append(f" {title}:")
            for c in family:
                u = c.usage if len(c.usage) < 40 else f"{c.name} ..."
                lines.append(f"  {u:<{width}}  {c.help.split(';')[0].split(':')[0]}")
        return "\n".join(lines)

    def c_quit(self, a: list[str]) -> str:
        self._argc(a, 0)
        self.quit = True
        return "leaving the ground station"

    def complete(self, line: str, text: str) -> list[str]:
        """Words that complete `text`, the word being typed at the end of `line`."""
        words = line.split()
        if line.endswith(" "):
            words.append("")
        if len(words) <= 1:
            names = [c.name for c in self.table.commands]
            return [n + " " for n in names if n.startswith(text.lower())]
        cmd = self.table.by_name.get(self.table.aliases.get(words[0].lower(), words[0].lower()))
        if cmd is None:
            return []
        if len(words) == 2:
            if cmd.name == "help":
                opts = [c.name for c in self.table.commands]
            elif cmd.name == "plot":
                return _paths(text)
            else:
                opts = list(cmd.words)
            return [o + " " for o in opts if o.lower().startswith(text.lower())]
        sub = words[1].lower()
        if cmd.name == "param" and sub in ("get", "set") and len(words) == 3:
            names = sorted({*self.st.vparams, *self.st.sparams})
            return [n + " " for n in names if n.startswith(text.upper())]
        if (cmd.name == "param" and sub in ("save", "load")) or (cmd.name == "log" and sub == "start") \
                or cmd.name == "plot":
            return _paths(text)
        if cmd.name == "wait" and sub == "until" and len(words) == 3:
            return [o + " " for o in (*STATE_LABELS, *WAIT_VARS, "mode") if o.startswith(text.lower())]
        if cmd.name == "vehicle" and sub == "switch" and len(words) == 3:
            heard = [o.name for o in self.st.vehicle.others.values() if o.as_target and o.address]
            return [n + " " for n in heard if n.startswith(text)]
        if cmd.name == "wind" and sub == "set" and len(words) > 4:
            return [o + " " for o in ("gust", "turb", "tc") if o.startswith(text.lower())]
        return []


def _paths(text: str) -> list[str]:
    p = Path(text or ".")
    base = p if text.endswith("/") or not text else p.parent
    stem = "" if text.endswith("/") or not text else p.name
    try:
        entries = sorted(base.iterdir())
    except OSError:
        return []
    bare = not text or (base == Path(".") and not text.startswith("./"))
    prefix = "" if bare else str(base).rstrip("/") + "/"
    return [prefix + e.name + ("/" if e.is_dir() else " ") for e in entries if e.name.startswith(stem)]


COMMANDS: tuple[Command[Session], ...] = (
    Command("help", Session.c_help, "help [COMMAND]", "the commands, or one command's usage"),
    Command("quit", Session.c_quit, "quit",
            "leave the ground station (the vehicle flies on; in `quadsitl up` the sim and firmware stop "
            "too)"),
)
