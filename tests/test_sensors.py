"""Sensor models against their data-sheet transfer functions, noise densities and the plant's frames."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim import (
    Accel,
    AccelParams,
    Battery,
    BatteryParams,
    DividerParams,
    FixParams,
    Gyro,
    GyroParams,
    SensorParams,
    ocv_per_cell,
    specific_force,
)
from sim.sensors import NormalStream, PositionFix, wrap_pi

DEG = 180.0 / math.pi
G = 9.81
QUIET = GyroParams(noise_dps_rthz=0.0)  # real mode without noise: bias, warm-up and filter remain


def rad(dps: float) -> float:
    return dps / DEG


# ------------------------------------------------------------------------------------------- gyro
def test_gyro_null_sensitivity_and_clip() -> None:
    g = Gyro(ideal=True)
    assert g.sample(0.0, 0.005, [0.0, 0.0, 0.0]) == pytest.approx([2.5, 2.5, 2.5], abs=1e-12)
    v = g.sample(0.0, 0.005, [rad(100.0), rad(-100.0), rad(40.0)])
    assert v == pytest.approx([2.5 + 1.25, 2.5 - 1.25, 2.5 + 0.5], abs=1e-12)
    # default: the rate channel saturates at 1.2 x 150 = 180 deg/s, which is the 0.25/4.75 V swing
    assert g.sample(0.0, 0.005, [rad(500.0), rad(-500.0), rad(179.0)]) == pytest.approx(
        [4.75, 0.25, 2.5 + 0.0125 * 179.0], abs=1e-12)
    tight = Gyro(GyroParams(overrange=1.0), ideal=True)
    assert tight.sample(0.0, 0.005, [rad(160.0), rad(-160.0), 0.0])[:2] == pytest.approx([4.375, 0.625])
    wide = Gyro(GyroParams(overrange=2.0), ideal=True)  # now the output swing clips first
    assert wide.sample(0.0, 0.005, [rad(250.0), rad(-250.0), 0.0])[:2] == pytest.approx([4.75, 0.25])


def test_gyro_temperature_output_and_warm_up() -> None:
    g = Gyro(seed=3)
    p = g.params
    assert g.temperature_c(0.0) == pytest.approx(20.0)
    assert g.temperature_c(300.0) == pytest.approx(20.0 + 8.0 * (1.0 - math.exp(-1.0)))
    assert g.temperature_c(1e5) == pytest.approx(28.0)
    for t in (0.0, 100.0, 300.0, 1e5):
        assert g.temperature_volts(t) == pytest.approx(2.50 + 0.0084 * (g.temperature_c(t) - 25.0))
    dv = g.temperature_volts(1e5) - g.temperature_volts(0.0)
    slope = dv / (g.temperature_c(1e5) - g.temperature_c(0.0))
    assert slope == pytest.approx(p.temp_v_per_k)
    out = [0.0] * 6
    g.sample_into(out, 0, 300.0, 0.005, 0.0, 0.0, 0.0, 3)
    assert out[3:] == pytest.approx([g.temperature_volts(300.0)] * 3)
    ideal = Gyro(ideal=True)
    assert ideal.temperature_c(0.0) == ideal.temperature_c(1e4) == p.ambient_c


def test_the_compiled_temperature_is_the_formula_bit_for_bit() -> None:
    """`part_temperature` (compiled, in the window kernel too) gives what the formula gives in Python, bit
    for bit: a numba build with vector maths or fast-math would change the flights; and a time before
    power-on is refused."""
    g = Gyro(seed=3)
    p = g.params
    ts = np.concatenate([np.random.default_rng(7).uniform(0.0, 2000.0, 20000), [0.0, 1e-9, 5e-3, 1e6]])
    for t in ts.tolist():
        assert g.temperature_c(t) == p.ambient_c - p.self_heat_k * math.expm1(-t / p.thermal_tau_s)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="since power-on"):
            g.temperature_c(bad)


def test_gyro_bias_drifts_with_temperature_by_tempco() -> None:
    g = Gyro(QUIET, seed=7)
    t1, t2 = 10.0, 900.0
    drift = [b2 - b1 for b1, b2 in zip(g.bias_dps(t1), g.bias_dps(t2), strict=True)]
    dT = g.temperature_c(t2) - g.temperature_c(t1)
    assert dT > 5.0
    assert drift == pytest.approx([0.05 * dT] * 3, rel=1e-12)
    assert g.bias_dps(0.0) == pytest.approx([b + 0.05 * (20.0 - 25.0) for b in g.bias0_dps])
    for t in (t1, t2):  # what the pins show at rest is the true bias (a fresh part starts settled)
        v = Gyro(QUIET, seed=7).sample(t, 0.005, [0.0, 0.0, 0.0])
        assert [(x - 2.5) / 0.0125 for x in v] == pytest.approx(list(g.bias_dps(t)), abs=1e-9)


def test_gyro_bias_spread_and_seed() -> None:
    b = [Gyro(seed=s).bias0_dps for s in range(300)]
    flat = [x for row in b for x in row]
    assert 0.42 < statistics.pstdev(flat) < 0.58  # N(0, 0.5 deg/s)
    assert abs(statistics.fmean(flat)) < 0.1
    assert Gyro(seed=5).bias0_dps == Gyro(seed=5).bias0_dps != Gyro(seed=6).bias0_dps
    assert Gyro(ideal=True, seed=5).bias_dps(100.0) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("dt", [0.005, 0.001])
def test_gyro_noise_matches_density_at_the_sample_rate(dt: float) -> None:
    g = Gyro(seed=11)
    t = 1e6  # warmed up: the bias is constant
    rates = np.array([g.sample(t, dt, [0.0, 0.0, 0.0]) for _ in range(20000)]) / 0.0125
    expected = 0.05 * math.sqrt(1.0 / (2.0 * dt))  # 0.5 deg/s at 200 Hz
    for j in range(3):
        assert np.std(rates[:, j]) == pytest.approx(expected, rel=0.04)
        assert np.mean(rates[:, j]) - 2.5 / 0.0125 == pytest.approx(g.bias_dps(t)[j], abs=0.02)
    # white: successive samples uncorrelated
    r = rates[:, 0] - rates[:, 0].mean()
    assert abs(np.dot(r[1:], r[:-1]) / np.dot(r, r)) < 0.03


def test_gyro_bandwidth_is_first_order_40_hz() -> None:
    g = Gyro(GyroParams(noise_dps_rthz=0.0, bias_sigma_dps=0.0, tempco_dps_per_k=0.0), seed=0)
    dt, f = 1e-4, 40.0
    n = int(0.5 / dt)
    v = np.array([g.sample(0.0, dt, [rad(50.0) * math.sin(2 * math.pi * f * i * dt), 0.0, 0.0])[0]
                  for i in range(n)])
    tail = (v[n // 2:] - 2.5) / 0.0125
    assert (tail.max() - tail.min()) / 2.0 == pytest.approx(50.0 / math.sqrt(2.0), rel=0.01)
    # a step reaches 1 - 1/e at tau = 1 / (2 pi 40 Hz) (the filter is exact at any step)
    g2 = Gyro(GyroParams(noise_dps_rthz=0.0, bias_sigma_dps=0.0, tempco_dps_per_k=0.0))
    tau = 1.0 / (2 * math.pi * 40.0)
    g2.sample(0.0, tau, [0.0, 0.0, 0.0])
    g2.sample(0.0, 1e-9, [rad(100.0), 0.0, 0.0])  # the step, within a nanosecond
    y = (g2.sample(0.0, tau, [rad(100.0), 0.0, 0.0])[0] - 2.5) / 0.0125
    assert y == pytest.approx(100.0 * (1.0 - math.exp(-1.0)), rel=1e-5)


@given(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(-2.5, 2.5))
def test_ideal_gyro_reads_the_exact_rates(p: float, q: float, r: float) -> None:
    v = Gyro(ideal=True).sample(123.0, 0.005, [p, q, r])
    assert [(x - 2.5) / 0.0125 for x in v] == pytest.approx([p * DEG, q * DEG, r * DEG], abs=1e-9)


# --------------------------------------------------------------------------------- accelerometers
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-math.pi, math.pi))
def test_static_tilt_specific_force(phi: float, theta: float, psi: float) -> None:
    f = specific_force(0.0, 0.0, 0.0, phi, theta, psi, G)
    cth = math.cos(theta)
    expected = (G * math.sin(theta), -G * math.sin(phi) * cth, G * math.cos(phi) * cth)
    assert f == pytest.approx(expected, abs=1e-12)


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-3.0, 3.0), st.floats(0.0, 20.0))
def test_thrust_alone_reads_along_body_z(phi: float, theta: float, psi: float, f: float) -> None:
    """The plant's thrust acceleration is f R e3 (R = Rz(psi) Ry(-theta) Rx(-phi)): it reads (0, 0, f)."""
    cps, sps = math.cos(psi), math.sin(psi)
    bx, by = -math.sin(theta) * math.cos(phi) * f, math.sin(phi) * f
    a = (cps * bx - sps * by, sps * bx + cps * by, math.cos(theta) * math.cos(phi) * f - G)
    assert specific_force(*a, phi, theta, psi, G) == pytest.approx((0.0, 0.0, f), abs=1e-9)


