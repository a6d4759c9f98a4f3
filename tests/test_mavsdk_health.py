"""MAVSDK's readiness (the native binding, 4.x), as its examples wait for it: with the default FIX_TYPE its
Telemetry health has a global position, a local position and a home (the SYS_STATUS GPS bit, GPS_RAW_INT's
3D fix, HOME_POSITION), and `in_air` follows EXTENDED_SYS_STATE through a takeoff and a landing; with the
vision kind it has a local position and a home, and no global position."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from firmware_model.app.params import Params
from tests.mavsdk_clients import native_system
from tests.processes import Stack

pytestmark = pytest.mark.system


@contextmanager
def _telemetry(vehicle_stack: Callable[..., Stack], eeprom: Path) -> Iterator[tuple[Any, Any]]:
    """The sim and the firmware in real time (its EEPROM image `eeprom`), MAVSDK's Telemetry and Action."""
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.telemetry import Telemetry

    with native_system(vehicle_stack, eeprom=eeprom) as system:
        yield Telemetry(system), Action(system)


def _wait(cond: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, what
        time.sleep(0.2)


def test_mavsdk_has_a_global_position_and_follows_in_air(vehicle_stack: Callable[..., Stack],
                                                         tmp_path: Path) -> None:
    from mavsdk.plugins.action import ActionError
    from mavsdk.plugins.telemetry import FixType, LandedState

    with _telemetry(vehicle_stack, tmp_path / "ee.bin") as (tel, action):
        def ready() -> bool:
            h = tel.health()
            return bool(h.is_global_position_ok and h.is_local_position_ok and h.is_home_position_ok)

        _wait(ready, 20, f"MAVSDK's health is not ready: {tel.health()}")
        gps = tel.gps_info()
        assert gps.fix_type == FixType.FIX_3D
        assert tel.raw_gps().horizontal_uncertainty_m == pytest.approx(0.002)
        assert tel.landed_state() == LandedState.ON_GROUND and not tel.in_air()
        end = time.monotonic() + 20
        while True:  # armed once the boot calibration is over
            try:
                action.arm()
                break
            except ActionError:
                assert time.monotonic() < end, "not armable"
                time.sleep(0.5)
        action.takeoff()
        _wait(lambda: bool(tel.in_air()), 5, "in_air did not turn true in the takeoff")
        assert tel.landed_state() in (LandedState.TAKING_OFF, LandedState.IN_AIR)
        _wait(lambda: tel.position().relative_altitude_m > 0.5, 10, "the takeoff did not climb")
        action.land()
        _wait(lambda: tel.landed_state() == LandedState.LANDING, 5, "the landing was not said")
        _wait(lambda: not tel.in_air() and not tel.armed(), 20, "in_air did not turn false on the ground")
        assert tel.landed_state() == LandedState.ON_GROUND


def test_mavsdk_has_no_global_position_from_a_vision_fix(vehicle_stack: Callable[..., Stack],
                                                         tmp_path: Path) -> None:
    from mavsdk.plugins.telemetry import FixType

    ee = tmp_path / "ee.bin"
    Params(ee).set("FIX_TYPE", 0)  # read at boot
    with _telemetry(vehicle_stack, ee) as (tel, _):
        _wait(lambda: bool(tel.health().is_local_position_ok and tel.health().is_home_position_ok), 20,
              f"MAVSDK's local position and home are not ready: {tel.health()}")
        for _ in range(3):  # SYS_STATUS comes at 1 Hz: three of them
            assert not tel.health().is_global_position_ok
            time.sleep(1.0)
        assert tel.health().is_local_position_ok and tel.gps_info().fix_type == FixType.NO_GPS
