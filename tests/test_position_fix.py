"""The position fix as the MAVLink ecosystem reads it, in process: by default (FIX_TYPE 1) a GPS receiver
(GPS_RAW_INT with a 3D fix, its accuracy from the fix's specified noise, SYS_STATUS's GPS bit: MAVSDK's
global position health), or (FIX_TYPE 0) a vision / motion-capture fix (the VISION_POSITION bit, no GPS);
and EXTENDED_SYS_STATE's landed state through a flight, at 1 Hz and at once on a change."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import pytest

from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.link import VehicleLink
from firmware_model.app.params import ParamError, Params
from mavdialect import geo, ned
from mavdialect import mavlink as ml
from mavdialect.wire import TELEMETRY_HZ, FlightState
from quadsitl.engines.config import RunConfig
from sim.runner import SimRunner
from sim.sensors import FixParams
from sim.vehicle import Vehicle
from tests.helpers import ack_results, command, decode, fly_link, linked_flight

GPS, VISION = ml.MAV_SYS_STATUS_SENSOR_GPS, ml.MAV_SYS_STATUS_SENSOR_VISION_POSITION
CFG = RunConfig(engine="firmware", sensors="real", wind="none", duration=30.0, seed=11)


def _on_ground(fix_gps: bool = True) -> tuple[VehicleLink, Vehicle, SimRunner, list[bytes]]:
    """The firmware with its link, calibrated on the ground, the sim's vehicle, their lockstep."""
    link, veh, runner, out = linked_flight(CFG)
    if not fix_gps:  # the firmware built for a vision fix, as FIX_TYPE 0 builds it at boot
        fw = link.fw
        fw.cfg = replace(fw.cfg, estimator=replace(fw.cfg.estimator, fix_gps=False))
    decode(out)
    return link, veh, runner, out


def _last(msgs: list[Any], name: str) -> Any:
    return [m for m in msgs if m.get_type() == name][-1]


def test_fix_type_is_a_boot_parameter_gps_by_default_and_refuses_other_values() -> None:
    p = Params(None)
    assert p.values["FIX_TYPE"] == 1 and p.estimator(EstimatorParams()).fix_gps
    assert EstimatorParams().fix_sigma_m == FixParams().pos_sigma_m  # built for the sim's fix
    p.set("FIX_TYPE", 0)
    assert not p.estimator(EstimatorParams()).fix_gps
    for bad in (2, 0.5, -1, math.nan):
        with pytest.raises(ParamError, match="FIX_TYPE"):
            p.set("FIX_TYPE", bad)
    assert p.values["FIX_TYPE"] == 0


def test_by_default_the_fix_is_a_gps_receiver_with_a_3d_fix() -> None:
    """Calibrated on the ground: GPS_RAW_INT at its rate, a 3D fix where the last fix is on the map, h_acc
    the horizontal RMS of the fix's 1 mm sigma (sqrt(2) mm, rounded up), v_acc the sigma; the DOPs, the
    velocity and the satellites unknown; SYS_STATUS's GPS bit present, enabled and healthy."""
    link, _, runner, out = _on_ground()
    fly_link(link, runner, 2.0)
    msgs = decode(out)
    raws = [m for m in msgs if m.get_type() == "GPS_RAW_INT"]
    assert len(raws) == round(2.0 * TELEMETRY_HZ[ml.MAVLINK_MSG_ID_GPS_RAW_INT])
    g = raws[-1]
    assert g.fix_type == ml.GPS_FIX_TYPE_3D_FIX
    assert (g.h_acc, g.v_acc) == (2, 1)
    assert (g.eph, g.epv, g.vel, g.cog, g.satellites_visible) == (0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0xFF)
    fix = link.fw.fix_g[:3].tolist()
    lat, lon, alt = geo.to_global(link.origin, *ned.to_ned(*(v / 65536 for v in fix)))
    assert (g.lat, g.lon, g.alt) == (geo.to_e7(lat), geo.to_e7(lon), round(alt * 1000))
    assert abs(g.lat - geo.to_e7(link.origin.lat)) < 100 and abs(g.alt - round(link.origin.alt * 1000)) < 50
    s = _last(msgs, "SYS_STATUS")
    for field in ("onboard_control_sensors_present", "onboard_control_sensors_enabled",
                  "onboard_control_sensors_health"):
        assert getattr(s, field) & GPS and not getattr(s, field) & VISION, field


