"""A real aircraft's flight envelope: the sim loses an aircraft when it crashes (not at 100 m from the
origin); the fence is off by default (FENCE_ENABLE 0, as on ArduPilot and PX4) and, on, refuses what
leaves it and acts on a breach; a speed above the airframe's top is flown at the top and said; a fence
circle of radius 0 is no circle; and the examples' mission (25 m up, 10 m/s legs) flown to its end by
the fixed-point firmware with real sensors in the paper's disturbance. docs/envelope.md has the figures."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from firmware_model.app.flight import TOP_SPEED_MPS, Flight, FlightParams
from firmware_model.app.link import VehicleLink
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.mission_items import FENCE, MISSION
from mavdialect.wire import VEHICLE, FlightState, Result
from quadsitl.engines.config import RunConfig
from sim.esc import EscParams
from sim.plant import CRASH_MPS, PHI, POSITION_LIMIT, VZ, X, Y, Z, lost
from sim.vehicle import Vehicle
from tests.helpers import command, decode, encoder, fence_on, fly_link, linked_flight, set_param, vehicle_link

G = encoder()
REL = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
WP, TAKEOFF, RTL = ml.MAV_CMD_NAV_WAYPOINT, ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_NAV_RETURN_TO_LAUNCH
SPEED = ml.MAV_CMD_DO_CHANGE_SPEED


# ---- the sim: lost when it crashes, not far from the origin
def test_the_sim_flies_kilometres_out_and_loses_only_past_its_numerical_bound() -> None:
    s = np.zeros(12)
    for axis, far in ((X, 150.0), (Y, -2000.0), (Z, 500.0)):
        s[axis] = far
        assert not lost(s), (axis, far)  # once lost at 100 m: a mission's legs go further
    s[X] = POSITION_LIMIT + 1.0
    assert lost(s)
    s[X], s[PHI] = 0.0, 1.3  # past ANGLE_LIMIT: lost, as before
    assert lost(s)


def _falling(thrust: float) -> Vehicle:
    """A vehicle on the ground climbed 2 s at 1.05 x the hover speed, then at `thrust` x the hover speed."""
    esc = EscParams()
    v = Vehicle(ground=True)
    wh = v.plant.params.hover_speed
    v.set_pulses([esc.pulse_for_speed(1.05 * wh, v.battery_voltage)] * 4, 0.0)
    v.advance(2.0)
    assert v.state[Z] > 1.0 and not v.lost()
    v.set_pulses([esc.pulse_for_speed(thrust * wh, v.battery_voltage)] * 4, v.t)
    return v


def test_a_fall_to_the_ground_is_a_crash_and_a_landing_is_not() -> None:
    cut = _falling(0.0)  # motors cut 1 m up and more: it hits at more than CRASH_MPS
    vz = 0.0
    while cut.t < 6.0 and not cut.lost():
        vz = cut.state[VZ]
        cut.advance(cut.t + cut.dt)
    assert cut.lost() and vz < -CRASH_MPS and cut.state[Z] <= 0.0  # lost where it struck, not rebounded
    soft = _falling(0.93)  # thrust a little under the weight: it sinks and lands slower than a crash
    soft.advance(10.0)
    assert soft.state[Z] == 0.0 and not soft.lost()


# ---- the fence: off by default, on when asked
def _item(link: VehicleLink, seq: int, n: float, e: float, alt: float, cmd: int = WP, p1: float = 0.0,
          p2: float = 0.0, mtype: int = MISSION) -> Any:
    lat, lon, _ = geo.to_global(link.origin, n, e, 0.0)
    return ml.MAVLink_mission_item_int_message(*VEHICLE, seq, REL, cmd, 0, 1, p1, p2, 0, math.nan,
                                               geo.to_e7(lat), geo.to_e7(lon), alt, mtype)


def _speed(seq: int, mps: float) -> Any:
    """DO_CHANGE_SPEED as MAVSDK writes it after a mission item with a speed."""
    return ml.MAVLink_mission_item_int_message(*VEHICLE, seq, ml.MAV_FRAME_MISSION, SPEED, 0, 1, 1.0, mps,
                                               -1.0, 0.0, 0, 0, math.nan, MISSION)


def _upload(link: VehicleLink, out: list[bytes], items: list[Any], mtype: int = MISSION) -> tuple[Any, str]:
    """The ground station's side of an upload: the MISSION_ACK, and what the vehicle said."""
    decode(out)
    link.receive(ml.MAVLink_mission_count_message(*VEHICLE, len(items), mtype).pack(G))
    got = decode(out)
    while got and got[0].get_type() == "MISSION_REQUEST_INT":
        link.receive(items[got[0].seq].pack(G))
        got = decode(out)
    acks = [m for m in got if m.get_type() == "MISSION_ACK"]
    return acks[-1], "".join(m.text for m in got if m.get_type() == "STATUSTEXT")


