"""The guided commands on the map: MAV_CMD_DO_REPOSITION (MAVSDK's goto_location, QGroundControl's go to
location) and MAV_CMD_DO_ORBIT, as COMMAND_INT and COMMAND_LONG. In process: the fixed-point firmware
with its vehicle link, its real sensors and the paper's disturbance, flown by MAVLink bytes; where it goes
is read from the sim's state, what it says from its bytes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from firmware_model.app.flight.modes.orbit import ORBIT_RATE_MAX_RAD_S
from mavdialect import geo, modes, ned
from mavdialect import mavlink as ml
from mavdialect.mission_items import INT32_MAX
from mavdialect.wire import MASK_POSITION, VEHICLE, FlightState, Result
from quadsitl.engines.config import RunConfig
from tests.helpers import command, decode, encoder, fly_link, heartbeat_state, linked_flight

G = encoder()
REACHED_M = 0.15  # at a goto's position in the paper's disturbance: 5 to 9 cm measured (seeds 3, 5, 7)
NAN = math.nan


class Flight:
    """A linked in-process flight: armed and hovering at `up` m; commands in, answers and the path out."""

    def __init__(self, seed: int = 3, up: float = 2.0, heading_deg: float = 0.0) -> None:
        cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=200.0, seed=seed)
        self.link, self.veh, self.runner, self.out = linked_flight(cfg, heading_deg)
        self.origin = self.link.missions.origin
        self.path: list[tuple[float, float, float, float]] = []  # t, north, east, up (the sim's truth)
        self.msgs: list[Any] = []
        if up:
            assert self.send(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)) == Result.ACCEPTED
            assert self.send(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, up)) == Result.ACCEPTED
            self.fly(up / 0.5 + 3.0)
            assert self.state() == FlightState.HOVER

    def state(self) -> FlightState:
        s = heartbeat_state(self.link.telemetry.message(ml.MAVLINK_MSG_ID_HEARTBEAT))
        assert s is not None
        return s

    def ned(self) -> tuple[float, float, float]:
        s = self.veh.state
        return ned.to_ned(s[0], s[1], s[2])

    def yaw_deg(self) -> float:
        return math.degrees(ned.yaw_to_ned(self.veh.state[8]))

    def fly(self, seconds: float) -> None:
        def note() -> None:
            n, e, d = self.ned()
            self.path.append((self.runner.t, n, e, -d))
        fly_link(self.link, self.runner, seconds, note)
        self.msgs += decode(self.out)

    def send(self, data: bytes) -> int:
        """A command; its COMMAND_ACK's result (the STATUSTEXT said with it is in `msgs`)."""
        self.link.receive(data)
        got = decode(self.out)
        self.msgs += got
        acks = [int(m.result) for m in got if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1, got
        return acks[0]

    def texts(self) -> list[str]:
        """The STATUSTEXT said, a long one's chunks (one id) joined."""
        out: list[str] = []
        last = 0
        for m in self.msgs:
            if m.get_type() == "STATUSTEXT":
                if m.id and m.id == last:
                    out[-1] += m.text
                else:
                    out.append(m.text)
                last = m.id
        return out

    def e7(self, n: float, e: float) -> tuple[int, int]:
        lat, lon, _ = geo.to_global(self.origin, n, e, 0.0)
        return geo.to_e7(lat), geo.to_e7(lon)

    def cmd_int(self, cmd: int, frame: int, p: tuple[float, float, float, float], n: float | None,
                e: float, z: float) -> bytes:
        x, y = (INT32_MAX, INT32_MAX) if n is None else self.e7(n, e)
        return bytes(ml.MAVLink_command_int_message(*VEHICLE, frame, cmd, 0, 0, *p, x, y, z).pack(G))

    def cmd_long(self, cmd: int, p: tuple[float, float, float, float], n: float | None, e: float,
                 z: float) -> bytes:
        lat, lon = (NAN, NAN) if n is None else geo.to_global(self.origin, n, e, 0.0)[:2]
        return command(cmd, *p, lat, lon, z)

    def amsl(self, up: float) -> float:
        return self.origin.alt + up


def _sent_place(f: Flight, data: bytes) -> tuple[float, float]:
    """North and east of what a COMMAND_LONG carries (its latitude and longitude are float32)."""
    m = ml.MAVLink(None).parse_buffer(data)[0]
    n, e, _ = geo.to_local(f.origin, m.param5, m.param6, f.origin.alt)
    return n, e


def test_reposition_as_command_int_and_long_flies_there_and_holds() -> None:
    """MAVSDK's goto_location (COMMAND_INT, GLOBAL_INT, the altitude above mean sea level, CHANGE_MODE,
    yaw 0), then a COMMAND_LONG with a new yaw, then a new height alone (INT32_MAX keeps the place): each
    flown to in hover, which HEARTBEAT reports (MAVSDK's HOLD)."""
    f = Flight()
    goto = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_INT, (-1, 1, 0, 0.0), 6.0, -4.0,
                     f.amsl(3.0))
    assert f.send(goto) == Result.ACCEPTED
    f.fly(20.0)  # 10.1 m at 2 m/s, then the paper's law settles in: 0.25 m off at 6 s, 0.09 m at 20 s
    assert "repositioning 7.3 m" in f.texts()
    assert math.dist(f.ned(), (6.0, -4.0, -3.0)) < REACHED_M and f.state() == FlightState.HOVER
    long = f.cmd_long(ml.MAV_CMD_DO_REPOSITION, (1.0, 0, 0, math.radians(90)), -3.0, 5.0, f.amsl(2.5))
    assert f.send(long) == Result.ACCEPTED
    f.fly(30.0)
    n, e = _sent_place(f, long)  # float32 degrees: up to 0.7 m east of what was meant, at this longitude
    assert math.dist(f.ned(), (n, e, -2.5)) < REACHED_M and abs(f.yaw_deg() - 90.0) < 3.0
    assert "turning to yaw 90 deg" in f.texts()
    t0 = f.runner.t  # 1 m/s asked: about 11.4 m in 11.4 s, not at WPNAV_SPEED's 2 m/s
    moved = [p for p in f.path if p[0] > t0 - 30.0]
    assert max(math.dist(a[1:3], b[1:3]) / (b[0] - a[0]) for a, b in zip(moved[::50], moved[50::50],
                                                                          strict=False)) < 1.15
    height = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (NAN, 0, 0, NAN),
                       None, 0.0, 4.0)
    assert f.send(height) == Result.ACCEPTED  # in hover: no mode change asked, none needed
    f.fly(8.0)
    assert math.dist(f.ned(), (n, e, -4.0)) < REACHED_M


