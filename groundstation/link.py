"""The ground station's two MAVLink links: the vehicle (the firmware) and the sim's bench.

A link owns a mavutil connection on the project's dialect and keeps what a person needs to see: the last
HEARTBEAT and its flight state, the last of every message, the STATUSTEXTs (MAVLink 2 chunks joined),
RADIO_STATUS, and whether the link is alive. `command` sends COMMAND_LONG and returns the COMMAND_ACK's
result with the vehicle's reasons; `params`, `get_param` and `set_param` speak the parameter protocol.
Nothing here prints: the shell decides what to say.

A link has one peer, and hears and answers nobody else. On UDP the peer is an address: an `udpout` link's
destination (its socket bound to the interface that reaches it), an `udpin` link's first sender that speaks
with the target's system and component ids (`follow` changes it, on a person's word). Datagrams from any
other address never reach the peer's parser; they and the peer's messages with other ids (but the
radio's RADIO_STATUS) are dropped, counted and named in `others` (mavutil's udpin would have answered
every sender). On a stream (serial, TCP) the peer is the target's ids. The peer's clock must also be one
it can have (`PeerClock`).
"""

from __future__ import annotations

import collections
import errno
import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil

from harness.options import bind_towards, exclusive
from mavdialect import mavlink as ml
from mavdialect import use
from mavdialect.modes import state_label
from mavdialect.receiver import parse_datagram
from mavdialect.wire import GCS, RADIO, Peer, result_name

REASON_WAIT_MAX_S = 3.0  # the longest a refusal's reason is waited for, whatever the vehicle's clock does
LEAP_S = 5.0  # how far past the reach of its clock (`PeerClock`) a peer's time may come
FASTEST_SPEED = 1000.0  # peer seconds a wall second that no run reaches (--speed 0 runs some 20 to 50x)
OTHERS_NAMED = 64  # other senders named one by one; past that they are only counted
DATAGRAMS_A_READ = 64  # a flood of others' datagrams cannot hold one read for ever

Address = tuple[str, int]


def peer_time(m: Any) -> float | None:
    """The peer's clock in a message, s: time_boot_ms (the vehicle's), or the lockstep time the sim's
    bench sends in QS_LOCKSTEP_STATUS; None if it carries neither."""
    tb = getattr(m, "time_boot_ms", None)
    if tb is not None:
        return float(tb) / 1000.0
    if m.get_type() == "QS_LOCKSTEP_STATUS":
        return float(m.time_usec) / 1e6
    return None


def sender_ids(m: Any) -> Peer:
    return Peer(m.get_srcSystem(), m.get_srcComponent())


def address_name(a: Address) -> str:
    return f"{a[0]}:{a[1]}"


def parse_address(text: str) -> Address:
    """HOST:PORT as a person types it, resolved as datagrams name their sender; ValueError if not one."""
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"'{text}' is not HOST:PORT")
    try:
        return socket.gethostbyname(host), int(port)
    except OSError:
        raise ValueError(f"'{host}' is not a host this machine knows") from None


class PeerClock:
    """The peer's clock as the ground station tracks it, and the one rule a new reading of it must pass.

    A reading is taken if it is the first, if it goes back (the peer booted again: its clock restarts), or
    if it is at most LEAP_S past the clock's reach, the last reading taken plus FASTEST_SPEED times the
    wall seconds since it was taken. A reading further ahead than that is no clock the peer can have (a
    forged or corrupted value: one ATTITUDE stamped 4294967295 ms): its message is dropped, so it neither
    ends a wait nor shows. The bound is generous so that the peer's true clock always passes, however
    fast the run and however late the ground station reads; what it rules out is the leap."""

    def __init__(self) -> None:
        self.t = math.nan  # the last reading taken, s
        self.wall = math.nan  # when it was taken (time.monotonic)
        self.refused = 0  # readings refused, in all

    def reach(self, now: float) -> float:
        """The furthest the peer's clock can be at wall time `now` (NaN before the first reading)."""
        return self.t + LEAP_S + FASTEST_SPEED * max(0.0, now - self.wall)

    def take(self, t: float, now: float) -> bool:
        """Whether reading t at wall time `now` is the peer's clock (and then it is the clock)."""
        if math.isfinite(t) and (math.isnan(self.t) or t <= self.t or t <= self.reach(now)):
            self.t, self.wall = t, now
            return True
        self.refused += 1
        return False


