"""The vehicle link's MAVLink sequences, as MAVProxy and MAVSDK drive them (checked on the bytes).

MAVProxy (1.8.75) was run by hand against `quadsitl up`: it detects the vehicle, fetches the 17
parameters, and polls MAV_CMD_GET_HOME_POSITION. MAVSDK finds an autopilot by its HEARTBEAT, asks for
AUTOPILOT_VERSION (MAV_CMD_REQUEST_MESSAGE) and sets stream rates with SET_MESSAGE_INTERVAL.
"""

from __future__ import annotations

import math
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest

from autopilot.law import M_PSI, M_VX, M_VY, M_VZ, M_X, M_Y, M_Z
from firmware_model.app.controller_fx import FxController
from firmware_model.app.link import VehicleLink
from firmware_model.app.link.setpoints import EPISODE_GAP_US
from firmware_model.app.params import TABLE, Params
from mavdialect import mavlink as ml
from mavdialect.wire import GCS, VEHICLE, FlightState, Peer
from tests.helpers import ack_results, command, decode, encoder, fence_on, heartbeat_state, vehicle_link

G = encoder()


def _cmd(link: VehicleLink, out: list[bytes], cmd: int, *p: float) -> list[Any]:
    link.receive(command(cmd, *p))
    return decode(out)


def _run(link: VehicleLink, t0_us: int, seconds: float) -> None:
    for k in range(round(seconds * 50)):
        link.tick(t0_us + k * 20_000)


def test_default_telemetry_rates() -> None:
    link, out = vehicle_link()
    _run(link, 0, 2.0)
    names = [m.get_type() for m in decode(out)]
    for name, n in (("HEARTBEAT", 2), ("SYS_STATUS", 2), ("ATTITUDE", 20), ("LOCAL_POSITION_NED", 20),
                    ("RAW_IMU", 20), ("SERVO_OUTPUT_RAW", 20), ("QS_CMAC_STATUS", 10),
                    ("POSITION_TARGET_LOCAL_NED", 10), ("GLOBAL_POSITION_INT", 4), ("HOME_POSITION", 1)):
        assert names.count(name) == n, (name, names.count(name))


def test_heartbeat_identity_and_armed_flag() -> None:
    link, out = vehicle_link()
    link.fw.flight.booted(0.0, 0.0, 0.0, 0.0)
    link.tick(0)
    hb = next(m for m in decode(out) if m.get_type() == "HEARTBEAT")
    # the mode table's layout (PX4's): AUTO (4) READY (1) on the ground, the armed flag says which
    assert (hb.type, hb.autopilot, hb.custom_mode) == (ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC,
                                                       4 << 16 | 1 << 24)
    assert heartbeat_state(hb) == FlightState.DISARMED
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == VEHICLE
    assert not hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    acks = [m for m in _cmd(link, out, ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) if m.get_type() == "COMMAND_ACK"]
    assert acks[0].result == ml.MAV_RESULT_ACCEPTED
    link.tick(1_000_000)
    hb = next(m for m in decode(out) if m.get_type() == "HEARTBEAT")
    assert hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED and heartbeat_state(hb) == FlightState.ARMED
    assert hb.system_status == ml.MAV_STATE_ACTIVE


