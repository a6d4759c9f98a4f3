"""The paper's controller: inner loop (20) at f_inner, outer loop (5)-(6)/(40) every outer_ratio ticks.

Pure and deterministic: `step` takes the measured state and returns the controls u (eq. 41 units); no
I/O, no clocks, no globals. It implements `autopilot.law.ControlLaw` on floats, and follows the rules
there that the fixed-point port follows too.

Sign: the printed (20) u = B^-1 (c - K z) makes the Lyapunov argument work
only with c = -Gamma w, so this is u = -B^-1 (Gamma w + K z) with w' = +beta Gamma^T z (see
docs/reproduction.md).

Modes (Appendix B): ORIENT yaws to the heading holding roll/pitch level and the height; on arrival the
position and yaw are re-zeroed (the flying frame) and HOVER begins; FLY is (40) at a forward speed.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.cmac_bank import F_LEARN, CmacBank, constants
from autopilot.law import (
    N_SIGNALS,
    TR_C,
    TR_PHI_D,
    TR_PMAX,
    TR_THETA_D,
    TR_U,
    TR_WMAX,
    TR_Z,
    CmacStatus,
    Measurement,
    Mode,
    Setpoint,
    channel_inputs,
    check_mode,
    enters_flying_frame,
    fill_signals,
    orient_done,
    orient_tolerances,
    wrap_angle,
    zero_position,
)
from autopilot.outer_loop import AttitudeRef, outer_loop
from autopilot.params import ControllerParams


class Controller:
    """Inner loop (20) with four CMACs and the chosen update law, and the outer loop at f_outer."""

    def __init__(self, params: ControllerParams, mode: str = Mode.HOVER, setpoint: Setpoint | None = None):
        self.mode = check_mode(mode)
        self.p = params
        self.dt = 1.0 / params.f_inner
        self.bank = CmacBank(params, channel_inputs(params))
        self.cmacs = self.bank.cmacs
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
        self._orient_tol = orient_tolerances(params)
        self._sig = np.zeros(N_SIGNALS)  # the CMAC signal vector
        self._zv, self._cv, self._tauv, self._uv = (np.zeros(4) for _ in range(4))
        self._wmax, self._pmax = np.zeros(4), np.zeros(4)
        self._consts, self._flags = constants(params)
        self._consts_of = params  # the parameters `_consts` were made from

    # ---- frames
    def _flying_frame(self, m: Measurement) -> tuple[float, float, float, float, float, float, float]:
        ox, oy, oz, opsi = self.origin
        if self.mode == Mode.ORIENT:  # world x, y (unused: no outer loop) and yaw; height from the origin
            return m.x, m.y, m.z - oz, m.vx, m.vy, m.vz, m.psi
        c, s = math.cos(opsi), math.sin(opsi)
        dx, dy = m.x - ox, m.y - oy
        return (
            c * dx + s * dy, -s * dx + c * dy, m.z - oz,
            c * m.vx + s * m.vy, -s * m.vx + c * m.vy, m.vz,
            wrap_angle(m.psi - opsi),
        )

    def set_law(self, adapt: str, nu: float) -> None:
        """Switch the update law in flight; the weights stay."""
        self.p = self.p.with_(adapt=adapt, nu=nu)

    def frame_origin(self) -> tuple[float, float, float, float]:
        return self.origin

    def set_learning(self, on: bool) -> None:
        self.learning_on = on

    def set_mode(self, mode: str, m: Measurement | None = None) -> None:
        """Switch mode; entering HOVER/FLY from ORIENT re-zeroes position and yaw at the current state."""
        new = check_mode(mode)
        if enters_flying_frame(self.mode, new) and m is not None:
            self.origin = (m.x, m.y, m.z, m.psi)
            zero_position(self.setpoint)
        self.mode = new

    # ---- one inner-loop period
    def step(self, m: Measurement) -> list[float]:
        prm = self.p
        if self.mode == Mode.ORIENT and orient_done(wrap_angle(m.psi - self.setpoint.heading), m.dpsi,
                                                    *self._orient_tol):
            self.set_mode(Mode.HOVER, m)
        x, y, zz, vx, vy, vz, psi = self._flying_frame(m)
        sp = self.setpoint
        if self.tick % prm.outer_ratio == 0:
            if self.mode == Mode.ORIENT:
                self.ref = AttitudeRef()
            else:
                self.ref = outer_loop(
                    x, y, vx, vy, m.phi, m.theta, m.dphi, m.dtheta, sp.x, sp.y, prm.K1, prm.K2,
                    prm.asin_clip, prm.g, sp.vx if self.mode == Mode.FLY else None,
                )
            self._ref_age = 0.0
        ref = self.ref.at(self._ref_age) if prm.ref_hold == "extrapolate" else self.ref
        self.ref_now = ref
        if self.mode == Mode.ORIENT:
            e4 = max(-prm.orient_yaw_step, min(prm.orient_yaw_step, wrap_angle(m.psi - sp.heading)))
        else:
            e4 = psi
        lam = prm.lam
        z = [
            lam[0] * (zz - sp.z) + vz,
            lam[1] * (m.phi - ref.phi) + (m.dphi - ref.dphi),
            lam[2] * (m.theta - ref.theta) + (m.dtheta - ref.dtheta),
            lam[3] * e4 + m.dpsi,
        ]
        sig = self._sig
        fill_signals(sig, m.phi, m.theta, m.dphi, m.dtheta, m.dpsi, z[0], z[1], z[2], z[3], m.w_r, ref.phi,
                     ref.theta)
        if self._consts_of is not prm:  # a new law (set_law) or parameters: the kernel's constants follow
            self._consts, self._flags = constants(prm)
            self._consts_of = prm
        self._flags[F_LEARN] = self.learning_on
        zv = self._zv
        zv[:] = z
        self.bank.step(sig, zv, self._consts, self._flags, self._cv, self._tauv, self._uv)
        u = self._uv.tolist()
        self.z, self.c, self.tau, self.u = z, self._cv.tolist(), self._tauv.tolist(), u
        self.tick += 1
        self._ref_age += self.dt
        return u

    # ---- reporting
    def max_abs_w(self) -> list[float]:
        self.bank.max_abs(self._wmax, self._pmax)
        return self._wmax.tolist()

    def max_abs_p(self) -> list[float]:
        self.bank.max_abs(self._wmax, self._pmax)
        return self._pmax.tolist()

    def cells(self) -> list[dict[str, int]]:
        return [
            {"used": cm.cells_used, "size": cm.size, "collisions": cm.collisions} for cm in self.cmacs
        ]

    def status(self) -> CmacStatus:
        return CmacStatus(
            [float(np.linalg.norm(cm.w)) for cm in self.cmacs],
            [float(np.linalg.norm(cm.p)) for cm in self.cmacs], [abs(v) for v in self.tau], self.max_abs_w(),
            self.max_abs_p(), [cm.cells_used for cm in self.cmacs], self.p.adapt, self.learning_on)

    def trace_into(self, row: np.ndarray) -> None:
        r = self.ref_now
        row[TR_PHI_D], row[TR_THETA_D] = r.phi, r.theta
        row[TR_U:TR_U + 4] = self.u
        row[TR_Z:TR_Z + 4] = self.z
        self.bank.max_abs(row[TR_WMAX:TR_WMAX + 4], row[TR_PMAX:TR_PMAX + 4])
        row[TR_C:TR_C + 4] = self.c
