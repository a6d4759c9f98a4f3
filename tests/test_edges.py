"""The edges a hostile test found: each one refused with its reason, nothing else changed."""

from __future__ import annotations

import math
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from autopilot.params import preset
from firmware_model.app.firmware import FirmwareConfig
from firmware_model.app.params import Params
from firmware_model.devices.ac4490 import RadioParams
from firmware_model.host.process import FirmwareHost
from harness import SensorFrame
from harness.options import BENCH_PORT, HARNESS_PORT, VEHICLE_PORT, bind_towards, port
from harness.udp import UdpFirmwareEnd
from mavdialect import mavlink as ml
from mavdialect.wire import SIM, VEHICLE, FlightState
from sim.bench import Bench
from sim.process import BENCH_FORGET_S, bench_link
from sim.scenario import Scenario
from sim.wind import Wind
from tests import ROOT
from tests.helpers import Gcs, command, decode, encoder, vehicle_link
from tests.processes import Stack, free_udp_port, run

VOLTS = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)


def _acks(out: list[bytes]) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in decode(out) if m.get_type() == "COMMAND_ACK"]


@pytest.mark.parametrize("radio", [None, RadioParams()], ids=["no-radio", "ac4490"])
def test_two_junk_bytes_do_not_swallow_the_next_commands(radio: RadioParams | None) -> None:
    """`fd ff` alone in a datagram (a MAVLink 2 frame "255 bytes long") used to make the vehicle drop the
    next five valid commands: a datagram is parsed on its own, and only whole frames go on."""
    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False), out.append,
                        radio)
    host.gcs_in(b"\xfd\xff")
    for _ in range(5):
        host.gcs_in(command(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    for k in range(400):  # two seconds of frames: every command crosses the radio and is handled
        host.on_frame(SensorFrame(k + 1, k * 5000, VOLTS, 1, (0.0, 0.0, 0.0, 0.0)))
    assert _acks(out) == [(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAV_RESULT_ACCEPTED)] * 5
    assert host.ingress is not None and host.ingress.dropped == 1


def _bench() -> tuple[Bench, list[bytes]]:
    out: list[bytes] = []
    return Bench(Scenario().build(), Wind(1), out.append), out


def test_the_bench_parses_each_datagram_on_its_own() -> None:
    bench, out = _bench()
    bench.receive(b"\xfd\xff")
    for _ in range(5):
        bench.receive(command(ml.MAV_CMD_QS_SIM_PAYLOAD, 0.01, target=SIM))
    assert _acks(out) == [(ml.MAV_CMD_QS_SIM_PAYLOAD, ml.MAV_RESULT_ACCEPTED)] * 5


def _param_set(name: str, v: float) -> bytes:
    return bytes(ml.MAVLink_param_set_message(*SIM, name.encode(), v, ml.MAV_PARAM_TYPE_REAL32)
                 .pack(encoder()))


@pytest.mark.parametrize(("name", "value", "why"), [
    ("SIM_DIST_ENABLE", 0.5, "whole numbers"),
    ("SIM_SPEED", 1.4e-45, "0, or 0.01"),
    ("SIM_SPEED", math.inf, "finite"),
])
def test_bench_parameters_take_only_what_the_sim_runs_with(name: str, value: float, why: str) -> None:
    bench, out = _bench()
    before = dict(bench.values)
    bench.receive(_param_set(name, value))
    assert bench.values == before  # nothing changed: the disturbance stays off, the speed stays
    texts = [m.text for m in decode(out) if m.get_type() == "STATUSTEXT"]
    assert any(name in t and why in t for t in texts), texts


@pytest.mark.system
def test_the_sim_refuses_a_speed_it_cannot_run_at() -> None:
    p = run([sys.executable, "-m", "sim.process", "--speed", "1e-45"], cwd=ROOT, capture_output=True,
            text=True, timeout=60)
    assert p.returncode == 2 and "SIM_SPEED" in p.stderr


@pytest.mark.parametrize("yaw", [math.inf, -math.inf, math.nan])
def test_a_setpoint_with_a_non_finite_yaw_is_refused_like_any_other(yaw: float,
                                                                   caplog: pytest.LogCaptureFixture) -> None:
    link, out = vehicle_link()
    with caplog.at_level("WARNING"):
        link.receive(bytes(ml.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x09F8, 1.0, 0.0, -1.0, 0, 0, 0, 0, 0, 0, yaw, 0)
            .pack(encoder())))
    msgs = decode(out)
    acks = [m for m in msgs if m.get_type() == "QS_SETPOINT_ACK"]
    assert acks and acks[0].result == ml.MAV_RESULT_DENIED
    assert any("not a finite number" in m.text for m in msgs if m.get_type() == "STATUSTEXT")
    assert "Traceback" not in caplog.text and "failed" not in caplog.text


def test_no_two_instances_share_a_port() -> None:
    seen: dict[int, str] = {}
    for n in range(101):
        for base, what in ((HARNESS_PORT, "harness"), (VEHICLE_PORT, "vehicle"), (BENCH_PORT, "bench")):
            p = port(base, n)
            assert p not in seen, f"instance {n}'s {what} port {p} is {seen[p]}"
            seen[p] = f"instance {n}'s {what} port"


def test_our_client_sockets_bind_to_the_interface_of_their_peer() -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    bind_towards(s, "127.0.0.1")
    assert s.getsockname()[0] == "127.0.0.1"  # not 0.0.0.0: no other host reaches it
    s.close()
    end = UdpFirmwareEnd(lambda f: None, port=free_udp_port())  # type: ignore[arg-type,return-value]
    assert end.sock.getsockname()[0] == "127.0.0.1"
    end.close()


def test_the_bench_forgets_senders_it_no_longer_hears() -> None:
    bport = free_udp_port()
    conn = bench_link(f"udpin:127.0.0.1:{bport}")
    assert conn.timeout == BENCH_FORGET_S
    conn.timeout = 0.3  # shortened for the test
    senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(30)]
    hb = bytes(ml.MAVLink_heartbeat_message(ml.MAV_TYPE_GCS, 0, 0, 0, 0, 3).pack(encoder()))
    try:
        for s in senders:
            s.sendto(hb, ("127.0.0.1", bport))
        deadline = time.monotonic() + 5
        while len(conn.clients) < 30 and time.monotonic() < deadline:
            conn.recv()
        assert len(conn.clients) == 30
        time.sleep(0.4)
        senders[0].sendto(hb, ("127.0.0.1", bport))  # one is still there
        while conn.recv():
            pass
        conn.write(hb)
        assert conn.clients == {("127.0.0.1", senders[0].getsockname()[1])}
    finally:
        for s in senders:
            s.close()
        conn.close()


