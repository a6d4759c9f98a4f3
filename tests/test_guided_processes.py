"""DO_REPOSITION and DO_ORBIT as COMMAND_INT through the real processes (the sim and the firmware on
127.0.0.1 UDP, the radio model): the place flown to as LOCAL_POSITION_NED reports it, the orbit's state
in HEARTBEAT, a return ending it. In-process flights measure them (tests/test_guided.py)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import pytest

from firmware_model.app.params import Params
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.wire import FlightState
from tests.helpers import Gcs
from tests.processes import Stack

pytestmark = pytest.mark.system
NAN = math.nan


def _command_int(gcs: Gcs, cmd: int, frame: int, p: tuple[float, float, float, float], n: float, e: float,
                 z: float) -> int | None:
    """A COMMAND_INT at the place (n, e) about the vehicle's default home origin; its ACK's result."""
    lat, lon, _ = geo.to_global(Params(None).origin(), n, e, 0.0)
    gcs.c.mav.command_int_send(*gcs.target, frame, cmd, 0, 0, *p, geo.to_e7(lat), geo.to_e7(lon), z)
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        m: Any = gcs.recv("COMMAND_ACK", end - time.monotonic())
        if m is not None and m.command == cmd:
            return int(m.result)
    return None


def _reach(gcs: Gcs, ok: Callable[[Any], bool], timeout: float) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = gcs.recv("LOCAL_POSITION_NED", end - time.monotonic())
        if m is not None and ok(m):
            return m
    return None


def test_reposition_and_orbit_over_udp(vehicle_stack: Callable[..., Stack]) -> None:
    stack = vehicle_stack(speed="0")
    with Gcs(stack.gcs_url) as gcs:
        assert gcs.wait_state(FlightState.DISARMED, 90)
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.HOVER, 60)
        rel = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        assert _command_int(gcs, ml.MAV_CMD_DO_REPOSITION, rel, (-1, 1, 0, NAN), 4.0, 3.0, 3.0) == \
            ml.MAV_RESULT_ACCEPTED
        there = _reach(gcs, lambda m: math.dist((m.x, m.y, m.z), (4.0, 3.0, -3.0)) < 0.2, 60)
        assert there is not None, "the reposition's place was not reached"
        assert _command_int(gcs, ml.MAV_CMD_DO_ORBIT, rel, (3, 1, 1, NAN), 4.0, 0.0, NAN) == \
            ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.ORBIT, 10)
        on = _reach(gcs, lambda m: abs(math.hypot(m.x - 4.0, m.y) - 3.0) < 0.2 and m.y < -1.0, 60)
        assert on is not None, "the orbit did not go round to the circle's west"  # clockwise from east
        assert gcs.command(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.RTL, 10)
