"""The plant: the quadrotor of Coza et al. 2011 (Table 1), its rotors and the disturbances that hit it.

The sim is the time master; it knows nothing of controllers. Public surface: `QuadParams`,
`Disturbance`, `Payload`, `Plant`, and the mixer `rotor_speeds_sq` / `controls_from_speeds_sq`; the
sensors (`sim.sensors`), ESC + motors (`sim.esc`), battery (`sim.battery`) and the `Vehicle` that puts
them together for the lockstep harness (`sim.vehicle`).
"""

from sim.battery import Battery, BatteryParams, ocv_per_cell
from sim.disturbance import Disturbance, Payload
from sim.esc import EscParams, current_draw, motor_update, steady_speed
from sim.mixer import controls_from_speeds_sq, rotor_speeds_sq
from sim.params import QuadParams
from sim.plant import STATE_NAMES, Plant
from sim.sensors import (
    ADC_CHANNELS,
    Accel,
    AccelParams,
    DividerParams,
    Fix,
    FixParams,
    Gyro,
    GyroParams,
    PositionFix,
    SensorParams,
    specific_force,
)
from sim.vehicle import Vehicle

__all__ = [
    "ADC_CHANNELS",
    "STATE_NAMES",
    "Accel",
    "AccelParams",
    "Battery",
    "BatteryParams",
    "Disturbance",
    "DividerParams",
    "EscParams",
    "Fix",
    "FixParams",
    "Gyro",
    "GyroParams",
    "Payload",
    "Plant",
    "PositionFix",
    "QuadParams",
    "SensorParams",
    "Vehicle",
    "controls_from_speeds_sq",
    "current_draw",
    "motor_update",
    "ocv_per_cell",
    "rotor_speeds_sq",
    "specific_force",
    "steady_speed",
]
