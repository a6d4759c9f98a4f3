"""MAVSDK-Python's examples' client flows, as scripts of our own (tests/client_flows.py), flown with the
gRPC binding `mavsdk_grpc` (the examples' `System`, on a mavsdk_server of its own) against the fixed-point
firmware with real sensors in the paper's disturbance, at PX4 SITL's home. The same flows fly with the
native binding in tests/test_client_flows_native.py; docs/clients.md has the table of what each sends,
what the vehicle does and where it differs from PX4 and ArduPilot."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from tests import client_flows as f
from tests.mavsdk_clients import SPEED, SPEED_STREAM, fly
from tests.processes import Stack

pytestmark = pytest.mark.system
BINDING = "mavsdk_grpc"


def test_info_params_gripper_geofence_takeoff_land_goto_orbit(vehicle_stack: Callable[..., Stack]) -> None:
    fly(vehicle_stack, BINDING, SPEED, [f.info_params_gripper, f.geofence, f.takeoff_and_land,
                                        f.goto_and_orbit], 400)


def test_offboard_from_the_ground(vehicle_stack: Callable[..., Stack]) -> None:
    fly(vehicle_stack, BINDING, SPEED_STREAM, [f.offboard_loss_for_speed, f.offboard_position,
                                               f.offboard_velocity_ned, f.offboard_velocity_body,
                                               f.offboard_attitude], 300)


def test_mission_at_25_m_at_10_m_s_and_qgroundcontrol_plan(vehicle_stack: Callable[..., Stack]) -> None:
    fly(vehicle_stack, BINDING, SPEED, [f.mission_speeds, f.mission, f.plan], 400)
