"""Offboard from the ground, flown: the fixed-point firmware with real sensors in the paper's disturbance,
driven through its vehicle link's bytes as MAVSDK's offboard examples drive PX4 (a setpoint streamed at
10 Hz before and after DO_SET_MODE OFFBOARD): by position, by NED and body velocity, by attitude and
thrust. Each takes off by the stream, comes back to the ground or holds, and lands. In process: bounded by
the sim's seconds, not the wall clock."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest

from mavdialect import mavlink as ml
from mavdialect.wire import MASK_POSITION_YAW, MASK_VELOCITY, VEHICLE, FlightState
from quadsitl.engines.config import RunConfig
from tests.helpers import ack_results, command, decode, encoder, fly_link, heartbeat_state, linked_flight

G = encoder()
ARMED = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ml.MAV_MODE_FLAG_SAFETY_ARMED
BODY_VELOCITY = 0x05C7  # MAVSDK's set_velocity_body: velocity and yaw rate given, MAV_FRAME_BODY_NED
ATTITUDE = 0x07  # MAVSDK's set_attitude: the body rates ignored


class Streamer:
    """A client's setpoint stream at 10 Hz (one message every fifth control tick), as MAVSDK's offboard
    plugin keeps one up; `msg` is the setpoint now (None: the stream stops)."""

    def __init__(self, link: Any) -> None:
        self.link = link
        self.msg: Callable[[], Any] | None = None
        self.n = 0

    def __call__(self) -> None:
        self.n += 1
        if self.msg is not None and self.n % 5 == 0:
            self.link.receive(self.msg().pack(G))


def _position(n: float, e: float, d: float) -> Callable[[], Any]:
    return lambda: ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, n, e, d, 0, 0, 0, 0, 0, 0, 0.0, 0)


def _velocity(frame: int, vx: float, vy: float, vz: float, yaw_rate: float = 0.0) -> Callable[[], Any]:
    mask = BODY_VELOCITY if frame == ml.MAV_FRAME_BODY_NED else MASK_VELOCITY
    return lambda: ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, frame, mask, 0, 0, 0, vx, vy, vz, 0, 0, 0, 0, yaw_rate)


def _attitude(roll_deg: float, pitch_deg: float, thrust: float) -> Callable[[], Any]:
    r, p = math.radians(roll_deg) / 2, math.radians(pitch_deg) / 2  # yaw 0, as MAVSDK packs it
    q = [math.cos(r) * math.cos(p), math.sin(r) * math.cos(p), math.cos(r) * math.sin(p),
         -math.sin(r) * math.sin(p)]
    return lambda: ml.MAVLink_set_attitude_target_message(0, *VEHICLE, ATTITUDE, q, 0, 0, 0, thrust)


def _start(heading_deg: float = 0.0) -> tuple[Any, Any, Any, list[bytes], Streamer]:
    """The flight on the ground after the boot calibration, armed, streaming, and in offboard."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=60.0, seed=4)
    link, veh, runner, out = linked_flight(cfg, heading_deg=heading_deg)
    stream = Streamer(link)
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    return link, veh, runner, out, stream


def _offboard(link: Any, runner: Any, out: list[bytes], stream: Streamer) -> None:
    fly_link(link, runner, 0.5, stream)  # the first setpoints, then offboard (as MAVSDK's start())
    decode(out)
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, ARMED, 6, 0))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED]
    fl = link.fw.flight
    assert fl.state == FlightState.OFFBOARD and fl.grounded
    hb = link.telemetry.message(ml.MAVLINK_MSG_ID_HEARTBEAT)
    assert heartbeat_state(hb) == FlightState.OFFBOARD and hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED


def _land(link: Any, runner: Any, out: list[bytes], veh: Any) -> list[str]:
    """NAV_LAND, flown until disarmed; the texts said through the flight."""
    link.receive(command(ml.MAV_CMD_NAV_LAND))
    for _ in range(40):
        fly_link(link, runner, 1.0)
        if link.fw.flight.state == FlightState.DISARMED:
            break
    assert link.fw.flight.state == FlightState.DISARMED and veh.state[2] < 0.01
    return [m.text for m in decode(out) if m.get_type() == "STATUSTEXT"]


