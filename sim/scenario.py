"""What a sim run starts from: the airframe, the disturbance, the sensors, the initial state.

The in-process firmware engine and the sim process build their vehicle here, so the same options give
the same flight whichever way it runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavdialect import ned
from sim.disturbance import Disturbance, Payload
from sim.esc import EscParams
from sim.params import QuadParams
from sim.sensors import SensorParams
from sim.vehicle import Vehicle

SENSOR_MODES = ("ideal", "real")  # SensorParams.ideal() (no noise, no bias), or the parts' own figures


@dataclass(frozen=True)
class Scenario:
    """Where a flight starts. "air": the paper's start, held at pitch theta0 for `boot_s` with the rotors
    at the hover speed, then released. "ground": at rest on the ground at the origin, rotors stopped, with
    ground contact for the whole flight (take off, land); `boot_s` and theta0 do not apply."""

    quad: QuadParams = field(default_factory=QuadParams)
    disturbance: Disturbance = field(default_factory=Disturbance)
    payload: Payload = field(default_factory=Payload)
    sensors: str = "ideal"  # one of SENSOR_MODES
    theta0: float = 0.1
    seed: int = 0
    dt: float = 1e-3
    boot_s: float = 2.0
    start: str = "air"
    noise_scale: float = 1.0  # every sensor noise figure times this (real sensors)
    heading_deg: float = 0.0  # the heading it starts at, clockwise from north (a home's HDG)

    def __post_init__(self) -> None:
        if self.start not in ("air", "ground"):
            raise ValueError(f"start must be 'air' or 'ground', not {self.start!r}")
        if self.sensors not in SENSOR_MODES:
            raise ValueError(f"sensors must be one of {', '.join(SENSOR_MODES)}, not {self.sensors!r}")
        if not (self.boot_s >= 0.0 and np.isfinite(self.boot_s)):
            raise ValueError(f"boot time must be >= 0 s, got {self.boot_s}")
        if not (self.noise_scale >= 0.0 and np.isfinite(self.noise_scale)):
            raise ValueError(f"the noise scale must be a finite number >= 0, got {self.noise_scale}")
        if not (np.isfinite(self.heading_deg) and 0.0 <= self.heading_deg <= 360.0):
            raise ValueError(f"the heading must be 0 .. 360 deg, got {self.heading_deg}")

    def sensor_params(self) -> SensorParams:
        if self.sensors == "ideal":
            return SensorParams.ideal()
        return SensorParams() if self.noise_scale == 1.0 else SensorParams().noise_scaled(self.noise_scale)

    @property
    def hold_s(self) -> float:
        """How long the sim holds the aircraft still before the release."""
        return self.boot_s if self.start == "air" else 0.0

    def build(self) -> Vehicle:
        """The vehicle at its initial state: in the air with the ESCs at the hover speed, or on the ground
        with them at the minimum pulse."""
        qp = self.quad
        esc = EscParams()
        x0 = np.zeros(12)
        if self.heading_deg:  # (psi stays +0.0 facing north: -0.0 would move the last bits of a flight)
            x0[8] = ned.yaw_from_ned(math.radians(self.heading_deg))  # psi: the paper's yaw, NED's negated
        if self.start == "ground":
            v = Vehicle(qp, self.disturbance, self.payload, self.sensor_params(), esc, dt=self.dt,
                        x0=None if self.heading_deg == 0.0 else x0, seed=self.seed, ground=True)
            v.set_pulses([esc.pulse_min_us] * 4, 0.0)
            return v
        x0[7] = self.theta0
        v = Vehicle(qp, self.disturbance, self.payload, self.sensor_params(), esc, dt=self.dt, x0=x0,
                    seed=self.seed, w0=qp.hover_speed)
        v.set_pulses([esc.pulse_for_speed(qp.hover_speed, v.battery_voltage)] * 4, 0.0)
        return v
