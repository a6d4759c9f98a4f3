"""The flight modes: the table (mavdialect.modes) as each client reads and sends it, the flight state
machine's offboard (a stream, and the hold when it stops) and return to launch, and both flown by the
firmware in process through its vehicle link's bytes."""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from firmware_model.app.flight import Flight, Refusal
from firmware_model.app.flight.modes import MODES
from mavdialect import geo, modes
from mavdialect import mavlink as ml
from mavdialect.wire import MASK_POSITION, MASK_POSITION_YAW, MASK_VELOCITY, VEHICLE, FlightState, Result
from quadsitl.engines.config import RunConfig
from tests.helpers import (
    ack_results,
    command,
    decode,
    encoder,
    fly_link,
    heartbeat_state,
    linked_flight,
    vehicle_link,
)

ARMED = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ml.MAV_MODE_FLAG_SAFETY_ARMED
G = encoder()


# ---- the table
def test_every_flight_state_has_its_handler() -> None:
    """The state machine runs the handler of its state, from a table keyed by the state: every state has
    one."""
    assert list(MODES) == list(FlightState)


@pytest.mark.parametrize("state", list(FlightState))
def test_every_state_reads_back_from_its_heartbeat(state: FlightState) -> None:
    armed = state not in (FlightState.BOOT, FlightState.DISARMED)
    base = ARMED if armed else ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    status = ml.MAV_STATE_BOOT if state == FlightState.BOOT else ml.MAV_STATE_ACTIVE
    assert modes.state_of(modes.custom_mode(state), base, status) == state


def test_px4_s_readers_name_the_modes_as_the_table_does() -> None:
    """pymavlink's PX4 decoding gives each state the table's name (it has none for READY, which MAVSDK
    names: the ground states)."""
    for m in modes.TABLE:
        want = "UNKNOWN" if (m.main, m.sub) == (modes.Main.AUTO, modes.Sub.READY) else m.name
        assert mavutil.interpret_px4_mode(0, m.custom_mode) == want, m.state


def test_do_set_mode_takes_px4_s_layout_and_arducopter_s_numbers_where_they_do_not_collide() -> None:
    sel = modes.selected
    assert sel(4, 3) == sel(4, 0) == sel(5, 0) == FlightState.HOVER  # LOITER; GUIDED, LOITER
    assert sel(4, 4) == sel(3, 0) == FlightState.MISSION  # MISSION; AUTO
    assert sel(4, 6) == sel(9, 0) == FlightState.LAND
    assert sel(4, 5) == FlightState.RTL
    assert sel(6, 0) == FlightState.OFFBOARD  # also ArduCopter's RTL: PX4's wins
    for bad in ((4, 2), (4, 1), (2, 0), (7, 0), (4.5, 3), (math.nan, 0), (4, math.inf), (6, 3)):
        assert sel(*bad) is None, bad  # takeoff and ready are commands; POSCTL, STABILIZED are not flown
    by32 = modes.selected_by_set_mode
    assert by32(modes.custom_mode(FlightState.OFFBOARD)) == FlightState.OFFBOARD
    assert by32(4) == FlightState.HOVER and by32(6) is None  # ArduCopter's RTL 6 is not taken this way
    assert by32(4 << 16) is None and by32(4 << 16 | 3 << 24 | 1) is None


def test_a_heartbeat_of_another_layout_is_no_state() -> None:
    assert modes.state_of(4, ARMED, ml.MAV_STATE_ACTIVE) is None  # ArduCopter's GUIDED
    assert modes.state_of(modes.custom_mode(FlightState.HOVER), ml.MAV_MODE_FLAG_SAFETY_ARMED,
                          ml.MAV_STATE_ACTIVE) is None  # not a custom mode
    hb = ml.MAVLink_heartbeat_message(2, 0, ARMED, 7 << 16, 4, 3)
    assert modes.state_label(hb) == str(7 << 16)


