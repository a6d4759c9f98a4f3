"""The takeoff altitude as PX4 (MIS_TAKEOFF_ALT for a NaN param7) and ArduPilot (param7) give it; offboard
entered armed on the ground, the stream taking it off and back down; the body and offset frames; attitude
and thrust setpoints (SET_ATTITUDE_TARGET), in both controllers; each refused by its cause. In process:
the flight state machine alone, and the vehicle link's bytes. The flights are in test_offboard_flown.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import Controller, Measurement
from autopilot.law import CONTROLLER_COLUMNS, TR_PHI_D, TR_THETA_D
from autopilot.params import preset
from firmware_model.app.controller_fx import FxController, FxMeasurement
from firmware_model.app.flight import Flight, Refusal
from firmware_model.app.flight.guidance import TILT_SLEW_RAD_S, thrust_climb
from firmware_model.app.link import VehicleLink
from firmware_model.app.link.setpoints import quaternion_euler
from mavdialect import mavlink as ml
from mavdialect.wire import MASK_POSITION_YAW, VEHICLE, FlightState, Result
from tests.helpers import ack_results, command, decode, encoder, vehicle_link

G = encoder()
TILT = math.asin(0.5)  # the outer loop's clip (asin_clip 0.5): 30 deg


def _ticks(f: Flight, seconds: float, stream: bool = True) -> None:
    """Control periods with the aircraft where its setpoint is; `stream`: the last setpoint streamed on
    (its age kept at zero, as its repetitions keep it), else the stream has stopped."""
    for _ in range(round(seconds / f.dt)):
        if stream and f.setpoint_age is not None:
            f.setpoint_age = 0.0
        f.tick(f.sp[0], f.sp[1], f.sp[2], 0.0)


def _armed() -> Flight:
    f = Flight(0.02)
    f.booted(0.0, 0.0, 0.0, 0.0)
    assert f.arm(True).result == Result.ACCEPTED
    return f


def set_param(link: VehicleLink, name: str, value: float) -> None:
    """A PARAM_SET through the in-process link, as a ground station sends it."""
    link.receive(ml.MAVLink_param_set_message(*VEHICLE, name.encode(), value, ml.MAV_PARAM_TYPE_REAL32)
                 .pack(G))
    assert link.params.values[name] == value, f"{name} {value} was refused"


def _quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """As MAVSDK's offboard set_attitude packs one (NED, ZYX), in float32."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
         cr * cp * sy - sr * sp * cy]
    return [float(np.float32(c)) for c in q]


# ---- the takeoff altitude
def test_a_takeoff_without_an_altitude_climbs_to_mis_takeoff_alt_and_param7_wins() -> None:
    """MAVSDK on a PX4 sets MIS_TAKEOFF_ALT and sends NAV_TAKEOFF with param7 NaN; ArduPilot's clients (and
    MAVSDK on any other autopilot) send the altitude in param7."""
    link, out = vehicle_link()
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    assert fl.params.takeoff_alt_m == 2.5  # PX4's default
    set_param(link, "MIS_TAKEOFF_ALT", 10.0)
    assert fl.params.takeoff_alt_m == 10.0  # live
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    decode(out)
    link.receive(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED]
    assert fl.state == FlightState.TAKEOFF and fl.target_z == 10.0
    assert fl.events[-1] == "taking off to 10.00 m (MIS_TAKEOFF_ALT)"
    g = _armed()
    assert g.takeoff(4.0, 0.0).result == Result.ACCEPTED and g.target_z == 4.0  # param7 given: it
    # the fence on: MIS_TAKEOFF_ALT above FENCE_ALT_MAX is refused as param7 is, and says whose it was
    link2, out2 = vehicle_link()
    set_param(link2, "FENCE_ENABLE", 1)
    set_param(link2, "MIS_TAKEOFF_ALT", 12.0)
    link2.fw.flight.booted(0.0, 0.0, 0.0, 0.0)
    link2.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    decode(out2)
    link2.receive(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan))
    got = decode(out2)
    assert ack_results(got) == [ml.MAV_RESULT_DENIED] and link2.fw.flight.state == FlightState.ARMED
    assert "(MIS_TAKEOFF_ALT)" in "".join(m.text for m in got if m.get_type() == "STATUSTEXT")


