"""The 6-DOF plant: eqs. (1)-(3), (31)-(37), (43)-(46), integrated by fixed-step RK4.

Internally the paper's frame: world Z0 up, roll/pitch/yaw as in Fig. 2, Euler rates used as body rates
(the paper's quasi-static model). The horizontal thrust of (35)-(36) is rotated by the yaw angle, which
reduces exactly to the paper's equations at psi = 0 (the paper assumes small yaw) and keeps the plant
honest when the orientation mode turns the aircraft. The controls are the rotors' W^2, held constant over
a control period (zero-order hold); the disturbance d_i(t) is evaluated continuously.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sim.disturbance import AIR, D_D1, D_D2, D_DRAG, D_GAIN, D_OMEGA, Disturbance, Payload
from sim.mixer import mix_into, rotor_speeds_sq
from sim.params import P_B, P_D, P_G, P_JR, P_JX, P_JY, P_JZ, P_L, P_M, QuadParams

# state layout
X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, P, Q, R = range(12)
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")
TRACE_STATE = (X, Y, Z, PHI, THETA, PSI)  # what a trace row records of the state, after its time
TRACE_STATE_NAMES = tuple(STATE_NAMES[i] for i in TRACE_STATE)

ANGLE_LIMIT = 1.2  # rad: past this roll or pitch the B(phi, theta) of (7) is near singular
# a numerical bound, not a fence: kilometres past any flight of a battery of minutes (the fence is the
# firmware's, FENCE_ENABLE and the FENCE_* parameters; the sim does not know it)
POSITION_LIMIT = 50_000.0  # m from the origin along any axis
# a touchdown that wrecks the airframe (the paper's aluminium frame is "strong enough to survive rough
# landings"; it gives no figures, so these are a small quadrotor's): faster than CRASH_MPS, a drop from
# about 0.46 m, down or along the ground; or tilted past CRASH_TILT, where a rotor disc about 0.36 m
# from the centre (L 0.232 m and a 10-inch propeller's 0.127 m) on legs about 0.17 m tall strikes first
CRASH_MPS = 3.0
CRASH_TILT = 0.5  # rad


@njit(cache=True)
def lost(s: np.ndarray) -> bool:
    """The aircraft is lost: a state not finite, a roll or pitch past ANGLE_LIMIT, or a position past
    POSITION_LIMIT. A crash on the ground is lost too, found where the ground is (`crash`, in
    sim/vehicle_kernel.py; `sim.vehicle.Vehicle.lost` asks both). The run stops there, cleanly.
    (Compiled: every frame of a run asks.)"""
    for i in range(s.shape[0]):
        if not np.isfinite(s[i]):
            return True
    return bool(abs(s[PHI]) > ANGLE_LIMIT or abs(s[THETA]) > ANGLE_LIMIT or abs(s[X]) > POSITION_LIMIT
                or abs(s[Y]) > POSITION_LIMIT or abs(s[Z]) > POSITION_LIMIT)


@njit(cache=True)
def crash(s: np.ndarray) -> bool:
    """A touchdown in state `s` (at the ground's contact) wrecks the airframe: faster than CRASH_MPS or
    tilted past CRASH_TILT."""
    v2 = s[VX] * s[VX] + s[VY] * s[VY] + s[VZ] * s[VZ]
    return bool(v2 > CRASH_MPS * CRASH_MPS or abs(s[PHI]) > CRASH_TILT or abs(s[THETA]) > CRASH_TILT)


@njit(cache=True)
def state_derivative(s: np.ndarray, t: float, w2: np.ndarray, prm: np.ndarray,
                     dist: np.ndarray) -> np.ndarray:
    out = np.empty(12)
    derivative_into(s, t, w2, prm, dist, out)
    return out


@njit(cache=True)
def derivative_into(s: np.ndarray, t: float, w2: np.ndarray, prm: np.ndarray, dist: np.ndarray,
                    out: np.ndarray) -> None:
    """The state derivative into `out` (the integrators' hot path: no array made per call)."""
    b, d, jx, jy, jz, jr = prm[P_B], prm[P_D], prm[P_JX], prm[P_JY], prm[P_JZ], prm[P_JR]
    m, arm, g = prm[P_M], prm[P_L], prm[P_G]
    u1 = w2[0] + w2[1] + w2[2] + w2[3]
    u2 = w2[3] - w2[1]
    u3 = w2[2] - w2[0]
    u4 = w2[0] - w2[1] + w2[2] - w2[3]
    wr = -np.sqrt(w2[0]) + np.sqrt(w2[1]) - np.sqrt(w2[2]) + np.sqrt(w2[3])
    dd = dist[D_D1] + dist[D_D2] * np.sin(dist[D_OMEGA] * t)
    ph, th, ps = s[PHI], s[THETA], s[PSI]
    p, q, r = s[P], s[Q], s[R]
    f = b / m * u1
    ax_b = -np.sin(th) * np.cos(ph) * f  # (35)
    ay_b = np.sin(ph) * f  # (36)
    cps, sps = np.cos(ps), np.sin(ps)
    out[X] = s[VX]
    out[Y] = s[VY]
    out[Z] = s[VZ]
    out[VX] = cps * ax_b - sps * ay_b
    out[VY] = sps * ax_b + cps * ay_b
    out[VZ] = -g + np.cos(th) * np.cos(ph) * f - dist[D_GAIN] * dd  # (37) with d1
    kd = dist[D_DRAG]
    if kd != 0.0:  # quadratic drag in the moving air (not in the paper's model: zero in its runs)
        rx, ry, rz = dist[AIR] - s[VX], dist[AIR + 1] - s[VY], dist[AIR + 2] - s[VZ]
        k = kd * np.sqrt(rx * rx + ry * ry + rz * rz) / m
        out[VX] += k * rx
        out[VY] += k * ry
        out[VZ] += k * rz
    out[PHI] = p
    out[THETA] = q
    out[PSI] = r
    out[P] = (jy - jz) / jx * q * r - jr / jx * q * wr + arm * b / jx * u2 - dist[D_GAIN + 1] * dd  # (44)
    out[Q] = (jz - jx) / jy * p * r + jr / jy * p * wr + arm * b / jy * u3 - dist[D_GAIN + 2] * dd  # (45)
    out[R] = (jx - jy) / jz * p * q + d / jz * u4 - dist[D_GAIN + 3] * dd  # (46)


@njit(cache=True, inline="always")  # inlined where it is called: a call per step costs ~10%
def rk4_step(x: np.ndarray, t: float, w2: np.ndarray, prm: np.ndarray, dist: np.ndarray, dt: float,
             k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray, tmp: np.ndarray) -> None:
    """One RK4 step of dt from (x, t) with W^2 held, in place; the stages k1..k4 and the trial state tmp
    are the caller's scratch, so no array is made per step."""
    h2, h6 = 0.5 * dt, dt / 6.0
    derivative_into(x, t, w2, prm, dist, k1)
    for m in range(12):
        tmp[m] = x[m] + h2 * k1[m]
    derivative_into(tmp, t + h2, w2, prm, dist, k2)
    for m in range(12):
        tmp[m] = x[m] + h2 * k2[m]
    derivative_into(tmp, t + h2, w2, prm, dist, k3)
    for m in range(12):
        tmp[m] = x[m] + dt * k3[m]
    derivative_into(tmp, t + dt, w2, prm, dist, k4)
    for m in range(12):
        x[m] += h6 * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m])