def test_the_fence_off_takes_a_50_m_takeoff_and_an_item_150_m_away_and_on_refuses_them() -> None:
    """Off, only the aircraft's reach (10 km) and ceiling (1000 m) hold; on, the fence's limits."""
    link, out = vehicle_link()
    assert link.params.values["FENCE_ENABLE"] == 0.0 and not link.fw.flight.params.fence
    far = [_item(link, 0, 0, 0, 50.0, TAKEOFF), _item(link, 1, 150.0, 0.0, 50.0)]
    ack, _ = _upload(link, out, far)
    assert ack.type == ml.MAV_MISSION_ACCEPTED
    ack, said = _upload(link, out, [_item(link, 0, 0, 0, 50.0, TAKEOFF), _item(link, 1, 1.0, 0.0, -1.0)])
    assert ack.type == ml.MAV_MISSION_INVALID_PARAM7 and "is not above the ground" in said  # still: no
    ack, said = _upload(link, out, [_item(link, 0, 0, 0, 50.0, TAKEOFF), _item(link, 1, 20_000.0, 0.0, 50.0)])
    assert ack.type == ml.MAV_MISSION_INVALID_PARAM5_X and "past the aircraft's reach 10000 m" in said
    ack, said = _upload(link, out, [_item(link, 0, 0, 0, 1500.0, TAKEOFF)])
    assert ack.type == ml.MAV_MISSION_INVALID_PARAM7 and "above the aircraft's ceiling, 1000 m" in said
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.arm(True)
    assert fl.takeoff(1500.0, 0.0).result == Result.DENIED  # the ceiling holds without the fence
    assert fl.takeoff(50.0, 0.0).result == Result.ACCEPTED
    fl.state = FlightState.HOVER
    for x, z, why in ((3.4e38, 50.0, "past the aircraft's reach"),
                      (0.0, 2000.0, "above the aircraft's ceiling")):
        a = fl.goto(x, 0.0, z, None)  # finite, but no aircraft flies there (a fuzzed setpoint's)
        assert a.result == Result.DENIED and why in a.text, a.text
    assert fl.goto(300.0, 0.0, 50.0, None).result == Result.ACCEPTED
    fl.state = FlightState.ARMED
    fence_on(link)
    ack, said = _upload(link, out, far)
    assert ack.type == ml.MAV_MISSION_INVALID_PARAM7 and "altitude 50.00 m above home is outside (0, 10] m" \
        in said
    ack, said = _upload(link, out, [_item(link, 0, 0, 0, 5.0, TAKEOFF), _item(link, 1, 150.0, 0.0, 5.0)])
    assert ack.type == ml.MAV_MISSION_INVALID_PARAM5_X and "150.0 m from home, past FENCE_RADIUS 20 m" in said
    f = Flight(0.02, FlightParams(fence=True))
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    a = f.takeoff(50.0, 0.0)
    assert a.result == Result.DENIED and "outside (0, 10] m" in a.text


def _hovering(**params: Any) -> Flight:
    f = Flight(0.02, FlightParams(**params))
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.takeoff(1.0, 0.0)
    f.state, f.sp = FlightState.HOVER, [0.0, 0.0, 1.0, 0.0]
    return f


