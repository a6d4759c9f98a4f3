"""End to end: sim and firmware as processes, a pymavlink GCS on the vehicle link and the bench link.

The flight: wait for the heartbeat, read every parameter, arm, take off to 1 m, hold a position, turn the
paper's disturbance on through the bench, hover 120 s of sim time, land, disarm. Its hover error, read
from LOCAL_POSITION_NED, must match the in-process firmware engine within 1 cm.

It flies e-modification: the comparison needs a hover that does not depend on when the commands land.
With alternate weights it does: arm at 40.0 s with the disturbance on at 47.5 s and the weights drift
into a standing 4.7, -4.8 and -7.1 cm (RMS 4.9, 4.9, 7.3 cm over the window), in process as through
the processes (docs/reproduction.md, "A drift that comes and goes"). With e-modification the same six
timings (arm 5 to 40 s) give RMS 1.8-2.4, 2.0-2.6 and 0.23-0.25 cm against the in-process 2.3, 2.3 and
0.24 cm.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from firmware_model.app.params import TABLE
from mavdialect import mavlink as ml
from mavdialect.wire import ADAPT_CODES, SIM, TELEMETRY_HZ, VEHICLE, FlightState
from quadsitl.engines.config import RunConfig
from quadsitl.engines.firmware import run_firmware
from tests.helpers import Gcs
from tests.processes import Stack

pytestmark = pytest.mark.system


def test_a_gcs_flies_the_paper_scenario_through_the_processes(vehicle_stack: Callable[..., Stack]) -> None:
    stack = vehicle_stack(speed="0", bench=True, sim_args=("--sensors", "real"), fw_args=("--adapt", "emod"),
                          sim_first=True, start=False)
    with stack, Gcs(stack.gcs_url) as gcs, Gcs(stack.bench_url, target=SIM) as bench:
        stack.start()
        hb = gcs.wait_heartbeat()
        assert hb is not None and hb.type == ml.MAV_TYPE_QUADROTOR and hb.get_srcSystem() == VEHICLE.sysid
        params = gcs.params()
        assert len(params) == len(TABLE) == 35 and params["CMAC_ADAPT"] == ADAPT_CODES["emod"]
        assert gcs.wait_state(FlightState.DISARMED, 30)  # calibrated on the ground
        res, texts = gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
        assert res == ml.MAV_RESULT_DENIED and any("disarmed" in t for t in texts)
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.HOVER, 60)
        t_hover = gcs.recv("LOCAL_POSITION_NED").time_boot_ms / 1000  # the vehicle's clock, soon after
        gcs.goto_ned(0.0, 0.0, -1.0)
        bench.ping()
        assert bench.wait_heartbeat(10) is not None
        res, _ = bench.command(ml.MAV_CMD_QS_SIM_DISTURBANCE, 1, 1.0, 0.5, 2 * np.pi)
        assert res == ml.MAV_RESULT_ACCEPTED
        # when it began, on the sim's clock (the vehicle's too): the first status after the ACK is at most
        # 1 s later; the vehicle's buffered telemetry may be seconds older than that
        t_on = bench.recv("QS_LOCKSTEP_STATUS").time_usec / 1e6
        raw = gcs.recv("RAW_IMU")
        servo = gcs.recv("SERVO_OUTPUT_RAW")
        pos = gcs.wait_time(t_on + 120.0, timeout=300)
        assert pos and pos[-1].time_boot_ms / 1000 >= t_on + 120.0
        target = gcs.recv("POSITION_TARGET_LOCAL_NED")  # the setpoint the vehicle holds
        texts, outages = list(gcs.texts), list(gcs.outages)
        assert gcs.command(ml.MAV_CMD_NAV_LAND)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.DISARMED, 120)
    # the raw telemetry is what the hardware has: 10-bit counts and pulse widths
    for v in (raw.xacc, raw.yacc, raw.zacc, raw.xgyro, raw.ygyro, raw.zgyro):
        assert 0 <= v <= 1023
    for v in (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw):
        assert 1000 <= v <= 2000
    # the last 30 s of the 120 s in the disturbance, against the in-process engine's last 30 s: on the
    # vehicle's clock, and read whole (a reader that fell behind and lost telemetry measures nothing)
    p = np.array([(m.time_boot_ms / 1000, m.x, m.y, m.z) for m in pos])
    w = p[(p[:, 0] >= t_on + 90.0) & (p[:, 0] <= t_on + 120.0)]
    rate = TELEMETRY_HZ[ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED]
    assert len(w) >= 0.9 * 30.0 * rate and np.diff(w[:, 0]).max() < 1.0, (len(w), outages, texts)
    rms = {"x": np.sqrt(np.mean(w[:, 1] ** 2)), "y": np.sqrt(np.mean(w[:, 2] ** 2)),
           "z": np.sqrt(np.mean((w[:, 3] + 1.0) ** 2))}
    ref = run_firmware(RunConfig(engine="firmware", sensors="real", wind="paper", duration=120.0,
                                 overrides={"adapt": "emod"}))[0]["rms_m"]
    print(f"hover RMS through the processes {rms}, in process {ref}")
    print("the vehicle said:", texts)  # whole, in the captured output (an assertion's text is truncated)
    mean = np.round(w[:, 1:].mean(axis=0) + np.array([0.0, 0.0, 1.0]), 4)
    print(f"hovering by {t_hover:.2f} s, the disturbance on by {t_on:.2f} s (sim time); holding "
          f"{(target.x, target.y, target.z)}; mean error {mean}")
    for ax in "xyz":
        assert abs(rms[ax] - ref[ax]) <= 0.01, (ax, rms, ref, texts)