# ---- the flight state machine
def _hovering(at: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> Flight:
    f = Flight(0.02)
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.takeoff(at[2], 0.0)
    f.state, f.sp = FlightState.HOVER, [*at, 0.0]
    return f


def _ticks(f: Flight, seconds: float) -> None:
    for _ in range(round(seconds / f.dt)):
        f.tick(f.sp[0], f.sp[1], f.sp[2], 0.0)  # the aircraft is where its setpoint is


def test_offboard_needs_a_stream_and_holds_when_it_stops() -> None:
    f = _hovering()
    a = f.offboard()
    assert a.result == Result.DENIED and "no setpoint" in a.text and f.state == FlightState.HOVER
    for _ in range(10):  # a stream at 50 Hz: the first ones already move it (hover takes setpoints)
        assert f.goto(1.0, 0.0, 1.0, 0.0).result == Result.ACCEPTED
        _ticks(f, 0.02)
    assert f.offboard().result == Result.ACCEPTED and f.state == FlightState.OFFBOARD
    for _ in range(50):
        f.goto(1.0, 0.0, 1.0, 0.0)
        _ticks(f, 0.02)
    assert f.sp[:3] == [1.0, 0.0, 1.0] and f.state == FlightState.OFFBOARD
    assert f.turn is None and not any("turning" in e for e in f.events)  # the yaw held, repeated
    f.velocity(0.5, 0.0, 0.0)  # then a velocity, and the stream stops
    _ticks(f, f.params.offboard_loss_s - 0.1)
    assert f.state == FlightState.OFFBOARD
    _ticks(f, 0.2)
    assert f.state == FlightState.HOVER and f.vel is None
    assert f.alerts[-1] == "offboard: no setpoint for 1 s: holding"
    held = list(f.sp)
    _ticks(f, 2.0)
    assert f.sp == held  # holding where the stream left it
    assert f.velocity(0.5, 0.0, 0.0, heading=math.pi / 2).cause == Refusal.TURN_MOVING


def test_return_to_launch_flies_home_at_its_height_then_lands() -> None:
    f = _hovering((4.0, -3.0, 2.0))
    assert f.rtl().result == Result.ACCEPTED and f.state == FlightState.RTL
    assert f.events[-1] == "returning to launch (5.0 m)"
    assert f.goto(0.0, 0.0, 1.0, None).cause == Refusal.NOT_HOVERING  # a return takes no setpoints
    _ticks(f, 5.0 / f.params.return_mps - 0.1)
    assert f.state == FlightState.RTL and f.sp[2] == 2.0
    _ticks(f, 0.2)
    assert f.state == FlightState.LAND and f.sp[:2] == [0.0, 0.0] and f.events[-1] == "home: landing"
    assert _hovering().rtl().result == Result.ACCEPTED
    g = Flight(0.02)
    g.booted(0.0, 0.0, 0.0, 0.0)
    assert g.rtl().result == Result.DENIED


# ---- on the wire, and flown
def test_set_mode_and_the_global_setpoint_on_the_bytes() -> None:
    link, out = vehicle_link()
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    link.receive(ml.MAVLink_set_mode_message(1, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                             modes.custom_mode(FlightState.RTL)).pack(G))
    got = decode(out)
    assert ack_results(got) == [ml.MAV_RESULT_DENIED]  # SET_MODE is answered as DO_SET_MODE
    assert got[0].command == ml.MAV_CMD_DO_SET_MODE and "not flying" in got[1].text
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, 1, 2, 0))  # PX4's ALTCTL: not flown here
    got = decode(out)
    assert ack_results(got) == [ml.MAV_RESULT_DENIED] and "LOITER 4/3" in "".join(m.text for m in got[1:])
    fl.arm(True)
    fl.takeoff(1.0, 0.0)
    fl.state, fl.sp[2] = FlightState.HOVER, 1.0
    # 3 m north and 4 m east of the home origin, 2 m above home, yaw 90 deg (east): through the origin
    o = link.origin
    lat, lon, _ = geo.to_global(o, 3.0, 4.0, 0.0)
    link.receive(ml.MAVLink_set_position_target_global_int_message(
        0, *VEHICLE, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MASK_POSITION_YAW, geo.to_e7(lat), geo.to_e7(lon),
        2.0, 0, 0, 0, 0, 0, 0, math.pi / 2, 0).pack(G))
    assert decode(out) == []  # taken
    assert fl.goal == pytest.approx((3.0, -4.0, 2.0), abs=0.01)  # the paper's frame: Y0 west, Z0 up
    link.receive(ml.MAVLink_set_position_target_global_int_message(
        0, *VEHICLE, ml.MAV_FRAME_GLOBAL_INT, MASK_POSITION, geo.to_e7(lat), geo.to_e7(lon), o.alt + 3.0,
        0, 0, 0, 0, 0, 0, 0, 0).pack(G))
    assert fl.goal == pytest.approx((3.0, -4.0, 3.0), abs=0.01)  # above mean sea level
    link.receive(ml.MAVLink_set_position_target_global_int_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, MASK_VELOCITY, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0).pack(G))
    got = decode(out)
    assert got[0].get_type() == "QS_SETPOINT_ACK" and got[0].result == ml.MAV_RESULT_DENIED
    assert got[1].text == "setpoint refused: frame 1, use GLOBAL_*_INT"


