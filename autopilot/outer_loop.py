"""The outer loop (5)-(6) and the flying law (40), with analytic derivatives of phi_d and theta_d.

The derivatives need X0'', Y0'' (and their rates for the second derivatives). The paper avoids b/m: so do
we, with the near-hover estimate that thrust balances weight, b u1 / m = g / (cos phi cos theta), which
turns (35)-(36) into X0'' = -g tan(theta), Y0'' = g tan(phi) / cos(theta). Angular accelerations are
taken as zero in those rates. The asin argument is clipped; where it is clipped the derivatives are zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class AttitudeRef:
    """Desired roll and pitch with first and second time derivatives."""

    phi: float = 0.0
    dphi: float = 0.0
    ddphi: float = 0.0
    theta: float = 0.0
    dtheta: float = 0.0
    ddtheta: float = 0.0

    def at(self, dt: float) -> AttitudeRef:
        """Second-order Taylor extrapolation dt seconds ahead (between 5 Hz updates)."""
        return AttitudeRef(
            self.phi + self.dphi * dt + 0.5 * self.ddphi * dt * dt,
            self.dphi + self.ddphi * dt,
            self.ddphi,
            self.theta + self.dtheta * dt + 0.5 * self.ddtheta * dt * dt,
            self.dtheta + self.ddtheta * dt,
            self.ddtheta,
        )


def _asin_with_rates(a: float, da: float, dda: float, clip: float) -> tuple[float, float, float]:
    if a > clip:
        return math.asin(clip), 0.0, 0.0
    if a < -clip:
        return -math.asin(clip), 0.0, 0.0
    c = 1.0 - a * a
    r = 1.0 / math.sqrt(c)
    return math.asin(a), da * r, dda * r + a * da * da * r / c


def accel_estimate(
    phi: float, theta: float, dphi: float, dtheta: float, g: float
) -> tuple[float, float, float, float]:
    """Near-hover X0'', Y0'' and their rates from the attitude alone (no b, no m)."""
    ct = math.cos(theta)
    cp2 = math.cos(phi) ** 2
    ax = -g * math.tan(theta)
    ay = g * math.tan(phi) / ct
    jx = -g * dtheta / (ct * ct)
    jy = g * (dphi / (cp2 * ct) + math.tan(phi) * math.sin(theta) * dtheta / (ct * ct))
    return ax, ay, jx, jy


def outer_loop(
    x: float, y: float, vx: float, vy: float,
    phi: float, theta: float, dphi: float, dtheta: float,
    xd: float, yd: float, K1: float, K2: float, clip: float, g: float,
    vxd: float | None = None,
) -> AttitudeRef:
    """Hovering (5)-(6) at (xd, yd); with `vxd` given, flying (40) forward at vxd with (5) holding yd."""
    ax, ay, jx, jy = accel_estimate(phi, theta, dphi, dtheta, g)
    # (5): phi_d = asin(K1 (Yd - Y0) - K2 Y0')
    a = K1 * (yd - y) - K2 * vy
    da = -K1 * vy - K2 * ay
    dda = -K1 * ay - K2 * jy
    ph, dph, ddph = _asin_with_rates(a, da, dda, clip)
    # (6) / (40): theta_d = -asin(n / cos(phi))
    if vxd is None:
        n = K1 * (xd - x) - K2 * vx
        dn = -K1 * vx - K2 * ax
        ddn = -K1 * ax - K2 * jx
    else:
        n = K2 * (vxd - vx)
        dn = -K2 * ax
        ddn = -K2 * jx
    c = math.cos(phi)
    s = 1.0 / c
    ds = math.sin(phi) * dphi * s * s  # d/dt (1 / cos phi), phi'' taken as zero
    dds = dphi * dphi * s * (2.0 * math.tan(phi) ** 2 + 1.0)
    b = n * s
    db = dn * s + n * ds
    ddb = ddn * s + 2.0 * dn * ds + n * dds
    th, dth, ddth = _asin_with_rates(b, db, ddb, clip)
    return AttitudeRef(ph, dph, ddph, -th, -dth, -ddth)
