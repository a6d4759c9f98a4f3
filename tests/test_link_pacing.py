"""The vehicle link paces what it sends by the room its transmit path has (firmware_model/app/link/out.py):
what was asked for goes first and whole, the telemetry sheds; AUTOPILOT_VERSION's revision; and at
--speed 0 the firmware host holds the lockstep for a ground station that is there
(`FirmwareHost.gcs_hold_s`), not for one that is gone."""

from __future__ import annotations

import itertools
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from firmware_model.app.link.out import QUEUE_BYTES, Out
from firmware_model.app.link.telemetry import source_revision
from firmware_model.app.params import TABLE
from firmware_model.app.resources import SCI_TX_BYTES
from firmware_model.host.process import SCI_TX_RING, gcs_heartbeat_in
from mavdialect import mavlink as ml
from mavdialect.wire import GCS, VEHICLE
from tests import ROOT
from tests.helpers import Gcs, command, decode, encoder
from tests.processes import Stack

N_PARAMS = len(TABLE)


# ---- the output side alone
class _Wire:
    """A transmit path with `free` bytes of room: what is written takes room until `drain`."""

    def __init__(self, free: int) -> None:
        self.free, self.frames = free, list[bytes]()

    def write(self, data: bytes) -> None:
        assert len(data) <= self.free, "written beyond the room the link was told of"
        self.free -= len(data)
        self.frames.append(data)


def _types(frames: list[bytes]) -> list[str]:
    return [m.get_type() for m in decode(list(frames))]


def test_asked_for_messages_wait_in_order_and_go_before_telemetry() -> None:
    wire = _Wire(60)
    out = Out(wire.write, *VEHICLE, room=lambda: wire.free)
    out.send(ml.MAVLink_command_ack_message(400, 0, 0, 0, 0, 0))  # fits: at once
    out.statustext(ml.MAV_SEVERITY_WARNING, "x" * 120)  # three chunks: no room, they wait
    assert _types(wire.frames) == ["COMMAND_ACK"] and out.backlogged
    assert not out.fits(ml.MAVLink_heartbeat_message)  # telemetry waits behind them
    wire.free = 1000
    out.flush()
    assert _types(wire.frames) == ["COMMAND_ACK"] + ["STATUSTEXT"] * 3 and not out.backlogged
    seqs = [m.get_seq() for m in decode(list(wire.frames))]
    assert seqs == list(range(4))  # sent in the order packed: no gap a GCS would count as loss
    assert out.fits(ml.MAVLink_heartbeat_message) and out.asked_dropped == 0


def test_the_queue_is_bounded_and_what_overflows_it_is_counted() -> None:
    wire = _Wire(0)
    out = Out(wire.write, *VEHICLE, room=lambda: wire.free)
    msg = ml.MAVLink_param_value_message(b"CMAC_NU", 1.0, ml.MAV_PARAM_TYPE_REAL32, 30, 1)
    for _ in range(20):
        out.send(msg)
    assert out.queued_bytes <= QUEUE_BYTES and out.queue_high_water <= QUEUE_BYTES
    assert out.asked_dropped == 20 - out.queued_bytes // len(msg.pack(ml.MAVLink(None)))
    assert not wire.frames


def test_the_tx_side_s_ram_is_the_ring_and_the_queue() -> None:
    assert SCI_TX_RING + QUEUE_BYTES == SCI_TX_BYTES


# ---- in process, through the SCI and the AC4490 model
def _host_flight(stream_attitude: bool, rf_loss: float = 0.0, ask_at: int = 80) -> tuple[Any, list[Any]]:
    from autopilot.params import preset
    from firmware_model.app.firmware import FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.devices.ac4490 import RadioParams
    from firmware_model.host.process import FirmwareHost
    from harness import InMemoryTransport, Lockstep
    from sim.runner import SimRunner
    from sim.scenario import Scenario

    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False), out.append,
                        RadioParams(loss=rf_loss, seed=7))
    run = SimRunner(Scenario(start="ground").build(), Lockstep(InMemoryTransport(host)), 0.0)
    g = encoder()
    for k in range(200 * 3):  # 3 s
        if k == 40 and stream_attitude:
            host.gcs_in(command(ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_ATTITUDE, 20000, mav=g))
        if k == ask_at:
            host.gcs_in(bytes(ml.MAVLink_param_request_list_message(*VEHICLE).pack(g)))
        run.step()
    return host, decode(out)