def test_accel_level_at_rest_reads_one_g_and_tilt() -> None:
    acc = Accel(ideal=True)
    assert acc.sample(0.005, specific_force(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, G)) == pytest.approx(
        [2.5, 2.5, 3.5], abs=1e-12)
    phi, th = 0.3, -0.2
    v = acc.sample(0.005, specific_force(0.0, 0.0, 0.0, phi, th, 1.0, G))
    assert [x - 2.5 for x in v] == pytest.approx(
        [math.sin(th), -math.sin(phi) * math.cos(th), math.cos(phi) * math.cos(th)], abs=1e-12)


def test_accel_is_ratiometric_and_clips_at_range() -> None:
    for vs in (5.0, 3.3, 4.5):
        acc = Accel(AccelParams(supply_v=vs), ideal=True)
        v = acc.sample(0.005, [0.0, G, -0.5 * G])
        s = vs / 5.0
        assert v == pytest.approx([vs / 2, vs / 2 + s, vs / 2 - 0.5 * s], abs=1e-12)
    acc = Accel(ideal=True)
    assert acc.sample(0.005, [3 * G, -3 * G, 1.69 * G]) == pytest.approx([4.2, 0.8, 2.5 + 1.69], abs=1e-12)


def test_accel_offsets_and_noise() -> None:
    acc = Accel(AccelParams(noise_ug_rthz=0.0), seed=2)
    v = acc.sample(0.005, [0.0, 0.0, 0.0])
    assert [x - 2.5 for x in v] == pytest.approx(list(acc.offsets_g), abs=1e-12)
    spread = [o for s in range(200) for o in Accel(seed=s).offsets_g]
    assert 0.021 < statistics.pstdev(spread) < 0.029  # N(0, 25 mg)
    noisy = Accel(seed=4)
    vals = np.array([noisy.sample(0.005, [0.0, 0.0, G]) for _ in range(20000)])
    expected = 110e-6 * math.sqrt(1.0 / (2 * 0.005))  # 1.1 mg at 200 Hz
    for j in range(3):
        assert np.std(vals[:, j]) == pytest.approx(expected, rel=0.04)


