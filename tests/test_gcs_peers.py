"""The ground station hears its peers and nobody else: the vehicle it heard first (and, on a person's word,
another one), and the sim's bench address. A stranger on 127.0.0.1 that speaks as the vehicle gets no
command; a clock leap, from a stranger or from the peer's own address, ends no wait and shows nothing;
a stranger's sim clock and STATUSTEXT on the bench socket are not taken; the bench socket is bound to
loopback. A vehicle that boots again on its address is followed still."""

from __future__ import annotations

import re
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from groundstation.commands import FAILED, OK, Commands
from groundstation.station import Station
from mavdialect import mavlink as ml
from mavdialect.modes import custom_mode
from mavdialect.wire import GCS, SIM, VEHICLE, FlightState
from tests.helpers import encoder, run_ok
from tests.processes import Stack, free_udp_port, running

FORGED_MS = 4294967295  # the largest time_boot_ms: 49.7 days, the leap the attack used


def _heartbeat(state: FlightState) -> Any:
    armed = ml.MAV_MODE_FLAG_SAFETY_ARMED if state not in (FlightState.DISARMED, FlightState.BOOT) else 0
    return ml.MAVLink_heartbeat_message(ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC,
                                        ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed, custom_mode(state),
                                        ml.MAV_STATE_ACTIVE, 3)


def _forged_attitude() -> Any:
    return ml.MAVLink_attitude_message(FORGED_MS, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0)  # 28.65 deg of roll, pitch


def _stranger() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def _name(s: socket.socket) -> str:
    host, port = s.getsockname()
    return f"{host}:{port}"


def _received(s: socket.socket, seconds: float) -> list[Any]:
    """What came to the socket `s` within `seconds`, parsed."""
    rx = ml.MAVLink(None)
    rx.robust_parsing = True
    got: list[Any] = []
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        s.settimeout(left)
        try:
            got += rx.parse_buffer(s.recv(65535)) or []
        except TimeoutError:
            break
    return got


class _Vehicle:
    """A vehicle in a thread, on its own socket: HEARTBEAT (hover) and ATTITUDE every 0.1 s, its clock at
    real time from `t0_s`; `reboot` starts its clock again."""

    def __init__(self, gcs_port: int, t0_s: float = 100.0) -> None:
        self.sock = _stranger()
        self.dest = ("127.0.0.1", gcs_port)
        self.mav = encoder(VEHICLE)
        self.t0, self.w0, self.roll = t0_s, time.monotonic(), 0.0
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def send(self, m: Any) -> None:
        with self.lock:
            self.sock.sendto(m.pack(self.mav), self.dest)
            self.mav.seq = (self.mav.seq + 1) % 256

    def _run(self) -> None:
        while not self.stop.wait(0.1):
            with self.lock:
                t_ms = round((self.t0 + time.monotonic() - self.w0) * 1000)
                roll = self.roll
            self.send(_heartbeat(FlightState.HOVER))
            self.send(ml.MAVLink_attitude_message(t_ms, roll, 0.0, 0.0, 0.0, 0.0, 0.0))

    def reboot(self, roll: float) -> None:
        with self.lock:
            self.t0, self.w0, self.roll = 0.3, time.monotonic(), roll

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.sock.close()


def test_a_clock_leap_from_the_peer_or_a_stranger_ends_no_wait_and_shows_nothing() -> None:
    """In process, real datagrams: a vehicle at real time, and through a `wait 2` a stranger speaking as it
    and ATTITUDEs stamped 4294967295 ms, from the stranger and from the vehicle's own address, every 20 ms
    (the latest ATTITUDE is mostly a forged one).
    The wait takes its two seconds, `status` shows the vehicle's level attitude and counts what it
    ignored, each said once; a new boot on the vehicle's address (its clock back to 0.3 s) is followed."""
    port = free_udp_port()
    said: list[str] = []
    st = Station(f"udpin:127.0.0.1:{port}", None, said.append)
    cmds = Commands(st, said.append)
    veh = _Vehicle(port)
    bad = _stranger()
    stop = threading.Event()

    def forge() -> None:
        mav = encoder(VEHICLE)
        while not stop.wait(0.02):
            bad.sendto(_heartbeat(FlightState.HOVER).pack(mav), ("127.0.0.1", port))
            bad.sendto(_forged_attitude().pack(mav), ("127.0.0.1", port))
            veh.send(_forged_attitude())  # from the peer's own address

    forger = threading.Thread(target=forge, daemon=True)
    try:
        assert cmds.execute("wait until hover timeout 5") == OK, said
        forger.start()
        t0, w0 = st.vtime, time.monotonic()
        assert cmds.execute("wait 2") == OK
        took = time.monotonic() - w0
        print(f"wait 2: {took:.2f} s of wall time, the vehicle's clock {t0:.2f} -> {st.vtime:.2f} s")
        assert took > 1.5 and st.vtime - t0 < 5.0, (took, t0, st.vtime)
        assert cmds.execute("status") == OK
        status = said[-1]
        assert "attitude roll +0.00 pitch +0.00" in status and "28.65" not in status, status
        assert re.search(r"; ignored \d+ messages from 1 other sender, \d+ clock readings refused", status), \
            status
        assert cmds.execute("wait until t > 1000 timeout 1") == FAILED
        stop.set()
        forger.join()
        peer = f"127.0.0.1:{veh.sock.getsockname()[1]}"
        stranger = [s for s in said if s.startswith(f"vehicle link: ignoring {_name(bad)} ")]
        assert stranger == [f"vehicle link: ignoring {_name(bad)} (sys 1 comp 1, HEARTBEAT): not the "
                            f"vehicle at {peer}; `vehicle switch {_name(bad)}` follows it instead"], said
        leaps = [s for s in said if s.startswith("vehicle link: ignoring messages stamped")]
        assert len(leaps) == 1 and f"4294967.295 s from the vehicle at {peer}" in leaps[0], said
        veh.reboot(roll=0.1)  # a new boot on the same address: the vehicle still
        assert cmds.execute("wait until t < 5 timeout 3") == OK, said
        assert cmds.execute("status") == OK and "attitude roll +5.73" in said[-1], said[-1]
    finally:
        stop.set()
        if forger.is_alive():
            forger.join()
        veh.close()
        bad.close()
        st.close()