# ---- offboard from the ground (the state machine)
def test_offboard_from_the_ground_takes_off_by_the_stream_and_comes_back_down() -> None:
    f = _armed()
    a = f.offboard()
    assert a.result == Result.DENIED and "no setpoint" in a.text  # a stream first, as PX4 asks
    assert f.goto(0.0, 0.0, 0.0, 0.0).result == Result.ACCEPTED  # MAVSDK's first setpoint: on the ground
    assert f.state == FlightState.ARMED and f.goal == (0.0, 0.0, 0.0)
    assert f.events[-1] == "setpoint kept for offboard: armed on the ground"
    f.goto(0.0, 0.0, 0.0, 0.0)
    assert f.events.count("setpoint kept for offboard: armed on the ground") == 1  # a stream: said once
    assert f.offboard().result == Result.ACCEPTED
    assert f.state == FlightState.OFFBOARD and f.grounded and f.on_ground
    assert f.armed and not f.controller_on and not f.airborne  # the rotors idle: the controller is off
    _ticks(f, 1.0)
    assert f.grounded and f.sp[:3] == [0.0, 0.0, 0.0]  # a stream that keeps it on the ground keeps it there
    assert f.goto(0.0, 0.0, 5.0, None).result == Result.ACCEPTED
    _ticks(f, 0.02)
    assert not f.grounded and f.lifting and f.controller_on and "offboard: taking off" in f.events
    _ticks(f, 2.0)
    assert f.sp[2] == pytest.approx(0.5 * 2.02, abs=1e-9)  # up at TKOFF_SPD, as a takeoff climbs
    assert not f.airborne  # still taking off (the landed state says so)
    _ticks(f, 8.0)
    assert f.sp[:3] == [0.0, 0.0, 5.0] and not f.lifting and f.airborne
    # a position on the ground: flown to above it, then down at LAND_SPEED; on it, armed, still offboard
    assert f.goto(2.0, 0.0, -0.5, None).result == Result.ACCEPTED  # below the takeoff point: the ground
    _ticks(f, 1.0)
    assert f.sp[:3] == [2.0, 0.0, 5.0]
    _ticks(f, (5.0 - 0.05) / f.params.descend_mps)
    assert not f.grounded and f.sp[2] < 0.06
    assert f.settling and not f.airborne  # against the ground soon: the monitor's thrust model is off
    _ticks(f, 3.0)
    assert f.grounded and f.state == FlightState.OFFBOARD and f.armed and not f.controller_on
    assert f.events[-1] == "offboard: on the ground, armed" and f.sp[:2] == [2.0, 0.0]
    # a velocity up lifts it again; a hold on the ground stops offboard there, armed
    assert f.velocity(0.0, 0.0, 0.5).result == Result.ACCEPTED
    _ticks(f, 1.0)
    assert not f.grounded and f.sp[2] > 0.5
    assert f.velocity(0.0, 0.0, -1.0).result == Result.ACCEPTED
    _ticks(f, 6.0)
    assert f.grounded
    assert f.hold(2.0, 0.0, 0.0).result == Result.ACCEPTED and f.state == FlightState.ARMED
    assert f.events[-1] == "offboard stopped: on the ground"
    # on the ground again: a land disarms it, a stream that stops leaves it armed there
    f.goto(0.0, 0.0, 0.0, None)
    assert f.offboard().result == Result.ACCEPTED and f.grounded
    _ticks(f, f.params.offboard_loss_s + 0.1, stream=False)
    assert f.state == FlightState.ARMED and f.alerts[-1] == "offboard: no setpoint for 1 s: on the ground"
    f.goto(0.0, 0.0, 0.0, None)
    f.offboard()
    assert f.land().result == Result.ACCEPTED and f.state == FlightState.DISARMED


