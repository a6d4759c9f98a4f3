"""The paper's controller: inner loop (20) at f_inner, outer loop (5)-(6)/(40) every outer_ratio ticks.

Pure and deterministic: `step` takes the measured state and returns the controls u (eq. 41 units); no
I/O, no clocks, no globals. Sign: the printed (20) u = B^-1 (c - K z) makes the Lyapunov argument work
only with c = -Gamma w, so this is u = -B^-1 (Gamma w + K z) with w' = +beta Gamma^T z (see
docs/reproduction.md).

Modes (Appendix B): ORIENT yaws to the heading holding roll/pitch level and the height; on arrival the
position and yaw are re-zeroed (the flying frame) and HOVER begins; FLY is (40) at a forward speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.cmac import Cmac
from autopilot.outer_loop import AttitudeRef, outer_loop
from autopilot.params import ControllerParams
from autopilot.update_laws import alt_step, emod_step

ORIENT, HOVER, FLY = "orient", "hover", "fly"


@dataclass(frozen=True)
class Measurement:
    """What the controller is told: position, velocity (world, Z up), attitude and its rates."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    phi: float
    theta: float
    psi: float
    dphi: float
    dtheta: float
    dpsi: float
    w_r: float = 0.0  # W_r of the previous control period (W_Delta of Appendix C.1)

    @staticmethod
    def from_vec(v: list[float] | tuple[float, ...], w_r: float = 0.0) -> Measurement:
        x, y, z, vx, vy, vz, ph, th, ps, p, q, r = (float(a) for a in v[:12])
        return Measurement(x, y, z, vx, vy, vz, ph, th, ps, p, q, r, w_r)