def test_reposition_refusals_say_why_and_change_nothing() -> None:
    f = Flight(up=0.0)
    assert f.send(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)) == Result.ACCEPTED
    near = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 1, 0, NAN), 2.0,
                     0.0, 2.0)
    assert f.send(near) == Result.DENIED and "reposition refused: not flying (armed)" in f.texts()
    assert f.send(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)) == Result.ACCEPTED
    f.fly(7.0)
    sp = f.link.fw.flight.setpoint
    bad = [
        (f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_LOCAL_NED, (-1, 1, 0, NAN), 2.0, 0.0, 2.0),
         "is not a global frame"),
        (command(ml.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, NAN, 149.0, 590.0), "give both, or neither"),
        (command(ml.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, 95.0, 149.0, 590.0), "are not on Earth"),
        (command(ml.MAV_CMD_DO_REPOSITION, -1, 2.5, 0, NAN, NAN, NAN, 590.0), "not a flags bitmask"),
        (command(ml.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.inf, NAN, NAN, 590.0), "infinite"),
        (f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_INT, (-1, 1, 0, NAN), 2.0, 0.0,
                   f.origin.alt - 1.0), "altitude -1.00 m"),
    ]
    for data, why in bad:
        n = len(f.texts())
        assert f.send(data) == Result.DENIED, why
        assert any(why in t for t in f.texts()[n:]), (why, f.texts()[n:])
    fl = f.link.fw.flight
    assert fl.setpoint == sp and fl.goal is None and f.state() == FlightState.HOVER