def test_offboard_and_return_to_launch_flown_by_the_firmware() -> None:
    """The fixed-point firmware with real sensors in calm air, driven through its vehicle link's bytes as
    MAVSDK drives it: a position streamed at 10 Hz, DO_SET_MODE OFFBOARD, the setpoint reached; the stream
    stops and it holds there; DO_SET_MODE RTL brings it home and lands it."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="none", duration=60.0, seed=2)
    link, veh, runner, out = linked_flight(cfg)
    fw = link.fw
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0))
    fly_link(link, runner, 6.0)
    assert fw.flight.state == FlightState.HOVER
    n = [0]

    def setpoint() -> None:  # 1.5 m north, 1 m east, 1.2 m up, facing north
        n[0] += 1
        if n[0] % 5 == 0:
            link.receive(ml.MAVLink_set_position_target_local_ned_message(
                0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, 1.5, 1.0, -1.2, 0, 0, 0, 0, 0, 0, 0.0,
                0).pack(G))

    fly_link(link, runner, 0.5, setpoint)
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, ARMED, 6, 0))
    fly_link(link, runner, 8.0, setpoint)
    hb = link.telemetry.message(ml.MAVLINK_MSG_ID_HEARTBEAT)
    assert heartbeat_state(hb) == FlightState.OFFBOARD
    assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "OFFBOARD"
    s = veh.state  # the true state, paper frame: north, west, up
    assert math.dist((s[0], s[1], s[2]), (1.5, -1.0, 1.2)) < 0.10
    fly_link(link, runner, 3.0)  # the stream stops
    assert fw.flight.state == FlightState.HOVER and fw.flight.sp[:3] == pytest.approx([1.5, -1.0, 1.2])
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, ARMED, 4, 5))
    fly_link(link, runner, 25.0)
    texts = [m.text for m in decode(out) if m.get_type() == "STATUSTEXT"]
    assert "offboard: no setpoint for 1 s: holding" in texts and "home: landing" in texts, texts
    assert fw.flight.state == FlightState.DISARMED and texts[-1] == "landed: disarmed"
    assert math.hypot(veh.state[0], veh.state[1]) < 0.15 and veh.state[2] < 0.01


def test_a_home_heading_east_is_held_and_a_goto_north_goes_north() -> None:
    """The sim's aircraft placed facing east (--home's HDG 90): the estimator takes the heading from the
    first fix, the takeoff holds it, and a setpoint 1.5 m north, in the world's frame, is flown north."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="none", duration=30.0, seed=3)
    link, veh, runner, _ = linked_flight(cfg, heading_deg=90.0)
    att = link.telemetry.message(ml.MAVLINK_MSG_ID_ATTITUDE)
    assert math.degrees(att.yaw) == pytest.approx(90.0, abs=1.0)  # NED yaw: east
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0))
    fly_link(link, runner, 8.0)
    link.receive(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, MASK_POSITION, 1.5, 0.0, -1.0, 0, 0, 0, 0, 0, 0, 0, 0).pack(G))
    fly_link(link, runner, 10.0)
    s = veh.state  # paper frame: x north, y west, psi the paper's yaw (NED's negated)
    assert math.dist((s[0], s[1], s[2]), (1.5, 0.0, 1.0)) < 0.1
    assert math.degrees(-s[8]) == pytest.approx(90.0, abs=2.0)