@dataclass
class Setpoint:
    """Where to be, in the flying frame (after the orientation mode re-zeroes it)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float | None = None  # forward speed for FLY (eq. 40)
    heading: float = 0.0  # world yaw the ORIENT mode turns to


class Controller:
    """Inner loop (20) with four CMACs and the chosen update law, and the outer loop at f_outer."""

    def __init__(self, params: ControllerParams, mode: str = HOVER, setpoint: Setpoint | None = None):
        if mode not in (ORIENT, HOVER, FLY):
            raise ValueError(f"mode must be one of orient, hover, fly; got {mode!r}")
        self.p = params
        self.dt = 1.0 / params.f_inner
        self.cmacs = [
            Cmac(
                tuple(params.cell_widths[n] for n in names),
                params.layers,
                params.hash_size,
                params.displacement,
            )
            for names in params.inputs
        ]
        self.mode = mode
        self.setpoint = setpoint or Setpoint()
        self.learning_on = True
        self.tick = 0
        self.ref = AttitudeRef()
        self._ref_age = 0.0
        self.origin = (0.0, 0.0, 0.0, 0.0)  # x, y, z, psi of the flying frame in world coordinates
        self.z = [0.0] * 4
        self.tau = [0.0] * 4
        self.c = [0.0] * 4
        self.u = [0.0] * 4
        self.ref_now = AttitudeRef()

    # ---- frames
    def _flying_frame(self, m: Measurement) -> tuple[float, float, float, float, float, float, float]:
        ox, oy, oz, opsi = self.origin
        if self.mode == ORIENT:
            return m.x, m.y, m.z, m.vx, m.vy, m.vz, m.psi
        c, s = math.cos(opsi), math.sin(opsi)
        dx, dy = m.x - ox, m.y - oy
        return (
            c * dx + s * dy, -s * dx + c * dy, m.z - oz,
            c * m.vx + s * m.vy, -s * m.vx + c * m.vy, m.vz,
            m.psi - opsi,
        )

    def set_law(self, adapt: str, nu: float) -> None:
        """Switch the update law in flight; the weights stay."""
        self.p = self.p.with_(adapt=adapt, nu=nu)

    def set_mode(self, mode: str, m: Measurement | None = None) -> None:
        """Switch mode; entering HOVER/FLY from ORIENT re-zeroes position and yaw at the current state."""
        if mode not in (ORIENT, HOVER, FLY):
            raise ValueError(f"mode must be one of orient, hover, fly; got {mode!r}")
        if self.mode == ORIENT and mode != ORIENT and m is not None:
            self.origin = (m.x, m.y, m.z, m.psi)
            self.setpoint.x = self.setpoint.y = self.setpoint.z = 0.0
        self.mode = mode

    # ---- one inner-loop period
    def step(self, m: Measurement) -> list[float]:
        prm = self.p
        if self.mode == ORIENT:
            yaw_err = m.psi - self.setpoint.heading
            if abs(yaw_err) < prm.orient_tol and abs(m.dpsi) < 10 * prm.orient_tol:
                self.set_mode(HOVER, m)
        x, y, zz, vx, vy, vz, psi = self._flying_frame(m)
        sp = self.setpoint
        if self.tick % prm.outer_ratio == 0:
            if self.mode == ORIENT:
                self.ref = AttitudeRef()
            else:
                self.ref = outer_loop(
                    x, y, vx, vy, m.phi, m.theta, m.dphi, m.dtheta, sp.x, sp.y, prm.K1, prm.K2,
                    prm.asin_clip, prm.g, sp.vx if self.mode == FLY else None,
                )
            self._ref_age = 0.0
        ref = self.ref.at(self._ref_age) if prm.ref_hold == "extrapolate" else self.ref
        self.ref_now = ref
        if self.mode == ORIENT:
            e4 = max(-prm.orient_yaw_step, min(prm.orient_yaw_step, m.psi - sp.heading))
        else:
            e4 = psi
        lam = prm.lam
        z = [
            lam[0] * (zz - sp.z) + vz,
            lam[1] * (m.phi - ref.phi) + (m.dphi - ref.dphi),
            lam[2] * (m.theta - ref.theta) + (m.dtheta - ref.dtheta),
            lam[3] * e4 + m.dpsi,
        ]
        signals = {
            "phi": m.phi, "theta": m.theta, "dphi": m.dphi, "dtheta": m.dtheta, "dpsi": m.dpsi,
            "z1": z[0], "z2": z[1], "z3": z[2], "z4": z[3], "wdelta": m.w_r,
            "phi_d": ref.phi, "theta_d": ref.theta,
        }
        acts = []
        c = [0.0] * 4
        tau = [0.0] * 4
        for i, cm in enumerate(self.cmacs):
            slots, gam = cm.activate([signals[n] for n in prm.inputs[i]])
            acts.append((slots, gam))
            c[i] = cm.output(slots, gam)
            if prm.adapt == "alt":
                tau[i] = c[i] - cm.alt_output(slots, gam)
        u = [-(c[i] + prm.k[i] * z[i]) / prm.b_hat[i] for i in range(4)]
        if prm.u1_max > 0.0:
            u[0] = min(u[0], prm.u1_max)
        if self.learning_on:
            self._learn(acts, z, tau)
        self.z, self.c, self.tau, self.u = z, c, tau, u
        self.tick += 1
        self._ref_age += self.dt
        return u

    def _learn(self, acts: list[tuple[np.ndarray, np.ndarray]], z: list[float], tau: list[float]) -> None:
        prm = self.p
        dt = self.dt
        if prm.adapt == "emod":
            zn = math.sqrt(sum(v * v for v in z))
            for i, cm in enumerate(self.cmacs):
                slots, gam = acts[i]
                emod_step(cm, slots, gam, z[i], zn, prm.beta[i], prm.nu, dt, prm.scope)
            return
        tn = math.sqrt(sum(v * v for v in tau))
        for i, cm in enumerate(self.cmacs):
            slots, gam = acts[i]
            big = (abs(tau[i]) if prm.tau_norm == "channel" else tn) > prm.delta
            alt_step(
                cm, slots, gam, z[i], tau[i], big, prm.beta[i], prm.alpha, prm.zeta1, prm.zeta2,
                prm.kappa, prm.eta, prm.rho, dt, prm.scope, prm.pbar,
            )

    # ---- reporting
    def max_abs_w(self) -> list[float]:
        return [cm.max_abs_w() for cm in self.cmacs]

    def max_abs_p(self) -> list[float]:
        return [cm.max_abs_p() for cm in self.cmacs]

    def cells(self) -> list[dict[str, int]]:
        return [
            {"used": cm.cells_used, "size": cm.size, "collisions": cm.collisions} for cm in self.cmacs
        ]
