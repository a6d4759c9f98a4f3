"""The paper's controller: inner loop (20) at f_inner, outer loop (5)-(6)/(40) every outer_ratio ticks.

Pure and deterministic: `step` takes the measured state and returns the controls u (eq. 41 units); no
I/O, no clocks, no globals. It implements `autopilot.law.ControlLaw` on floats, and follows the rules
there that the fixed-point port follows too.

Sign: the printed (20) u = B^-1 (c - K z) makes the Lyapunov argument work
only with c = -Gamma w, so this is u = -B^-1 (Gamma w + K z) with w' = +beta Gamma^T z (see
docs/reproduction.md).

Speed: the inner loop's arithmetic, from the measurement to u and the update law, is one compiled call
(`_inner`, with the CMAC bank's kernel inside it), as the fixed-point port's is; the outer loop, the modes
and the flying frame's origin stay in Python, entered every outer_ratio ticks or at a mode change. Numba's
cache keys on this file only: after editing cmac_bank.py, law.py or the kernels they call,
tests/test_cmac_bank.py and the golden flights catch a stale `_inner` (remove
autopilot/__pycache__/controller.*.nb* to rebuild).

Modes (Appendix B): ORIENT yaws to the heading holding roll/pitch level and the height; on arrival the
position and yaw are re-zeroed (the flying frame) and HOVER begins; FLY is (40) at a forward speed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from autopilot.cmac_bank import F_LEARN, CmacBank, bank_max_abs, bank_step, constants
from autopilot.law import (
    M_DPHI,
    M_DPSI,
    M_DTHETA,
    M_PHI,
    M_PSI,
    M_THETA,
    M_VX,
    M_VY,
    M_VZ,
    M_X,
    M_Y,
    M_Z,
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

# the reference in force as `_inner` reads it (phi_d, its rate and acceleration, theta_d likewise); the
# flying frame's origin with the cosine and sine of its yaw; the setpoint's height and ORIENT's heading
R_PHI, R_DPHI, R_DDPHI, R_THETA, R_DTHETA, R_DDTHETA = range(6)
O_X, O_Y, O_Z, O_PSI, O_COS, O_SIN = range(6)


@njit(cache=True)
def _inner(m: np.ndarray, w_r: float, ref: np.ndarray, age: float, extrapolate: bool, orient: bool,
           origin: np.ndarray, z_sp: float, heading: float, yaw_step: float, lam: np.ndarray,
           ref_now: np.ndarray, sig: np.ndarray, idx: np.ndarray, n_in: np.ndarray, inv_w: np.ndarray,
           offsets: np.ndarray, tags: np.ndarray, shared: np.ndarray, alloc: np.ndarray, n_alloc: np.ndarray,
           w: np.ndarray, p: np.ndarray, slots: np.ndarray, gam: np.ndarray, q: np.ndarray, z: np.ndarray,
           k: np.ndarray, flags: np.ndarray, c: np.ndarray, tau: np.ndarray, u: np.ndarray) -> None:
    """One inner-loop period (20) on the measurement vector m (MEASURED order): the reference `age` s after
    the outer loop set it (second-order Taylor, or held), the errors z = Lambda e + e', the signals, then
    the CMACs and the update law (`bank_step`)."""
    if extrapolate:
        a = age
        ref_now[R_PHI] = ref[R_PHI] + ref[R_DPHI] * a + 0.5 * ref[R_DDPHI] * a * a
        ref_now[R_DPHI] = ref[R_DPHI] + ref[R_DDPHI] * a
        ref_now[R_DDPHI] = ref[R_DDPHI]
        ref_now[R_THETA] = ref[R_THETA] + ref[R_DTHETA] * a + 0.5 * ref[R_DDTHETA] * a * a
        ref_now[R_DTHETA] = ref[R_DTHETA] + ref[R_DDTHETA] * a
        ref_now[R_DDTHETA] = ref[R_DDTHETA]
    else:
        for i in range(6):
            ref_now[i] = ref[i]
    phi, theta, dphi, dtheta, dpsi = m[M_PHI], m[M_THETA], m[M_DPHI], m[M_DTHETA], m[M_DPSI]
    zz = m[M_Z] - origin[O_Z]  # height in the flying frame (x, y go to the outer loop only)
    if orient:  # the yaw error to the heading, limited per tick (Python's max(-s, min(s, e)), NaN alike)
        e = wrap_angle(m[M_PSI] - heading)
        e = e if e < yaw_step else yaw_step
        e4 = e if e > -yaw_step else -yaw_step
    else:
        e4 = wrap_angle(m[M_PSI] - origin[O_PSI])
    z[0] = lam[0] * (zz - z_sp) + m[M_VZ]
    z[1] = lam[1] * (phi - ref_now[R_PHI]) + (dphi - ref_now[R_DPHI])
    z[2] = lam[2] * (theta - ref_now[R_THETA]) + (dtheta - ref_now[R_DTHETA])
    z[3] = lam[3] * e4 + dpsi
    fill_signals(sig, phi, theta, dphi, dtheta, dpsi, z[0], z[1], z[2], z[3], w_r, ref_now[R_PHI],
                 ref_now[R_THETA])
    bank_step(sig, idx, n_in, inv_w, offsets, tags, shared, alloc, n_alloc, w, p, slots, gam, q, z, k, flags,
              c, tau, u)


@njit(cache=True)
def _trace_into(row: np.ndarray, ref_now: np.ndarray, u: np.ndarray, z: np.ndarray, c: np.ndarray,
                w: np.ndarray, p: np.ndarray, alloc: np.ndarray, n_alloc: np.ndarray, wmax: np.ndarray,
                pmax: np.ndarray) -> None:
    """The trace's controller columns phi_d, theta_d, u1-4, z1-4, wmax1-4, pmax1-4, c1-4."""
    row[TR_PHI_D], row[TR_THETA_D] = ref_now[R_PHI], ref_now[R_THETA]
    bank_max_abs(w, p, alloc, n_alloc, wmax, pmax)
    for i in range(4):
        row[TR_U + i] = u[i]
        row[TR_Z + i] = z[i]
        row[TR_WMAX + i] = wmax[i]
        row[TR_PMAX + i] = pmax[i]
        row[TR_C + i] = c[i]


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
        self._origin = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])  # x, y, z, psi of the flying frame (world)
        self._orient_tol = orient_tolerances(params)
        self._m = np.zeros(12)  # the measurement as `_inner` reads it
        self._refv = np.zeros(6)  # self.ref, as `_inner` reads it
        self._ref_now = np.zeros(6)  # the reference this tick
        self._lam = np.array(params.lam, dtype=np.float64)
        self._sig = np.zeros(N_SIGNALS)  # the CMAC signal vector
        self._zv, self._cv, self._tauv, self._uv = (np.zeros(4) for _ in range(4))
        self._wmax, self._pmax = np.zeros(4), np.zeros(4)
        self._consts, self._flags = constants(params)
        self._consts_of = params  # the parameters `_consts` were made from

    # ---- what the last tick computed (lists, in the reference's floats)
    @property
    def origin(self) -> tuple[float, float, float, float]:
        """x, y, z, psi of the flying frame in world coordinates."""
        o = self._origin
        return o.item(O_X), o.item(O_Y), o.item(O_Z), o.item(O_PSI)

    @property
    def z(self) -> list[float]:
        return self._zv.tolist()  # type: ignore[no-any-return]

    @property
    def c(self) -> list[float]:
        return self._cv.tolist()  # type: ignore[no-any-return]

    @property
    def tau(self) -> list[float]:
        return self._tauv.tolist()  # type: ignore[no-any-return]

    @property
    def u(self) -> list[float]:
        return self._uv.tolist()  # type: ignore[no-any-return]

    @property
    def ref_now(self) -> AttitudeRef:
        """The reference the last tick used (extrapolated from the outer loop's)."""
        return AttitudeRef(*self._ref_now.tolist())

    # ---- frames
    def _frame_xy(self, v: list[float]) -> tuple[float, float, float, float]:
        """Position and velocity in the flying frame (rotated by the origin's yaw): the outer loop's."""
        o = self._origin
        if self.mode == Mode.ORIENT:  # world x, y (unused: ORIENT runs no outer loop)
            return v[M_X], v[M_Y], v[M_VX], v[M_VY]
        c, s = o.item(O_COS), o.item(O_SIN)
        dx, dy = v[M_X] - o.item(O_X), v[M_Y] - o.item(O_Y)
        vx, vy = v[M_VX], v[M_VY]
        return c * dx + s * dy, -s * dx + c * dy, c * vx + s * vy, -s * vx + c * vy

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
            self._origin[:] = (m.x, m.y, m.z, m.psi, math.cos(m.psi), math.sin(m.psi))
            zero_position(self.setpoint)
        self.mode = new

    # ---- one inner-loop period
    def step(self, m: Measurement) -> list[float]:
        self._m[:] = (m.x, m.y, m.z, m.vx, m.vy, m.vz, m.phi, m.theta, m.psi, m.dphi, m.dtheta, m.dpsi)
        return self.step_state(self._m, m.w_r)

    def step_state(self, v: np.ndarray, w_r: float = 0.0) -> list[float]:
        """`step` on a measurement vector in MEASURED order (a plant's state is one), without making a
        Measurement (but at an ORIENT's end, for the new frame's origin)."""
        if v.shape != (12,):
            raise ValueError(f"a measurement vector has the 12 entries of MEASURED, got shape {v.shape}")
        prm = self.p
        sp = self.setpoint
        if self.mode == Mode.ORIENT and orient_done(wrap_angle(v.item(M_PSI) - sp.heading), v.item(M_DPSI),
                                                    *self._orient_tol):
            self.set_mode(Mode.HOVER, Measurement.from_vec(v.tolist(), w_r))
        if self.tick % prm.outer_ratio == 0:
            if self.mode == Mode.ORIENT:
                self.ref = AttitudeRef()
            elif sp.attitude is not None:  # an attitude setpoint replaces (5)-(6): held to the next
                self.ref = AttitudeRef(phi=sp.attitude[0], theta=sp.attitude[1])
            else:
                a = v.tolist()
                x, y, vx, vy = self._frame_xy(a)
                self.ref = outer_loop(
                    x, y, vx, vy, a[M_PHI], a[M_THETA], a[M_DPHI], a[M_DTHETA], sp.x, sp.y, prm.K1, prm.K2,
                    prm.asin_clip, prm.g, sp.vx if self.mode == Mode.FLY else None,
                )
            r = self.ref
            self._refv[:] = (r.phi, r.dphi, r.ddphi, r.theta, r.dtheta, r.ddtheta)
            self._ref_age = 0.0
        if self._consts_of is not prm:  # a new law (set_law) or parameters: the kernel's constants follow
            self._consts, self._flags = constants(prm)
            self._consts_of = prm
            self._lam = np.array(prm.lam, dtype=np.float64)
        self._flags[F_LEARN] = self.learning_on
        b = self.bank
        _inner(v, w_r, self._refv, self._ref_age, prm.ref_hold == "extrapolate", self.mode == Mode.ORIENT,
               self._origin, sp.z, sp.heading, prm.orient_yaw_step, self._lam, self._ref_now, self._sig,
               b.idx, b.n_in, b.inv_w, b.offsets, b.tags, b.shared, b.alloc, b.n_alloc, b.w, b.p, b.slots,
               b.gam, b.q, self._zv, self._consts, self._flags, self._cv, self._tauv, self._uv)
        self.tick += 1
        self._ref_age += self.dt
        return self._uv.tolist()  # type: ignore[no-any-return]

    # ---- reporting
    def max_abs_w(self) -> list[float]:
        self.bank.max_abs(self._wmax, self._pmax)
        return self._wmax.tolist()  # type: ignore[no-any-return]

    def max_abs_p(self) -> list[float]:
        self.bank.max_abs(self._wmax, self._pmax)
        return self._pmax.tolist()  # type: ignore[no-any-return]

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
        b = self.bank
        _trace_into(row, self._ref_now, self._uv, self._zv, self._cv, b.w, b.p, b.alloc, b.n_alloc,
                    self._wmax, self._pmax)
