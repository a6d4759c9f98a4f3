"""The fixed-point controller against the float reference, fed the same recorded inputs.

The bound on the outputs, from the Q formats (docs/firmware.md): the inputs are quantised once, for both.
The fixed port adds (i) the rounding of c = Gamma w_hi to the high words of the weights, <= 0.5 LSB of w_hi
times sum(Gamma) = 1: 6.1e-5 in c1, which is 24 units of u1 after 1/b_hat1; (ii) Gamma in Q0.15 and the
spline's 16-bit products, relative 2^-14 of c; (iii) the weights' own drift from the float ones, measured
below as a relative error. At hover dW/du1 = 1/(8 W) and one PWM count is 1000 us / 5000 / (Km V) of
throttle, 0.067 rad/s, which is 108 units of u1: so c and the rounding stay well under one count, and the
duty, rounded to counts on both sides, differs by at most one count when the float value sits near a
half count; isqrt's floor adds a bias of half an LSB of W (Q9.6), 0.12 count. Measured: one count on
about a tenth of the ticks (RMS 0.32). The test allows 2 counts at most and an RMS below half a count.
"""

from __future__ import annotations

import numpy as np
import pytest

from autopilot import Controller, Measurement
from autopilot.params import preset
from firmware_model.app.control_task import mix_fixed, mix_float
from firmware_model.app.controller_fx import FxController, FxMeasurement
from firmware_model.app.qformats import F_W, quantise_measurement, quantise_wr
from sim import Disturbance, Plant
from sim.mixer import rotor_rate_sum

FRAC = [16] * 3 + [12] * 3 + [13] * 3 + [12] * 3
KMV = 30.0 * 11.1  # Km V of the mixer, rad/s at full throttle
SPAN, LO = 5000, 5000  # 1000 us at 5 MHz, from 1000 us


def _fly_both(adapt: str, seconds: float, scope: str = "active") -> dict[str, np.ndarray]:
    cp = preset("mcu").with_(adapt=adapt, scope=scope)
    x0 = np.zeros(12)
    x0[7] = 0.1
    plant = Plant(disturbance=Disturbance("paper"), x0=x0)
    fl, fx = Controller(cp), FxController(cp)
    n = round(seconds * cp.f_inner)
    d_duty = np.zeros((n, 4))
    w_r = 0.0
    kmv_q6 = round(KMV * 64)
    duty_fx = np.zeros(4, dtype=np.int64)
    w_fx = np.zeros(4, dtype=np.int64)
    for k in range(n):
        q = quantise_measurement(plant.x)
        wq = quantise_wr(w_r)
        u = fl.step(Measurement.from_vec([q[i] / 2.0 ** FRAC[i] for i in range(12)], wq / 64.0))
        ufx = fx.step(FxMeasurement(q, wq))
        duty_fl, _, _ = mix_float(list(u), kmv_q6 / 64.0, SPAN, LO)
        mix_fixed(ufx, kmv_q6, SPAN, LO, duty_fx, w_fx, fx.ctr)
        d_duty[k] = duty_fx - np.array(duty_fl)
        plant.command_u(np.array(u))  # the float reference flies; both see its measurements
        w_r = rotor_rate_sum(plant.w2)
        plant.step(20)
    rel = []
    for i in range(4):
        wf = fl.cmacs[i].w
        wx = fx.w[i] / float(1 << F_W[i])
        rel.append(float(np.max(np.abs(wx - wf)) / np.max(np.abs(wf))))
    return {"d_duty": d_duty, "rel_w": np.array(rel), "cells": np.array(
        [[fl.cmacs[i].n_alloc, int(fx.n_alloc[i])] for i in range(4)]), "overflows": np.array(fx.ctr[1])}


@pytest.mark.parametrize("scope", ["active", "all"])
@pytest.mark.parametrize("adapt", ["alt", "emod"])
def test_fixed_and_float_controllers_agree_over_a_120_s_flight(adapt: str, scope: str) -> None:
    """Both laws, with the Gamma-free terms on the activated weights or on the whole vectors."""
    r = _fly_both(adapt, 120.0, scope)
    d = r["d_duty"]
    assert np.max(np.abs(d)) <= 2, f"duty differs by {np.max(np.abs(d))} counts"
    assert np.sqrt(np.mean(d * d)) < 0.5
    # weights: within 0.1% of the largest weight of the channel over the whole flight; learning not lost
    assert np.all(r["rel_w"] < 1e-3), r["rel_w"]
    assert np.all(r["cells"][:, 0] == r["cells"][:, 1])  # the same cells allocated
    assert int(r["overflows"]) == 0


def test_sub_lsb_learning_increments_accumulate() -> None:
    """An increment 1/700 of a weight's visible LSB, repeated, moves the weight as the float one moves."""
    cp = preset("mcu").with_(adapt="emod", nu=0.0)
    fl, fx = Controller(cp), FxController(cp)
    vz = 2e-4  # m/s: z1 = vz; dt beta1 Gamma z1 <= 0.008 * 2e-4 = 1.6e-6 per step summed over the layers
    m = [0.0] * 12
    m[5] = vz
    q = quantise_measurement(m)
    lsb_hi = 2.0 ** -(F_W[0] - 16)
    per_step = 1.0 / cp.f_inner * cp.beta[0] * (q[5] / 4096.0) / cp.layers  # one layer's share, Gamma ~ 1/m
    assert per_step < lsb_hi / 500
    for _ in range(3000):
        fl.step(Measurement.from_vec([q[i] / 2.0 ** FRAC[i] for i in range(12)]))
        fx.step(FxMeasurement(q, 0))
    wf = fl.cmacs[0].w
    wx = fx.w[0] / float(1 << F_W[0])
    moved = np.max(np.abs(wf))
    assert moved > 3 * lsb_hi  # many visible LSBs, built from sub-LSB steps
    assert np.max(np.abs(wx - wf)) < 1e-3 * moved