def test_accel_bandwidth_from_cx() -> None:
    assert AccelParams().bandwidth_hz == pytest.approx(50.0)
    assert AccelParams(cx_uf=0.047).bandwidth_hz == pytest.approx(106.4, rel=1e-3)
    acc = Accel(AccelParams(noise_ug_rthz=0.0, offset_sigma_mg=0.0))
    dt, f = 1e-4, 50.0
    n = int(0.4 / dt)
    v = np.array([acc.sample(dt, [0.5 * G * math.sin(2 * math.pi * f * i * dt), 0.0, 0.0])[0]
                  for i in range(n)])
    tail = v[n // 2:]
    assert (tail.max() - tail.min()) / 2.0 == pytest.approx(0.5 / math.sqrt(2.0), rel=0.01)


def test_ideal_accel_reads_exact() -> None:
    acc = Accel(ideal=True, seed=9)
    for f in ([0.1, -2.0, 9.0], [5.0, 5.0, 12.0]):
        v = acc.sample(0.005, f)
        assert [x - 2.5 for x in v] == pytest.approx([x / G for x in f], abs=1e-12)


# ---------------------------------------------------------------------------------------- battery
def test_battery_ocv_end_points_and_plateau() -> None:
    assert ocv_per_cell(1.0) == pytest.approx(4.20)
    assert ocv_per_cell(0.0) == pytest.approx(3.30)
    assert ocv_per_cell(-0.5) == pytest.approx(3.30) and ocv_per_cell(1.5) == pytest.approx(4.20)
    mid = [ocv_per_cell(s) for s in (0.2, 0.4, 0.6)]
    assert 3.7 < mid[0] < mid[1] < mid[2] < 3.9  # the plateau
    soc = np.linspace(0.0, 1.0, 101)
    assert np.all(np.diff([ocv_per_cell(float(s)) for s in soc]) >= 0.0)
    assert Battery().ocv() == pytest.approx(12.6)


def test_battery_sag_is_i_r_and_load_solution() -> None:
    b = Battery()
    r = 3 * 0.015 + 0.01
    assert b.params.r_total_ohm == pytest.approx(r)
    assert b.terminal_voltage(10.0) == pytest.approx(12.6 - 10.0 * r)
    v, i = b.load(40.0, 0.3)
    assert v == pytest.approx(12.6 - i * r, rel=1e-12)
    assert v * (i - 0.3) == pytest.approx(40.0, rel=1e-12)
    v0, i0 = Battery(BatteryParams(r_cell_ohm=0.0, r_wiring_ohm=0.0)).load(40.0, 0.3)
    assert v0 == pytest.approx(12.6) and i0 == pytest.approx(40.0 / 12.6 + 0.3)


def test_battery_soc_falls_by_the_coulombs_and_stops_at_zero() -> None:
    b = Battery()
    for _ in range(600):
        b.drain(5.0, 0.1)
    assert b.charge_drawn_c == pytest.approx(300.0)
    assert b.soc == pytest.approx(1.0 - 300.0 / (1300 * 3.6))
    assert not b.empty(5.0)
    for _ in range(2000):
        b.drain(5.0, 1.0)  # 10000 C from a 4680 C pack
    assert b.soc == 0.0 and b.empty()
    assert b.terminal_voltage(5.0) == pytest.approx(3 * 3.30 - 5.0 * b.params.r_total_ohm)  # still reporting


def test_battery_divider() -> None:
    d = DividerParams()
    assert d.ratio == pytest.approx(1.0 / 3.0)
    assert d.volts(12.6) == pytest.approx(4.2)


# ----------------------------------------------------------------------------------------- misc
def test_params_validation_and_ideal_constructor() -> None:
    sp = SensorParams.ideal()
    assert sp.is_ideal and sp.mode == "ideal" and not SensorParams().is_ideal
    assert SensorParams.ideal(fix=FixParams(rate_hz=100.0)).fix.rate_hz == 100.0
    with pytest.raises(ValueError, match="mode"):
        SensorParams(mode="perfect")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="bandwidth_hz"):
        GyroParams(bandwidth_hz=0.0)
    with pytest.raises(ValueError, match="supply_v"):
        AccelParams(supply_v=float("nan"))
    with pytest.raises(ValueError, match="rate_hz"):
        FixParams(rate_hz=-1.0)
    with pytest.raises(ValueError, match="OCV"):
        BatteryParams(soc_table=(0.0, 0.6, 0.5, 1.0), ocv_table_v=(3.3, 3.7, 3.8, 4.2))