@pytest.mark.parametrize("stream_attitude", [False, True], ids=["default-rates", "attitude-50hz"])
def test_a_list_asked_for_once_arrives_whole_through_the_radio(stream_attitude: bool) -> None:
    """Before the link paced by the ring's room, 7 of the 30 went missing at the full ring."""
    host, msgs = _host_flight(stream_attitude)
    got = {m.param_index for m in msgs if m.get_type() == "PARAM_VALUE"}
    assert got == set(range(N_PARAMS)), sorted(set(range(N_PARAMS)) - got)
    assert host.sci.messages_dropped == 0
    att = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    if stream_attitude:  # the stream was at 50 Hz, and shed (not dropped) while the list went
        assert host.link.out.shed > 0
        late = [b - a for a, b in itertools.pairwise(att) if a > 1000]
        assert late and min(late) == 20
        status = [m for m in msgs if m.get_type() == "SYS_STATUS"]
        assert status and status[-1].errors_count1 > 0  # SYS_STATUS tells the GCS what was shed
    vehicle_seqs = [m.get_seq() for m in msgs if m.get_srcComponent() == VEHICLE.compid]
    gaps = sum((b - a - 1) % 256 for a, b in itertools.pairwise(vehicle_seqs))
    assert gaps == 0  # nothing the vehicle sent was lost on the way (a clean radio)


def test_a_list_asked_for_once_arrives_whole_through_a_radio_losing_five_percent_at_50_hz() -> None:
    """Under load: ATTITUDE at 50 Hz with the rest of the telemetry, 5% of the RF attempts lost each way.
    What the RF loses the AC4490 sends again (addressed mode, four retries, as the vehicle's radio does)
    and the link never drops a value at the SCI's ring: every index arrives from the one request. (A
    packet lost five times over, 3e-7 at 5%, would be gone: a ground station's read by index, as
    QGroundControl and MAVProxy send for the gaps, gets it.)"""
    host, msgs = _host_flight(stream_attitude=True, rf_loss=0.05, ask_at=60)
    got = {m.param_index for m in msgs if m.get_type() == "PARAM_VALUE"}
    assert got == set(range(N_PARAMS)), sorted(set(range(N_PARAMS)) - got)
    radio = host.radio.stats()
    assert radio["up_fixed"] > 0 and radio["up_lost"] == 0, radio  # the RF lost some: retried, none lost
    assert host.sci.messages_dropped == 0 and host.link.out.asked_dropped == 0
    assert host.link.out.shed > 0  # the telemetry gave way, not the list