@pytest.mark.parametrize("action", [0, 1])
def test_pushed_out_of_the_fence_it_says_so_and_returns(action: int) -> None:
    """A gust, not a setpoint, takes the aircraft past FENCE_RADIUS: said once (critical), and with
    FENCE_ACTION 1 it returns. With the fence off the same place is no breach."""
    off = _hovering()
    off.tick(25.0, 0.0, 1.0, 0.0)
    assert off.alerts == [] and off.state == FlightState.HOVER
    f = _hovering(fence=True, fence_action=action)
    f.sp[0] = 19.5  # held at the fence
    f.tick(20.5, 0.0, 1.0, 0.0)  # within BREACH_MARGIN_M of the 20 m fence: not yet a breach
    assert f.alerts == []
    for _ in range(3):
        f.tick(25.0, 0.0, 1.0, 0.0)
    assert f.alerts == ["fence breached: 25.0 m from the takeoff point, past FENCE_RADIUS 20 m"
                        + ("; returning" if action else "")]
    assert f.state == (FlightState.RTL if action else FlightState.HOVER)


# ---- speeds above the airframe's top: capped and said
def test_a_velocity_above_the_top_speed_is_flown_at_it_and_said_once() -> None:
    link, out = vehicle_link()
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.arm(True)
    fl.takeoff(1.0, 0.0)
    fl.state, fl.sp = FlightState.HOVER, [0.0, 0.0, 1.0, 0.0]
    decode(out)
    for _ in range(5):  # a stream: said once
        link.receive(ml.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 20.0, 0, -8.0, 0, 0, 0, 0, 0).pack(G))
        link.tick(0)
    said = "".join(m.text for m in decode(out) if m.get_type() == "STATUSTEXT")  # (50-byte chunks joined)
    assert fl.vel == pytest.approx((TOP_SPEED_MPS, 0.0, 3.0))  # north 12 m/s, up 3 m/s (NED down -8)
    cap = "velocity horizontal 20.0 m/s capped at 12 m/s and vertical 8.0 m/s capped at 3 m/s"
    assert said.count(cap + ", the airframe's top speed") == 1, said
    link.receive(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 5.0, 0, 0, 0, 0, 0, 0, 0).pack(G))
    assert fl.vel == (5.0, 0.0, -0.0)  # under the top (and above WPNAV_SPEED): flown as asked


def test_a_mission_speed_above_the_top_is_flown_at_it_and_said() -> None:
    link, out = vehicle_link()
    ack, _ = _upload(link, out, [_item(link, 0, 0, 0, 1.0, TAKEOFF), _speed(1, 30.0),
                                 _item(link, 2, 10.0, 0.0, 1.0)])
    assert ack.type == ml.MAV_MISSION_ACCEPTED  # not refused: the item is kept as sent
    f = link.fw.flight
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.takeoff(1.0, 0.0)
    f.state, f.sp = FlightState.HOVER, [0.0, 0.0, 1.0, 0.0]
    assert f.start_mission(1.0).result == Result.ACCEPTED  # in the air: its takeoff is over at once
    x0 = f.sp[0]
    f.tick(*f.sp[:3], 0.0)
    f.tick(*f.sp[:3], 0.0)
    assert "speed 30 m/s capped at 12 m/s, the airframe's top speed" in f.events
    assert f.sp[0] - x0 == pytest.approx(TOP_SPEED_MPS * f.dt)  # a step at 12 m/s, not 30


