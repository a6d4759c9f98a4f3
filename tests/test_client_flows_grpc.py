"""MAVSDK-Python's examples' client flows, as scripts of our own (tests/client_flows.py), flown with the
gRPC binding `mavsdk_grpc` (the examples' `System`, on a mavsdk_server of its own) against the fixed-point
firmware with real sensors in the paper's disturbance, at PX4 SITL's home. The same flows fly with the
native binding in tests/test_client_flows_native.py; docs/clients.md has the table of what each sends,
what the vehicle does and where it differs from PX4 and ArduPilot."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from tests import client_flows as f
from tests.mavsdk_clients import fly
from tests.processes import Stack

pytestmark = pytest.mark.system
BINDING = "mavsdk_grpc"


@pytest.mark.parametrize("name", list(f.FLIGHTS))
def test_client_flight(vehicle_stack: Callable[..., Stack], name: str) -> None:
    flight = f.FLIGHTS[name]
    fly(vehicle_stack, BINDING, flight.speed, flight.flows, flight.wall_s)
