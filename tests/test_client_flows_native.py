"""MAVSDK-Python's examples' client flows, as scripts of our own (tests/client_flows.py), flown with the
native binding `mavsdk` 4.x (synchronous, in this process, as tests/test_mavsdk.py uses it) against the
fixed-point firmware with real sensors in the paper's disturbance, at PX4 SITL's home: the same flows as
tests/test_client_flows_grpc.py, one file a binding so that the suite's two workers share them."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from tests import client_flows as f
from tests.mavsdk_clients import fly
from tests.processes import Stack

pytestmark = pytest.mark.system
BINDING = "mavsdk"


@pytest.mark.parametrize("name", list(f.FLIGHTS))
def test_client_flight(vehicle_stack: Callable[..., Stack], name: str) -> None:
    flight = f.FLIGHTS[name]
    fly(vehicle_stack, BINDING, flight.speed, flight.flows, flight.wall_s)