def test_the_fence_refuses_a_reposition_and_an_orbit_outside_it() -> None:
    """FENCE_ENABLE 1: FENCE_RADIUS (20 m) and FENCE_ALT_MAX (10 m), checked as a setpoint is: the place,
    and every 10 degrees round an orbit's circle."""
    f = Flight()
    f.link.receive(bytes(ml.MAVLink_param_set_message(*VEHICLE, b"FENCE_ENABLE", 1.0,
                                                      ml.MAV_PARAM_TYPE_REAL32).pack(G)))
    far = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 1, 0, NAN), 25.0,
                    0.0, 3.0)
    high = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 1, 0, NAN), 2.0,
                     0.0, 12.0)
    wide = f.cmd_int(ml.MAV_CMD_DO_ORBIT, ml.MAV_FRAME_GLOBAL_INT, (10, 2, 1, 0), 12.0, 0.0, f.amsl(3.0))
    for data, why in ((far, "more than 20 m from the takeoff point"), (high, "outside (0, 10] m"),
                      (wide, "orbit refused: more than 20 m")):
        n = len(f.texts())
        assert f.send(data) == Result.DENIED, why
        assert any(why in t for t in f.texts()[n:]), (why, f.texts()[n:])
    assert f.state() == FlightState.HOVER


def _radius_errors(f: Flight, t_from: float, centre: tuple[float, float], r: float) -> np.ndarray:
    p = np.array([q for q in f.path if q[0] >= t_from])
    return np.asarray(np.hypot(p[:, 1] - centre[0], p[:, 2] - centre[1]) - r)