def test_with_the_vision_kind_the_fix_is_vision_position_and_there_is_no_gps() -> None:
    link, _, runner, out = _on_ground(fix_gps=False)
    fly_link(link, runner, 1.0)
    msgs = decode(out)
    s = _last(msgs, "SYS_STATUS")
    assert s.onboard_control_sensors_health & VISION and s.onboard_control_sensors_present & VISION
    assert not s.onboard_control_sensors_present & GPS and not s.onboard_control_sensors_health & GPS
    g = _last(msgs, "GPS_RAW_INT")
    assert (g.fix_type, g.lat, g.lon, g.satellites_visible) == (ml.GPS_FIX_TYPE_NO_GPS, 0, 0, 0)


def test_a_lost_fix_is_no_fix_and_an_unhealthy_gps() -> None:
    """The sim's fix stops (SIM_GPS_DISABLE's effect): after FS_FIX_TIMEOUT the monitor holds the fix
    lost, GPS_RAW_INT says no fix and SYS_STATUS clears the GPS health bit; the fix back, both come back."""
    link, veh, runner, out = _on_ground()
    veh.enable_fix(False)
    fly_link(link, runner, 2.0)
    msgs = decode(out)
    assert _last(msgs, "GPS_RAW_INT").fix_type == ml.GPS_FIX_TYPE_NO_FIX
    s = _last(msgs, "SYS_STATUS")
    assert s.onboard_control_sensors_present & GPS and not s.onboard_control_sensors_health & GPS
    veh.enable_fix(True)
    fly_link(link, runner, 2.0)
    msgs = decode(out)
    assert _last(msgs, "GPS_RAW_INT").fix_type == ml.GPS_FIX_TYPE_3D_FIX
    assert _last(msgs, "SYS_STATUS").onboard_control_sensors_health & GPS


LANDED = {FlightState.TAKEOFF: ml.MAV_LANDED_STATE_TAKEOFF, FlightState.LAND: ml.MAV_LANDED_STATE_LANDING,
          FlightState.HOVER: ml.MAV_LANDED_STATE_IN_AIR}


def test_the_landed_state_through_a_takeoff_and_a_landing() -> None:
    """On the ground at 1 Hz; arm, take off to 1 m, hover, land: each change of the landed state goes out in
    the tick it happens (its stream would wait up to a second), and the states run on ground, taking off,
    in air, landing, on ground (disarmed by the touchdown). VTOL state: undefined, as a multicopter's."""
    link, _, runner, out = _on_ground()
    fw = link.fw
    fly_link(link, runner, 3.0)
    ground = [m for m in decode(out) if m.get_type() == "EXTENDED_SYS_STATE"]
    assert len(ground) == 3 and {(m.vtol_state, m.landed_state) for m in ground} == {
        (ml.MAV_VTOL_STATE_UNDEFINED, ml.MAV_LANDED_STATE_ON_GROUND)}
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 1.0))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED] * 2
    said = [ground[-1].landed_state]  # the distinct states in the order said
    was = ml.MAV_LANDED_STATE_ON_GROUND
    hovered = 0
    for _ in range(30 * 50):
        fly_link(link, runner, 0.02)
        now = LANDED.get(fw.flight.state, ml.MAV_LANDED_STATE_ON_GROUND)
        states = [m.landed_state for m in decode(out) if m.get_type() == "EXTENDED_SYS_STATE"]
        if now != was:
            assert states and states[-1] == now, (fw.flight.state, states)
            was = now
        said += [s for s in states if not said or said[-1] != s]
        if fw.flight.state == FlightState.HOVER:
            hovered += 1
            if hovered == 50:  # a second in hover, then land
                link.receive(command(ml.MAV_CMD_NAV_LAND))
        if fw.flight.state == FlightState.DISARMED:
            break
    assert fw.flight.state == FlightState.DISARMED and hovered >= 50
    assert said == [ml.MAV_LANDED_STATE_ON_GROUND, ml.MAV_LANDED_STATE_TAKEOFF, ml.MAV_LANDED_STATE_IN_AIR,
                    ml.MAV_LANDED_STATE_LANDING, ml.MAV_LANDED_STATE_ON_GROUND], said