def test_offboard_on_the_ground_disarms_takes_off_and_refuses_a_turn() -> None:
    f = _armed()
    a = f.goto(0.0, 0.0, 2.0, math.pi / 2)  # a new heading on the ground: the law turns in the air
    assert a.result == Result.DENIED and a.cause == Refusal.TURN_GROUND
    f.goto(0.0, 0.0, 0.0, None)
    f.offboard()
    assert f.arm(False).result == Result.ACCEPTED and f.state == FlightState.DISARMED  # not in flight
    f.arm(True)
    f.goto(0.0, 0.0, 0.0, None)
    f.offboard()
    assert f.takeoff(1.0, 0.0).result == Result.ACCEPTED and f.state == FlightState.TAKEOFF
    assert f.goal is None and not f.grounded  # the stream's setpoint is not flown after the takeoff
    g = _armed()  # a takeoff from armed does not fly what a stream left
    g.goto(3.0, 0.0, 2.0, None)
    g.takeoff(1.0, 0.0)
    _ticks(g, 3.0)
    assert g.state == FlightState.HOVER and g.sp[:3] == [0.0, 0.0, 1.0]


# ---- attitude and thrust (the state machine)
def test_thrust_is_a_climb_about_mpc_thr_hover() -> None:
    assert thrust_climb(0.5, 0.5, 2.0) == 0.0
    assert thrust_climb(0.7, 0.5, 2.0) == pytest.approx(0.8)
    assert thrust_climb(1.0, 0.5, 2.0) == 2.0 and thrust_climb(0.0, 0.5, 2.0) == -2.0
    assert thrust_climb(0.6, 0.6, 2.0) == 0.0 and thrust_climb(0.3, 0.6, 2.0) == pytest.approx(-1.0)


def test_attitude_setpoints_are_flown_slewed_and_refused_by_cause() -> None:
    f = _armed()
    f.goto(0.0, 0.0, 0.0, None)
    f.offboard()
    assert f.attitude(0.0, 0.0, 0.0, 0.0, TILT).result == Result.ACCEPTED  # MAVSDK's first: thrust 0
    _ticks(f, 0.5)
    assert f.grounded  # a thrust below hover keeps it on the ground
    assert f.attitude(-0.3, 0.0, 0.0, 0.7, TILT).result == Result.ACCEPTED  # NED roll 0.3 (right wing down)
    _ticks(f, 0.2)
    assert not f.grounded and f.lifting and f.attitude_target == (0.0, 0.0)  # level until LIFT_M up
    for _ in range(50):
        _ticks(f, 0.02)
        if not f.lifting:
            break
    assert not f.lifting and f.sp[2] >= 0.3
    _ticks(f, 0.1)
    phi = f.attitude_target
    assert phi is not None and -0.3 < phi[0] < -0.05 and phi[1] == 0.0  # slewed towards it, never a step
    _ticks(f, 0.4)
    assert f.attitude_target == (-0.3, 0.0)
    z = f.sp[2]
    _ticks(f, 1.0)
    assert f.sp[2] == pytest.approx(z + 0.8, abs=1e-9)  # 0.7 climbs at 0.8 m/s (WPNAV_SPEED 2, hover 0.5)
    for bad, cause in (((0.6, 0.0, 0.0, 0.5), Refusal.TILT), ((0.0, -0.6, 0.0, 0.5), Refusal.TILT),
                       ((0.0, 0.0, 0.0, 1.2), Refusal.ATTITUDE), ((0.2, 0.0, 1.0, 0.5), Refusal.TURN_MOVING),
                       ((math.nan, 0.0, 0.0, 0.5), Refusal.NOT_FINITE)):
        assert f.attitude(*bad, TILT).cause == cause, bad
    assert f.attitude(-TILT, TILT, 0.0, 0.5, TILT).result == Result.ACCEPTED  # at the clip: taken
    a = f.attitude(0.0, 0.0, 1.0, 0.5, TILT)  # a new yaw, level: ORIENT turns to it
    assert a.result == Result.ACCEPTED and "turning" in a.text
    assert f.take_turn() == 1.0  # the firmware's ORIENT turns there
    f.turned(-1.0)
    # a position takes over where the aircraft is; the stream stopping holds
    assert f.goto(1.0, 0.0, 3.0, None).result == Result.ACCEPTED and f.att is None
    assert f.attitude_target is None
    f.attitude(0.0, 0.1, 1.0, 0.5, TILT)
    _ticks(f, f.params.offboard_loss_s + 0.1, stream=False)
    assert f.state == FlightState.HOVER and f.att is None and f.attitude_target is None
    # hover takes one too (as ArduPilot's GUIDED), and holds when its stream stops
    assert f.attitude(0.0, 0.1, 1.0, 0.5, TILT).result == Result.ACCEPTED
    _ticks(f, 0.5)
    assert f.attitude_target == pytest.approx((0.0, 0.1))
    _ticks(f, f.params.offboard_loss_s, stream=False)
    assert f.att is None and "attitude: no setpoint for 1 s: holding" in f.events
    f.attitude(0.0, 0.1, 1.0, 0.5, TILT)
    assert f.hold(*f.setpoint).result == Result.ACCEPTED and f.att is None  # a hold in hover ends it
    assert TILT_SLEW_RAD_S == 1.0


