"""ESC + motor: pulse width to throttle, eq. (4) W = Km V, the first-order lag and the current drawn."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim import EscParams, QuadParams, current_draw, motor_update, steady_speed
from sim.esc import lag_coeffs

E = EscParams()


def test_throttle_mapping_and_clipping() -> None:
    assert E.throttle(1000.0) == 0.0 and E.throttle(2000.0) == 1.0
    assert E.throttle(1500.0) == pytest.approx(0.5)
    assert E.throttle(1250.0) == pytest.approx(0.25)
    assert E.throttle(900.0) == 0.0 and E.throttle(2300.0) == 1.0 and E.throttle(-5.0) == 0.0
    custom = EscParams(pulse_min_us=1100.0, pulse_max_us=1900.0)
    assert custom.throttle(1100.0) == 0.0 and custom.throttle(1900.0) == 1.0
    assert custom.throttle(1500.0) == pytest.approx(0.5)


@given(st.floats(0.0, 3000.0))
def test_throttle_is_monotone_and_bounded(pw: float) -> None:
    t = E.throttle(pw)
    assert 0.0 <= t <= 1.0
    assert E.throttle(pw + 1.0) >= t


def test_steady_speed_is_km_tau_v() -> None:
    assert steady_speed(0.6, 11.1, 30.0) == pytest.approx(30.0 * 0.6 * 11.1)
    assert steady_speed(1.0, 12.6, 30.0, w_max=300.0) == pytest.approx(300.0)
    assert steady_speed(0.0, 12.6, 30.0) == 0.0
    # the defaults put hover (Table 1) near 60 % throttle at the nominal 11.1 V
    hover = QuadParams().hover_speed
    tau = E.throttle(E.pulse_for_speed(hover, 11.1))
    assert tau == pytest.approx(hover / (30.0 * 11.1))
    assert 0.55 < tau < 0.65


def test_lag_reaches_63_percent_at_tau_for_any_step() -> None:
    w_ss = 200.0
    for n in (1, 3, 15, 150):
        w = 0.0
        for _ in range(n):
            w, _ = motor_update(w, w_ss, E.tau_m_s / n, E.tau_m_s)
        assert w == pytest.approx(w_ss * (1.0 - math.exp(-1.0)), rel=1e-12)
    w, _ = motor_update(120.0, 80.0, 10 * E.tau_m_s, E.tau_m_s)
    assert w == pytest.approx(80.0, abs=1e-2)


@given(st.floats(0.0, 400.0), st.floats(0.0, 400.0), st.floats(1e-4, 0.05))
def test_step_mean_of_w_squared_is_exact(w0: float, w_ss: float, dt: float) -> None:
    tau = E.tau_m_s
    _, w2 = motor_update(w0, w_ss, dt, tau)
    t = np.linspace(0.0, dt, 2001)
    w = w_ss + (w0 - w_ss) * np.exp(-t / tau)
    y = w * w
    mean = float(np.sum((y[1:] + y[:-1]) * 0.5 * np.diff(t)) / dt)  # trapezoid, fine grid
    assert w2 == pytest.approx(mean, rel=1e-5, abs=1e-6)
    a, c1, c2 = lag_coeffs(dt, tau)
    assert 0.0 < a < c1 < 1.0 and 0.0 < c2 < c1


def test_current_draw() -> None:
    p = QuadParams()
    wh = p.hover_speed
    i = current_draw([wh] * 4, 11.1, p.d, E.eta, E.i_avionics_a)
    assert i == pytest.approx(4 * p.d * wh**3 / (0.7 * 11.1) + 0.3)
    assert 3.0 < i < 4.5  # ~25 W of rotor power at hover for this 0.52 kg airframe
    assert current_draw([0.0] * 4, 11.1, p.d, E.eta, E.i_avionics_a) == pytest.approx(0.3)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="pulse_max_us"):
        EscParams(pulse_min_us=2000.0, pulse_max_us=1000.0)
    with pytest.raises(ValueError, match="time constant"):
        EscParams(tau_m_s=0.0)
    with pytest.raises(ValueError, match="efficiency"):
        EscParams(eta=1.5)
