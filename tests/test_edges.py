"""The edges a hostile test found: each one refused with its reason, nothing else changed."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import time

import pytest

from autopilot.params import preset
from firmware_model.firmware import FirmwareConfig
from firmware_model.params import Params
from firmware_model.process import FirmwareHost
from firmware_model.radio import RadioParams
from harness import InMemoryTransport, Lockstep, SensorFrame
from harness.options import BENCH_PORT, HARNESS_PORT, VEHICLE_PORT, bind_towards, port
from harness.udp import UdpFirmwareEnd
from mavdialect import mavlink as ml
from mavdialect import ned
from mavdialect.wire import SIM, VEHICLE, FlightState
from sim.bench import Bench
from sim.process import bench_link
from sim.runner import SimRunner
from sim.scenario import Scenario
from sim.wind import Wind
from tests.helpers import ROOT, command, decode, encoder, free_udp_port, vehicle_link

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


def test_the_sim_refuses_a_speed_it_cannot_run_at() -> None:
    p = subprocess.run([sys.executable, "-m", "sim.process", "--speed", "1e-45"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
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
    conn.timeout = 0.3  # BENCH_FORGET_S, shortened for the test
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


def test_goto_with_a_yaw_turns_the_aircraft_and_says_so() -> None:
    """A position with a yaw: the paper's ORIENT turns the aircraft (roll and pitch level, height held),
    then it hovers in the frame re-zeroed there, at that yaw, and flies to the position; what the vehicle
    reports (POSITION_TARGET_LOCAL_NED's yaw, STATUSTEXT) is what it does."""
    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False), out.append,
                        None)
    scen = Scenario(sensors="real", seed=3, start="ground")
    vehicle = scen.build()
    runner = SimRunner(vehicle, Lockstep(InMemoryTransport(host)), scen.hold_s)
    g = encoder()
    yaw = math.radians(45)
    script = {
        3.0: command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=g),
        3.5: command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0, mav=g),
        9.0: bytes(ml.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x09F8, 0.5, 0.5, -1.0, 0, 0, 0, 0, 0, 0, yaw, 0).pack(g)),
    }
    targets = []
    for k in range(round(25.0 * 1e6 / runner.frame_us)):
        t = k * runner.frame_us / 1e6
        for when, data in script.items():
            if abs(t - when) < 1e-9:
                host.gcs_in(data)
        assert runner.step() is not None
        if k % 200 == 0:
            targets += [m for m in decode(out) if m.get_type() in ("POSITION_TARGET_LOCAL_NED", "STATUSTEXT")]
    texts = [m.text for m in targets if m.get_type() == "STATUSTEXT"]
    assert "turning to yaw 45 deg" in texts and any(t.startswith("turned: holding yaw 4") for t in texts)
    s = vehicle.state
    assert abs(ned.yaw_to_ned(s[8]) - yaw) < math.radians(3)  # it turned
    n, e, d = ned.to_ned(s[0], s[1], s[2])
    assert math.dist((n, e, d), (0.5, 0.5, -1.0)) < 0.10  # and flew to the position
    held = [m.yaw for m in targets if m.get_type() == "POSITION_TARGET_LOCAL_NED"][-1]
    assert abs(held - yaw) < math.radians(3) and host.fw.flight.state == FlightState.HOVER
