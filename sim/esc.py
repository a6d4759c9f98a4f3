"""ESC + motor: from the firmware's pulse width to rotor speed, and the current the four of them draw.

Chain: pulse width -> throttle tau = clip((pw - pw_min) / (pw_max - pw_min), 0, 1) -> motor voltage
tau V_batt -> steady speed W_ss = Km tau V_batt (the paper's eq. (4), W_i = Km V_i) -> first-order lag
dW/dt = (W_ss - W) / tau_m. The lag is integrated exactly over a physics step with W_ss held; the plant
gets the step mean of W^2 (also exact), so a motor spinning up feeds the rigid body its true average thrust.

Current: the rotor's aerodynamic shaft power is its drag torque times speed, d W^2 * W (d the drag factor of
Table 1), through an ESC + motor efficiency eta, plus the avionics' constant draw:
I = sum_i d W_i^3 / (eta V_batt) + I_avionics. The inertial power of spinning up is neglected (Jr W W' is
small against d W^3 at hover speeds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from numba import njit


@dataclass(frozen=True)
class EscParams:
    """ESC and motor figures; defaults put hover (202 rad/s) near 60 % throttle on a 3S pack."""

    pulse_min_us: float = 1000.0  # zero throttle (1000-2000 us is zero to full: hobby ESCs' range)
    pulse_max_us: float = 2000.0  # full throttle
    km_rad_s_per_v: float = 30.0  # eq. (4): steady rotor speed per motor volt, rad/s/V
    tau_m_s: float = 0.015  # motor + rotor time constant, s (small outrunners: 10-25 ms)
    eta: float = 0.7  # ESC x motor efficiency from battery power to shaft power
    i_avionics_a: float = 0.3  # board, radio, sensors, A

    def __post_init__(self) -> None:
        if not (math.isfinite(self.pulse_min_us) and math.isfinite(self.pulse_max_us)):
            raise ValueError("ESC pulse limits must be finite")
        if self.pulse_max_us <= self.pulse_min_us:
            raise ValueError(
                f"need pulse_max_us > pulse_min_us, got {self.pulse_min_us}..{self.pulse_max_us} us")
        if not self.km_rad_s_per_v > 0.0:
            raise ValueError(f"motor constant must be positive, got {self.km_rad_s_per_v}")
        if not self.tau_m_s > 0.0:
            raise ValueError(f"motor time constant must be positive, got {self.tau_m_s} s")
        if not 0.0 < self.eta <= 1.0:
            raise ValueError(f"efficiency must be in (0, 1], got {self.eta}")
        if not self.i_avionics_a >= 0.0:
            raise ValueError(f"avionics current must be >= 0, got {self.i_avionics_a} A")

    def throttle(self, pulse_us: float) -> float:
        """tau = clip((pw - pw_min) / (pw_max - pw_min), 0, 1)."""
        return self.throttles((pulse_us,))[0]

    def throttles(self, pulses_us: Sequence[float]) -> list[float]:
        """`throttle` of each pulse (the four ESCs' in one call)."""
        lo, span = self.pulse_min_us, self.pulse_max_us - self.pulse_min_us
        return [min(1.0, max(0.0, (p - lo) / span)) for p in pulses_us]

    def pulse_for_speed(self, w: float, v_batt: float) -> float:
        """The pulse width whose steady speed at v_batt is w (for trimming tests and hover starts)."""
        span = self.pulse_max_us - self.pulse_min_us
        return self.pulse_min_us + span * w / (self.km_rad_s_per_v * v_batt)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def steady_speed(throttle: float, v_batt: float, km: float, w_max: float = 0.0) -> float:
    """W_ss = Km tau V_batt, capped at w_max when the airframe has a cap (w_max > 0)."""
    return float(w_steady(float(throttle), float(v_batt), float(km), float(w_max)))


def lag_coeffs(dt: float, tau_m: float) -> tuple[float, float, float]:
    """Per-step constants of the exact lag: a = exp(-dt/tau), and the means over the step of
    exp(-t/tau) and exp(-2t/tau), which give the step mean of W^2."""
    h = dt / tau_m
    a = math.exp(-h)
    c1 = -math.expm1(-h) / h
    c2 = -math.expm1(-2.0 * h) / (2.0 * h)
    return a, c1, c2


def motor_update(w: float, w_ss: float, dt: float, tau_m: float) -> tuple[float, float]:
    """One exact step of dW/dt = (W_ss - W) / tau_m: (W after dt, mean of W^2 over the step)."""
    a, c1, c2 = lag_coeffs(dt, tau_m)
    wn, w2 = lag_step(float(w), float(w_ss), a, c1, c2)
    return float(wn), float(w2)


def current_draw(speeds: Sequence[float], v_batt: float, d: float, eta: float, i_avionics: float) -> float:
    """I = sum_i d W_i^3 / (eta V_batt) + I_avionics."""
    return sum(d * w * w * w for w in speeds) / (eta * v_batt) + i_avionics


@njit(cache=True)
def w_steady(thr: float, v: float, km: float, w_max: float) -> float:
    w = km * thr * v
    if w < 0.0:
        w = 0.0
    if w_max > 0.0 and w > w_max:
        w = w_max
    return w


@njit(cache=True)
def lag_step(w: float, w_ss: float, a: float, c1: float, c2: float) -> tuple[float, float]:
    """W(t) = W_ss + D exp(-t/tau), D = W - W_ss: end value and step mean of W^2."""
    dlt = w - w_ss
    return w_ss + dlt * a, w_ss * w_ss + 2.0 * w_ss * dlt * c1 + dlt * dlt * c2
