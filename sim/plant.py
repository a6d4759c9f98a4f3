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

from sim.disturbance import Disturbance, Payload
from sim.mixer import rotor_speeds_sq
from sim.params import QuadParams

# state layout
X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, P, Q, R = range(12)
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")


@njit(cache=True)
def _deriv(s: np.ndarray, t: float, w2: np.ndarray, prm: np.ndarray, dist: np.ndarray) -> np.ndarray:
    b, d, jx, jy, jz, jr, m, arm, g = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6], prm[7], prm[8]
    u1 = w2[0] + w2[1] + w2[2] + w2[3]
    u2 = w2[3] - w2[1]
    u3 = w2[2] - w2[0]
    u4 = w2[0] - w2[1] + w2[2] - w2[3]
    wr = -np.sqrt(w2[0]) + np.sqrt(w2[1]) - np.sqrt(w2[2]) + np.sqrt(w2[3])
    dd = dist[0] + dist[1] * np.sin(dist[2] * t)
    ph, th, ps = s[6], s[7], s[8]
    p, q, r = s[9], s[10], s[11]
    f = b / m * u1
    ax_b = -np.sin(th) * np.cos(ph) * f  # (35)
    ay_b = np.sin(ph) * f  # (36)
    cps, sps = np.cos(ps), np.sin(ps)
    out = np.empty(12)
    out[0] = s[3]
    out[1] = s[4]
    out[2] = s[5]
    out[3] = cps * ax_b - sps * ay_b
    out[4] = sps * ax_b + cps * ay_b
    out[5] = -g + np.cos(th) * np.cos(ph) * f - dist[3] * dd  # (37) with d1
    kd = dist[10]
    if kd != 0.0:  # quadratic drag in the moving air (not in the paper's model: zero in its runs)
        rx, ry, rz = dist[7] - s[3], dist[8] - s[4], dist[9] - s[5]
        k = kd * np.sqrt(rx * rx + ry * ry + rz * rz) / m
        out[3] += k * rx
        out[4] += k * ry
        out[5] += k * rz
    out[6] = p
    out[7] = q
    out[8] = r
    out[9] = (jy - jz) / jx * q * r - jr / jx * q * wr + arm * b / jx * u2 - dist[4] * dd  # (44)
    out[10] = (jz - jx) / jy * p * r + jr / jy * p * wr + arm * b / jy * u3 - dist[5] * dd  # (45)
    out[11] = (jx - jy) / jz * p * q + d / jz * u4 - dist[6] * dd  # (46)
    return out


@njit(cache=True)
def rk4_steps(
    s: np.ndarray, t: float, w2: np.ndarray, prm: np.ndarray, dist: np.ndarray, dt: float, n: int
) -> np.ndarray:
    """n RK4 steps of dt from (s, t) with W^2 held: the zero-order hold of one control period."""
    x = s.copy()
    for i in range(n):
        ti = t + i * dt
        k1 = _deriv(x, ti, w2, prm, dist)
        k2 = _deriv(x + 0.5 * dt * k1, ti + 0.5 * dt, w2, prm, dist)
        k3 = _deriv(x + 0.5 * dt * k2, ti + 0.5 * dt, w2, prm, dist)
        k4 = _deriv(x + dt * k3, ti + dt, w2, prm, dist)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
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
        self._prm = self.params.as_array()
        self._dist = self.disturbance.as_array()
        self._payload_applied = False
        self.w2 = np.zeros(4)

    @property
    def mass(self) -> float:
        return float(self._prm[6])

    def rotor_speeds_sq(self, u: np.ndarray) -> np.ndarray:
        """The mixer inverse (42) with this airframe's clip."""
        return rotor_speeds_sq(float(u[0]), float(u[1]), float(u[2]), float(u[3]), self.params.w_max)

    def command_u(self, u: np.ndarray) -> None:
        self.w2 = self.rotor_speeds_sq(u)

    def command_w2(self, w2: np.ndarray) -> None:
        self.w2 = np.asarray(w2, dtype=np.float64).copy()

    def step(self, n: int = 1) -> np.ndarray:
        """Integrate n physics steps with the held command; apply the payload when its time comes."""
        if not self._payload_applied and self.payload.mass_kg != 0.0:
            t_end = self.t + n * self.dt
            if t_end > self.payload.t_s:
                k = max(0, round((self.payload.t_s - self.t) / self.dt))
                if k > 0:
                    self.x = rk4_steps(self.x, self.t, self.w2, self._prm, self._dist, self.dt, k)
                    self.t += k * self.dt
                    n -= k
                self._prm[6] = self.params.m + self.payload.mass_kg
                self._payload_applied = True
        if n > 0:
            self.x = rk4_steps(self.x, self.t, self.w2, self._prm, self._dist, self.dt, n)
            self.t += n * self.dt
        return self.x

    def derivative(self) -> np.ndarray:
        """The state derivative now (for tests and for accelerations the sensors will need)."""
        return _deriv(self.x, self.t, self.w2, self._prm, self._dist)