@dataclass
class Sender:
    """Someone on a link that is not its peer: ignored, and counted."""

    name: str  # HOST:PORT, or with the ids when they are not the target's on the peer's own address
    address: Address | None  # None on a stream
    ids: Peer | None  # the ids of its last message (None: nothing it sent parsed)
    first: str  # the type of the first message it sent (JUNK: none parsed)
    messages: int = 0
    as_target: bool = False  # it spoke with the target's ids: a vehicle, or one posing as it


@dataclass(frozen=True)
class LinkEvent:
    """What the link has to say about its peers (the station puts it in words): another sender heard the
    first time, or the first reading of the peer's clock that it refused."""

    other: Sender | None = None
    leap: tuple[float, float] | None = None  # (the reading refused, the clock then), s


@dataclass
class Reply:
    """A command's outcome: the ACK's result (None: no answer) and what the vehicle said with it."""

    command: int
    result: int | None
    texts: list[str] = field(default_factory=list)
    latency_s: float | None = None  # first send to COMMAND_ACK, wall clock

    @property
    def ok(self) -> bool:
        return bool(self.result == ml.MAV_RESULT_ACCEPTED)

    def describe(self) -> str:
        name = ml.enums["MAV_CMD"][self.command].name if self.command in ml.enums["MAV_CMD"] else str(
            self.command)
        if self.result is None:
            return f"{name}: no answer"
        why = f" ({'; '.join(self.texts)})" if self.texts and not self.ok else ""
        return f"{name}: {result_name(self.result)}{why}"