# ---- AUTOPILOT_VERSION
def test_autopilot_version_carries_the_source_s_revision() -> None:
    """From a git checkout (CI's clean clone is one), the revision in PX4's layout; a source tree without
    git has nothing to compare with."""
    rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                         check=False).stdout.strip()
    if not rev:
        pytest.skip("the source is not a git checkout")
    from tests.helpers import vehicle_link

    link, out = vehicle_link()
    link.receive(command(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    link.tick(20_000)
    av = [m for m in decode(out) if m.get_type() == "AUTOPILOT_VERSION"]
    assert len(av) == 1
    custom = bytes(av[0].flight_custom_version)
    assert custom[::-1].hex() == rev[:16]  # PX4's layout: a ground station reads it from the last byte
    assert list(av[0].middleware_custom_version) == [0] * 8 and list(av[0].os_custom_version) == [0] * 8


def test_autopilot_version_outside_a_checkout_is_zeros(tmp_path: Path) -> None:
    """A tree that is not a checkout of the project (an installed package): zeros, not text."""
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "quadsitl"\n')
    assert source_revision(tmp_path) == bytes(8)
    assert source_revision(tmp_path / "nowhere") == bytes(8)


# ---- the GCS heartbeat the host sees arrive
def test_the_host_sees_a_gcs_heartbeat_among_frames() -> None:
    g = encoder()
    hb = bytes(ml.MAVLink_heartbeat_message(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3).pack(g))
    other = bytes(ml.MAVLink_heartbeat_message(ml.MAV_TYPE_QUADROTOR, 0, 0, 0, 4, 3).pack(g))
    cmd = command(ml.MAV_CMD_NAV_LAND, mav=g)
    assert gcs_heartbeat_in(cmd + hb) and gcs_heartbeat_in(hb)
    assert not gcs_heartbeat_in(cmd) and not gcs_heartbeat_in(other + cmd) and not gcs_heartbeat_in(b"")
    g1 = ml.MAVLink(None, srcSystem=GCS.sysid, srcComponent=GCS.compid)
    g1.WIRE_PROTOCOL_VERSION = "1.0"
    hb1 = ml.MAVLink_heartbeat_message(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
    ml1 = bytes(hb1.pack(g1, force_mavlink1=True))
    assert ml1[0] == 0xFE and gcs_heartbeat_in(ml1)


def test_the_host_holds_only_for_a_gcs_that_keeps_the_vehicle_s_time_and_was_heard_lately() -> None:
    from autopilot.params import preset
    from firmware_model.app.firmware import FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.host.process import GCS_GRACE_S, GCS_MARGIN_US, FirmwareHost

    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False),
                        list[bytes]().append)
    link = host.link
    assert link is not None and host.gcs_hold_s(0.0) == 0.0  # no GCS yet
    timeout_us = round(host.fw.flight.params.gcs_timeout_s * 1e6)
    link.gcs_seen_us, link.gcs_gap_us = 10_000_000, 1_000_000  # a HEARTBEAT a vehicle second
    host.gcs_heard_wall, host._gcs_taken_wall = 100.0, 100.01  # heard, and taken
    host.t_us = 10_000_000 + timeout_us - GCS_MARGIN_US - 20_000
    assert host.gcs_hold_s(100.1) == 0.0  # not near the timeout yet
    host.t_us += 20_000
    assert host.gcs_hold_s(100.1) == pytest.approx(GCS_GRACE_S - 0.1)  # near it: wait for the GCS
    assert host.gcs_hold_s(100.0 + GCS_GRACE_S) == 0.0  # not heard for the grace: gone, the vehicle goes on
    host.gcs_heard_wall = 100.2  # its next HEARTBEAT came in: on its way to the firmware, no hold
    assert host.gcs_hold_s(100.2) == 0.0
    host.gcs_heard_wall = 100.0
    link.gcs_gap_us = timeout_us  # a HEARTBEAT a wall second at a high speed: not waited for
    assert host.gcs_hold_s(100.1) == 0.0


# ---- the processes: a plain pymavlink client asks once
def _list_once(conn: Any, timeout: float = 20.0) -> set[int]:
    conn.mav.param_request_list_send(*VEHICLE)
    got: set[int] = set()
    end = time.monotonic() + timeout
    while time.monotonic() < end and len(got) < N_PARAMS:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None:
            got.add(m.param_index)
    return got


@pytest.mark.system
@pytest.mark.parametrize(("speed", "radio"), [("1", "ideal"), ("10", "ideal"), ("1", "ac4490"),
                                              ("10", "ac4490"), ("1", "ac4490-loss-5%")])
def test_a_pymavlink_client_asking_once_gets_every_parameter(vehicle_stack: Callable[..., Stack], speed: str,
                                                            radio: str) -> None:
    """Asked once, no retries: every index, at the default rates and with ATTITUDE at 50 Hz besides; also
    through a radio that loses 5% of its RF attempts (its retries carry them)."""
    loss = ("--radio-loss", "0.05") if radio.endswith("5%") else ()
    stack = vehicle_stack(speed=speed, fw_args=("--radio", radio.split("-")[0], *loss), start=False)
    conn = mavutil.mavlink_connection(stack.gcs_url, source_system=GCS.sysid, source_component=GCS.compid)
    try:
        stack.start()
        assert conn.wait_heartbeat(timeout=30) is not None, stack.fw.text()
        got = _list_once(conn)
        assert got == set(range(N_PARAMS)), (sorted(set(range(N_PARAMS)) - got), stack.fw.text())
        conn.mav.command_long_send(*VEHICLE, ml.MAV_CMD_SET_MESSAGE_INTERVAL, 0, ml.MAVLINK_MSG_ID_ATTITUDE,
                                   20000, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        assert ack is not None and ack.result == ml.MAV_RESULT_ACCEPTED
        got = _list_once(conn)
        assert got == set(range(N_PARAMS)), sorted(set(range(N_PARAMS)) - got)
    finally:
        conn.close()


# ---- the processes at --speed 0: a GCS that stalls is not lost, one that is gone is
def _run_until(gcs: Gcs, vtime_s: float, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not gcs.vtime >= vtime_s:
        gcs.pump(0.05)
    assert gcs.vtime >= vtime_s, gcs.vtime


def _back_texts(gcs: Gcs) -> list[str]:
    return [t for t in gcs.texts if t.startswith("GCS back")]


@pytest.mark.system
def test_at_full_speed_a_stalled_gcs_is_not_lost_and_a_gone_one_is(
        vehicle_stack: Callable[..., Stack]) -> None:
    """The test's GCS sleeps (no HEARTBEAT, nothing read), as a descheduled process does: 0.6 s of wall
    time, which at --speed 0 is well over FS_GCS_TIMEOUT (5 s) of the vehicle's unless the host holds;
    then 5 s silent, past the hold's grace: the vehicle lost it, and says so when it comes back."""
    stack = vehicle_stack(speed="0", start=False)
    with stack, Gcs(stack.gcs_url) as gcs:
        stack.start()
        assert gcs.wait_heartbeat(30) is not None, stack.fw.text()
        _run_until(gcs, 3.0)
        for _ in range(3):  # stalled three times, each time back within the grace
            time.sleep(0.6)
            t0 = gcs.vtime
            _run_until(gcs, t0 + 8.0)  # the vehicle goes on once it hears the GCS again
        assert not _back_texts(gcs), gcs.texts
        end = time.monotonic() + 5.0  # gone: it reads (so that its socket has room for what comes when it
        while time.monotonic() < end:  # is back) but says nothing; past the grace the vehicle runs on
            gcs.c.recv_match(blocking=True, timeout=0.05)
        end = time.monotonic() + 20
        while time.monotonic() < end and not _back_texts(gcs):
            gcs.pump(0.1)
        back = _back_texts(gcs)
        assert back, (gcs.texts, stack.fw.text())
        assert float(back[0].split()[3]) > 5.0, back  # "GCS back after N s": it had been lost
        stack.fw.stop()
        assert "the lockstep waited" in stack.fw.text(), stack.fw.text()  # what held, and says so