def test_normal_stream_is_seeded_and_block_independent() -> None:
    a, b = NormalStream(1, block=7), NormalStream(1, block=4096)
    xa = [a() for _ in range(10)] + list(a.three()) + [a() for _ in range(20)]
    xb = [b() for _ in range(33)]
    assert xa[:7] == pytest.approx(np.random.default_rng(1).standard_normal(7).tolist())
    assert len(set(xa)) == 33 and len(set(xb)) == 33
    c = NormalStream(1, block=2)  # a block shorter than a sample's three: drawn until there are enough
    assert [*c.three(), *c.three()] == np.random.default_rng(1).standard_normal(6).tolist()


def test_wrap_pi() -> None:
    for a in (0.0, 1.0, -1.0, 3.0, 4.0, -4.0, 10.0, math.pi):
        w = wrap_pi(a)
        assert -math.pi < w <= math.pi
        assert math.cos(w) == pytest.approx(math.cos(a))
        assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)


def test_the_fix_in_flight_is_the_newest_sampled_a_latency_ago_however_long_between_reads() -> None:
    """The fix model's ring holds the latency's steps of fixes: fixes already due arrive when a new one is
    sampled, so a caller that samples for a long time between reads (an `advance` of seconds) reads the
    fix it would have read at once, its noise drawn in order."""
    p = FixParams(rate_hz=250.0, latency_s=0.02)  # a sample every 4 steps, 20 steps of latency
    dt = 0.001
    for gap in (1, 3, 50, 400):  # steps between reads
        f = PositionFix(p, ideal=False, dt=dt, seed=3)
        noise = np.random.default_rng(np.random.SeedSequence(3).spawn(1)[0]).standard_normal(4 * 2000)
        taken: list[tuple[int, int]] = []  # (step, seq)
        for k in range(2000):
            if k == f.next_step:
                f.take(k, 1.0, 2.0, 3.0, 0.5 * k)
                taken.append((k, len(taken) + 1))
            if k % gap == 0:
                got = f.latest(k)
                due = [(ks, n) for ks, n in taken if ks + 20 <= k]
                if not due:
                    assert got is None
                    continue
                ks, n = due[-1]
                b = noise[4 * (n - 1):4 * n]
                assert got == (n, ks * dt, 1.0 + 1e-3 * b[0], 2.0 + 1e-3 * b[1], 3.0 + 1e-3 * b[2],
                               wrap_pi(0.5 * ks + 0.005 * b[3]))
        assert len(taken) == 500 and f.queue.shape[0] == 22


