"""Outer loop (5), (6), (40): angles, analytic derivatives, clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.outer_loop import accel_estimate, outer_loop

G = 9.81
K1, K2 = 0.1, 0.14


def _traj(t: float) -> tuple[float, ...]:
    """A smooth attitude history with X0, Y0 obeying the near-hover model the loop assumes."""
    phi, dphi = 0.05 * math.sin(t), 0.05 * math.cos(t)
    th, dth = 0.04 * math.cos(0.7 * t), -0.028 * math.sin(0.7 * t)
    return phi, th, dphi, dth


def _integrate(t_end: float, dt: float = 1e-4) -> list[tuple[float, ...]]:
    x = y = vx = vy = 0.0
    out = []
    for k in range(int(t_end / dt) + 1):
        t = k * dt
        phi, th, dphi, dth = _traj(t)
        out.append((t, x, y, vx, vy, phi, th, dphi, dth))
        ax, ay, _, _ = accel_estimate(phi, th, dphi, dth, G)
        x, y = x + vx * dt + 0.5 * ax * dt * dt, y + vy * dt + 0.5 * ay * dt * dt
        vx, vy = vx + ax * dt, vy + ay * dt
    return out


def test_first_derivatives_match_finite_differences() -> None:
    tr = _integrate(3.0)
    dt = 1e-4
    refs = [outer_loop(*r[1:9], 0.3, -0.2, K1, K2, 0.5, G) for r in tr]
    for k in (5000, 15000, 25000):
        r0, rm, rp = refs[k], refs[k - 1], refs[k + 1]
        assert r0.dphi == pytest.approx((rp.phi - rm.phi) / (2 * dt), rel=1e-3, abs=1e-7)
        assert r0.dtheta == pytest.approx((rp.theta - rm.theta) / (2 * dt), rel=1e-3, abs=1e-7)
        # phi_d'' is exact (no angular acceleration enters it through cos(phi))
        assert r0.ddphi == pytest.approx((rp.dphi - rm.dphi) / (2 * dt), rel=2e-2, abs=1e-6)


def test_hover_signs_follow_35_36() -> None:
    """X0 behind the set point needs negative pitch (X0'' = -g tan theta); Y0 needs positive roll."""
    r = outer_loop(-1.0, -1.0, 0, 0, 0, 0, 0, 0, 0.0, 0.0, K1, K2, 0.5, G)
    assert r.theta < 0 and r.phi > 0
    assert r.phi == pytest.approx(math.asin(K1 * 1.0))
    assert r.theta == pytest.approx(-math.asin(K1 * 1.0))


def test_flying_mode_40() -> None:
    r = outer_loop(5.0, 0, 0.2, 0, 0.1, 0, 0, 0, 0, 0, K1, K2, 0.5, G, vxd=1.0)
    assert r.theta == pytest.approx(-math.asin(K2 * 0.8 / math.cos(0.1)))


def test_asin_argument_is_clipped() -> None:
    r = outer_loop(-100.0, 100.0, 0, 0, 0, 0, 0, 0, 0, 0, K1, K2, 0.5, G)
    assert r.phi == pytest.approx(-math.asin(0.5)) and r.theta == pytest.approx(-math.asin(0.5))
    assert r.dphi == r.ddphi == r.dtheta == r.ddtheta == 0.0
    assert all(np.isfinite([r.phi, r.theta]))