def test_a_takeoff_to_mis_takeoff_alt_reaches_it_in_the_seconds_mavsdk_s_example_waits() -> None:
    """MAVSDK's telemetry_takeoff_and_land sets 10 m, takes off and lands 10 s later. The altitude is
    honoured (param7, or MIS_TAKEOFF_ALT for a NaN one), but at the default TKOFF_SPD, 0.5 m/s, the
    aircraft is only about 5 m up when the land comes; at PX4's MPC_TKO_SPEED, 1.5 m/s (TKOFF_SPD is
    live), it is at 10 m."""
    link, veh, runner, _, _ = _start()
    fl = link.fw.flight
    for name, value in (("MIS_TAKEOFF_ALT", 10.0), ("TKOFF_SPD", 1.5)):
        link.receive(ml.MAVLink_param_set_message(*VEHICLE, name.encode(), value, ml.MAV_PARAM_TYPE_REAL32)
                     .pack(G))
        assert link.params.values[name] == value
    link.receive(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan))
    assert fl.state == FlightState.TAKEOFF and fl.target_z == 10.0
    fly_link(link, runner, 10.0)
    assert fl.state == FlightState.HOVER and abs(veh.state[2] - 10.0) < 0.2, veh.state[:3]


def test_offboard_from_the_ground_by_position_up_over_and_back_down() -> None:
    """MAVSDK's offboard_position_ned, scaled to the sim's minutes: (0, 0, 0) streamed on the ground, offboard
    started there (PX4 takes off by the stream); 1 m north 2 m up reached; (1, 0, 0) brings it down onto the
    ground, where it stays armed in offboard; a land disarms it."""
    link, veh, runner, out, stream = _start()
    stream.msg = _position(0.0, 0.0, 0.0)
    _offboard(link, runner, out, stream)
    fl = link.fw.flight
    fly_link(link, runner, 1.0, stream)
    assert fl.grounded and veh.state[2] < 0.01  # a setpoint on the ground keeps it there, rotors idling
    stream.msg = _position(1.0, 0.0, -2.0)
    fly_link(link, runner, 15.0, stream)
    s = veh.state  # paper frame: north, west, up
    assert math.dist((s[0], s[1], s[2]), (1.0, 0.0, 2.0)) < 0.2, s[:3]
    assert fl.state == FlightState.OFFBOARD and fl.airborne
    stream.msg = _position(1.0, 0.0, 0.0)
    fly_link(link, runner, 3.0, stream)
    assert fl.settling and link.telemetry.landed_state() == ml.MAV_LANDED_STATE_LANDING  # coming down
    fly_link(link, runner, 7.0, stream)
    s = veh.state
    assert fl.grounded and fl.state == FlightState.OFFBOARD and fl.armed and s[2] < 0.01
    assert link.telemetry.landed_state() == ml.MAV_LANDED_STATE_ON_GROUND
    assert math.hypot(s[0] - 1.0, s[1]) < 0.3, s[:3]  # straight down from above it
    texts = _land(link, runner, out, veh)
    assert "offboard: taking off" in texts and "offboard: on the ground, armed" in texts, texts
    assert texts[-1] == "landed: disarmed"


