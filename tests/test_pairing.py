"""The lockstep's pairing (harness/pairing.py): the sim serves only a firmware that proves the run's token,
a firmware with a token only a sim that proves it; ends without one pair openly and say so.

In process, the two ends on real loopback sockets, a stranger on a third; then the processes as the
launcher and a person start them, with a stranger that says hello first."""

from __future__ import annotations

import logging
import os
import re
import socket
import threading
import time
from pathlib import Path

import pytest

from harness import ActuatorFrame, SensorFrame
from harness.codec import Framer, SensorMessage, parse
from harness.pairing import ENV, MAX_TOKEN_FILE, PENDING, Pairing, PairingError, load, new_token
from harness.udp import UdpFirmwareEnd, UdpSimEnd
from mavdialect import mavlink as ml
from mavdialect.wire import SIM, VEHICLE
from tests.helpers import serving
from tests.processes import Proc, Stack

TOKEN = Pairing(b"the run's token", "test")
OTHER = Pairing(b"another token", "test")
VOLTS = tuple([2.5] * 16)


def _frame(seq: int) -> SensorFrame:
    return SensorFrame(seq, seq * 5000, VOLTS, 0, (0.0, 0.0, 0.0, 0.0))


def _answer(f: SensorFrame) -> ActuatorFrame:
    return ActuatorFrame(f.seq, f.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, f.time_us)


def _stop_after(sim: UdpSimEnd, seconds: float) -> None:
    end = time.monotonic() + seconds
    sim.stop = lambda: time.monotonic() > end


class _Stranger:
    """A third socket on 127.0.0.1 that talks to the sim as a firmware would, and keeps what it is sent."""

    def __init__(self, sim: tuple[str, int]) -> None:
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.bind(("127.0.0.1", 0))
        self.s.settimeout(0.005)
        self.sim = sim
        self.addr = self.s.getsockname()
        self.mav = ml.MAVLink(None, srcSystem=VEHICLE.sysid, srcComponent=VEHICLE.compid)
        self.frames = 0
        self.challenges: list[ml.MAVLink_qs_harness_pair_message] = []
        self._stop = threading.Event()
        self._th: threading.Thread | None = None

    def hello(self) -> None:
        hb = ml.MAVLink_heartbeat_message(ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC, 0, 0,
                                          ml.MAV_STATE_BOOT, 3)
        self.s.sendto(hb.pack(self.mav), self.sim)
        pair = ml.MAVLink_qs_harness_pair_message(ml.QS_PAIR_STAGE_HELLO, 0, [7] * 16, [0] * 16)
        self.s.sendto(pair.pack(self.mav), self.sim)
        if self.challenges:  # the sim's challenge, answered without the token
            proof = ml.MAVLink_qs_harness_pair_message(ml.QS_PAIR_STAGE_PROOF, 0, [0] * 16, [1] * 16)
            self.s.sendto(proof.pack(self.mav), self.sim)

    def read(self) -> None:
        try:
            data, _ = self.s.recvfrom(4096)
        except OSError:
            return
        m = parse(data)
        if isinstance(m, SensorMessage):
            self.frames += 1
            return
        msgs = ml.MAVLink(None).parse_buffer(data) or []
        self.challenges += [x for x in msgs if x.get_type() == "QS_HARNESS_PAIR"]

    def run(self) -> _Stranger:
        def loop() -> None:
            while not self._stop.is_set():
                self.hello()
                self.read()
        self._th = threading.Thread(target=loop, daemon=True)
        self._th.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._th is not None:
            self._th.join(5)
        self.s.close()


