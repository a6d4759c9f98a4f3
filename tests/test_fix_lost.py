"""A lost position fix, in process (the sim's vehicle on the ground, the firmware with its flight state
machine, the lockstep in memory): the estimator dead reckons on the accelerometers with the averaged
acceleration bias, the landing leads the estimate down, and ground contact, not the drifting height
estimate, ends it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_model.app.flight import Flight
from mavdialect.wire import FlightState
from quadsitl.engines.config import RunConfig
from tests.helpers import state_machine_flight


def _lose_the_fix(seed: int, t_fail: float = 12.0) -> dict[str, float]:
    """Take off to 1 m in the paper's disturbance, lose the fix at t_fail, fly to the disarm."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=t_fail + 30.0, seed=seed)
    fw, veh, runner, frames = state_machine_flight(cfg, start="ground")
    fl = fw.flight
    x0: np.ndarray | None = None
    out = {"drift": 0.0, "z_max": 0.0, "vz_hit": math.nan, "t_down": math.nan, "t_disarm": math.nan}
    prev_vz = math.nan
    for _ in range(frames):
        runner.step()
        s = veh.state
        if fl.state == FlightState.DISARMED and x0 is None:
            fl.arm(True)
            fl.takeoff(1.0, fw.est.state_float()["z"])
        if x0 is None and runner.t >= t_fail:
            assert fl.state == FlightState.HOVER
            veh.enable_fix(False)
            x0 = s[:2].copy()
        if x0 is None:
            continue
        out["drift"] = max(out["drift"], math.hypot(*(s[:2] - x0)))
        out["z_max"] = max(out["z_max"], s[2])
        if math.isnan(out["t_down"]) and s[2] == 0.0:
            out["t_down"], out["vz_hit"] = runner.t, prev_vz
        if not math.isnan(out["t_down"]):
            assert s[2] < 0.01, f"off the ground again at {runner.t:.2f} s"
        if s[2] > 0.005:
            prev_vz = s[5]  # the speed it comes down at
        if fl.state == FlightState.DISARMED:
            out["t_disarm"] = runner.t
            break
    assert "failsafe: no position fix: landing" in fl.alerts, fl.alerts
    assert fw.monitor is not None and set(fw.monitor.faults) == {"fix"}, fw.monitor.faults
    return out


@pytest.mark.parametrize(("seed", "t_fail"), [(3, 12.0), (4, 5.5), (5, 12.0), (6, 7.0)])
def test_a_lost_fix_in_the_paper_disturbance_holds_then_lands_softly_and_disarms_on_the_ground(
        seed: int, t_fail: float) -> None:
    """Lost 12 s into the flight, or just as the hover begins (the takeoff ends at about 5 s)."""
    r = _lose_the_fix(seed, t_fail)
    assert r["z_max"] < 1.3, r  # the hold on the estimator: within 0.3 m of the 1 m it held
    assert -0.45 < r["vz_hit"] < -0.15, r  # touched down at about the landing speed (0.3 m/s)
    assert r["t_disarm"] - r["t_down"] < 2.0, r  # ground contact found: disarmed down there
    assert r["drift"] < 6.0, r  # some 9 s on the gyros and accelerometers alone, in the buffeting


def test_blind_the_landing_leads_the_estimate_and_ground_contact_lands_it() -> None:
    f = Flight(0.02)
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.takeoff(1.0, 0.0)
    f.state, f.sp[2] = FlightState.HOVER, 1.0
    f.faults["fix"] = "position fix lost (0.6 s old)"
    f.land()
    for _ in range(500):  # the estimate stuck at 0.8 m: the setpoint never more than 0.5 m below it
        f.tick(0.0, 0.0, 0.8, 0.0, 0.0)
    assert f.sp[2] == pytest.approx(0.8 - f.params.land_lead_m)
    for _ in range(100):  # the estimate at the ground and still: blind, that is no touchdown
        f.tick(0.0, 0.0, 0.0, 0.0, 0.0)
    assert f.state == FlightState.LAND
    n = 0
    while f.state == FlightState.LAND:  # the accelerometer reads the ground's reaction: landed in 1 s
        f.tick(0.0, 0.0, 0.4, -0.2, f.params.contact_mps2 + 0.1)
        n += 1
    assert f.state == FlightState.DISARMED and n == round(f.params.touchdown_s / 0.02)
    # with the fix, the estimate lands it, as before; and so it does without the fix when the
    # accelerometers are not read (nan: failed too), nothing better being left
    for faults in ({}, {"fix": "position fix lost (0.6 s old)"}):
        g = Flight(0.02)
        g.booted(0.0, 0.0, 0.0, 0.0)
        g.arm(True)
        g.takeoff(1.0, 0.0)
        g.state = FlightState.HOVER
        g.faults.update(faults)
        g.land()
        for _ in range(49):
            g.tick(0.0, 0.0, 0.0, 0.0, math.nan)
            assert g.sp[2] >= -0.5  # the floor of the landing with a height estimate
        assert g.state == FlightState.LAND
        g.tick(0.0, 0.0, 0.0, 0.0, math.nan)
        assert g.state == FlightState.DISARMED, faults
