"""The ground station without a terminal: its two links, what it knows of the vehicle and the sim, the
telemetry log, and waiting on the vehicle's clock.

`pump` reads both links (select on their sockets), notes link loss and return, and hands every new
STATUSTEXT and link event to `say`: another sender heard the first time (said once, and logged; counted
in `status`), a clock reading its link refused. Each link hears only its peer (`link.Link`): the vehicle
first heard, whom `switch_vehicle` changes on a person's word, and the sim's bench address. The shell's
reader thread pumps while a person types; a command holds `lock` while it runs and pumps itself. `wait`
counts the vehicle's time (sim time), so a script means the same at `--speed 0` and at real time; while
the vehicle is silent it counts wall time, so no wait hangs.
"""

from __future__ import annotations

import collections
import logging
import math
import select
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from groundstation import record, tlog
from groundstation.link import FASTEST_SPEED, LEAP_S, Address, Link, LinkEvent, address_name
from groundstation.seq import LossCounter
from mavdialect.wire import SIM, VEHICLE, param_name

Say = Callable[[str], None]
log = logging.getLogger("quadsitl-gcs")


class Station:
    def __init__(self, vehicle_url: str, bench_url: str | None, say: Say, lost_after_s: float = 3.0,
                 baud: int = 57600) -> None:
        self.say = say
        kw: dict[str, Any] = {}
        if not vehicle_url.startswith(("udp", "tcp")):  # a serial device: reopen it if it goes away
            kw = {"baud": baud, "autoreconnect": True}
        self.vehicle = Link(vehicle_url, VEHICLE, lost_after_s, **kw)
        self.bench = Link(bench_url, SIM, lost_after_s) if bench_url else None
        self.lock = threading.RLock()
        self.log: tlog.TlogWriter | None = None
        self.vparams: dict[str, float] = {}  # PARAM_VALUEs seen, vehicle and sim
        self.sparams: dict[str, float] = {}
        self.loss = LossCounter()  # the vehicle's packets, from its MAVLink sequence numbers
        self._was_alive = {"vehicle": False, "sim": False}
        self._lost_at: dict[str, tuple[float, float]] = {}  # vehicle time and wall time last heard
        self._said = {"vehicle": 0, "sim": 0}
        self._quality_at = 0.0
        self.sim_time = math.nan  # the sim's clock, from the bench's QS_LOCKSTEP_STATUS
        self._sim_clock: collections.deque[tuple[float, float]] = collections.deque(maxlen=64)
        self.env = record.Environment()  # the sim's environment, from the bench's answers
        self._quality: collections.deque[tuple[int, int]] = collections.deque(maxlen=11)  # 10 s window
        self._draining = False
        if self.bench is not None:
            self.vehicle.clock = lambda: self.sim_time  # the vehicle is lost after 3 s of sim time too
            self.vehicle.idle = lambda: self._drain(self.bench)
            self.bench.idle = lambda: self._drain(self.vehicle)
        self.vehicle.on_message = self._from_vehicle
        self.vehicle.c.mav.set_send_callback(self._sent)
        if self.bench is not None:
            self.bench.on_message = self._from_bench
            self.bench.c.mav.set_send_callback(self._sent)

    @property
    def vtime(self) -> float:
        """The vehicle's clock (time_boot_ms of its latest message), s; NaN before the first."""
        return self.vehicle.vtime

    def links(self) -> list[tuple[str, Link]]:
        out = [("vehicle", self.vehicle)]
        if self.bench is not None:
            out.append(("sim", self.bench))
        return out

    def close(self) -> None:
        self.stop_log()
        for _, link in self.links():
            link.close()

    # ---- what comes in, what goes out
    def _drain(self, link: Link | None) -> None:
        """Read another link while one waits (not recursively): both stay read in time order."""
        if link is None or self._draining:
            return
        self._draining = True
        try:
            link.pump(0.0)
        finally:
            self._draining = False

    def _from_vehicle(self, m: Any) -> None:
        if self.log is not None:
            self.log.message(m)
        if (m.get_srcSystem(), m.get_srcComponent()) != VEHICLE:
            return
        if m.get_type() == "HEARTBEAT" and self.bench is not None:
            self._drain(self.bench)  # the sim's clock now, against which the vehicle's silence counts
            self.vehicle.heard_clock = self.sim_time
        tb = getattr(m, "time_boot_ms", None)
        self.loss.feed(m.get_seq(), None if tb is None else tb / 1000.0)
        if m.get_type() == "PARAM_VALUE":
            self.vparams[param_name(m.param_id)] = float(m.param_value)

    def _from_bench(self, m: Any) -> None:
        if self.log is not None:
            self.log.message(m)
        t = m.get_type()
        if t == "PARAM_VALUE":
            self.env.param(param_name(m.param_id), float(m.param_value), self.sparams)
        elif t == "COMMAND_ACK":
            self.env.acked(m)
        elif t == "QS_LOCKSTEP_STATUS":
            self.sim_time = m.time_usec / 1e6
            self._sim_clock.append((time.monotonic(), self.sim_time))

    def _sent(self, m: Any) -> None:
        if self.log is not None:
            self.log.message(m)
        if m.get_type() == "COMMAND_LONG" and (m.target_system, m.target_component) == SIM:
            self.env.sent(m)

    def pump(self, timeout: float = 0.0) -> None:
        """Read both links for `timeout` s (at least once), say what happened."""
        end = time.monotonic() + timeout
        links = self.links()
        while True:
            with self.lock:
                for _, link in links:
                    link.pump(0.0)
                self._housekeeping()
            left = end - time.monotonic()
            if left <= 0:
                return
            fds = [fd for _, link in links if (fd := getattr(link.c, "fd", None)) is not None]
            if fds:
                select.select(fds, [], [], min(left, 0.1))
            else:
                time.sleep(min(left, 0.01))

    def _housekeeping(self) -> None:
        now = time.monotonic()
        if now - self._quality_at >= 1.0:
            self._quality_at = now
            self._quality.append((self.loss.received, self.loss.lost))
        for name, link in self.links():
            alive = link.alive
            if alive and self._was_alive[name]:  # an outage this reader only saw afterwards (it was behind)
                for v0, v1 in link.outages:
                    self.say(f"{name} link lost: no HEARTBEAT for {link.lost_after_s:g} s; "
                             f"{'listening' if link.url.startswith('udpin') else 'retrying'}")
                    self.say(f"{name} link back after {v1 - v0:.1f} s: {link.state}")
                link.outages.clear()
            while link.events:
                text = self._event(name, link, link.events.popleft())
                log.warning("%s", text)
                self.say(text)
            if alive != self._was_alive[name]:
                self._was_alive[name] = alive
                if alive:
                    link.c.mav.param_request_list_send(*link.target)  # names for completion, the sim's wind
                    gone = self._lost_at.pop(name, None)
                    link.outages.clear()  # this one is said here
                    if gone is None:
                        back = "connected"
                    else:  # the outage in the vehicle's seconds where it has a clock
                        v0, w0 = gone
                        back = f"back after {link.vtime - v0 if link.vtime > v0 else now - w0:.1f} s"
                    state = f": {link.state}" if name == "vehicle" else ""
                    self.say(f"{name} link {back}{state}")
                else:
                    self._lost_at[name] = (link.heard_vtime, link.heard_at or now)
                    self.say(f"{name} link lost: no HEARTBEAT for {link.lost_after_s:g} s; "
                             f"{'listening' if link.url.startswith('udpin') else 'retrying'}")
        self.flush_texts()

    def _event(self, name: str, link: Link, e: LinkEvent) -> str:
        peer = f" at {address_name(link.peer)}" if link.peer is not None else ""
        who = "the vehicle" if name == "vehicle" else "the sim's bench"
        if e.other is not None:
            o = e.other
            ids = "nothing that parses" if o.ids is None else f"sys {o.ids.sysid} comp {o.ids.compid}"
            switch = f"; `vehicle switch {o.name}` follows it instead" \
                if name == "vehicle" and o.address is not None and o.address != link.peer and o.as_target \
                else ""
            return f"{name} link: ignoring {o.name} ({ids}, {o.first}): not {who}{peer}{switch}"
        assert e.leap is not None
        t, clock = e.leap
        return (f"{name} link: ignoring messages stamped {t:.3f} s from {who}{peer}: its clock was at "
                f"{clock:.3f} s, and runs at most {FASTEST_SPEED:g}x wall time (+{LEAP_S:g} s)")

    def switch_vehicle(self, address: Address) -> None:
        """Follow the vehicle at `address` from now on: a new peer, heard as connected when it speaks."""
        with self.lock:
            self.vehicle.follow(address)
            self.loss = LossCounter()
            self._quality.clear()
            self._was_alive["vehicle"] = False
            self._lost_at.pop("vehicle", None)

    def flush_texts(self) -> None:
        """Say the STATUSTEXTs not said yet, but those a command's reply carried (`Link.replied`): it says
        them itself."""
        for name, link in self.links():
            for i in range(self._said[name], len(link.texts)):
                if i not in link.replied:
                    self.say(f"{name}: {link.texts[i]}")
            self._said[name] = len(link.texts)

    # ---- logs
    def start_log(self, path: Path) -> None:
        if self.log is not None:
            raise RuntimeError(f"already logging to {self.log.path}; `log stop` first")
        self.log = tlog.TlogWriter(path)

    def stop_log(self) -> Path | None:
        log, self.log = self.log, None
        if log is None:
            return None
        log.close()
        return log.path

    def mark(self, text: str) -> None:
        if self.log is not None:
            self.log.mark(text)

    # ---- waiting
    def wait(self, seconds: float, until: Callable[[], bool] | None = None,
             interrupt: Callable[[], bool] | None = None) -> bool:
        """Pump for `seconds` of the vehicle's clock (wall time while it is silent); with `until`, return
        True as soon as it holds and False at the timeout."""
        clock = _WaitClock(self)
        while True:
            self.pump(0.05)
            if until is not None and until():
                return True
            if interrupt is not None and interrupt():
                return False
            if clock.elapsed() >= seconds:
                return until is None

    def position_error(self) -> tuple[float, float, float] | None:
        """Position minus the setpoint held, NED, m (None until both have come)."""
        p = self.vehicle.last.get("LOCAL_POSITION_NED")
        s = self.vehicle.last.get("POSITION_TARGET_LOCAL_NED")
        if p is None or s is None:
            return None
        return p.x - s.x, p.y - s.y, p.z - s.z

    def sim_speed(self) -> float | None:
        """Sim seconds per wall second over the last second or so, from the bench's clock (the sim's
        own figure is a whole wall second old)."""
        if self.bench is None or not self.bench.alive or len(self._sim_clock) < 2:
            return None
        now = time.monotonic()
        recent = [(w, t) for w, t in list(self._sim_clock) if now - w < 2.0]  # (a copy: the reader appends)
        if len(recent) < 2 or recent[-1][0] - recent[0][0] < 0.2 or recent[-1][1] < recent[0][1]:
            ls = self.bench.last.get("QS_LOCKSTEP_STATUS")
            return None if ls is None else float(ls.speed)
        return (recent[-1][1] - recent[0][1]) / (recent[-1][0] - recent[0][0])

    def recent_link_quality(self) -> float | None:
        """The same over the last ten seconds."""
        if len(self._quality) < 2:
            return self.link_quality()
        (r0, l0), (r1, l1) = self._quality[0], (self.loss.received, self.loss.lost)
        return (r1 - r0) / (r1 - r0 + l1 - l0) if r1 - r0 + l1 - l0 else None

    def link_quality(self) -> float | None:
        """Share of the vehicle's packets received, from the MAVLink sequence numbers."""
        total = self.loss.received + self.loss.lost
        return self.loss.received / total if total else None


class _WaitClock:
    """Elapsed time for waits: the vehicle's clock while it talks, the wall clock while it does not."""

    def __init__(self, st: Station) -> None:
        self.st = st
        self.total = 0.0
        self.v0 = st.vtime
        self.w0 = time.monotonic()
        self.walled = 0.0  # wall time counted since the vehicle's clock last moved

    def elapsed(self) -> float:
        v, w = self.st.vtime, time.monotonic()
        if not math.isnan(v) and not math.isnan(self.v0) and v > self.v0:
            # the vehicle's clock moved on: what it moved, less the silence already counted in wall time
            self.total += max(0.0, v - self.v0 - self.walled)
            self.v0, self.w0, self.walled = v, w, 0.0
        elif w - self.w0 >= 1.0:  # silent for a wall second (or rebooted, or no clock yet)
            self.total += w - self.w0
            self.walled += w - self.w0
            self.w0 = w
            if math.isnan(self.v0) or (not math.isnan(v) and v < self.v0):  # no clock yet, or a reboot's
                self.v0, self.walled = v, 0.0
        return self.total
