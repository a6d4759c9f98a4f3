"""Interoperability: MAVSDK (the native binding, 4.x) finds the firmware as an autopilot and streams its
attitude and position, and its home and position on the map."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import numpy as np
import pytest

from firmware_model.params import Params
from mavdialect.geo import Origin
from tests.helpers import free_udp_port, running, start


def test_mavsdk_finds_the_autopilot_and_streams_attitude_and_position(tmp_path: Path) -> None:
    assert importlib.util.find_spec("mavsdk") is not None, "MAVSDK is not installed: pip install '.[test]'"
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.telemetry import Telemetry

    hport, vport = free_udp_port(), free_udp_port()
    with running(tmp_path) as procs:
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        assert m.add_any_connection(f"udpin://127.0.0.1:{vport}") == 0  # ConnectionResult.SUCCESS
        start(procs, tmp_path, "sim", "sim.process", "--harness-port", str(hport), "--bench", "none",
              "--speed", "1")
        start(procs, tmp_path, "fw", "firmware_model.process", "--sim-port", str(hport), "--link",
              f"udpout:127.0.0.1:{vport}", "--eeprom", str(tmp_path / "ee.bin"),
              "--home", "51.08,-114.13,1111")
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
        assert Params(tmp_path / "ee.bin").origin() == Origin(*(float(np.float32(v))
                                                                for v in (51.08, -114.13, 1111.0)))
