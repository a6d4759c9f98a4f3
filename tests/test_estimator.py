"""The firmware's estimator on hand-made ATD sums: boot calibration, and what it learns in flight.

The aircraft here is still and level (true tilt and acceleration zero, the position fix at the origin
every tick); the sensors carry one error each, and the estimate must come back to the truth.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_model.app.estimator import FINE, S_AOFF, S_BETA, S_GB, Estimator, EstimatorParams
from firmware_model.app.fxmath import G_ONE
from firmware_model.app.qformats import MEAS_FRAC
from firmware_model.chip.cpu import N_COUNTERS

NULL4 = 2048  # a four-sample sum at mid-scale (2.5 V)
ONE_G4 = round(1.0 / 5.0 * 1024 * 4)  # 1 V/g at 5 V: +819 in a four-sample sum
MG_PER_UNIT = 5000 / 1024 / 4  # one unit of a four-sample accelerometer sum, mg
DPS_PER_UNIT = 5000 / 1024 / 4 / 12.5  # one unit of a four-sample gyro sum, deg/s
FINE_ONE = float(G_ONE << FINE)


def _booted(acc_x_units: int = 0, acc_z_units: int = 0, **kw: float) -> Estimator:
    est = Estimator(EstimatorParams(fix_latency_s=0.0, **kw), 50.0, np.zeros(N_COUNTERS, dtype=np.int64))
    g4, t4 = np.full(3, NULL4, dtype=np.int64), np.full(3, NULL4, dtype=np.int64)
    a4 = np.array([NULL4 + acc_x_units, NULL4, NULL4 + ONE_G4 + acc_z_units], dtype=np.int64)
    for _ in range(100):
        est.calibrate(g4, t4, a4)
    est.finish_calibration(np.zeros(4, dtype=np.int64))
    return est


def _fly(est: Estimator, seconds: float, gyro_units: tuple[int, int, int] = (0, 0, 0), acc_x_units: int = 0,
         acc_z_units: int = 0) -> None:
    g4 = np.array([NULL4 + u for u in gyro_units], dtype=np.int64)
    t4 = np.full(3, NULL4, dtype=np.int64)
    a4 = np.array([NULL4 + acc_x_units, NULL4, NULL4 + ONE_G4 + acc_z_units], dtype=np.int64)
    fix = np.zeros(4, dtype=np.int64)
    for _ in range(round(seconds * 50)):
        est.update(g4, t4, a4, fix, True)


def test_boot_calibration_takes_the_gyro_nulls_and_follows_temperature() -> None:
    est = _booted()
    g4 = np.array([NULL4 + 10, NULL4, NULL4], dtype=np.int64)  # roll gyro 10 units above its boot null
    a4 = np.array([NULL4, NULL4, NULL4 + ONE_G4], dtype=np.int64)
    fix = np.zeros(4, dtype=np.int64)
    # the board warmed by 1 K: the temperature output rose 8.4 mV = 6.9 units, and the nominal tempco
    # (0.05 deg/s/K at 12.5 mV/(deg/s)) moves the null by 0.625 mV = 0.51 units per K
    per_k_units = 8.4 / (5000 / 1024 / 4)
    null_per_k = 0.05 * 12.5 / (5000 / 1024 / 4)
    k = 10 / null_per_k  # the warming that explains the 10 units
    t4 = np.full(3, NULL4 + round(k * per_k_units), dtype=np.int64)
    out = est.update(g4, t4, a4, fix, True)
    rate_explained = float(out[9])
    out = est.update(g4, np.full(3, NULL4, dtype=np.int64), a4, fix, True)
    rate_raw = float(out[9])
    assert abs(rate_explained) < 0.05 * abs(rate_raw)  # the temperature channel accounts for the shift
    assert math.isclose(rate_raw / (1 << int(MEAS_FRAC[9])), math.radians(10 * DPS_PER_UNIT), rel_tol=0.05)


def test_accelerometer_offset_tilts_the_boot_estimate_and_flight_learns_it_away() -> None:
    """A 24 mg x offset reads as 24 mrad of pitch at boot. In flight the x and y channels see no force
    but their offsets, so the firmware learns them, and the fix-aided tilt brings pitch back to level."""
    units = 20
    est = _booted(acc_x_units=units)
    assert abs(est.state_float()["theta"] - units * MG_PER_UNIT * 1e-3) < 1e-3
    _fly(est, 30.0, acc_x_units=units)
    assert abs(est.state_float()["theta"]) < 2e-4 and abs(est.state_float()["phi"]) < 2e-4
    learnt_mg = est.st[S_AOFF] / FINE_ONE / 9.81 * 1e3
    assert math.isclose(learnt_mg, units * MG_PER_UNIT, rel_tol=0.02)
    # without the learning (a time constant far beyond the flight) the fix-aided tilt cannot tell the
    # offset from a tilt, and pitch stays wrong by the offset
    est = _booted(acc_x_units=units, accel_bias_tau_s=1e7)
    _fly(est, 30.0, acc_x_units=units)
    assert abs(est.state_float()["theta"]) > 0.8 * units * MG_PER_UNIT * 1e-3


def test_a_gyro_null_missed_at_boot_is_learnt_in_flight_with_sub_lsb_steps() -> None:
    """One unit of roll-gyro drift after boot (0.098 deg/s). The proportional correction alone would
    leave tau_tilt x drift = 1.7 mrad of roll; the integral learns the null instead. Its per-tick steps
    (~1e-6 rad/s) and the tilt corrections (~5e-6 rad) are below one LSB of G (1.5e-5), so they
    accumulate in the fine format: with FINE = 0 (G resolution) this flight ends 0.8 mrad off."""
    est = _booted()
    _fly(est, 60.0, gyro_units=(1, 0, 0))
    drift = math.radians(DPS_PER_UNIT)
    assert abs(est.state_float()["phi"]) < 1e-4
    assert math.isclose(est.st[S_GB] / FINE_ONE, drift, rel_tol=0.05)
    assert abs(est.st[S_GB + 1]) < 0.01 * drift * FINE_ONE


def test_the_position_filter_learns_a_vertical_accelerometer_bias() -> None:
    """A 24 mg z offset: a two-state filter would sit b / w^2 = 6 mm off the fix; with the acceleration
    bias state it converges to the fix."""
    units = 20
    est = _booted(acc_z_units=units)
    _fly(est, 20.0, acc_z_units=units)
    assert abs(est.state_float()["z"]) < 1e-4
    b = units * MG_PER_UNIT * 1e-3 * 9.81
    assert math.isclose(est.st[S_BETA + 2] / FINE_ONE, b, rel_tol=0.05)


def test_a_tick_from_the_sums_is_the_battery_then_the_update() -> None:
    """`Estimator.tick` (the build without the monitor: one compiled call on the ATD's AN0..AN9 sums)
    leaves the estimator, its output and the cycle counters as `battery` then `update` with no part
    failed, tick after tick, fixes new and old."""
    rng = np.random.default_rng(11)
    a, b = _booted(), _booted()
    w = np.array([19000, 19100, 18900, 19050], dtype=np.int64)
    fix = np.zeros(4, dtype=np.int64)
    for k in range(300):
        acc = [NULL4 + int(rng.integers(-60, 60)), NULL4, NULL4 + ONE_G4 + int(rng.integers(-80, 80))]
        sums = np.array([NULL4 + int(rng.integers(-40, 40)) for _ in range(6)] + acc
                        + [2900 + int(rng.integers(-20, 20))], dtype=np.int64)
        new_fix = k % 5 == 0
        if new_fix:
            fix[:] = rng.integers(-3000, 3000, 4)
        vq10 = a.battery(int(sums[9]))
        a.update(sums[0:3].copy(), sums[3:6].copy(), sums[6:9].copy(), fix, new_fix, 0, w)
        assert b.tick(sums, fix, new_fix, w) == vq10 == a.vbatt_q10 == b.vbatt_q10
        assert b.out.tolist() == a.out.tolist() and b.st.tolist() == a.st.tolist(), k
        assert b.ctr.tolist() == a.ctr.tolist(), k