@njit(cache=True)
def rk4_steps(
    s: np.ndarray, t: float, w2: np.ndarray, prm: np.ndarray, dist: np.ndarray, dt: float, n: int
) -> np.ndarray:
    """n RK4 steps of dt from (s, t) with W^2 held: the zero-order hold of one control period."""
    x = s.copy()
    k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    for i in range(n):
        rk4_step(x, t + i * dt, w2, prm, dist, dt, k1, k2, k3, k4, tmp)
    return x


class Plant:
    """The quadrotor: give it W^2 commands (or u), step it forward by whole physics steps."""

    def __init__(
        self,
        params: QuadParams | None = None,
        disturbance: Disturbance | None = None,
        payload: Payload | None = None,
        dt: float = 1e-3,
        x0: np.ndarray | None = None,
    ) -> None:
        if not (dt > 0.0 and np.isfinite(dt)):
            raise ValueError(f"physics step must be positive, got {dt}")
        self.params = params or QuadParams()
        self.disturbance = disturbance or Disturbance()
        self.payload = payload or Payload()
        self.dt = dt
        self.t = 0.0
        self.x = np.zeros(12) if x0 is None else np.asarray(x0, dtype=np.float64).copy()
        self.prm = self.params.as_array()
        self.dist = self.disturbance.as_array()
        self.payload_applied = False
        self.w2 = np.zeros(4)

    @property
    def mass(self) -> float:
        return float(self.prm[P_M])

    def rotor_speeds_sq(self, u: np.ndarray | list[float]) -> np.ndarray:
        """The mixer inverse (42) with this airframe's clip."""
        return rotor_speeds_sq(float(u[0]), float(u[1]), float(u[2]), float(u[3]), self.params.w_max)

    def pick_up_payload(self) -> None:
        """From now on the airframe carries the scenario's payload (the kernels read the mass from prm)."""
        self.prm[P_M] = self.params.m + self.payload.mass_kg
        self.payload_applied = True

    def command_u(self, u: np.ndarray | list[float]) -> float:
        """Hold W^2 for the controls u (the mixer and its clip); returns W_r of (3) for them."""
        self.w2 = np.empty(4)
        return float(mix_into(float(u[0]), float(u[1]), float(u[2]), float(u[3]), self.params.w_max, self.w2))

    def command_w2(self, w2: np.ndarray) -> None:
        self.w2 = np.asarray(w2, dtype=np.float64).copy()

    def step(self, n: int = 1) -> np.ndarray:
        """Integrate n physics steps with the held command; apply the payload when its time comes."""
        if not self.payload_applied and self.payload.mass_kg != 0.0:
            t_end = self.t + n * self.dt
            if t_end > self.payload.t_s:
                k = max(0, round((self.payload.t_s - self.t) / self.dt))
                if k > 0:
                    self.x = rk4_steps(self.x, self.t, self.w2, self.prm, self.dist, self.dt, k)
                    self.t += k * self.dt
                    n -= k
                self.pick_up_payload()
        if n > 0:
            self.x = rk4_steps(self.x, self.t, self.w2, self.prm, self.dist, self.dt, n)
            self.t += n * self.dt
        return self.x

    def derivative(self) -> np.ndarray:
        """The state derivative now (for tests and for accelerations the sensors will need)."""
        return state_derivative(self.x, self.t, self.w2, self.prm, self.dist)
