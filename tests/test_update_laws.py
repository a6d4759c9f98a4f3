"""Update laws: Appendix D's static training, the Lyapunov-consistent sign, e-mod's bound."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.cmac import Cmac
from autopilot.update_laws import alt_step, emod_step


def test_static_training_appendix_d() -> None:
    """(26) with w fixed: tau ends inside rho a / (alpha ||Gamma||), a = 2 ||w||; ||p|| <= ||w||."""
    rng = np.random.default_rng(3)
    cm = Cmac((1.0,), layers=10, table_size=4096)
    pts = np.linspace(-4.0, 4.0, 17)
    acts = [tuple(a.copy() for a in cm.activate((q,))) for q in pts]
    alloc = cm.allocated.copy()
    cm.w[alloc] = rng.normal(0.0, 1.0, len(alloc)) + 2.0  # a target with a non-zero mean
    w0 = cm.w.copy()
    w_norm = float(np.linalg.norm(cm.w[alloc]))
    alpha, rho, dt = 5.0, 0.02, 0.01
    for _ in range(4000):
        for slots, gam in acts:
            tau = float(gam @ cm.w[slots] - gam @ cm.p[slots])
            alt_step(cm, slots, gam, 0.0, tau, True, 0.0, alpha, 0.1, 10.0, 1.0, 0.0, rho, dt, "all")
    a = 2.0 * w_norm
    for slots, gam in acts:
        tau = abs(float(gam @ cm.w[slots] - gam @ cm.p[slots]))
        assert tau <= rho * a / (alpha * float(np.linalg.norm(gam)))
    p = cm.p[alloc]
    assert float(np.linalg.norm(p)) <= w_norm
    # the alternate set is a true alternate: same outputs, weights clustered nearer their mean
    assert np.std(p) < np.std(cm.w[alloc])
    np.testing.assert_array_equal(cm.w, w0)  # static training: beta = 0 leaves w alone


def _scalar_loop(sign: float, steps: int = 3000) -> tuple[float, float]:
    """z' = f - G (Gamma w + k z), the inner loop's error dynamics with an unknown constant f."""
    cm = Cmac((1.0,), layers=10, table_size=256)
    f, G, k, beta, dt = 3.0, 5.0, 1.0, 2.0, 0.01
    z = 0.0
    for _ in range(steps):
        slots, gam = cm.activate((0.2,))
        c = cm.output(slots, gam)
        z += dt * (f - G * (c + k * z))
        emod_step(cm, slots, gam, sign * z, 0.0, beta, 0.0, dt)
    return z, cm.max_abs_w()


def test_lyapunov_consistent_sign_learns_and_the_other_runs_away() -> None:
    z, w = _scalar_loop(+1.0)
    assert abs(z) < 1e-3  # the approximator took over f: no standing error
    z_bad, w_bad = _scalar_loop(-1.0)
    assert w_bad > 100 * w and abs(z_bad) > 1.0


def test_emod_leakage_bounds_weights() -> None:
    """(21) with z held: w_j -> Gamma_j z / (nu |z|), whatever the size of z."""
    for zval in (0.1, 10.0):
        cm = Cmac((1.0,), layers=10, table_size=256)
        for _ in range(20000):
            slots, gam = cm.activate((0.37,))
            emod_step(cm, slots, gam, zval, abs(zval), 0.4, 0.5, 0.02)
        slots, gam = cm.activate((0.37,))
        np.testing.assert_allclose(cm.w[slots], gam / 0.5, rtol=1e-3)


def test_alternate_dead_zone_ties_w_to_p() -> None:
    """(28) inside the dead zone: w' = beta (Gamma z + zeta2 (p - w)) pulls w onto p."""
    cm = Cmac((1.0,), layers=10, table_size=256)
    slots, gam = cm.activate((0.5,))
    cm.w[slots] = 1.0
    for _ in range(500):
        alt_step(cm, slots, gam, 0.0, 0.0, False, 0.4, 5.0, 0.1, 10.0, 0.5, 0.026, 0.02, 0.02)
    assert np.max(np.abs(cm.w[slots] - cm.p[slots])) < 1e-3
    # learning branch: +alpha Gamma tau moves the output of p toward the output of w
    cm2 = Cmac((1.0,), layers=10, table_size=256)
    s2, g2 = cm2.activate((0.5,))
    cm2.w[s2] = 1.0
    tau0 = float(g2 @ cm2.w[s2] - g2 @ cm2.p[s2])
    alt_step(cm2, s2, g2, 0.0, tau0, True, 0.4, 5.0, 0.1, 10.0, 0.5, 0.026, 0.02, 0.02)
    tau1 = float(g2 @ cm2.w[s2] - g2 @ cm2.p[s2])
    assert 0.0 < tau1 < tau0
    assert cm2.p_bar() == pytest.approx(float(cm2.p[cm2.allocated].mean()))