def test_the_links_are_bound_to_loopback_and_hear_only_their_peers() -> None:
    """Both udpout sockets (a vehicle's, the bench's) are bound to the interface towards their peer, and
    neither takes a STATUSTEXT from another socket."""
    vehicle, bench, bad = _stranger(), _stranger(), _stranger()
    vport, bport = vehicle.getsockname()[1], bench.getsockname()[1]
    said: list[str] = []
    st = Station(f"udpout:127.0.0.1:{vport}", f"udpout:127.0.0.1:{bport}", said.append)
    try:
        assert st.bench is not None
        for link, peer in ((st.vehicle, vehicle), (st.bench, bench)):
            link.ping()
            peer.settimeout(2.0)
            _, gcs_addr = peer.recvfrom(2048)
            assert link.c.port.getsockname() == gcs_addr == ("127.0.0.1", gcs_addr[1]), \
                link.c.port.getsockname()
            text = ml.MAVLink_statustext_message(ml.MAV_SEVERITY_WARNING, b"forged", 0, 0)
            bad.sendto(text.pack(encoder(VEHICLE if link is st.vehicle else SIM)), gcs_addr)
            real = ml.MAVLink_statustext_message(ml.MAV_SEVERITY_INFO, b"real", 0, 0)
            peer.sendto(real.pack(encoder(VEHICLE if link is st.vehicle else SIM)), gcs_addr)
        st.pump(0.3)
        texts = [s for s in said if s.startswith(("vehicle: ", "sim: "))]
        assert texts == ["vehicle: real", "sim: real"], said
    finally:
        st.close()
        for s in (vehicle, bench, bad):
            s.close()


# ---- against the real sim and firmware
@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    tmp: Path = tmp_path_factory.mktemp("peers")
    with running(tmp) as procs:
        s = Stack(procs, tmp, speed="0", bench=True, sim_first=True)
        assert s.vehicle is not None and s.bench is not None
        yield s


@pytest.fixture
def gcs(stack: Stack) -> Iterator[Commands]:
    said: list[str] = []
    st = Station(stack.gcs_url, stack.bench_url, said.append)
    cmds = Commands(st, said.append)
    cmds.said = said  # type: ignore[attr-defined]
    try:
        assert cmds.execute("wait until disarmed timeout 60") == OK, said
        yield cmds
    finally:
        st.close()