def test_autopilot_version_home_and_message_interval() -> None:
    link, out = vehicle_link()
    got = _cmd(link, out, ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    av = next(m for m in got if m.get_type() == "AUTOPILOT_VERSION")
    assert av.capabilities & ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    # the release as the installed distribution names it (pyproject.toml), a byte each and the type
    major, minor, patch = (int(p) for p in metadata.version("quadsitl").split(".")[:3])
    assert av.flight_sw_version == major << 24 | minor << 16 | patch << 8 | ml.FIRMWARE_VERSION_TYPE_OFFICIAL
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [ml.MAV_RESULT_ACCEPTED]
    got = _cmd(link, out, ml.MAV_CMD_GET_HOME_POSITION)
    assert [m.get_type() for m in got] == ["HOME_POSITION", "COMMAND_ACK"]
    # the home on the map: the takeoff point through the home origin (by default ArduPilot SITL's)
    home, origin = got[0], link.params.origin()
    assert (home.latitude, home.longitude, home.altitude) == (
        round(origin.lat * 1e7), round(origin.lon * 1e7), 584_000)
    got = _cmd(link, out, ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    assert [(m.latitude, m.longitude, m.altitude) for m in got if m.get_type() == "GPS_GLOBAL_ORIGIN"] == [
        (home.latitude, home.longitude, home.altitude)]
    # ATTITUDE at 50 Hz, RAW_IMU off, for one second
    _cmd(link, out, ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_ATTITUDE, 20_000)
    _cmd(link, out, ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_RAW_IMU, -1)
    _run(link, 0, 1.0)
    names = [m.get_type() for m in decode(out)]
    assert names.count("ATTITUDE") == 50 and names.count("RAW_IMU") == 0
    bad = _cmd(link, out, ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_ATTITUDE, 10)
    assert [m.result for m in bad if m.get_type() == "COMMAND_ACK"] == [ml.MAV_RESULT_DENIED]
    # REQUEST_DATA_STREAM, as MAVProxy sends it: all streams at 2 Hz
    link.receive(ml.MAVLink_request_data_stream_message(*VEHICLE, ml.MAV_DATA_STREAM_ALL, 2, 1).pack(G))
    _run(link, 2_000_000, 1.0)
    names = [m.get_type() for m in decode(out)]
    assert names.count("ATTITUDE") == 2 and names.count("RAW_IMU") == 2


def test_the_estimate_on_the_map_through_the_home_origin(tmp_path: Path, monkeypatch: Any) -> None:
    """GLOBAL_POSITION_INT is the estimate (LOCAL_POSITION_NED's) through HOME_LAT/LON/ALT, which the
    EEPROM keeps; the home moves with the takeoff point. 10 m north of the origin is 10 / 111319.5 deg."""
    ee = tmp_path / "ee.bin"
    params = Params(ee)
    for name, v in (("HOME_LAT", 51.08), ("HOME_LON", -114.13), ("HOME_ALT", 1111.0)):
        params.set(name, v)
    link, out = vehicle_link(ee)
    o = link.origin
    assert (o.lat, o.lon, o.alt) == pytest.approx((51.08, -114.13, 1111.0), abs=1e-5)
    link.fw.flight.booted(10.0, 4.0, 0.0, 0.0)  # takeoff point 10 m north, 4 m west (paper frame)
    meas = [0.0] * 12
    meas[M_X], meas[M_Y], meas[M_Z] = 10.0, 4.0, 2.0  # the estimate: above it, 2 m up
    meas[M_VX], meas[M_VY], meas[M_VZ] = 0.5, 0.25, 0.1  # north, west, up (paper frame)
    meas[M_PSI] = -math.pi / 2  # the paper's psi turns counter-clockwise: -90 deg is east, NED 90 deg
    monkeypatch.setattr(link.telemetry, "measurement", lambda: meas)
    got = _cmd(link, out, ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    g = next(m for m in got if m.get_type() == "GLOBAL_POSITION_INT")
    deg_m = 111_319.4908  # a degree of latitude, m
    assert g.lat == round((o.lat + 10.0 / deg_m) * 1e7)
    assert g.lon == round((o.lon - 4.0 / (deg_m * math.cos(math.radians(o.lat)))) * 1e7)
    assert (g.alt, g.relative_alt) == (round((o.alt + 2.0) * 1000), 2000)
    assert (g.vx, g.vy, g.vz, g.hdg) == (50, -25, -10, 9000)  # cm/s north, east, down; cdeg
    home = next(m for m in _cmd(link, out, ml.MAV_CMD_GET_HOME_POSITION) if m.get_type() == "HOME_POSITION")
    assert (home.latitude, home.longitude, home.x, home.y) == (g.lat, g.lon, 10.0, -4.0)
    assert home.altitude == round(o.alt * 1000)


def test_parameter_list_and_an_unsupported_command() -> None:
    link, out = vehicle_link()
    link.receive(ml.MAVLink_param_request_list_message(*VEHICLE).pack(G))
    _run(link, 0, 1.0)
    pv = [m for m in decode(out) if m.get_type() == "PARAM_VALUE"]
    assert [m.param_index for m in pv] == list(range(len(TABLE)))
    assert all(m.param_count == len(TABLE) and len(m.param_id) <= 16 for m in pv)
    for k in range(3):
        got = _cmd(link, out, 12345)
        assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [ml.MAV_RESULT_UNSUPPORTED]
        assert len([m for m in got if m.get_type() == "STATUSTEXT"]) == (1 if k == 0 else 0)


def test_a_retransmitted_command_gets_its_first_result_and_is_not_run_again() -> None:
    """The radio lost a land's ACK; by the retransmission (confirmation 1) the aircraft has landed and
    disarmed. The vehicle answers the retransmission with the land's ACCEPTED, not a refusal of the land
    it did; a new land (confirmation 0) is a new command and is refused; a retransmission of a refused
    command, of a query, with other parameters, of an older command, or from another sender, is run."""
    link, out = vehicle_link()
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.state = FlightState.HOVER
    land = ml.MAV_CMD_NAV_LAND
    nan = float("nan")  # as ground stations send a parameter they leave as is
    assert ack_results(_cmd(link, out, land, 0, 0, 0, nan)) == [ml.MAV_RESULT_ACCEPTED]
    assert fl.state == FlightState.LAND
    fl.state = FlightState.DISARMED  # it landed
    got = decode_after(link, out, command(land, 0, 0, 0, nan, confirmation=1))
    assert ack_results(got) == [ml.MAV_RESULT_ACCEPTED] and fl.state == FlightState.DISARMED
    assert not [m for m in got if m.get_type() == "STATUSTEXT"]
    assert ack_results(decode_after(link, out, command(land))) == [ml.MAV_RESULT_DENIED]
    # a refused land did nothing: its retransmission runs again, and says why again
    got = decode_after(link, out, command(land, confirmation=1))
    assert ack_results(got) == [ml.MAV_RESULT_DENIED]
    assert [m.text for m in got if m.get_type() == "STATUSTEXT"] == ["land refused: not flying (disarmed)"]
    # a query only asks: its retransmission is answered again, the message and the ACK (both may be lost)
    for k in (0, 1):
        got = decode_after(link, out, command(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                              confirmation=k))
        assert [m.get_type() for m in got] == ["AUTOPILOT_VERSION", "COMMAND_ACK"]
    # arm, then a retransmission of it with other parameters is another command
    arm = ml.MAV_CMD_COMPONENT_ARM_DISARM
    assert ack_results(_cmd(link, out, arm, 1)) == [ml.MAV_RESULT_ACCEPTED] and fl.state == FlightState.ARMED
    assert ack_results(decode_after(link, out, command(arm, 0, confirmation=1))) == [ml.MAV_RESULT_ACCEPTED]
    assert fl.state == FlightState.DISARMED
    # a retransmission of an older command, another one sent since, is run as it comes
    fl.state = FlightState.HOVER
    assert ack_results(_cmd(link, out, land)) == [ml.MAV_RESULT_ACCEPTED]
    fl.state = FlightState.DISARMED
    assert ack_results(_cmd(link, out, arm, 0)) == [ml.MAV_RESULT_ACCEPTED]
    assert ack_results(decode_after(link, out, command(land, confirmation=2))) == [ml.MAV_RESULT_DENIED]
    # each sender's own: another ground station's retransmission of the same land is not this one's
    fl.state = FlightState.HOVER
    assert ack_results(_cmd(link, out, land)) == [ml.MAV_RESULT_ACCEPTED]
    fl.state = FlightState.DISARMED
    other = decode_after(link, out, command(land, confirmation=1, mav=encoder(Peer(254, GCS.compid))))
    assert ack_results(other) == [ml.MAV_RESULT_DENIED]


def decode_after(link: VehicleLink, out: list[bytes], data: bytes) -> list[Any]:
    link.receive(data)
    return decode(out)


def test_mode_adaptation_law_learning_and_velocity_commands() -> None:
    link, out = vehicle_link()
    fw = link.fw
    fw.flight.booted(0.0, 0.0, 0.0, 0.0)
    assert fw.law.status().adapt == "alt"

    def result(msgs: list[Any]) -> int:
        return next(m.result for m in msgs if m.get_type() == "COMMAND_ACK")

    # the project's commands: the law with its nu, then learning off; a bad law is refused
    assert result(_cmd(link, out, ml.MAV_CMD_QS_SET_ADAPT, 1, 0.5)) == ml.MAV_RESULT_ACCEPTED
    assert isinstance(fw.law, FxController) and fw.law.p.adapt == "emod" and fw.law.p.nu == 0.5
    assert link.params.values["CMAC_ADAPT"] == 1
    assert result(_cmd(link, out, ml.MAV_CMD_QS_SET_ADAPT, 7)) == ml.MAV_RESULT_DENIED
    assert result(_cmd(link, out, ml.MAV_CMD_QS_SET_ADAPT, 0, float("inf"))) == ml.MAV_RESULT_DENIED
    assert fw.law.status().adapt == "emod"
    assert result(_cmd(link, out, ml.MAV_CMD_QS_SET_LEARNING, 0)) == ml.MAV_RESULT_ACCEPTED
    assert not fw.law.learning_on
    # DO_SET_MODE: land (PX4's AUTO/LAND, ArduCopter's 9) needs flight
    assert result(_cmd(link, out, ml.MAV_CMD_DO_SET_MODE, 1, 4, 6)) == ml.MAV_RESULT_DENIED
    assert result(_cmd(link, out, ml.MAV_CMD_DO_SET_MODE, 1, 9)) == ml.MAV_RESULT_DENIED
    assert result(_cmd(link, out, ml.MAV_CMD_DO_SET_MODE, 0, 4)) == ml.MAV_RESULT_DENIED  # no custom flag
    fw.flight.arm(True)
    fw.flight.takeoff(1.0, 0.0)
    for _ in range(150):
        fw.flight.tick(0.0, 0.0, fw.flight.sp[2], 0.0)
    assert fw.flight.name == "hover"
    assert result(_cmd(link, out, ml.MAV_CMD_DO_SET_MODE, 1, 4, 0)) == ml.MAV_RESULT_ACCEPTED  # GUIDED
    assert result(_cmd(link, out, ml.MAV_CMD_DO_SET_MODE, 1, 4, 3)) == ml.MAV_RESULT_ACCEPTED  # LOITER
    assert fw.law.status().adapt == "emod"  # a mode leaves the law as it is
    # a velocity setpoint in NED: 0.5 m/s east is -Y0 in the paper's frame
    link.receive(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 0.0, 0.5, 0.0, 0, 0, 0, 0, 0).pack(G))
    assert fw.flight.vel == (0.0, -0.5, -0.0)
    # the setpoint held comes back in NED with its velocity: a GCS computes the position error from it
    link.receive(ml.MAVLink_command_long_message(*VEHICLE, ml.MAV_CMD_REQUEST_MESSAGE, 0,
                                                 ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 0, 0, 0, 0, 0,
                                                 0).pack(G))
    tgt = next(m for m in decode(out) if m.get_type() == "POSITION_TARGET_LOCAL_NED")
    assert (tgt.x, tgt.y, tgt.vy) == (0.0, 0.0, 0.5) and tgt.z == pytest.approx(-fw.flight.sp[2])
    assert tgt.coordinate_frame == ml.MAV_FRAME_LOCAL_NED and not tgt.type_mask & 0x38
    link.receive(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_BODY_FRD, 0x0DF8, 1, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0).pack(G))
    got = decode(out)
    assert [m.get_type() for m in got] == ["QS_SETPOINT_ACK", "STATUSTEXT"]  # the result, then why
    assert got[0].result == ml.MAV_RESULT_DENIED and got[0].coordinate_frame == ml.MAV_FRAME_BODY_FRD
    assert "use LOCAL_NED" in got[1].text
    link.receive(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x0DF8, 1, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0).pack(G))
    assert decode(out) == []  # taken: no answer (it shows in POSITION_TARGET_LOCAL_NED), no text
    assert result(_cmd(link, out, ml.MAV_CMD_DO_SET_MODE, 1, 9)) == ml.MAV_RESULT_ACCEPTED
    assert fw.flight.name == "land"