# ---- the link: frames, yaw rates, SET_ATTITUDE_TARGET
def test_the_local_offset_and_body_frames_and_a_yaw_rate_on_the_bytes() -> None:
    link, out = vehicle_link()
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.arm(True)
    fl.takeoff(1.0, 0.0)
    _ticks(fl, 3.0)
    assert fl.state == FlightState.HOVER
    # the estimate in a link without a sim: at the origin, facing north (yaw 0); the frames about it
    e = link.fw.est.state_float()
    assert (e["x"], e["y"], e["psi"]) == (0.0, 0.0, 0.0)

    def send(frame: int, mask: int, x: float, y: float, z: float, vx: float = 0.0, vy: float = 0.0,
             vz: float = 0.0, yaw: float = 0.0, yaw_rate: float = 0.0) -> list[object]:
        link.receive(ml.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, frame, mask, x, y, z, vx, vy, vz, 0, 0, 0, yaw, yaw_rate).pack(G))
        return decode(out)

    assert send(ml.MAV_FRAME_LOCAL_OFFSET_NED, MASK_POSITION_YAW, 1.0, 2.0, -1.5) == []
    assert fl.goal == pytest.approx((1.0, -2.0, 1.5))  # from the aircraft (the paper's frame: y west)
    assert send(ml.MAV_FRAME_BODY_OFFSET_NED, MASK_POSITION_YAW, 1.0, 0.0, -2.0) == []
    assert fl.goal == pytest.approx((1.0, 0.0, 2.0))
    assert send(ml.MAV_FRAME_BODY_NED, MASK_POSITION_YAW, 1.0, 0.0, -2.0) == []
    assert fl.goal == pytest.approx((1.0, 0.0, 2.0))  # BODY_NED's position is LOCAL_NED's
    body_vel = 0x05C7  # MAVSDK's set_velocity_body: velocity and yaw rate given
    assert send(ml.MAV_FRAME_BODY_NED, body_vel, 0, 0, 0, 0.5, 0.0, -0.5) == []  # yaw rate 0: taken
    assert fl.vel == pytest.approx((0.5, 0.0, 0.5))
    got = send(ml.MAV_FRAME_BODY_NED, body_vel, 0, 0, 0, 0.0, 0.0, -1.0, yaw_rate=math.radians(60))
    assert [m.get_type() for m in got] == ["QS_SETPOINT_ACK", "STATUSTEXT"]
    assert got[0].result == ml.MAV_RESULT_DENIED and got[0].coordinate_frame == ml.MAV_FRAME_BODY_NED
    assert got[1].text == "setpoint refused: a yaw rate; the law takes a yaw"
    assert fl.vel == pytest.approx((0.5, 0.0, 0.5))  # the last one taken is flown on
    assert send(ml.MAV_FRAME_BODY_NED, body_vel, 0, 0, 0, 0.0, 0.0, 0.0, yaw_rate=math.nan)[0].result == \
        ml.MAV_RESULT_DENIED


