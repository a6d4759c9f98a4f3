"""`quadsitl tune --inner-hz HZ`: the inner loop's B^ for a loop rate, and the poles it gives.

About hover each channel i (Z0, roll, pitch, yaw) is a double integrator driven by its control,
x_i'' = b_i u_i + what the CMAC learns (b_i: `sim.params.QuadParams.input_gains`, from Table 1). The inner
loop (20) sets u_i = -(k_i / b^_i) z_i, z_i = Lambda_i x_i + x_i' (47), once a period T = 1 / f_inner,
and the PWM holds it to the next: a zero-order hold. Discretised so (scipy.signal.cont2discrete), the
loop z -> u -> z is z[n+1] = (1 - T b_i k_i / b^_i) z[n]; `tune` puts that pole at P (default 0.5) by
b^_i = T b_i k_i / (1 - P), and prints the two poles of each channel's whole loop (the state x_i, x_i'
with that feedback, held): one near P (the auxiliary error's), one near exp(-Lambda T) (the sliding
surface's), when the two are apart.

With Table 2's B^ at 50 Hz the roll, pitch and yaw poles fall outside the unit circle (-1.33, -1.33,
-12.4: the paper-literal preset goes unstable, docs/reproduction.md); the `mcu` preset's B^ are tune's at
50 Hz and P = 0.5, rounded up (2.41e-6, 4.66e-5, 4.66e-5, 2.68e-6 to 2.5e-6, 5e-5, 5e-5, 3e-6).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.signal import cont2discrete

from autopilot.params import ControllerParams
from sim import QuadParams

CHANNELS = ("Z0", "roll", "pitch", "yaw")


def _held(b: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """The channel's double integrator x'' = b u, held over T: (Ad, Bd)."""
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    bb = np.array([[0.0], [b]])
    ad, bd, *_ = cont2discrete((a, bb, np.eye(2), np.zeros((2, 1))), T, method="zoh")
    return np.asarray(ad), np.asarray(bd)


def error_gain(b: float, T: float) -> float:
    """How much z = Lambda x + x' moves in a period per unit of held control: T b (the ZOH of z' = b u)."""
    _, bd, *_ = cont2discrete((np.zeros((1, 1)), np.array([[b]]), np.eye(1), np.zeros((1, 1))), T,
                              method="zoh")
    return float(bd[0, 0])


def b_hat_for(cp: ControllerParams, qp: QuadParams, f_inner: float, pole: float) -> list[float]:
    """B^ that puts each channel's auxiliary-error pole at `pole` at this loop rate."""
    T = 1.0 / f_inner
    return [error_gain(b, T) * k / (1.0 - pole) for b, k in zip(qp.input_gains, cp.k, strict=True)]


def poles(cp: ControllerParams, qp: QuadParams, f_inner: float,
          b_hat: Sequence[float] | None = None) -> list[list[complex]]:
    """Each channel's two closed-loop poles at this rate with these B^ (the parameters' own if None)."""
    T = 1.0 / f_inner
    out = []
    for b, k, bh, lam in zip(qp.input_gains, cp.k, b_hat or cp.b_hat, cp.lam, strict=True):
        ad, bd = _held(b, T)
        gain = (k / bh) * np.array([[lam, 1.0]])
        out.append([complex(p) for p in np.linalg.eigvals(ad - bd @ gain)])
    return out


def largest_poles(cp: ControllerParams, f_inner: float) -> list[float]:
    """Each channel's largest |pole| with the controller moved to this rate (its outer loop keeping its
    share of the ticks), B^ as it is."""
    return [max(abs(p) for p in ch) for ch in poles(cp.with_(**cp.rate(f_inner)), QuadParams(), f_inner)]


def check(f_inner: float, pole: float) -> None:
    if not (f_inner > 0 and np.isfinite(f_inner)):
        raise ValueError(f"--inner-hz must be a positive number of Hz, got {f_inner}")
    if not -1.0 < pole < 1.0:
        raise ValueError(f"--pole must be inside the unit circle (-1, 1), got {pole}")


def report(cp: ControllerParams, qp: QuadParams, f_inner: float, pole: float) -> dict[str, Any]:
    """B^ for the rate and pole, and the poles each channel then has."""
    check(f_inner, pole)
    bh = b_hat_for(cp, qp, f_inner, pole)
    ps = poles(cp, qp, f_inner, bh)
    return {"inner_hz": f_inner, "pole": pole, "b_hat": bh,
            "poles": [[[p.real, p.imag] for p in ch] for ch in ps],
            "max_abs": [max(abs(p) for p in ch) for ch in ps]}


def text(r: dict[str, Any]) -> str:
    lines = [f"inner loop at {r['inner_hz']:g} Hz, the auxiliary error's pole at {r['pole']:g}:",
             f"{'channel':8s} {'b_hat':>11s}   {'poles':34s}   max |pole|"]
    for name, bh, ps, m in zip(CHANNELS, r["b_hat"], r["poles"], r["max_abs"], strict=True):
        pole_txt = ", ".join(f"{re:+.4f}{im:+.4f}j" if im else f"{re:+.4f}" for re, im in ps)
        lines.append(f"{name:8s} {bh:11.4g}   {pole_txt:34s}   {m:.4f}")
    lines.append("--set b_hat=" + ",".join(f"{v:.4g}" for v in r["b_hat"]))
    return "\n".join(lines)


def main(cp: ControllerParams, f_inner: float, pole: float, as_json: bool) -> int:
    r = report(cp, QuadParams(), f_inner, pole)
    print(json.dumps(r) if as_json else text(r))
    return 0
