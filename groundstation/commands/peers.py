"""Who the links hear: the vehicle followed, the sim's bench, and everyone else, ignored and counted; and
following another vehicle on a person's word.

The ground station follows the first vehicle it hears (`groundstation.link`); a vehicle restarted as a
new process speaks from a new address and is one of the others until `vehicle switch` follows it.
"""

from __future__ import annotations

from groundstation.commands.base import Base, Command, CommandError, UsageError
from groundstation.link import Link, address_name, parse_address


class Peers(Base):
    def c_vehicle(self, a: list[str]) -> str:
        if not a:
            return self._peers()
        if a[0].lower() != "switch":
            raise UsageError(f"unknown vehicle command '{a[0]}'")
        self._argc(a[1:], 1)
        try:
            address = parse_address(a[1])
        except ValueError as e:
            raise UsageError(str(e)) from None
        v = self.st.vehicle
        if not v.datagrams:
            raise CommandError(f"the vehicle link {v.url} is not UDP: it has no other address to follow")
        if address == v.peer:
            raise CommandError(f"already following the vehicle at {address_name(address)}")
        heard = v.others.get(address_name(address))
        if heard is None or not heard.as_target:
            raise CommandError(f"no vehicle was heard from {address_name(address)} (`vehicle` lists who "
                               "was)")
        before = "nobody" if v.peer is None else address_name(v.peer)
        self.st.switch_vehicle(address)
        return f"following the vehicle at {address_name(address)} (was {before})"

    def _peers(self) -> str:
        lines = [_described("vehicle", self.st.vehicle)]
        if self.st.bench is not None:
            lines.append(_described("sim", self.st.bench))
        return "\n".join(lines)


def ignored_note(link: Link) -> str:
    """What a link ignored, for `status` ("" when nothing)."""
    parts = []
    if link.ignored:
        n = len(link.others)
        senders = f" from {n} other sender{'' if n == 1 else 's'}" if n else ""
        parts.append(f"ignored {link.ignored} messages{senders}")
    if link.pclock.refused:
        n = link.pclock.refused
        parts.append(f"{n} clock reading{'' if n == 1 else 's'} refused")
    return f"; {', '.join(parts)} (`vehicle` names them)" if parts else ""


def _described(name: str, link: Link) -> str:
    """A link's peer, then the others it ignored, a line each."""
    if link.peer is not None:
        peer = address_name(link.peer)
    elif link.datagrams:
        peer = "nobody heard yet"
    else:
        peer = link.url
    n = link.pclock.refused
    refused = f"; {n} clock reading{'' if n == 1 else 's'} refused" if n else ""
    lines = [f"{name:<8} {peer} (sys {link.target.sysid} comp {link.target.compid}){refused}"]
    for o in link.others.values():
        ids = "junk" if o.ids is None else f"sys {o.ids.sysid} comp {o.ids.compid}"
        posing = f", speaks as the {name}" if o.as_target else ""
        lines.append(f"  ignored {o.name}: {o.messages} messages ({ids}, first {o.first}{posing})")
    if link.unnamed:
        lines.append(f"  ignored {link.unnamed} messages more, from senders past those named")
    return "\n".join(lines)


COMMANDS: tuple[Command[Peers], ...] = (
    Command("vehicle", Peers.c_vehicle, "vehicle [switch ADDR]",
            "the vehicle followed, the sim's bench and the other senders ignored; switch: follow the vehicle "
            "heard at ADDR (HOST:PORT) instead", ("switch",)),
)