# ---- the two ends in process
def test_a_stranger_that_says_hello_first_is_never_served_and_the_real_firmware_is(
        caplog: pytest.LogCaptureFixture) -> None:
    sim = UdpSimEnd(port=0, pairing=TOKEN, timeout_s=0.05)
    stranger = _Stranger(sim.address).run()
    try:
        with caplog.at_level(logging.INFO):
            _stop_after(sim, 0.6)
            assert sim.exchange(_frame(1)) is None  # the stranger alone: nobody served
            assert stranger.frames == 0 and sim.fw_addr is None
            fw = UdpFirmwareEnd(lambda f: _answer(f), port=sim.address[1], pairing=TOKEN, hello_every_s=0.05)
            with serving(fw):
                _stop_after(sim, 10.0)
                for k in range(1, 40):
                    assert sim.exchange(_frame(k)) is not None
                assert sim.fw_addr == fw.sock.getsockname()
    finally:
        stranger.close()
        sim.close()
    assert stranger.frames == 0  # not one sensor frame went to it
    assert sim.stats.unpaired > 0
    who = f"{stranger.addr[0]}:{stranger.addr[1]}"
    assert re.search(rf"firmware at {who} says hello without pairing", caplog.text), caplog.text
    assert re.search(rf"firmware at {who} failed the pairing", caplog.text), caplog.text
    assert "proved the token" in caplog.text


def test_hellos_queued_while_the_sim_is_busy_pair_without_a_false_alarm(
        caplog: pytest.LogCaptureFixture) -> None:
    """Several hellos wait in the sim's socket (it was busy): it answers each, the firmware answers each
    challenge, and the answers to the older ones are no failure to report."""
    sim = UdpSimEnd(port=0, pairing=TOKEN, timeout_s=0.05)
    fw = UdpFirmwareEnd(lambda f: _answer(f), port=sim.address[1], pairing=TOKEN, hello_every_s=0.05)
    for _ in range(4):
        fw.hello()
    with caplog.at_level(logging.INFO), serving(fw):
        _stop_after(sim, 10.0)
        assert all(sim.exchange(_frame(k)) is not None for k in range(1, 20))
    sim.close()
    assert "failed" not in caplog.text and sim.stats.unpaired == 0 and fw.stats.unpaired == 0, caplog.text


def test_a_firmware_with_another_token_is_not_served_and_says_so(caplog: pytest.LogCaptureFixture) -> None:
    sim = UdpSimEnd(port=0, pairing=TOKEN, timeout_s=0.05)
    fw = UdpFirmwareEnd(lambda f: _answer(f), port=sim.address[1], pairing=OTHER, hello_every_s=0.05)
    with caplog.at_level(logging.INFO), serving(fw):
        _stop_after(sim, 0.8)
        assert sim.exchange(_frame(1)) is None
    sim.close()
    assert fw.stats.frames == 0 and sim.fw_addr is None
    assert "the sim at" in caplog.text and "failed the pairing" in caplog.text  # each end names the other
    assert fw.stats.unpaired > 0


def test_a_firmware_with_a_token_serves_no_frame_of_a_sim_that_has_not_proven_it(
        caplog: pytest.LogCaptureFixture) -> None:
    """A stranger holding the harness port (the sim not started yet, or gone) sends frames and a forged
    challenge: the firmware runs none of them."""
    fake = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fake.bind(("127.0.0.1", 0))
    ran: list[int] = []
    fw = UdpFirmwareEnd(lambda f: (ran.append(f.seq), _answer(f))[1], port=fake.getsockname()[1],
                        pairing=TOKEN, hello_every_s=0.05)
    f = Framer(*SIM)
    mav = ml.MAVLink(None, srcSystem=SIM.sysid, srcComponent=SIM.compid)
    me = fw.sock.getsockname()
    with caplog.at_level(logging.INFO), serving(fw):
        for k in range(1, 30):
            forged = ml.MAVLink_qs_harness_pair_message(ml.QS_PAIR_STAGE_CHALLENGE, 77, [3] * 16, [9] * 16)
            fake.sendto(forged.pack(mav), me)
            fake.sendto(f.sensors(_frame(k), 5, 77), me)
            time.sleep(0.01)
    fake.close()
    assert ran == [] and fw.stats.frames == 0
    assert "failed the pairing" in caplog.text and "has not proven the token" in caplog.text