def test_normals_reserved_then_skipped_are_the_normals_taken() -> None:
    a, b = NormalStream(4, block=10), NormalStream(4, block=10)
    got_a, got_b = [], []
    for n in (3, 7, 1, 12, 5, 9):
        i = a.take(n)
        got_a += a.buf[i:i + n].tolist()
        j = b.reserve(n + 4)  # room for more than is then taken
        got_b += b.buf[j:j + n].tolist()
        b.skip(n)
    assert got_a == got_b == np.random.default_rng(4).standard_normal(40)[:37].tolist()
    with pytest.raises(ValueError, match="reserved"):
        b.skip(100)


def test_a_noise_scale_multiplies_every_noise_figure_and_nothing_else() -> None:
    from dataclasses import asdict

    from sim.sensors import SensorParams

    base, k = SensorParams(), 2.5
    s = base.noise_scaled(k)
    assert s.gyro.noise_dps_rthz == base.gyro.noise_dps_rthz * k
    assert s.accel.noise_ug_rthz == base.accel.noise_ug_rthz * k
    assert (s.fix.pos_sigma_m, s.fix.yaw_sigma_rad) == (base.fix.pos_sigma_m * k, base.fix.yaw_sigma_rad * k)
    noise = {"noise_dps_rthz", "noise_ug_rthz", "pos_sigma_m", "yaw_sigma_rad"}
    for part in ("gyro", "accel", "fix", "divider"):
        a, b = asdict(getattr(base, part)), asdict(getattr(s, part))
        assert {n: v for n, v in a.items() if n not in noise} == \
            {n: v for n, v in b.items() if n not in noise}
    assert base.noise_scaled(1.0) == base
    with pytest.raises(ValueError, match="noise scale"):
        base.noise_scaled(float("nan"))