class Link:
    """One MAVLink link of the ground station to a target system and component."""

    def __init__(self, url: str, target: Peer, lost_after_s: float = 3.0, **kw: Any) -> None:
        use()
        self.url = url
        if url.startswith("udpin:"):
            _refuse_a_shared_port(url)
        self.c = mavutil.mavlink_connection(url, source_system=GCS.sysid, source_component=GCS.compid, **kw)
        self.target = target
        self.peer: Address | None = None  # the address heard and answered (datagram links)
        self.others: dict[str, Sender] = {}  # everyone else, by name
        self.ignored = 0  # their messages (datagrams that parsed to none count one)
        self.unnamed = 0  # of those, the messages of senders past OTHERS_NAMED
        self.events: collections.deque[LinkEvent] = collections.deque(maxlen=OTHERS_NAMED)
        self.pclock = PeerClock()
        self._inbox: collections.deque[Any] = collections.deque()
        self._others_rx = ml.MAVLink(None)  # others' datagrams parsed apart: they never touch ours
        self._others_rx.robust_parsing = True
        self._sock: socket.socket | None = self.c.port if isinstance(self.c, mavutil.mavudp) else None
        if self._sock is not None:
            if self.c.udp_server:
                exclusive(self._sock)  # no other process may bind it and take the vehicle's replies
            elif not self.c.broadcast:  # udpout: the peer is where it sends, on the interface towards it
                host, port = self.c.destination_addr
                self.peer = (socket.gethostbyname(host), int(port))
                bind_towards(self._sock, host)
            self.c.recv_msg = self._recv_datagrams  # every datagram sorted by its sender before it is parsed
        else:
            stream_recv = self.c.recv_msg

            def recv_stream() -> Any:
                for _ in range(DATAGRAMS_A_READ):
                    m = stream_recv()
                    if m is None or m.get_type() == "BAD_DATA" or self._admit(m, None):
                        return m
                return None

            self.c.recv_msg = recv_stream
        self.lost_after_s = lost_after_s
        self.last: dict[str, Any] = {}
        self.texts: list[str] = []
        self.replied: set[int] = set()  # the texts (by index) a Reply carried: said with it, not again
        self.heard_at: float | None = None  # wall time of the target's last HEARTBEAT
        self.on_message: Callable[[Any], None] = lambda m: None  # the log recorder hooks in here
        # The target's own clock (time_boot_ms), and a clock that runs on while the target is silent (the
        # sim's, from its bench): a sim faster than real time is lost after lost_after_s of either.
        self.vtime = math.nan
        self.clock: Callable[[], float] = lambda: math.nan
        self.idle: Callable[[], None] = lambda: None  # while this link waits: read the other links
        self.heard_clock = math.nan
        self.heard_vtime = math.nan  # the target's time at its last HEARTBEAT
        self.outages: list[tuple[float, float]] = []  # (from, to) on its clock: gaps of lost_after_s or more
        self._chunks: dict[int, str] = {}
        self._ping_at = -math.inf
        self._ping_vtime = math.nan

    def close(self) -> None:
        self.c.close()

    # ---- who is heard
    @property
    def datagrams(self) -> bool:
        """A UDP link: its peer is an address."""
        return self._sock is not None

    def follow(self, address: Address) -> None:
        """Hear and answer the peer at `address` from now on (a person's choice: `vehicle switch`); what
        was known of the one before goes."""
        self._pin(address)
        self.others.pop(address_name(address), None)
        self.pclock = PeerClock()
        self.last.clear()
        self.heard_at = None
        self.vtime = self.heard_vtime = self.heard_clock = math.nan
        self._ping_vtime = math.nan
        self._chunks.clear()
        self.outages.clear()
        self._inbox.clear()
        parse_datagram(self.c.mav, b"")  # a clean parser: an unfinished frame of the one before goes

    def _pin(self, address: Address) -> None:
        self.peer = address
        if self.c.udp_server:  # mavutil's udpin answers every address it heard: only this one now
            self.c.clients = {address}
            self.c.clients_last_alive = {address: time.time()}
        elif self.c.broadcast:  # udpbcast: mavutil sends to the last address it was told of
            self.c.last_address = address
        else:
            self.c.destination_addr = address

    def _recv_datagrams(self) -> Any:
        """mavutil's recv_msg for a UDP link: each datagram sorted by its sender before it is parsed, so
        that nobody else's bytes reach the peer's parser or the link's state."""
        assert self._sock is not None
        for _ in range(DATAGRAMS_A_READ):
            if self._inbox:
                break
            try:
                data, (host, port, *_) = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):  # (an ICMP for an udpout)
                return None
            self._datagram(data, (host, port))
        return self._inbox.popleft() if self._inbox else None

    def _datagram(self, data: bytes, sender: Address) -> None:
        """The peer's bytes are a stream (behind the radio model a frame may span datagrams); anyone
        else's are parsed a datagram at a time on a parser of their own, only to name them."""
        if self.peer is None:  # nobody followed yet: the first to speak as the target is the peer
            msgs = parse_datagram(self._others_rx, data)
            if not any(sender_ids(m) == self.target for m in msgs if m.get_type() != "BAD_DATA"):
                return
            self._pin(sender)
        if sender != self.peer:
            named = [m for m in parse_datagram(self._others_rx, data) if m.get_type() != "BAD_DATA"]
            for m in named or [None]:
                self._other(sender, m)
            return
        if self.c.first_byte:
            self.c.auto_mavlink_version(data)
        try:
            msgs = self.c.mav.parse_buffer(data) or []
        except ml.MAVError:  # (robust parsing returns BAD_DATA instead; a parser set otherwise raises)
            msgs = []
        for m in msgs:
            if m.get_type() != "BAD_DATA" and self._admit(m, sender):
                self.c.post_message(m)
                self._inbox.append(m)

    def _admit(self, m: Any, sender: Address | None) -> bool:
        """Whether a message from the peer's address (or a stream) is the peer's: its ids are the target's
        (RADIO_STATUS: the radio's), and its clock is one the peer can have."""
        ids = sender_ids(m)
        if ids != self.target and not (ids == RADIO and m.get_type() == "RADIO_STATUS"):
            self._other(sender, m)
            return False
        t = peer_time(m)
        if t is not None and not self.pclock.take(t, time.monotonic()):
            if self.pclock.refused == 1:  # said once a peer; counted after
                self.events.append(LinkEvent(leap=(t, self.pclock.t)))
            return False
        return True

    def _other(self, sender: Address | None, m: Any) -> None:
        ids = None if m is None else sender_ids(m)
        if sender is not None and sender != self.peer:
            name = address_name(sender)
        else:  # other ids on the peer's own address (or on a stream)
            name = ("" if sender is None else address_name(sender) + " ") + \
                ("junk" if ids is None else f"sys {ids.sysid} comp {ids.compid}")
        self.ignored += 1
        s = self.others.get(name)
        if s is None:
            if len(self.others) >= OTHERS_NAMED:
                self.unnamed += 1
                return
            s = self.others[name] = Sender(name, sender, ids, "JUNK" if m is None else m.get_type())
            self.events.append(LinkEvent(other=s))
        s.messages += 1
        if ids is not None:
            s.ids = ids
            s.as_target = s.as_target or ids == self.target

    # ---- what came in
    @property
    def alive(self) -> bool:
        if self.heard_at is None or time.monotonic() - self.heard_at >= self.lost_after_s:
            return False
        return not self.clock() - self.heard_clock >= self.lost_after_s  # (NaN: no such clock)

    @property
    def state(self) -> str:
        hb = self.last.get("HEARTBEAT")
        if hb is None:
            return "unknown"
        return state_label(hb)

    def _note(self, m: Any) -> None:
        t = m.get_type()
        src = (m.get_srcSystem(), m.get_srcComponent())
        if t == "HEARTBEAT" and src == self.target:
            self.heard_at = time.monotonic()
            self.heard_clock = self.clock()
            self.heard_vtime = self.vtime
        if src == self.target and (tb := getattr(m, "time_boot_ms", None)) is not None:
            v = tb / 1000.0
            if v - self.vtime >= self.lost_after_s:  # silent that long on its own clock: an outage, even if
                self.outages.append((self.vtime, v))  # a reader who fell behind read it all in one go
            self.vtime = v
        if t != "HEARTBEAT" or src == self.target:
            self.last[t] = m
        if t == "STATUSTEXT":
            if not m.id:
                self.texts.append(m.text)
            else:  # MAVLink 2 chunks, joined by id; the last one is short
                part = self._chunks.get(m.id, "") + m.text
                if len(m.text) < 50:
                    self._chunks.pop(m.id, None)
                    self.texts.append(part)
                else:
                    self._chunks[m.id] = part
        self.on_message(m)

    def pump(self, timeout: float = 0.0, want: str | list[str] | None = None) -> Any:
        """Read what has come (waiting up to `timeout` s for a message of type `want`); return it or None."""
        wanted = [want] if isinstance(want, str) else want
        end = time.monotonic() + timeout
        while True:
            self.ping_if_due()
            left = end - time.monotonic()
            if left > 0:
                self.idle()
            m = self.c.recv_match(blocking=True, timeout=min(0.02, left)) if left > 0 else \
                self.c.recv_match(blocking=False)  # (a timeout of 0 would return before reading)
            if m is not None and m.get_type() != "BAD_DATA":
                self._note(m)
                if wanted is not None and m.get_type() in wanted:
                    return m
                continue
            if left <= 0:
                return None

    def ping_if_due(self) -> None:
        """A GCS HEARTBEAT once a second (udpin peers learn of us by it), of wall time or of the target's
        time if that runs faster: the vehicle's GCS failsafe counts its own (sim) seconds."""
        v, last = self.vtime, self._ping_vtime
        v_due = not math.isnan(v) and (math.isnan(last) or not v - 1.0 < last <= v)  # (a reboot: v < last)
        if v_due or time.monotonic() - self._ping_at >= 1.0:
            self.ping()

    def ping(self) -> None:
        self._ping_at, self._ping_vtime = time.monotonic(), self.vtime
        self.c.mav.heartbeat_send(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, ml.MAV_STATE_ACTIVE)

    # ---- what goes out
    def command(self, cmd: int, *params: float, timeout: float = 5.0, retries: int = 2) -> Reply:
        """COMMAND_LONG, resent (confirmation counting up) until its COMMAND_ACK or the last retry."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        n0 = len(self.texts)
        t0 = time.monotonic()
        for attempt in range(retries + 1):
            self.c.mav.command_long_send(self.target[0], self.target[1], cmd, attempt, *p)
            end = time.monotonic() + timeout / (retries + 1)
            while time.monotonic() < end:
                m = self.pump(end - time.monotonic(), "COMMAND_ACK")
                if m is not None and m.command == cmd:
                    latency = time.monotonic() - t0
                    if m.result != ml.MAV_RESULT_ACCEPTED:
                        return Reply(cmd, m.result, self.reason(), latency)
                    self.pump(0.05)  # what the vehicle says as it does it comes in its next control tick
                    return Reply(cmd, m.result, self.carried(n0), latency)
        return Reply(cmd, None, self.carried(n0))

    def reason(self, timeout: float = 0.3) -> list[str]:
        """A refusal's reason: the STATUSTEXT that follows the refusal just read (COMMAND_ACK,
        QS_SETPOINT_ACK), perhaps in chunks, waited for whole up to `timeout` s of wall time and of the
        vehicle's own (its radio delivers the text after the ACK on the vehicle's clock, which a loaded
        machine slows), and never past REASON_WAIT_MAX_S of wall time."""
        n0, t0, v0 = len(self.texts), time.monotonic(), self.vtime
        cap = t0 + max(timeout, REASON_WAIT_MAX_S)

        def waiting() -> bool:
            now = time.monotonic()
            if now >= cap:
                return False
            vehicle_short = not math.isnan(v0) and self.vtime - v0 < timeout  # (NaN: no clock yet)
            return now - t0 < timeout or vehicle_short

        while (len(self.texts) == n0 or self._chunks) and waiting():
            self.pump(min(0.05, cap - time.monotonic()), "STATUSTEXT")
        return self.carried(n0)

    def carried(self, n0: int) -> list[str]:
        """The texts from the n0-th on, which a reply carries from now (so they are not said twice)."""
        n1 = len(self.texts)
        self.replied.update(range(n0, n1))
        return self.texts[n0:n1]

    def params(self, timeout: float = 20.0) -> dict[str, float]:
        """Every parameter (PARAM_REQUEST_LIST; the missing ones asked for by index)."""
        self.c.mav.param_request_list_send(*self.target)
        got: dict[int, tuple[str, float]] = {}
        count = None
        end = time.monotonic() + timeout
        while time.monotonic() < end and (count is None or len(got) < count):
            m = self.pump(min(1.0, end - time.monotonic()), "PARAM_VALUE")
            if m is not None:
                got[m.param_index] = (m.param_id, float(m.param_value))
                count = m.param_count
            elif count is not None:  # a second with none: the link lost some; ask for those again (the
                for i in sorted(set(range(count)) - set(got)):  # answers to a first ask may be lost too)
                    self.c.mav.param_request_read_send(self.target[0], self.target[1], b"", i)
        return dict(got[i] for i in sorted(got))

    def get_param(self, name: str, timeout: float = 5.0) -> float | None:
        self.c.mav.param_request_read_send(self.target[0], self.target[1], name.encode(), -1)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.pump(end - time.monotonic(), "PARAM_VALUE")
            if m is not None and m.param_id == name:
                return float(m.param_value)
        return None

    def set_param(self, name: str, value: float, timeout: float = 5.0) -> tuple[float | None, list[str]]:
        """PARAM_SET; the value that stands (the vehicle's PARAM_VALUE) and what it said."""
        n0 = len(self.texts)
        self.c.mav.param_set_send(self.target[0], self.target[1], name.encode(), value,
                                  ml.MAV_PARAM_TYPE_REAL32)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.pump(end - time.monotonic(), "PARAM_VALUE")
            if m is not None and m.param_id == name:
                self.pump(0.02)  # the vehicle says why before its PARAM_VALUE: this is what follows
                return float(m.param_value), self.carried(n0)
        return None, self.carried(n0)


def _refuse_a_shared_port(url: str) -> None:
    """mavutil binds udpin ports with SO_REUSEADDR, so a second ground station on the same port would bind
    too and silently take the datagrams from the first: refuse it instead."""
    host, _, port = url[len("udpin:"):].rpartition(":")
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((host or "0.0.0.0", int(port)))
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise OSError(e.errno, f"{url}: the port is in use (another ground station listens there)") \
                from None
        raise
    except ValueError:
        raise ValueError(f"{url}: not a udpin:HOST:PORT connection string") from None
    finally:
        probe.close()
