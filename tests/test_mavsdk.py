"""Interoperability: MAVSDK (the native binding, 4.x) finds the firmware as an autopilot and streams its
attitude and position, and its home and position on the map; it flies offboard to a position."""

from __future__ import annotations

import importlib.util
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from firmware_model.app.params import Params
from mavdialect.geo import Origin
from tests.mavsdk_clients import native_system
from tests.processes import Stack

pytestmark = pytest.mark.system


def test_mavsdk_finds_the_autopilot_and_streams_attitude_and_position(
        vehicle_stack: Callable[..., Stack]) -> None:
    assert importlib.util.find_spec("mavsdk") is not None, "MAVSDK is not installed: pip install '.[test]'"
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.telemetry import Telemetry

    stack = vehicle_stack(speed="1", fw_args=("--home", "51.08,-114.13,1111"), start=False)
    with stack:
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        assert m.add_any_connection(f"udpin://127.0.0.1:{stack.vehicle}") == 0  # ConnectionResult.SUCCESS
        stack.start()
        system = m.first_autopilot(30.0)
        assert system is not None and system.has_autopilot() and system.get_system_id() == 1
        tel = Telemetry(system)
        time.sleep(3.0)
        att = tel.attitude_euler()
        pv = tel.position_velocity_ned()
        t1 = att.timestamp_us
        time.sleep(1.0)
        assert tel.attitude_euler().timestamp_us > t1  # streaming, not a single reading
        assert abs(att.roll_deg) < 5 and abs(att.pitch_deg) < 5  # on the ground, level
        assert abs(pv.position.north_m) < 0.1 and abs(pv.position.down_m) < 0.1
        # on the map: the home and the position through the home origin given on the command line
        home, pos = tel.home(), tel.position()
        assert (home.latitude_deg, home.longitude_deg) == pytest.approx((51.08, -114.13), abs=1e-5)
        assert home.absolute_altitude_m == pytest.approx(1111.0, abs=0.01)
        assert (pos.latitude_deg, pos.longitude_deg) == pytest.approx((51.08, -114.13), abs=1e-5)
        assert abs(pos.relative_altitude_m) < 0.1
        m.destroy()
        # --home is kept in the EEPROM's parameters: a run without it has the same home
        assert Params(stack.eeprom).origin() == Origin(*(float(np.float32(v))
                                                                for v in (51.08, -114.13, 1111.0)))


def _ready(action: Any, timeout: float = 30.0) -> None:
    """Arm once the boot calibration is over (arming is TEMPORARILY_REJECTED while it lasts)."""
    from mavsdk.plugins.action import ActionError

    end = time.monotonic() + timeout
    while True:
        try:
            action.arm()
            return
        except ActionError:
            if time.monotonic() > end:
                raise
            time.sleep(0.5)


def _wait(cond: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, what
        time.sleep(0.2)


def test_mavsdk_offboard_reaches_a_position_setpoint_and_stops(vehicle_stack: Callable[..., Stack]) -> None:
    """As a MAVSDK user flies: arm, take off (MAVSDK's 2 m), a position setpoint, Offboard.start(), the
    position reached within 10 cm, Offboard.stop() (hold), land, disarmed on the ground."""
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Offboard, PositionNedYaw
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    with native_system(vehicle_stack) as system:
        tel, action, offboard = Telemetry(system), Action(system), Offboard(system)
        _ready(action)
        action.takeoff()
        _wait(lambda: tel.flight_mode() == FlightMode.HOLD and tel.position().relative_altitude_m > 1.9,
              30, "the takeoff to 2 m did not end in hold")
        target = (1.0, -0.5, -1.5)
        offboard.set_position_ned(PositionNedYaw(*target, 0.0))
        offboard.start()
        assert offboard.is_active()

        def at() -> tuple[float, float, float]:
            p = tel.position_velocity_ned().position
            return p.north_m, p.east_m, p.down_m

        _wait(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 5, "the vehicle did not say OFFBOARD")
        inside: list[float] = []  # reached: within 10 cm for 3 s on end, not passed through

        def settled() -> bool:
            inside[:] = [*inside, time.monotonic()] if math.dist(at(), target) < 0.10 else []
            return bool(inside) and inside[-1] - inside[0] >= 3.0

        _wait(settled, 40, f"the setpoint was not reached within 10 cm: {at()}")
        offboard.stop()
        _wait(lambda: tel.flight_mode() == FlightMode.HOLD, 5, "Offboard.stop() did not hold")
        held = at()
        time.sleep(2.0)
        assert math.dist(at(), held) < 0.10  # holding where offboard left it
        action.land()
        _wait(lambda: not tel.armed(), 40, "the landing did not disarm")


def test_mavsdk_uploads_downloads_and_flies_a_mission_of_three_global_waypoints(
        vehicle_stack: Callable[..., Stack]) -> None:
    """MissionRaw: a takeoff, three waypoints in GLOBAL_RELATIVE_ALT_INT about the vehicle's home, a land;
    uploaded, downloaded back identical, started armed on the ground; the progress runs to the end, the
    mission is finished and the aircraft lands and disarms."""
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
    from mavsdk.plugins.telemetry import Telemetry

    from firmware_model.app.params import HOME_DEFAULT
    from mavdialect import geo
    from mavdialect import mavlink as ml

    origin = Origin(*HOME_DEFAULT)
    rel = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    def wp(seq: int, cmd: int, n: float, e: float, alt: float) -> MissionItem:
        lat, lon, _ = geo.to_global(origin, n, e, 0.0)
        here = cmd in (ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_NAV_LAND)
        return MissionItem(seq, rel, cmd, int(seq == 0), 1, 0.0, 0.0, 0.0, float("nan"),
                           0 if here else geo.to_e7(lat), 0 if here else geo.to_e7(lon), alt, 0)

    items = [wp(0, ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 1.5), wp(1, ml.MAV_CMD_NAV_WAYPOINT, 2, 0, 1.5),
             wp(2, ml.MAV_CMD_NAV_WAYPOINT, 2, 2, 2.0), wp(3, ml.MAV_CMD_NAV_WAYPOINT, 0, 2, 1.5),
             wp(4, ml.MAV_CMD_NAV_LAND, 0, 0, 0.0)]
    with native_system(vehicle_stack) as system:
        tel, action, mission = Telemetry(system), Action(system), MissionRaw(system)
        mission.upload_mission(items)
        back = mission.download_mission()
        fields = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "x", "y", "z",
                  "mission_type")
        assert [[getattr(i, f) for f in fields] for i in back] == [[getattr(i, f) for f in fields]
                                                                    for i in items]
        _ready(action)
        mission.start_mission()
        seen: list[int] = []

        def done() -> bool:
            p = mission.mission_progress()
            if not seen or seen[-1] != p.current:
                seen.append(p.current)
            return bool(mission.is_mission_finished()) and not tel.armed()

        _wait(done, 90, "the mission did not finish with the aircraft landed")
        assert seen[-1] == len(items) and seen == sorted(seen), seen