def test_a_stream_of_refused_setpoints_is_said_once_per_cause_and_episode() -> None:
    """A client still streaming setpoints after a land (25 Hz for 4 s): every one gets its QS_SETPOINT_ACK,
    the reason comes once. A new cause, flight state or setpoint, or a pause of more than EPISODE_GAP_US
    (a person typing, not a stream) says it again; a setpoint taken ends the episode."""
    link, out = vehicle_link()
    fence_on(link)
    decode(out)
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.state = FlightState.LAND

    def stream(n: int, t0_us: int, z: float = -1.0) -> list[Any]:
        for k in range(n):
            link.now_us = t0_us + k * 40_000
            link.receive(ml.MAVLink_set_position_target_local_ned_message(
                0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x0DF8, 0, 0, z, 0, 0, 0, 0, 0, 0, 0, 0).pack(G))
        return decode(out)

    def texts(msgs: list[Any]) -> list[str]:  # whole texts (a long one comes in 50-byte chunks)
        out: list[str] = []
        for m in (m for m in msgs if m.get_type() == "STATUSTEXT"):
            if m.chunk_seq:
                out[-1] += m.text
            else:
                out.append(m.text)
        return out

    got = stream(100, 0)
    assert len([m for m in got if m.get_type() == "QS_SETPOINT_ACK"]) == 100
    assert texts(got) == ["setpoint refused: not hovering or offboard (land)"]
    fl.state = FlightState.DISARMED  # landed: the same cause in another state is said again, once
    assert texts(stream(10, 4_000_000)) == ["setpoint refused: not hovering or offboard (disarmed)"]
    assert texts(stream(3, 4_400_000 + EPISODE_GAP_US + 1)) == [
        "setpoint refused: not hovering or offboard (disarmed)"]
    fl.state = FlightState.HOVER  # flying: a setpoint out of the fence, then one taken, then out again
    assert texts(stream(5, 10_000_000, z=-50.0)) == [
        "setpoint refused: altitude 50.00 m is outside (0, 10] m"]
    assert stream(1, 10_300_000) == []
    assert len(texts(stream(5, 10_340_000, z=-50.0))) == 1
    # another setpoint refused for the same cause (a person's next try): its own reason
    assert texts(stream(1, 10_600_000, z=-40.0)) == [
        "setpoint refused: altitude 40.00 m is outside (0, 10] m"]


def test_a_command_that_fails_inside_gets_failed_not_silence(monkeypatch: Any) -> None:
    link, out = vehicle_link()

    def broken(name: str, v: float) -> float:
        raise OSError("EEPROM image not writable")

    monkeypatch.setattr(link.params, "set", broken)
    got = _cmd(link, out, ml.MAV_CMD_QS_SET_LEARNING, 0)
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [ml.MAV_RESULT_FAILED]
