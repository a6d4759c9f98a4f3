"""Sensor and battery failsafes, end to end over the three processes: the bench fails a part of the sim in a
hover at 1 m, the firmware finds it from what its chip sees (ATD codes, the fix's age, the bus voltage),
says so (STATUSTEXT, SYS_STATUS's health bits) and acts per its FS_* and BATT_* parameters."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mavdialect import mavlink as ml
from mavdialect.wire import SIM, FlightState
from tests.helpers import Gcs, heartbeat_state, read_trace
from tests.processes import Stack

pytestmark = pytest.mark.system


def _stack(vehicle_stack: Callable[..., Stack], tmp: Path, wind: str = "paper") -> Stack:
    """A hover's processes, not started: the GCS listens first."""
    return vehicle_stack(speed="4", bench=True, start=False, fw_args=("--radio", "ideal"),
                         sim_args=("--wind", wind, "--seed", "3", "--trace", str(tmp / "trace.csv")))


def _hover(stack: Stack, gcs: Gcs, bench: Gcs) -> None:
    stack.start()
    assert gcs.wait_state(FlightState.DISARMED, 90), stack.fw.text()
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
    assert gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)[0] == ml.MAV_RESULT_ACCEPTED
    assert gcs.wait_state(FlightState.HOVER, 60)
    bench.ping()


def _fail(bench: Gcs, name: str, value: float) -> None:
    bench.c.mav.param_set_send(*SIM, name.encode(), value, ml.MAV_PARAM_TYPE_REAL32)
    m = bench.recv("PARAM_VALUE", 10)
    assert m is not None and m.param_id == name and abs(m.param_value - value) < 1e-6  # float32


def _until(gcs: Gcs, state: FlightState, timeout: float) -> tuple[bool, list[str], list[Any]]:
    """Read until the vehicle is in `state`: whether it got there, the critical texts, the SYS_STATUS seen."""
    texts: list[str] = []
    status: list[Any] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = gcs.recv(None, 1.0)
        gcs.ping_if_due()
        if m is None:
            continue
        if m.get_type() == "STATUSTEXT" and m.severity <= ml.MAV_SEVERITY_CRITICAL:
            texts.append(m.text)
        elif m.get_type() == "SYS_STATUS":
            status.append(m)
        elif m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and heartbeat_state(m) == state:
            return True, texts, status
    return False, texts, status


GYRO, ACCEL = ml.MAV_SYS_STATUS_SENSOR_3D_GYRO, ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL
CASES = {
    # the bench parameters set, what the vehicle says first, the SYS_STATUS sensor it marks unhealthy
    "fix-lost": ({"SIM_GPS_DISABLE": 1}, "position fix lost", ml.MAV_SYS_STATUS_SENSOR_GPS),  # FIX_TYPE 1
    "battery-low": ({"SIM_BATT_SOC": 0.03}, "battery low", ml.MAV_SYS_STATUS_SENSOR_BATTERY),
    "gyro-stuck": ({"SIM_GYR_FAIL": 1}, "gyro roll stuck at code", GYRO),
    "gyro-railed": ({"SIM_GYR_FAIL": 2}, "gyro roll railed (ATD code 1023)", GYRO),
    "gyros-all-stuck": ({"SIM_GYR_FAIL_MSK": 7, "SIM_GYR_FAIL": 1}, "gyro", GYRO),
    "accel-stuck": ({"SIM_ACC_FAIL": 1}, "accelerometer z stuck", ACCEL),
    "accel-railed": ({"SIM_ACC_FAIL": 2}, "accelerometer", ACCEL),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_failure_in_hover_ends_in_a_controlled_landing(case: str, tmp_path: Path,
                                                        vehicle_stack: Callable[..., Stack]) -> None:
    fail, said, bit = CASES[case]
    stack = _stack(vehicle_stack, tmp_path)
    with Gcs(stack.gcs_url) as gcs, Gcs(stack.bench_url, target=SIM) as bench:
        _hover(stack, gcs, bench)
        for name, value in fail.items():
            _fail(bench, name, value)
        landed, texts, status = _until(gcs, FlightState.DISARMED, 60)
        assert landed, texts  # down, and disarmed by the touchdown
        assert texts and texts[0].startswith(said) and any(t.startswith("failsafe:") for t in texts), texts
        if case == "fix-lost":
            assert texts[1] == "failsafe: holding on the estimator, landing in 5 s", texts
            assert "failsafe: no position fix: landing" in texts
        else:
            assert texts[1] == "failsafe: landing", texts
        assert any(not s.onboard_control_sensors_health & bit for s in status)  # unhealthy, and said so
        assert all(s.onboard_control_sensors_present & bit for s in status)
        # on the ground now: no arming until the fault is gone
        r, why = gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert r == ml.MAV_RESULT_DENIED and any(said in t for t in why), why
    assert stack.sim.p.poll() is None and "lost" not in stack.sim.text()
    # what the aircraft did, from the sim's trace (t x y z phi theta psi, paper frame): one touchdown, soft,
    # near where it hovered, and on the ground from then on (the disarm came down there, not in the air)
    stack.sim.stop()
    tr = read_trace(tmp_path / "trace.csv")
    up = int(np.flatnonzero(tr[:, 3] > 0.5)[-1])  # the last row of the hover at 1 m
    down = up + int(np.argmax(tr[up:, 3] == 0.0))
    assert tr[down, 3] == 0.0 and np.all(tr[down:, 3] < 0.01), case  # stayed down
    k = up + int(np.flatnonzero(tr[up:down, 3] > 0.005)[-1])  # the last row coming down
    vz_hit = (tr[k, 3] - tr[k - 1, 3]) / (tr[k, 0] - tr[k - 1, 0])
    assert -0.6 < vz_hit < 0.0, (case, vz_hit)
    assert math.hypot(tr[down, 1], tr[down, 2]) < 5.0, case
    assert np.abs(tr[up:, 4:6]).max() < 0.2, case  # upright all the way down