def test_the_paired_ends_fly_and_a_restarted_sim_pairs_again() -> None:
    runs: list[int] = []
    restarts: list[str] = []
    sim = UdpSimEnd(port=0, pairing=TOKEN, sim_boot=1, timeout_s=0.05)
    fw = UdpFirmwareEnd(lambda f: (runs.append(f.seq), _answer(f))[1], port=sim.address[1], pairing=TOKEN,
                        hello_every_s=0.05)
    fw.on_restart = restarts.append
    with serving(fw):
        _stop_after(sim, 10.0)
        for k in range(1, 6):
            assert sim.exchange(_frame(k)) is not None
        sim.close()
        sim2 = UdpSimEnd(port=sim.address[1], pairing=TOKEN, sim_boot=2, timeout_s=0.05)
        _stop_after(sim2, 10.0)
        assert sim2.exchange(_frame(1)) is not None  # the new run proves itself and is served
        sim2.close()
    assert runs == [1, 2, 3, 4, 5, 1] and restarts and "restarted" in restarts[0]


def test_open_ends_pair_as_before_and_say_so() -> None:
    sim = UdpSimEnd(port=0, timeout_s=0.05)
    fw = UdpFirmwareEnd(lambda f: _answer(f), port=sim.address[1], hello_every_s=0.05)
    assert "pairing open" in sim.pairing_said and "pairing open" in fw.pairing_said
    me = fw.sock.getsockname()
    with serving(fw):
        _stop_after(sim, 10.0)
        assert all(sim.exchange(_frame(k)) is not None for k in range(1, 6))
    sim.close()
    assert sim.fw_addr == me and sim.stats.frames == 5


def test_one_end_with_a_token_and_one_without_do_not_pair_and_each_says_why(
        caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO):
        sim = UdpSimEnd(port=0, pairing=TOKEN, timeout_s=0.05)
        fw = UdpFirmwareEnd(lambda f: _answer(f), port=sim.address[1], hello_every_s=0.05)
        with serving(fw):
            _stop_after(sim, 0.5)
            assert sim.exchange(_frame(1)) is None
        sim.close()
        assert "says hello without pairing" in caplog.text
        sim = UdpSimEnd(port=0, timeout_s=0.05)
        fw = UdpFirmwareEnd(lambda f: _answer(f), port=sim.address[1], pairing=TOKEN, hello_every_s=0.05)
        with serving(fw):
            _stop_after(sim, 0.5)
            assert sim.exchange(_frame(1)) is None
        sim.close()
        assert "has not proven the token" in caplog.text and fw.stats.frames == 0


def test_a_flood_of_hellos_from_many_ports_keeps_the_sim_s_open_challenges_bounded() -> None:
    sim = UdpSimEnd(port=0, pairing=TOKEN, timeout_s=0.02)
    socks = [_Stranger(sim.address) for _ in range(PENDING * 3)]
    for s in socks:
        s.hello()
    _stop_after(sim, 0.3)
    assert sim.exchange(_frame(1)) is None
    assert sim.challenges is not None and len(sim.challenges.pending) <= PENDING
    for s in socks:
        s.close()
    sim.close()


# ---- the token
def test_the_token_comes_from_the_file_s_first_line_or_the_environment(tmp_path: Path) -> None:
    f = tmp_path / "token"
    f.write_text("  s3cret \nsecond line\n")
    f.chmod(0o600)
    p, warnings = load(f, {})
    assert p is not None and p.token == b"s3cret" and not warnings and str(f) in p.source
    assert "s3cret" not in repr(p)  # a repr in a log or a traceback does not show it
    f.chmod(0o644)
    assert "chmod 600" in load(f, {})[1][0]
    p, _ = load(None, {ENV: "from-env"})
    assert p is not None and p.token == b"from-env" and ENV in p.source
    assert load(None, {})[0] is None and load(None, {ENV: "  "})[0] is None  # open
    assert len(new_token()) == 32 and new_token() != new_token()


