"""The ground station's commands: parse a line, do it on the links, say the outcome in words.

Every command either succeeds with a sentence, fails with the vehicle's (or the sim's) own reason, or is
refused here with its usage when the line is wrong. `execute` returns OK, FAILED or USAGE, which the
scripts turn into exit codes. Units are SI; positions and velocities are local NED (x north, y east, z
down: `goto 0 0 -1` is 1 m above the takeoff point), angles typed by a person are in degrees.

Each family of commands is a module, as MAVProxy's are: a mixin over `base.Base` with the handlers and
its own table of them. This package puts the tables together in `help`'s order and the mixins into
`Commands`.
"""

from __future__ import annotations

from groundstation.commands import bench, flying, logs, missions, params, session, waits
from groundstation.commands.base import (
    FAILED,
    OK,
    USAGE,
    Command,
    CommandError,
    Table,
    UsageError,
    split_commands,
)

__all__ = ["ALIASES", "BY_NAME", "COMMANDS", "FAILED", "OK", "USAGE", "Command", "CommandError", "Commands",
           "UsageError", "split_commands"]

# what `help` lists first: the look at the vehicle, then a flight in the order it is flown, the bench, the
# settings, the logs, the waits, the shell
HELP_ORDER = ("status", "arm", "disarm", "takeoff", "goto", "vel", "hold", "land", "rtl", "wp", "mode",
              "adapt", "learn", "wind", "payload", "gripper", "param", "stream", "link", "watch", "log",
              "plot", "phase", "wait", "speed", "help", "quit")
_FAMILIES: dict[str, Command[Commands]] = {
    c.name: c for family in (flying.COMMANDS, bench.COMMANDS, params.COMMANDS, missions.COMMANDS,
                             logs.COMMANDS, waits.COMMANDS, session.COMMANDS) for c in family}
if sorted(HELP_ORDER) != sorted(_FAMILIES):  # a command help would not list, or one no family runs
    raise ImportError(f"HELP_ORDER {sorted(HELP_ORDER)} is not the families' {sorted(_FAMILIES)}")

# the shell's command table: what `help` lists, what Tab completes, and the method that runs each
COMMANDS = tuple(_FAMILIES[name] for name in HELP_ORDER)
BY_NAME = {c.name: c for c in COMMANDS}
ALIASES = session.ALIASES


class Commands(flying.Flying, bench.Bench, params.Params, missions.Missions, logs.Logs, waits.Waits,
               session.Session):
    table = Table(COMMANDS, BY_NAME, ALIASES)
