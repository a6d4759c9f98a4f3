"""A physical wind: mean speed and direction, a sinusoidal gust, Dryden turbulence, moving with a time
constant when changed. It acts on the airframe as quadratic drag, F = kd |v_air - v| (v_air - v).

The paper's model has no drag; this is the sim's addition for a wind that blows rather than the paper's
abstract d_i(t). kd = 1/2 rho Cd A with A ~ 0.05 m^2 of frontal area and Cd ~ 1 for the frame and rotors
gives 0.03 N/(m/s)^2: a 5 m/s wind pushes with 0.75 N, a tilt of about 0.1 rad to hold.

Turbulence: each component a first-order Gauss-Markov process with standard deviation `turb` and the
time constant L / V of the Dryden model's low-altitude length scale (L = 30 m, V the mean speed, at least
1 m/s). Directions are meteorological: the direction the wind blows from, clockwise from north.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mavdialect import ned

DRAG_N_PER_MPS2 = 0.03
DRYDEN_L_M = 30.0
LIMITS = {"speed": (0.0, 30.0), "direction": (0.0, 360.0), "gust": (0.0, 15.0), "gust_hz": (0.0, 5.0),
          "turb": (0.0, 10.0), "tc": (0.0, 600.0)}


@dataclass(frozen=True)
class WindSetting:
    speed: float = 0.0  # m/s, mean
    direction: float = 0.0  # deg, blowing from, clockwise from north
    gust: float = 0.0  # m/s, amplitude of the sinusoidal gust along the mean direction
    gust_hz: float = 0.0
    turb: float = 0.0  # m/s, Dryden intensity per component
    tc: float = 0.0  # s, time constant of the change to this setting

    def check(self) -> str | None:
        """None if every value is finite and in its range; else which one is not."""
        for name, (lo, hi) in LIMITS.items():
            v = getattr(self, name)
            if not math.isfinite(v):
                return f"wind {name} must be a finite number, got {v}"
            if not lo <= v <= hi:
                return f"wind {name} = {v:g} is outside {lo:g} .. {hi:g}"
        return None

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


class Wind:
    """The wind's state; `velocity(t)` in the paper's frame (X0 north, Y0 west, Z0 up), stepped per call."""

    def __init__(self, seed: int = 0, drag: float = DRAG_N_PER_MPS2) -> None:
        self.setting = WindSetting()
        self.drag = drag
        self._mean = np.zeros(2)  # north, east of the mean wind now (it moves toward the target)
        self._turb = np.zeros(3)
        self._rng = np.random.default_rng(seed)
        self._t = 0.0
        self._calm: WindSetting | None = None  # the setting whose still air `_calm_v` is
        self._calm_v = (0.0, 0.0, 0.0)

    def set(self, s: WindSetting) -> None:
        why = s.check()
        if why:
            raise ValueError(why)
        self.setting = s

    @property
    def still(self) -> bool:
        """Still air, settled: every later `velocity` gives the last one, until a new setting."""
        return self.setting is self._calm

    def velocity(self, t: float) -> tuple[float, float, float]:
        s = self.setting
        if s is self._calm:  # still air, settled: the same velocity, the same object (`Bench.tick`)
            self._t = t
            return self._calm_v
        before = self._mean.tobytes()
        v = self._step(t)
        # calm and settled: no wind, no turbulence, the mean at zero and left there by this step (at zero
        # it stays, bit for bit, whatever the step length), so every later step gives this velocity
        settled = s.speed == 0.0 and s.turb == 0.0 and not self._mean.any() and not self._turb.any() \
            and self._mean.tobytes() == before
        self._calm, self._calm_v = (s, v) if settled else (None, v)
        return v

    def _step(self, t: float) -> tuple[float, float, float]:
        s = self.setting
        h = max(0.0, t - self._t)
        self._t = t
        tn, te = ned.wind_velocity_ned(s.speed, s.direction)
        if s.tc > 0.0 and h > 0.0:
            a = math.exp(-h / s.tc)
            self._mean = a * self._mean + (1.0 - a) * np.array([tn, te])
        elif s.tc == 0.0:
            self._mean = np.array([tn, te])
        n, e = float(self._mean[0]), float(self._mean[1])
        if s.gust > 0.0 and s.speed > 0.0:
            g = s.gust * math.sin(2.0 * math.pi * s.gust_hz * t)
            un, ue = ned.wind_velocity_ned(1.0, s.direction)
            n, e = n + g * un, e + g * ue
        if s.turb > 0.0 and h > 0.0:
            tau = DRYDEN_L_M / max(1.0, s.speed)
            a = math.exp(-h / tau)
            self._turb = a * self._turb + s.turb * math.sqrt(1.0 - a * a) * self._rng.standard_normal(3)
        elif s.turb == 0.0:
            self._turb[:] = 0.0
        n, e, d = n + self._turb[0], e + self._turb[1], float(self._turb[2])
        return ned.from_ned(n, e, d)
