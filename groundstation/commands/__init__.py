"""The ground station's commands: parse a line, do it on the links, say the outcome in words.

Every command either succeeds with a sentence, fails with the vehicle's (or the sim's) own reason, or is
refused here with its usage when the line is wrong. `execute` returns OK, FAILED or USAGE, which the
scripts turn into exit codes. Units are SI; positions and velocities are local NED (x north, y east, z
down: `goto 0 0 -1` is 1 m above the takeoff point), angles typed by a person are in degrees.

Each family of commands is a module, as MAVProxy's are: a mixin over `base.Base` with the handlers and
its own table of them. This package puts the tables together, family by family as `help` lists them,
and the mixins into `Commands`.
"""

from __future__ import annotations

from groundstation.commands import bench, flying, logs, missions, params, peers, session, waits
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

__all__ = [
    "ALIASES",
    "BY_NAME",
    "COMMANDS",
    "FAILED",
    "FAMILIES",
    "OK",
    "USAGE",
    "Command",
    "CommandError",
    "Commands",
    "UsageError",
    "split_commands",
]

# the families in the order `help` lists them: the look at the vehicle, a flight in the order it is flown,
# its missions, the bench, the settings, who is heard, the logs, the shell
FAMILIES = (("status and waits", waits.COMMANDS), ("flying", flying.COMMANDS),
            ("missions", missions.COMMANDS), ("the bench", bench.COMMANDS),
            ("parameters, streams and the link", params.COMMANDS), ("who the links hear", peers.COMMANDS),
            ("logs and plots", logs.COMMANDS), ("the shell", session.COMMANDS))
# the shell's command table: what `help` lists, what Tab completes, and the method that runs each
COMMANDS: tuple[Command[Commands], ...] = tuple(c for _, family in FAMILIES for c in family)
BY_NAME = {c.name: c for c in COMMANDS}
ALIASES = session.ALIASES


class Commands(flying.Flying, bench.Bench, params.Params, peers.Peers, missions.Missions, logs.Logs,
               waits.Waits, session.Session):
    table = Table(COMMANDS, BY_NAME, ALIASES, tuple((title, tuple(f)) for title, f in FAMILIES))
