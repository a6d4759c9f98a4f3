"""What a sim run starts from: the airframe, the disturbance, the sensors, the initial state.

The in-process firmware engine and the sim process build their vehicle here, so the same options give
the same flight whichever way it runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.disturbance import Disturbance, Payload
from sim.esc import EscParams
from sim.params import QuadParams
from sim.sensors import SensorParams
from sim.vehicle import Vehicle


@dataclass(frozen=True)
class Scenario:
    """The paper's start: held at pitch theta0 for `boot_s`, rotors at the hover speed, then released."""

    quad: QuadParams = field(default_factory=QuadParams)
    disturbance: Disturbance = field(default_factory=Disturbance)
    payload: Payload = field(default_factory=Payload)
    sensors: str = "ideal"  # "ideal" or "real"
    theta0: float = 0.1
    seed: int = 0
    dt: float = 1e-3
    boot_s: float = 2.0

    def __post_init__(self) -> None:
        if self.sensors not in ("ideal", "real"):
            raise ValueError(f"sensors must be 'ideal' or 'real', not {self.sensors!r}")
        if not (self.boot_s >= 0.0 and np.isfinite(self.boot_s)):
            raise ValueError(f"boot time must be >= 0 s, got {self.boot_s}")

    def sensor_params(self) -> SensorParams:
        return SensorParams.ideal() if self.sensors == "ideal" else SensorParams()

    def build(self) -> Vehicle:
        """The vehicle at its initial state, the ESCs commanded to the hover speed."""
        qp = self.quad
        x0 = np.zeros(12)
        x0[7] = self.theta0
        esc = EscParams()
        v = Vehicle(qp, self.disturbance, self.payload, self.sensor_params(), esc, dt=self.dt, x0=x0,
                    seed=self.seed, w0=qp.hover_speed)
        v.set_pulses([esc.pulse_for_speed(qp.hover_speed, v.battery_voltage)] * 4, 0.0)
        return v