def test_set_attitude_target_on_the_bytes() -> None:
    link, out = vehicle_link()
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.arm(True)

    def send(mask: int, q: list[float], thrust: float, rates: tuple[float, float, float] = (0, 0, 0)) -> list[
            object]:
        link.receive(ml.MAVLink_set_attitude_target_message(0, *VEHICLE, mask, q, *rates, thrust).pack(G))
        return decode(out)

    mavsdk = 0x07  # set_attitude: the body rates ignored
    assert send(mavsdk, _quaternion(0, 0, 0), 0.0) == []  # armed on the ground: the stream, for offboard
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED] and fl.grounded
    assert send(mavsdk, _quaternion(math.radians(30), 0, 0), 0.6) == []  # 30 deg: at the clip, taken
    assert fl.att == pytest.approx((-math.radians(30), 0.0, 0.4), abs=1e-6)  # paper frame: phi = -roll
    for mask, q, thrust, rates, why in (
            (mavsdk, _quaternion(math.radians(31), 0, 0), 0.6, (0, 0, 0), "past the 30 deg"),
            (mavsdk, _quaternion(0, 0, 0), 1.5, (0, 0, 0), "thrust 1.5"),
            (0x80, [1.0, 0.0, 0.0, 0.0], 0.6, (0.1, 0, 0), "body rates alone"),
            (0x00, _quaternion(0, 0, 0), 0.6, (0, 0.2, 0), "body rates are not flown"),
            (mavsdk, [2.0, 0.0, 0.0, 0.0], 0.6, (0, 0, 0), "not a unit quaternion"),
            (mavsdk, _quaternion(0.1, 0, 1.0), 0.6, (0, 0, 0), "a new yaw while tilted"),
            (mavsdk, _quaternion(0, 0, 1.0), 0.6, (0, 0, 0), "new heading near the ground")):
        got = send(mask, q, thrust, rates)
        assert got[0].get_type() == "QS_SETPOINT_ACK" and got[0].result == ml.MAV_RESULT_DENIED, why
        assert got[0].coordinate_frame == ml.MAV_FRAME_BODY_FRD and got[0].type_mask == mask
        text = "".join(m.text for m in got[1:] if m.get_type() == "STATUSTEXT")  # 50-byte chunks
        assert why in text, (why, text)
    assert send(0x47, _quaternion(0, 0, 0), math.nan) == []  # thrust ignored: the height held
    assert fl.att == (0.0, 0.0, 0.0)
    assert quaternion_euler(_quaternion(0.2, -0.1, 2.0)) == pytest.approx((0.2, -0.1, 2.0), abs=1e-6)


# ---- the controllers: both fly the attitude instead of the outer loop
def test_both_controllers_fly_an_attitude_setpoint_instead_of_the_outer_loop() -> None:
    cp = preset("mcu")
    fl, fx = Controller(cp), FxController(cp)
    row_fl, row_fx = np.zeros(len(CONTROLLER_COLUMNS)), np.zeros(len(CONTROLLER_COLUMNS))
    q = np.zeros(12, dtype=np.int64)
    for law in (fl, fx):
        law.setpoint.x, law.setpoint.y = 2.0, -1.0  # the outer loop would tilt to these
        law.setpoint.attitude = (0.3, -0.2)
    for _ in range(cp.outer_ratio):
        fl.step(Measurement.from_vec([0.0] * 12))
        fx.step(FxMeasurement(q, 0))
        fl.trace_into(row_fl)
        fx.trace_into(row_fx)
        assert (row_fl[TR_PHI_D], row_fl[TR_THETA_D]) == (0.3, -0.2)  # held to the next outer tick
        assert (row_fx[TR_PHI_D], row_fx[TR_THETA_D]) == pytest.approx((0.3, -0.2), abs=2.0 ** -15)
    for law in (fl, fx):
        law.setpoint.attitude = None
    fl.step(Measurement.from_vec([0.0] * 12))
    fx.step(FxMeasurement(q, 0))
    fl.trace_into(row_fl)
    fx.trace_into(row_fx)
    # the outer loop's (5)-(6) again: towards y -1 (east) is phi_d < 0, towards x 2 (north) theta_d < 0
    assert row_fl[TR_PHI_D] < 0.0 and row_fl[TR_THETA_D] < 0.0
    assert (row_fx[TR_PHI_D], row_fx[TR_THETA_D]) == pytest.approx((row_fl[TR_PHI_D], row_fl[TR_THETA_D]),
                                                                    abs=1e-3)
