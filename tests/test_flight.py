"""The flight state machine: its rules alone, then a whole flight from the ground through the firmware."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.params import preset
from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.firmware import Firmware, FirmwareConfig
from firmware_model.app.flight import Flight, FlightParams
from firmware_model.host.lockstep import LockstepEnd
from harness import InMemoryTransport, Lockstep
from mavdialect.wire import FlightState, Result
from sim.disturbance import Disturbance
from sim.runner import SimRunner
from sim.scenario import Scenario


def test_refusals_say_why() -> None:
    f = Flight(0.02, FlightParams(fence=True))
    assert f.state == FlightState.BOOT
    a = f.arm(True)
    assert a.result == Result.TEMPORARILY_REJECTED and "calibrating" in a.text
    f.booted(0.0, 0.0, 0.0, 0.0)
    assert f.state == FlightState.DISARMED
    a = f.takeoff(1.0, 0.0)
    assert a.result == Result.DENIED and "disarmed" in a.text
    assert f.land().result == Result.DENIED
    assert f.arm(True).result == Result.ACCEPTED and f.state == FlightState.ARMED
    for bad in (-1.0, 0.0, 11.0, float("inf")):  # NaN: MIS_TAKEOFF_ALT (tests/test_offboard_ground.py)
        assert f.takeoff(bad, 0.0).result == Result.DENIED
    assert f.goto(1.0, 0.0, 1.0, None).result == Result.ACCEPTED  # armed: a stream for offboard, not flown
    assert f.state == FlightState.ARMED
    assert f.takeoff(1.0, 0.0).result == Result.ACCEPTED and f.state == FlightState.TAKEOFF
    a = f.arm(False)
    assert a.result == Result.DENIED and "in flight" in a.text
    for _ in range(200):  # 4 s at 0.5 m/s: the ramp reaches 1 m
        f.tick(0.0, 0.0, f.sp[2], 0.0)
    assert f.state == FlightState.HOVER and f.sp[2] == pytest.approx(1.0)
    assert f.goto(float("nan"), 0.0, 1.0, None).result == Result.DENIED
    assert f.goto(0.0, 0.0, 50.0, None).result == Result.DENIED
    assert f.goto(100.0, 0.0, 1.0, None).result == Result.DENIED
    start = f.sp[:3]
    assert f.goto(1.0, -0.5, 1.5, 0.3).result == Result.ACCEPTED and f.goal == (1.0, -0.5, 1.5)
    assert f.sp[3] == 0.3 and f.turn == 0.3  # the heading asked for: the firmware turns to it
    f.tick(*start, 0.0)
    assert f.sp[:3] == start  # the setpoint waits for the turn (ORIENT has no lateral control)
    f.turn = None  # the firmware started the turn ...
    f.turned(0.3)  # ... and it is over
    f.tick(*start, 0.0)  # the setpoint moves at WPNAV_SPEED (2 m/s), a step of 4 cm a tick, not at once
    assert math.dist(f.sp[:3], start) == pytest.approx(2.0 * 0.02)
    for _ in range(100):
        f.tick(*start, 0.0)
    assert f.sp == [1.0, -0.5, 1.5, 0.3] and f.goal is None
    a = f.velocity(20.0, 0.0, 0.0)  # faster than the airframe: flown at its top speed, and said
    assert a.result == Result.ACCEPTED and f.vel == (12.0, 0.0, 0.0) and "capped at 12 m/s" in a.text
    assert f.velocity(0.5, 0.0, 0.0).result == Result.ACCEPTED
    f.tick(1.0, -0.5, 1.5, 0.0)
    assert f.sp[0] == pytest.approx(1.0 + 0.5 * 0.02)
    # a velocity setpoint stops at the fence, it does not fly on
    for _ in range(50 * 60):
        f.tick(0.0, 0.0, 1.5, 0.0)
    assert f.vel is None and f.sp[0] <= 20.0 and any("fence" in e for e in f.events)
    assert f.land().result == Result.ACCEPTED and f.state == FlightState.LAND
    for _ in range(100):
        f.tick(1.0, -0.5, 0.0, 0.0)  # on the ground, still
    assert f.state == FlightState.DISARMED and "landed: disarmed" in f.events
    # a forced disarm in flight cuts the motors
    g = Flight(0.02, autostart=True)
    g.booted(0.0, 0.0, 1.0, 0.0)
    assert g.state == FlightState.HOVER
    assert g.arm(False, force=True).result == Result.ACCEPTED and g.state == FlightState.DISARMED


def test_a_flight_from_the_ground_in_the_paper_disturbance() -> None:
    """Real sensors: calibrate on the ground, arm, take off to 1 m, hover through the disturbance, land."""
    scen = Scenario(start="ground", sensors="real", disturbance=Disturbance("paper"))
    v = scen.build()
    fw = Firmware(FirmwareConfig(controller=preset("mcu"), autostart=False,
                                 estimator=EstimatorParams(fix_latency_s=0.02)))
    run = SimRunner(v, Lockstep(InMemoryTransport(LockstepEnd(fw))), scen.hold_s)
    states, rows = [], []
    for k in range(200 * 50):
        run.step()
        if k == 200 * 3:
            assert fw.flight.arm(True).result == Result.ACCEPTED
        if k == 200 * 4:
            assert fw.flight.takeoff(1.0, fw.est.state_float()["z"]).result == Result.ACCEPTED
        if k == 200 * 40:
            assert fw.flight.land().result == Result.ACCEPTED
        if k % 20 == 0:
            states.append(fw.flight.state)
            rows.append((run.t, *v.state[:3]))
    tr = np.array(rows)
    assert states[0] == FlightState.BOOT
    assert {FlightState.DISARMED, FlightState.ARMED, FlightState.TAKEOFF} <= set(states)
    assert tr[(tr[:, 0] > 2.0) & (tr[:, 0] < 3.0), 3].max() == 0.0  # on the ground until takeoff
    hover = tr[(tr[:, 0] > 25.0) & (tr[:, 0] < 40.0)]
    assert np.all(np.abs(hover[:, 3] - 1.0) < 0.08) and np.all(np.hypot(hover[:, 1], hover[:, 2]) < 0.1)
    assert fw.flight.state == FlightState.DISARMED and v.state[2] == 0.0  # landed and disarmed itself
    assert fw.flight.events[-1] == "landed: disarmed"


def _hovering(fs: bool = True) -> Flight:
    f = Flight(0.02, FlightParams(gcs_failsafe=fs, gcs_timeout_s=5.0, return_mps=0.5))
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.takeoff(1.0, 0.0)
    for _ in range(200):
        f.tick(0.0, 0.0, f.sp[2], 0.0)
    assert f.state == FlightState.HOVER
    return f


def test_the_gcs_failsafe_flies_home_and_holds_when_the_gcs_goes_silent() -> None:
    f = _hovering()
    f.gcs_seen()
    assert f.goto(3.0, 4.0, 1.0, None).result == Result.ACCEPTED
    for _ in range(250):  # 5 s of silence: not yet
        f.tick(3.0, 4.0, 1.0, 0.0)
    assert not f.returning and f.sp[:2] == [3.0, 4.0]
    f.tick(3.0, 4.0, 1.0, 0.0)
    assert f.returning and "GCS lost for 5 s: returning home (5.0 m)" in f.events
    for _ in range(50 * 10 + 5):  # 5 m at 0.5 m/s
        f.tick(*f.sp[:3], 0.0)
    assert not f.returning and f.sp[:3] == [0.0, 0.0, 1.0] and f.events[-1] == "home: holding"
    f.gcs_seen()
    assert f.events[-1].startswith("GCS back after 15")
    # a setpoint from the GCS takes over from a return
    g = _hovering()
    g.gcs_seen()
    g.goto(2.0, 0.0, 1.0, None)
    for _ in range(300):
        g.tick(2.0, 0.0, 1.0, 0.0)
    assert g.returning
    g.gcs_seen()
    assert g.goto(2.0, 1.0, 1.0, None).result == Result.ACCEPTED and not g.returning
    # off (the default, as ArduCopter's FS_GCS_ENABLE), or no GCS ever heard: it holds where it is
    for h in (_hovering(fs=False), _hovering()):
        if not h.params.gcs_failsafe:
            h.gcs_seen()
        h.goto(2.0, 0.0, 1.0, None)
        for _ in range(1000):
            h.tick(2.0, 0.0, 1.0, 0.0)
        assert not h.returning and h.sp[0] == 2.0


def _in_hover(**kw: object) -> Flight:
    f = Flight(0.02, FlightParams(**kw))  # type: ignore[arg-type]
    f.booted(0.0, 0.0, 0.0, 0.0)
    assert f.arm(True).result == Result.ACCEPTED
    assert f.takeoff(1.0, 0.0).result == Result.ACCEPTED
    for _ in range(200):
        f.tick(0.0, 0.0, f.sp[2], 0.0)
    assert f.state == FlightState.HOVER
    return f


def test_each_failsafe_acts_as_its_parameter_says() -> None:
    """FS_IMU_ACT, FS_FIX_ACT, BATT_FS_LOW_ACT: 1 acts (disarm on the ground, land or hold-then-land in
    flight), 0 only says so; a fix that comes back ends the hold."""
    for kind in ("gyro roll", "fix", "battery"):  # armed on the ground, rotors idling: a fault stops them
        g = Flight(0.02)
        g.booted(0.0, 0.0, 0.0, 0.0)
        g.arm(True)
        g.failsafe(kind, "what the monitor said")
        assert g.state == FlightState.DISARMED and g.alerts[-1] == "failsafe: disarmed", kind
    for kind in ("gyro roll", "battery"):
        f = _in_hover()
        f.failsafe(kind, "what the monitor said")
        assert f.state == FlightState.LAND and f.alerts == ["what the monitor said", "failsafe: landing"]
    f = _in_hover()
    f.failsafe("fix", "position fix lost (0.5 s old)")
    assert f.state == FlightState.HOVER and f.fix_hold == f.params.fix_hold_s
    for _ in range(100):
        f.tick(0.0, 0.0, f.sp[2], 0.0)
    f.fix_back()  # 2 s into the 5 s hold
    assert f.alerts[-1] == "position fix back: holding" and f.fix_hold is None
    for _ in range(400):
        f.tick(0.0, 0.0, f.sp[2], 0.0)
    assert f.state == FlightState.HOVER
    f.failsafe("fix", "position fix lost (0.5 s old)")  # gone again, and for good: the hold, then land
    n = 0
    while f.state == FlightState.HOVER:
        f.tick(0.0, 0.0, f.sp[2], 0.0)
        n += 1
    assert f.state == FlightState.LAND and abs(n - f.params.fix_hold_s / 0.02) <= 1  # within a tick
    assert f.alerts[-1] == "failsafe: no position fix: landing"
    for kind, off in (("gyro pitch", {"imu_act": 0}), ("fix", {"fix_act": 0}), ("battery", {"batt_act": 0})):
        f = _in_hover(**off)
        f.failsafe(kind, "said")
        for _ in range(500):
            f.tick(0.0, 0.0, f.sp[2], 0.0)
        assert f.state == FlightState.HOVER and f.alerts == ["said"], kind