# ---- the geofence as clients send it
def test_a_fence_circle_of_radius_0_is_no_circle() -> None:
    """MAVSDK's geofence example sends `Circle(Point(0, 0), 0, INCLUSION)` for "no circle": accepted,
    given back on download, and no zone (a zone of radius 0 would fence everything out)."""
    link, out = vehicle_link()
    fence_on(link)
    decode(out)
    pts = [_item(link, k, n, e, 0.0, ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, p1=4.0, mtype=FENCE)
           for k, (n, e) in enumerate(((-11, -7.5), (11, -7.5), (11, 7.5), (-11, 7.5)))]
    circle = ml.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
    none = ml.MAVLink_mission_item_int_message(*VEHICLE, 4, ml.MAV_FRAME_GLOBAL_INT, circle, 0, 1, 0.0, 0, 0,
                                               0, 0, 0, 0.0, FENCE)
    ack, said = _upload(link, out, [*pts, none], FENCE)
    assert ack.type == ml.MAV_MISSION_ACCEPTED, said
    fl = link.fw.flight
    assert len(fl.zones) == 1 and fl.zones[0].radius == 0.0 and len(fl.zones[0].vertices) == 4
    link.receive(ml.MAVLink_mission_request_int_message(*VEHICLE, 4, FENCE).pack(G))
    back = next(m for m in decode(out) if m.get_type() == "MISSION_ITEM_INT")
    assert (back.command, back.param1, back.x, back.y) == (circle, 0.0, 0, 0)
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.arm(True)
    fl.takeoff(1.0, 0.0)
    fl.state, fl.sp = FlightState.HOVER, [0.0, 0.0, 1.0, 0.0]
    assert fl.goto(5.0, 0.0, 1.0, None).result == Result.ACCEPTED  # inside the polygon: no circle in the way
    bad = ml.MAVLink_mission_item_int_message(*VEHICLE, 0, ml.MAV_FRAME_GLOBAL_INT, circle, 0, 1, -5.0, 0, 0,
                                              0, 0, 0, 0.0, FENCE)
    ack, said = _upload(link, out, [bad], FENCE)
    assert ack.type == ml.MAV_MISSION_INVALID_PARAM1 and "circle radius -5.0 m" in said


# ---- the examples' mission, flown
def test_the_examples_mission_at_25_m_with_10_m_s_legs_is_flown_to_its_end() -> None:
    """MAVSDK's mission.py as the vehicle gets it (a takeoff first, as the .plan has): 25 m up, three
    waypoints (3 m acceptance radius), each followed by DO_CHANGE_SPEED 10 m/s, then a return; the
    fixed-point firmware with real sensors in the paper's disturbance flies it to its landing, every
    item reached in order, the legs at 10 m/s (under the top speed: not capped), never 0.5 m off 25 m."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=600.0, seed=4)
    link, veh, runner, out = linked_flight(cfg)
    fw = link.fw
    set_param(link, "TKOFF_SPD", 2.0)  # the climb to 25 m in 12.5 s
    wps = [(33.0, -1.7), (33.0, -43.6), (9.3, -44.0)]  # north, east of home, m: the example's, about PX4's
    items = [_item(link, 0, 0, 0, 25.0, TAKEOFF)]
    for n, e in wps:
        items += [_item(link, len(items), n, e, 25.0, p2=3.0), _speed(len(items) + 1, 10.0)]
    items.append(ml.MAVLink_mission_item_int_message(*VEHICLE, len(items), ml.MAV_FRAME_MISSION, RTL, 0, 1,
                                                     0, 0, 0, 0, 0, 0, 0, MISSION))
    ack, said = _upload(link, out, items)
    assert ack.type == ml.MAV_MISSION_ACCEPTED, said
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_MISSION_START, 0, 0))
    reached: list[int] = []
    texts: list[str] = []
    fastest, worst_dz, climbed = 0.0, 0.0, False

    def watch() -> None:
        nonlocal fastest, worst_dz, climbed
        s = veh.state
        fastest = max(fastest, math.hypot(s[3], s[4]))
        climbed = climbed or s[Z] > 24.5
        if climbed and fw.flight.state == FlightState.MISSION:
            worst_dz = max(worst_dz, abs(s[Z] - 25.0))

    for _ in range(400):
        fly_link(link, runner, 1.0, watch)
        for m in decode(out):
            if m.get_type() == "MISSION_ITEM_REACHED" and m.seq not in reached:
                reached.append(m.seq)
            elif m.get_type() == "STATUSTEXT":
                texts.append(m.text)
        assert not veh.lost()
        if fw.flight.state == FlightState.DISARMED:
            break
    assert reached == list(range(len(items))), (reached, texts)
    assert fw.flight.state == FlightState.DISARMED and veh.state[Z] < 0.01, texts  # returned and landed
    assert math.hypot(veh.state[X], veh.state[Y]) < 1.0  # at home
    assert 9.5 < fastest < 10.5 and not any("capped" in t for t in texts)
    assert worst_dz < 0.5