@pytest.mark.system
def test_a_stranger_speaking_as_the_vehicle_gets_no_command_until_a_person_follows_it(
        gcs: Commands, stack: Stack) -> None:
    """HEARTBEATs from another socket to the ground station's vehicle port while the firmware runs: `arm`
    goes to the firmware alone, and the stranger hears nothing; it is named once and counted. `vehicle
    switch` follows it on purpose (it hears the ground station then), and back."""
    assert stack.vehicle is not None
    st = gcs.st
    firmware = next(iter(st.vehicle.c.clients))  # the firmware's vehicle-link socket, as mavutil answers it
    bad = _stranger()
    try:
        mav = encoder(VEHICLE)
        for _ in range(5):
            bad.sendto(_heartbeat(FlightState.DISARMED).pack(mav), ("127.0.0.1", stack.vehicle))
            st.pump(0.05)
        out = run_ok(gcs, "arm")
        assert "arm: ACCEPTED" in out, out
        got = _received(bad, 1.2)  # a second and more: a HEARTBEAT of the ground station's would have come
        assert [m.get_type() for m in got if m.get_type() == "COMMAND_LONG"] == [], got
        assert got == [], got
        said: list[str] = gcs.said  # type: ignore[attr-defined]
        named = [s for s in said if _name(bad) in s]
        assert named == [f"vehicle link: ignoring {_name(bad)} (sys 1 comp 1, HEARTBEAT): not the vehicle at "
                         f"127.0.0.1:{firmware[1]}; `vehicle switch {_name(bad)}` follows it instead"], said
        assert "ignored 5 messages from 1 other sender" in run_ok(gcs, "status")
        assert f"ignored {_name(bad)}: 5 messages (sys 1 comp 1, first HEARTBEAT, speaks as the vehicle)" \
            in run_ok(gcs, "vehicle")
        assert f"following the vehicle at {_name(bad)}" in run_ok(gcs, f"vehicle switch {_name(bad)}")
        st.pump(1.2)
        assert any(m.get_type() == "HEARTBEAT" and (m.get_srcSystem(), m.get_srcComponent()) == GCS
                   for m in _received(bad, 1.0))
        st.pump(0.3)  # the firmware, now another sender, is heard: it may be followed again
        run_ok(gcs, f"vehicle switch 127.0.0.1:{firmware[1]}", "wait until armed timeout 10", "disarm",
             "wait until disarmed timeout 30")
    finally:
        bad.close()
        if st.vehicle.state == "armed":  # a failed run leaves the vehicle on the ground, disarmed
            gcs.execute("disarm")


@pytest.mark.system
def test_a_stranger_s_clock_leap_ends_no_wait_against_the_real_vehicle(gcs: Commands, stack: Stack) -> None:
    """ATTITUDEs stamped 4294967295 ms from another socket, every 20 ms through a `wait 60`: the wait runs
    its 60 s of the vehicle's clock, and the forged attitude is never shown."""
    assert stack.vehicle is not None
    st = gcs.st
    bad = _stranger()
    stop = threading.Event()

    def forge() -> None:
        mav = encoder(VEHICLE)
        while not stop.wait(0.02):
            bad.sendto(_forged_attitude().pack(mav), ("127.0.0.1", stack.vehicle))

    th = threading.Thread(target=forge, daemon=True)
    th.start()
    try:
        t0, w0 = st.vtime, time.monotonic()
        run_ok(gcs, "wait 60")
        print(f"wait 60: {time.monotonic() - w0:.2f} s of wall time, the vehicle's clock {t0:.1f} -> "
              f"{st.vtime:.1f} s")
        assert 60.0 <= st.vtime - t0 < 90.0, (t0, st.vtime)
        status = run_ok(gcs, "status")
        assert "28.65" not in status and "ignored" in status, status
    finally:
        stop.set()
        th.join()
        bad.close()


@pytest.mark.system
def test_a_stranger_s_sim_clock_and_text_on_the_bench_socket_are_not_taken(gcs: Commands) -> None:
    """A sim clock 10,000 s ahead and a STATUSTEXT, from another socket to the ground station's bench
    socket for 1.5 s: the text is not shown, the sim's clock stays the sim's (which at --speed 0 goes on
    some tens of seconds in that time), and no "vehicle link lost"."""
    st = gcs.st
    assert st.bench is not None
    bench_socket = st.bench.c.port.getsockname()
    bad = _stranger()
    try:
        mav = encoder(SIM)
        said: list[str] = gcs.said  # type: ignore[attr-defined]
        n0, t0 = len(said), st.sim_time
        assert t0 == t0, "no sim clock yet"
        end, k = time.monotonic() + 1.5, 0
        while time.monotonic() < end:
            forged = ml.MAVLink_qs_lockstep_status_message(round((t0 + 1e4 + 0.01 * k) * 1e6), 0, 0, 0, 0,
                                                           1.0, 0.0, 1)
            bad.sendto(forged.pack(mav), ("127.0.0.1", bench_socket[1]))
            if k % 20 == 0:
                text = ml.MAVLink_statustext_message(ml.MAV_SEVERITY_CRITICAL, b"forged: sim stopped", 0, 0)
                bad.sendto(text.pack(mav), ("127.0.0.1", bench_socket[1]))
            st.pump(0.01)
            k += 1
        lines = said[n0:]
        print(f"{k} forged lockstep statuses; the sim's clock {t0:.1f} -> {st.sim_time:.1f} s")
        assert not [s for s in lines if "forged" in s or "vehicle link lost" in s], lines
        assert st.sim_time < t0 + 1e3 and st.vehicle.alive, (t0, st.sim_time)
        assert [s for s in lines if _name(bad) in s] == [
            f"sim link: ignoring {_name(bad)} (sys 1 comp 25, QS_LOCKSTEP_STATUS): not the sim's bench at "
            f"127.0.0.1:{st.bench.peer[1] if st.bench.peer else '?'}"], lines
        assert "ignored" in run_ok(gcs, "status").split("sim      ", 1)[1]
    finally:
        bad.close()