def test_mavsdk_s_orbit_flies_circles_of_the_radius_at_the_speed() -> None:
    """MAVSDK's do_orbit as its example sends it: COMMAND_INT in GLOBAL_RELATIVE_ALT carrying an altitude
    above mean sea level (as PX4 reads param7), 10 m at 2 m/s, facing the centre (flown holding the heading,
    and said). HEARTBEAT reports PX4's POSCTL/ORBIT; a reposition without CHANGE_MODE is refused in it; a
    return ends it."""
    f = Flight()
    yaw0 = f.yaw_deg()
    orbit = f.cmd_int(ml.MAV_CMD_DO_ORBIT, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT, (10, 2, 0, NAN), 5.0, 0.0,
                      f.amsl(3.0))
    assert f.send(orbit) == Result.ACCEPTED
    hb = f.link.telemetry.message(ml.MAVLINK_MSG_ID_HEARTBEAT)
    assert hb.custom_mode == modes.custom_mode(FlightState.ORBIT) == 3 << 16 | 1 << 24
    assert f.state() == FlightState.ORBIT
    f.fly(8.0)  # 5 m to the circle's nearest point (south of the centre) at 2 m/s, and the lag
    assert "on the circle: orbiting" in f.texts()
    assert any(t.startswith("orbit yaw facing the centre flown holding the heading") for t in f.texts())
    t_on = f.runner.t
    f.fly(2 * math.pi * 10 / 2)  # one turn
    err = _radius_errors(f, t_on, (5.0, 0.0), 10.0)
    # measured: -0.06 m mean, 0.16 m at most; the aircraft lags its setpoint ~1.7 s, cutting inside
    assert abs(err.mean()) < 0.15 and np.abs(err).max() < 0.35, (err.mean(), np.abs(err).max())
    p = np.array([q for q in f.path if q[0] >= t_on])
    turned = np.unwrap(np.arctan2(p[:, 2], p[:, 1] - 5.0))
    speed = abs(turned[-1] - turned[0]) * 10.0 / (p[-1, 0] - p[0, 0])
    assert abs(speed - 2.0) < 0.1 and turned[-1] > turned[0]  # east of north: clockwise seen from above
    assert abs(p[:, 3] - 3.0).max() < 0.15 and abs(f.yaw_deg() - yaw0) < 3.0
    near = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 0, 0, NAN), 0.0,
                     0.0, 3.0)
    assert f.send(near) == Result.DENIED and any("orbit, not hover" in t for t in f.texts())
    assert f.send(command(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == Result.ACCEPTED
    assert f.state() == FlightState.RTL
    sp = f.link.fw.flight.setpoint
    f.fly(4.0)  # the setpoint off the circle, home at RTL's 0.5 m/s
    assert math.hypot(*sp[:2]) - math.hypot(*f.link.fw.flight.setpoint[:2]) > 1.9


def test_an_orbit_about_where_it_is_for_half_a_turn_holds_there_then() -> None:
    """COMMAND_LONG, centre and altitude NaN (where the aircraft is, its height), 3 m counter-clockwise
    (negative radius) for pi rad: it flies out to the circle's north point, half round, then holds (hover),
    and says so."""
    f = Flight()
    start = f.ned()
    assert f.send(command(ml.MAV_CMD_DO_ORBIT, -3, 1, 1, math.pi, NAN, NAN, NAN)) == Result.ACCEPTED
    f.fly(4.0 + math.pi * 3 / 1 + 4.0)
    assert f.state() == FlightState.HOVER and any(t.startswith("orbit done (180 deg)") for t in f.texts())
    sp = f.link.fw.flight.setpoint
    assert math.dist(ned.to_ned(*sp), (start[0] - 3.0, start[1], start[2])) < 0.2  # south, height kept
    assert math.dist(f.ned(), (start[0] - 3.0, start[1], start[2])) < REACHED_M + 0.05


def test_orbit_refusals_and_caps_say_why() -> None:
    f = Flight(up=0.0)
    assert f.send(command(ml.MAV_CMD_DO_ORBIT, 5, 1, 1, 0, NAN, NAN, NAN)) == Result.DENIED  # disarmed
    assert "orbit refused: not flying (disarmed)" in f.texts()
    f = Flight()
    bad = [
        (command(ml.MAV_CMD_DO_ORBIT, 5, 1, 7, 0, NAN, NAN, NAN), "is not an ORBIT_YAW_BEHAVIOUR"),
        (command(ml.MAV_CMD_DO_ORBIT, 0.5, 1, 1, 0, NAN, NAN, NAN), "radius 0.50 m is under 1 m"),
        (command(ml.MAV_CMD_DO_ORBIT, NAN, 1, 1, 0, NAN, NAN, NAN), "no radius given"),
        (command(ml.MAV_CMD_DO_ORBIT, 5, 1, 1, -1, NAN, NAN, NAN), "is negative"),
        (command(ml.MAV_CMD_DO_ORBIT, 5, 0, 1, 0, NAN, NAN, NAN), "speed 0"),
        (command(ml.MAV_CMD_DO_ORBIT, math.inf, 1, 1, 0, NAN, NAN, NAN), "infinite"),
        (f.cmd_int(ml.MAV_CMD_DO_ORBIT, ml.MAV_FRAME_BODY_FRD, (5, 1, 1, 0), 2.0, 0.0, 2.0), "global frame"),
        (f.cmd_int(ml.MAV_CMD_DO_ORBIT, ml.MAV_FRAME_GLOBAL_INT, (5, 1, 1, 0), 2.0, 0.0, 3.0),
         "altitude -581.00 m"),  # 3 m above mean sea level: under the ground
    ]
    for data, why in bad:
        n = len(f.texts())
        assert f.send(data) == Result.DENIED, why
        assert any(why in t for t in f.texts()[n:]), (why, f.texts()[n:])
    assert f.state() == FlightState.HOVER
    n = len(f.texts())  # 2 m round at 2 m/s: 1 rad/s, flown at the rate the law keeps a circle at
    far = f.cmd_int(ml.MAV_CMD_DO_ORBIT, ml.MAV_FRAME_GLOBAL_INT, (2, 2, 1, 0), 2.0, 0.0, f.amsl(2.0))
    assert f.send(far) == Result.ACCEPTED and f.state() == FlightState.ORBIT
    f.fly(0.1)  # what the flight says goes with the link's next tick
    top = ORBIT_RATE_MAX_RAD_S * 2
    assert f"orbit speed 2 m/s flown at {top:.2f} m/s ({ORBIT_RATE_MAX_RAD_S:g} rad/s round a 2 m radius)" \
        in f.texts()[n:]
    assert f.send(command(ml.MAV_CMD_NAV_LAND)) == Result.ACCEPTED and f.state() == FlightState.LAND


def test_a_reposition_with_change_mode_ends_an_orbit_and_all_nan_pauses_it() -> None:
    """PX4's flag MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: from the orbit to hover, then to the place; a
    DO_REPOSITION with nothing given stops where the setpoint is (PX4's pause); DO_SET_MODE hover ends an
    orbit too."""
    f = Flight()
    assert f.send(command(ml.MAV_CMD_DO_ORBIT, 3, 1, 1, 0, NAN, NAN, NAN)) == Result.ACCEPTED
    f.fly(6.0)
    go = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 1, 0, NAN), -8.0,
                   0.0, 2.0)
    assert f.send(go) == Result.ACCEPTED and f.state() == FlightState.HOVER
    f.fly(2.0)
    fl = f.link.fw.flight
    assert fl.goal is not None and math.dist(fl.goal, ned.from_ned(-8.0, 0.0, -2.0)) < 0.02  # degE7: 1 cm
    stop = f.cmd_int(ml.MAV_CMD_DO_REPOSITION, ml.MAV_FRAME_GLOBAL_INT, (NAN, 0, 0, NAN), None, 0.0, NAN)
    assert f.send(stop) == Result.ACCEPTED
    f.fly(4.0)
    assert fl.goal is None and fl.setpoint[0] > -6.0  # stopped short of the place
    assert f.send(command(ml.MAV_CMD_DO_ORBIT, 3, 1, 1, 0, NAN, NAN, NAN)) == Result.ACCEPTED
    assert f.send(command(ml.MAV_CMD_DO_SET_MODE, 1, 4, 3)) == Result.ACCEPTED
    assert f.state() == FlightState.HOVER and fl.vel is None and fl.goal is None


