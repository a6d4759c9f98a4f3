"""The paper's adaptive fuzzy (CMAC) controller in floating point: pure, deterministic, I/O-free.

This is the reference the fixed-point firmware must agree with.
"""

from autopilot.cmac import Cmac, spline
from autopilot.controller import FLY, HOVER, ORIENT, Controller, Measurement, Setpoint
from autopilot.outer_loop import AttitudeRef, outer_loop
from autopilot.params import DEFAULT_PRESET, PRESETS, ControllerParams, preset

__all__ = [
    "DEFAULT_PRESET",
    "FLY",
    "HOVER",
    "ORIENT",
    "PRESETS",
    "AttitudeRef",
    "Cmac",
    "Controller",
    "ControllerParams",
    "Measurement",
    "Setpoint",
    "outer_loop",
    "preset",
    "spline",
]