@pytest.mark.system
def test_no_other_local_socket_can_fly_the_aircraft_or_take_its_ports(
        vehicle_stack: Callable[..., Stack]) -> None:
    """The vehicle's socket is connected to its GCS: an ARM from a third socket reaches nothing; and the
    ports our ends listen on cannot be bound a second time (mavutil sets SO_REUSEADDR; we clear it)."""
    stack = vehicle_stack(speed="4", bench=True, fw_args=("--radio", "ideal"), start=False)
    vport, bport = stack.vehicle, stack.bench
    with Gcs(stack.gcs_url) as gcs:
        stack.start()
        assert gcs.wait_state(FlightState.DISARMED, 90)
        vehicle = next(iter(gcs.c.clients))
        intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        intruder.bind(("127.0.0.1", 0))
        intruder.settimeout(0.5)
        for _ in range(20):
            intruder.sendto(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1), vehicle)
        with pytest.raises(OSError):
            intruder.recvfrom(2048)  # no answer: nothing reached the vehicle
        assert gcs.wait_state(FlightState.DISARMED, 10)  # and it is still disarmed
        for p in (vport, bport):  # the GCS's port and the bench's: not to be shared
            thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            thief.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            with pytest.raises(OSError):
                thief.bind(("127.0.0.1", p))
            thief.close()
        intruder.close()
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED  # its GCS can


@pytest.mark.system
def test_the_firmware_process_refuses_a_rate_the_sim_process_s_frames_do_not_sample(tmp_path: Path) -> None:
    """The three processes fly the 50 Hz build: the paper preset's 1 kHz loop is refused, with where it
    flies instead, before a port or the EEPROM is touched."""
    p = run([sys.executable, "-m", "firmware_model.host.process", "--preset", "paper"], cwd=tmp_path,
            capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "preset paper asks 1000 Hz" in p.stderr and "--inner-hz" in p.stderr
    assert list(tmp_path.iterdir()) == []  # no EEPROM image made