def test_offboard_takes_over_from_an_orbit_once_a_stream_is_seen() -> None:
    """In an orbit a setpoint is refused (QS_SETPOINT_ACK) but counts as the stream seen, as in a mission
    or a return: MAVSDK's Offboard.start() (a setpoint, then DO_SET_MODE 6/0) takes over."""
    f = Flight()
    assert f.send(command(ml.MAV_CMD_DO_ORBIT, 3, 1, 1, 0, NAN, NAN, NAN)) == Result.ACCEPTED
    f.fly(2.0)
    assert f.send(command(ml.MAV_CMD_DO_SET_MODE, 129, 6, 0)) == Result.DENIED  # no stream yet
    f.link.receive(bytes(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, MASK_POSITION, 0.0, 0.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0).pack(G)))
    acks = [m for m in decode(f.out) if m.get_type() == "QS_SETPOINT_ACK"]
    assert [a.result for a in acks] == [Result.DENIED] and f.state() == FlightState.ORBIT
    assert f.send(command(ml.MAV_CMD_DO_SET_MODE, 129, 6, 0)) == Result.ACCEPTED
    assert f.state() == FlightState.OFFBOARD and f.link.fw.flight.vel is None


def test_the_gcs_failsafe_ends_an_orbit_and_flies_home() -> None:
    """FS_GCS_ENABLE 1: the ground station silent for FS_GCS_TIMEOUT in an orbit (a GCS's command, as
    hover's and offboard's setpoints are) flies home and holds there, as in hover."""
    f = Flight()
    f.link.receive(bytes(ml.MAVLink_param_set_message(*VEHICLE, b"FS_GCS_ENABLE", 1.0,
                                                      ml.MAV_PARAM_TYPE_REAL32).pack(G)))
    f.link.receive(bytes(ml.MAVLink_heartbeat_message(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 0,
                                                      3).pack(G)))
    assert f.send(command(ml.MAV_CMD_DO_ORBIT, 3, 1, 1, 0, NAN, NAN, NAN)) == Result.ACCEPTED
    f.fly(4.0)
    assert f.state() == FlightState.ORBIT
    f.fly(3.0)  # 7 s since the GCS's HEARTBEAT
    fl = f.link.fw.flight
    assert f.state() == FlightState.HOVER and fl.returning and fl.vel is None
    assert any(t.startswith("GCS lost for 5 s: returning home") for t in f.texts())
