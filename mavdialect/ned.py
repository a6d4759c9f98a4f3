"""The one conversion between the paper's frame (inside sim, autopilot, firmware) and NED / FRD (the wire).

The paper's world frame has Z0 up; X0 is north, so a right-handed Y0 is west. Its angles, read off the
plant (35)-(36) and (43)-(46): positive roll phi accelerates toward +Y0 (west), positive pitch theta toward
-X0 (south), and yaw psi turns counter-clockwise seen from above. In NED and the FRD body frame, positive
roll (right side down) accelerates east, positive pitch (nose up) south, and yaw turns clockwise. Hence

    north = X0, east = -Y0, down = -Z0;  roll = -phi, pitch = theta, yaw = -psi;
    p = -dphi, q = dtheta, r = -dpsi.

At small angles this is exact for the Euler rates the paper uses as body rates.
"""

from __future__ import annotations

import math

TURN_RAD = 2.0 * math.pi  # one turn: the largest yaw, either way, a field may carry (`is_yaw`)
F32_EPS = 2.0 ** -23  # float32's relative rounding: a float32 field's one turn (6.2831855) is one turn


def to_ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    """A position or velocity in the paper's frame as north, east, down."""
    return x, -y, -z


def from_ned(n: float, e: float, d: float) -> tuple[float, float, float]:
    """North, east, down as the paper's X0, Y0, Z0."""
    return n, -e, -d


def attitude_to_ned(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """The paper's roll, pitch, yaw (or their rates) as NED roll, pitch, yaw (or FRD p, q, r)."""
    return -phi, theta, -psi


def attitude_from_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    return -roll, pitch, -yaw


def yaw_to_ned(psi: float) -> float:
    """A heading: the paper's psi as NED yaw in (-pi, pi]."""
    return wrap_pi(-psi)


def yaw_from_ned(yaw: float) -> float:
    return wrap_pi(-yaw)


def is_yaw(yaw: float, turn: float = TURN_RAD) -> bool:
    """A yaw a field may carry: finite and within one turn either way (`turn`: 360.0 for a field in
    degrees). Past it a number is no heading a client means (3.4e38 is float32's largest, not a direction),
    and wrapping it would fly an arbitrary one, so it is refused."""
    return math.isfinite(yaw) and abs(yaw) <= turn * (1.0 + F32_EPS)


def wrap_pi(a: float) -> float:
    """a in (-pi, pi]; unchanged (bit for bit) if it is there already; NaN for a non-finite angle (no
    heading is infinite: the caller refuses it as it refuses any NaN)."""
    if -math.pi < a <= math.pi:
        return a
    if not math.isfinite(a):
        return math.nan
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def wind_velocity_ned(speed: float, from_deg: float) -> tuple[float, float]:
    """The air's velocity (north, east) for a wind of `speed` blowing from `from_deg` (clockwise from north),
    as meteorologists and ArduPilot's SIM_WIND_DIR give it: a north wind (0 deg) moves the air south."""
    a = math.radians(from_deg)
    return -speed * math.cos(a), -speed * math.sin(a)
