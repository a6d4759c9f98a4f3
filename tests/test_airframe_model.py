"""The airframe model that stands in for a failed gyro or accelerometer (firmware_model.app.estimator), and
the monitor's thrust plausibility check (firmware_model.app.failsafe), in process: the sim's vehicle, the
firmware with its flight state machine, the lockstep in memory."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.failsafe import ACC_MOVE_CODES, ACC_STILL_S, FailsafeParams, Monitor
from firmware_model.app.firmware import Firmware
from mavdialect.wire import FlightState
from quadsitl.engines.config import RunConfig
from sim.params import QuadParams
from sim.vehicle import FAIL_RAILED, FAIL_STUCK
from tests.helpers import state_machine_flight


def _fly_and_fail(mask: int, wind: str, t_fail: float = 12.0, act: int = 1, after_s: float = 12.0,
                  mode: int = FAIL_STUCK) -> tuple[Firmware, float, float]:
    """Take off to 1 m, hover, stick the gyros in `mask` at t_fail; fly on for after_s (or to the
    touchdown). Returns the firmware and the largest drift from where it was (m) and tilt (rad)."""
    cfg = RunConfig(engine="firmware", sensors="real", wind=wind, duration=t_fail + after_s, seed=3)
    fw, veh, runner, frames = state_machine_flight(cfg)
    fw.flight.set_params(replace(fw.flight.params, imu_act=act))
    fl, drift, tilt = fw.flight, 0.0, 0.0
    x0: np.ndarray | None = None  # where it was when the gyros stuck
    for _ in range(frames):
        runner.step()
        s = veh.state
        if fl.state == FlightState.DISARMED and x0 is None:
            fl.arm(True)
            fl.takeoff(1.0, fw.est.state_float()["z"])
        if x0 is None and runner.t >= t_fail:
            assert fl.state == FlightState.HOVER
            veh.fail_gyros(mode, mask)
            x0 = s[:2].copy()
        if x0 is not None:
            drift, tilt = max(drift, math.hypot(*(s[:2] - x0))), max(tilt, abs(s[6]), abs(s[7]))
            if fl.state == FlightState.DISARMED:
                break
        assert abs(s[6]) < 1.0 and abs(s[7]) < 1.0, f"lost at {runner.t:.2f} s"
    return fw, drift, tilt


@pytest.mark.parametrize("mask", [1, 2, 4, 7])
def test_a_gyro_stuck_in_the_paper_disturbance_is_found_and_the_aircraft_lands_upright_near_by(
        mask: int) -> None:
    fw, drift, tilt = _fly_and_fail(mask, "paper")
    assert fw.flight.state == FlightState.DISARMED, fw.flight.alerts
    assert "failsafe: landing" in fw.flight.alerts
    assert fw.monitor is not None and all(k.startswith("gyro") for k in fw.monitor.faults)
    assert len(fw.monitor.faults) == bin(mask).count("1")
    assert drift < 0.5 and tilt < 0.15, (drift, tilt)


def test_a_gyro_railed_mid_tick_as_the_hover_begins_lands_too() -> None:
    """Two of the tick's four samples railed: the monitor sees the rail only on the next tick, and the
    controller has had one tick of a false rate."""
    fw, drift, tilt = _fly_and_fail(1, "paper", t_fail=5.01, mode=FAIL_RAILED)
    assert fw.flight.state == FlightState.DISARMED and fw.monitor is not None
    assert list(fw.monitor.faults) == ["gyro roll"] and "railed" in fw.monitor.faults["gyro roll"]
    assert drift < 0.5 and tilt < 0.15, (drift, tilt)


def test_with_the_roll_gyro_stuck_the_model_holds_the_hover() -> None:
    """FS_IMU_ACT 0 (say so, fly on): 30 s on the airframe model in the disturbance."""
    fw, drift, tilt = _fly_and_fail(1, "paper", act=0, after_s=30.0)
    assert fw.flight.state == FlightState.HOVER and "gyro roll" in (fw.monitor.faults if fw.monitor else {})
    assert drift < 0.4 and tilt < 0.12, (drift, tilt)


def test_the_firmware_is_built_with_the_papers_airframe() -> None:
    """The model's figures are what the firmware was built with: Table 1, as the sim's plant has it."""
    q, e = QuadParams(), EstimatorParams()
    assert (e.thrust_factor, e.drag_factor, e.arm_m, e.mass_kg) == (q.b, q.d, q.L, q.m)
    assert e.inertia == (q.Jx, q.Jy, q.Jz)


def test_the_monitor_finds_an_accelerometer_that_stays_while_the_thrust_moves() -> None:
    dt = 0.02
    gyro4, acc4 = np.array([2000, 2010, 2020]), np.array([2048, 2048, 2850])

    def run(thrust: list[float]) -> list[str]:
        mon, said = Monitor(FailsafeParams(), dt), []
        for k, tc in enumerate(thrust):
            g = gyro4 + k % 2  # live gyros
            new, _ = mon.check(g, acc4, True, 12.0, True, tc)
            said += new
        return said

    steady = [712.0 + 0.5 * math.sin(k) for k in range(250)]  # chatter of half a code: a live part at rest
    assert run(steady) == []
    assert run([math.nan] * 250) == []  # thrust not known (on the ground): the 5 s rule only
    ramp = [712.0 + 0.5 * k for k in range(250)]  # the thrust moves a code in two ticks
    said = run(ramp)
    assert said == ["accelerometer z"]
    # found once the smoothed expectation has moved ACC_MOVE_CODES, well within a second
    mon = Monitor(FailsafeParams(), dt)
    for k, tc in enumerate(ramp):
        if mon.check(gyro4 + k % 2, acc4, True, 12.0, True, tc)[0]:
            break
    assert ACC_MOVE_CODES / 0.5 <= k < 50, k
    assert "as thrust moved" in mon.faults["accelerometer z"]
    # a live part whose code stays put for 0.14 s at a time while the thrust swings 20 codes at 1 Hz (the
    # controller cancelling the paper's buffeting, which the accelerometer reads too) is not stuck
    swing = [712.0 + 10.0 * math.sin(2 * math.pi * k * dt) for k in range(500)]
    mon = Monitor(FailsafeParams(), dt)
    for k, tc in enumerate(swing):
        a = acc4 + np.array([k % 2, k % 2, (k // 8) % 2])  # eight equal sums: still for 0.14 s
        assert mon.check(gyro4 + k % 2, a, True, 12.0, True, tc)[0] == [], k
    # a dead one is: found once it has been still ACC_STILL_S, however fast the thrust moved before
    fast = [712.0 + 4.0 * k for k in range(100)]
    mon = Monitor(FailsafeParams(), dt)
    for k, tc in enumerate(fast):
        if mon.check(gyro4 + k % 2, acc4, True, 12.0, True, tc)[0]:
            break
    assert k * dt == pytest.approx(ACC_STILL_S), k
    # nor while the fix is lost (the controller then holds what the accelerometer reads), nor when it
    # comes back mid-hold with the code still: the span starts afresh with the fix
    mon = Monitor(FailsafeParams(), dt)
    for k in range(600):
        fix = not 100 <= k < 400
        tc = 712.0 if k < 130 else 722.0  # the hold without the fix settles 10 codes higher
        a = acc4 + np.array([k % 2, k % 2, 0 if k >= 385 else k % 2])  # z still from 0.3 s before it
        new, _ = mon.check(gyro4 + k % 2, a, fix, 12.0, True, tc)
        assert not any(n.startswith("accelerometer") for n in new), (k, new)
        if k >= 420:
            break