def test_offboard_from_the_ground_by_ned_and_body_velocity_facing_east() -> None:
    """MAVSDK's offboard_velocity_ned and _body, the aircraft facing east: up at 1 m/s from the ground;
    forward at 1 m/s in the body frame goes east; a yaw rate (the examples' turning climb) is refused by its
    cause and the aircraft keeps to the last velocity taken; down at 1 m/s onto the ground."""
    link, veh, runner, out, stream = _start(heading_deg=90.0)
    stream.msg = _velocity(ml.MAV_FRAME_LOCAL_NED, 0.0, 0.0, 0.0)
    _offboard(link, runner, out, stream)
    fl = link.fw.flight
    stream.msg = _velocity(ml.MAV_FRAME_LOCAL_NED, 0.0, 0.0, -1.0)
    fly_link(link, runner, 3.0, stream)
    stream.msg = _velocity(ml.MAV_FRAME_BODY_NED, 0.0, 0.0, 0.0)
    fly_link(link, runner, 3.0, stream)
    s0 = list(veh.state)
    assert 2.5 < s0[2] < 3.5 and fl.airborne, s0[:3]
    stream.msg = _velocity(ml.MAV_FRAME_BODY_NED, 1.0, 0.0, 0.0)
    fly_link(link, runner, 2.0, stream)
    stream.msg = _velocity(ml.MAV_FRAME_BODY_NED, 0.0, 0.0, 0.0)
    fly_link(link, runner, 4.0, stream)
    s1 = veh.state
    east, north = -(s1[1] - s0[1]), s1[0] - s0[0]
    assert 1.6 < east < 2.4 and abs(north) < 0.3, (east, north)  # forward is east: 2 m at 1 m/s
    decode(out)
    stream.msg = _velocity(ml.MAV_FRAME_BODY_NED, 0.0, 0.0, -1.0, math.radians(60.0))
    fly_link(link, runner, 0.6, stream)  # (a refused stream is no stream: at COM_OF_LOSS_T it holds)
    got = decode(out)
    acks = [m for m in got if m.get_type() == "QS_SETPOINT_ACK"]
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert len(acks) >= 5 and all(a.result == ml.MAV_RESULT_DENIED for a in acks)
    assert texts == ["setpoint refused: a yaw rate; the law takes a yaw"]  # once for the stream
    assert fl.vel is None and math.dist(veh.state[:3], s1[:3]) < 0.3  # the last taken: holding
    stream.msg = _velocity(ml.MAV_FRAME_LOCAL_NED, 0.0, 0.0, 1.0)
    fly_link(link, runner, 8.0, stream)
    assert fl.grounded and fl.state == FlightState.OFFBOARD and veh.state[2] < 0.01
    assert _land(link, runner, out, veh)[-1] == "landed: disarmed"


def test_offboard_from_the_ground_by_attitude_and_thrust() -> None:
    """MAVSDK's offboard_attitude, scaled: thrust 0 on the ground stays there; 0.7 climbs (0.8 m/s about
    MPC_THR_HOVER 0.5, level until LIFT_M); a 20 deg roll at hover thrust is flown (measured), accelerating
    east, holding the height; -20 deg brings it back; a hold stops it there; it lands."""
    link, veh, runner, out, stream = _start()
    stream.msg = _attitude(0.0, 0.0, 0.0)
    _offboard(link, runner, out, stream)
    fl = link.fw.flight
    fly_link(link, runner, 1.0, stream)
    assert fl.grounded and veh.state[2] < 0.01
    stream.msg = _attitude(0.0, 0.0, 0.7)
    fly_link(link, runner, 3.0, stream)
    assert 1.8 < veh.state[2] < 2.8, veh.state[:3]
    stream.msg = _attitude(20.0, 0.0, 0.5)
    fly_link(link, runner, 0.1, stream)
    z_sp = fl.sp[2]
    rolls, ve = [], []
    for _ in range(75):  # 1.5 s
        fly_link(link, runner, 0.02, stream)
        rolls.append(math.degrees(-veh.state[6]))  # NED roll = -phi
        ve.append(-veh.state[4])
    assert max(rolls) == pytest.approx(20.0, abs=2.0) and min(rolls[-25:]) > 17.0, rolls[-25:]
    assert ve[-1] > 2.0 and fl.sp[2] == z_sp  # east; hover thrust: the height setpoint held
    assert abs(veh.state[2] - z_sp) < 0.2
    stream.msg = _attitude(-20.0, 0.0, 0.5)
    fly_link(link, runner, 1.5, stream)
    stream.msg = _attitude(0.0, 0.0, 0.5)
    fly_link(link, runner, 1.0, stream)
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, ARMED, 4, 3))  # MAVSDK's offboard.stop(): hold
    stream.msg = None
    fly_link(link, runner, 6.0)
    assert fl.state == FlightState.HOVER and math.hypot(veh.state[3], veh.state[4]) < 0.3
    assert _land(link, runner, out, veh)[-1] == "landed: disarmed"