@pytest.mark.parametrize("case", ["empty", "missing", "huge", "dev-zero", "directory"])
def test_a_token_file_that_cannot_be_one_is_refused_with_why(tmp_path: Path, case: str) -> None:
    f = {"empty": tmp_path / "empty", "missing": tmp_path / "nowhere", "huge": tmp_path / "huge",
         "dev-zero": Path("/dev/zero"), "directory": tmp_path}[case]
    if case == "empty":
        f.write_text("\n\n")
    if case == "huge":
        with f.open("wb") as h:
            h.truncate(MAX_TOKEN_FILE * 1000)  # sparse: nothing is written
    with pytest.raises(PairingError, match=re.escape(str(f))):
        load(f, {})


# ---- the processes
def _port_of(proc: Proc) -> tuple[str, int]:
    assert proc.wait_for("lockstep client of", 60), proc.text()
    me = re.search(r"from 127\.0\.0\.1:(\d+)", proc.text())
    assert me, proc.text()
    return "127.0.0.1", int(me.group(1))


@pytest.mark.system
def test_a_stranger_before_the_firmware_and_while_it_is_stopped_never_becomes_the_sim_s_firmware(
        tmp_path: Path, procs: dict[str, Proc]) -> None:
    """As the launcher starts them (a token to both): a third process says hello to the sim's harness port
    first, and keeps saying it while the firmware is stopped and started again; it is sent no frame, the
    firmware is served each time, and the sim's log names the stranger."""
    stack = Stack(procs, tmp_path, speed="4", link="none", start=False, fw_args=("--autostart",),
                  sim_args=("--start", "air", "--sensors", "ideal"))
    sim = stack.start_sim()
    assert sim.wait_for("harness on udp", 60), sim.text()
    assert "pairing by token" in sim.text()
    stranger = _Stranger(("127.0.0.1", stack.harness)).run()
    try:
        time.sleep(0.5)
        fw = stack.start_fw()
        first = _port_of(fw)
        assert sim.wait_for(f"proved the token from 127.0.0.1:{first[1]}", 30), sim.text()
        assert "pairing by token" in fw.text()
        time.sleep(0.5)
        fw.stop()
        time.sleep(2.5)  # past the 2 s after which a new firmware's hello may take the stream
        fw2 = stack.start_fw("fw2")
        second = _port_of(fw2)
        assert sim.wait_for(f"proved the token from 127.0.0.1:{second[1]}", 30), sim.text()
        time.sleep(0.5)
    finally:
        stranger.close()
    assert stranger.frames == 0, sim.text()
    who = f"{stranger.addr[0]}:{stranger.addr[1]}"
    assert f"a firmware at {who} says hello without pairing" in sim.text(), sim.text()
    assert f"a firmware at {who} failed the pairing" in sim.text(), sim.text()
    assert "Traceback" not in sim.text() + fw2.text()


@pytest.mark.system
def test_a_sim_and_a_firmware_started_by_hand_without_a_token_fly_and_say_the_pairing_is_open(
        tmp_path: Path, procs: dict[str, Proc]) -> None:
    env = os.environ.pop(ENV, None)
    try:
        stack = Stack(procs, tmp_path, speed="4", link="none", pair=False, sim_first=True,
                      fw_args=("--autostart",), sim_args=("--start", "air", "--sensors", "ideal"))
        _port_of(stack.fw)
        assert stack.sim.wait_for("a firmware says hello from", 30), stack.sim.text()
        assert stack.sim.wait_for("firmware at", 30), stack.sim.text()
    finally:
        if env is not None:
            os.environ[ENV] = env
    assert "pairing open" in stack.sim.text() and "pairing open" in stack.fw.text()
