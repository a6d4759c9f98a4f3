"""The bank's one compiled call gives, bit for bit, what the per-channel CMACs and update laws give."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import preset
from autopilot.cmac import Cmac
from autopilot.cmac_bank import F_LEARN, CmacBank, constants
from autopilot.law import N_SIGNALS, channel_inputs
from autopilot.params import ControllerParams
from autopilot.update_laws import alt_step, emod_step


def per_channel(p: ControllerParams, cmacs: list[Cmac], sig: np.ndarray, z: list[float], learn: bool,
                ) -> tuple[list[float], list[float], list[float]]:
    """One tick the way the controller made it before the bank: each channel's calls from Python."""
    inputs = channel_inputs(p)
    acts, c, tau = [], [0.0] * 4, [0.0] * 4
    for i, cm in enumerate(cmacs):
        slots, gam = cm.activate(sig[list(inputs[i])])
        acts.append((slots.copy(), gam.copy()))
        c[i] = cm.output(slots, gam)
        if p.adapt == "alt":
            tau[i] = c[i] - cm.alt_output(slots, gam)
    u = [-(c[i] + p.k[i] * z[i]) / p.b_hat[i] for i in range(4)]
    if p.u1_max > 0.0:
        u[0] = min(u[0], p.u1_max)
    if learn:
        dt = 1.0 / p.f_inner
        if p.adapt == "emod":
            zn = math.sqrt(sum(v * v for v in z))
            for i, cm in enumerate(cmacs):
                emod_step(cm, *acts[i], z[i], zn, p.beta[i], p.nu, dt, p.scope)
        else:
            tn = math.sqrt(sum(v * v for v in tau))
            for i, cm in enumerate(cmacs):
                big = (abs(tau[i]) if p.tau_norm == "channel" else tn) > p.delta
                alt_step(cm, *acts[i], z[i], tau[i], big, p.beta[i], p.alpha, p.zeta1, p.zeta2, p.kappa,
                         p.eta, p.rho, dt, p.scope, p.pbar)
    return u, c, tau


@pytest.mark.parametrize("over", [
    {}, {"adapt": "emod", "nu": 5.0}, {"scope": "all"}, {"adapt": "emod", "scope": "all"},
    {"pbar": "active"}, {"tau_norm": "channel"}, {"u1_max": 2e5}, {"hash_size": 64},
])
def test_the_bank_step_is_the_per_channel_path_bit_for_bit(over: dict[str, object]) -> None:
    p = preset("mcu").with_(**over)
    ref = [Cmac(tuple(p.cell_widths[n] for n in names), p.layers, p.hash_size, p.displacement)
           for names in p.inputs]
    bank = CmacBank(p, channel_inputs(p))
    consts, flags = constants(p)
    rng = np.random.default_rng(7)
    sig = np.zeros(N_SIGNALS)
    zv, c, tau, u = (np.zeros(4) for _ in range(4))
    scale = np.array([1.0] * N_SIGNALS)
    scale[9] = 300.0  # W_r
    for k in range(400):
        sig[:] = rng.normal(0.0, 0.6, N_SIGNALS) * scale
        z = (rng.normal(0.0, 0.3, 4) * (1.0 + 3.0 * (k % 7 == 0))).tolist()  # now and then past delta
        learn = k % 11 != 5
        want = per_channel(p, ref, sig, z, learn)
        zv[:] = z
        flags[F_LEARN] = learn
        bank.step(sig, zv, consts, flags, c, tau, u)
        assert (u.tolist(), c.tolist(), tau.tolist()) == want
    for i, cm in enumerate(ref):
        assert cm.n_alloc == bank.cmacs[i].n_alloc > 0
        np.testing.assert_array_equal(bank.w[i], cm.w)
        np.testing.assert_array_equal(bank.p[i], cm.p)
        np.testing.assert_array_equal(bank.tags[i], cm.tags)
    assert np.abs(bank.w).max() > 0.0
    wmax, pmax = np.zeros(4), np.zeros(4)
    bank.max_abs(wmax, pmax)
    assert wmax.tolist() == [cm.max_abs_w() for cm in ref]
    assert pmax.tolist() == [cm.max_abs_p() for cm in ref]
