"""What a run is and what it yields, for both engines: `RunConfig` and its checks, the trace's columns,
and the summary.

The ideal engine (`quadsitl.engines.ideal`) and the firmware engine (`quadsitl.engines.firmware`) both
import this and nothing of each other. A trace row is the state (`sim.plant.TRACE_STATE`) after its time,
then what the controller writes (`autopilot.law.CONTROLLER_COLUMNS`), then, for the firmware engine, the
PWM duty registers and the raw ATD codes. The aircraft is lost by `sim.vehicle.Vehicle.lost`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from autopilot import ControlLaw, ControllerParams, Mode, preset
from autopilot.law import CONTROLLER_COLUMNS
from autopilot.params import DEFAULT_PRESET
from firmware_model.app.control_task import ARITHS
from firmware_model.app.controller_fx import check_weight_bits
from firmware_model.app.firmware import SAMPLES_PER_TICK, check_inner_hz
from firmware_model.chip.atd import check_bits
from harness.frames import AN_WIRED
from sim import QuadParams
from sim.plant import TRACE_STATE, TRACE_STATE_NAMES
from sim.scenario import SENSOR_MODES

ENGINES = ("ideal", "firmware")  # the plant's state to the float controller, or through the emulated chip
STATE_COLUMNS = ("t", *TRACE_STATE_NAMES)
TRACE_COLUMNS = STATE_COLUMNS + CONTROLLER_COLUMNS
PWM_COLUMNS = tuple(f"pwm{i}" for i in range(1, 5))
ADC_COLUMNS = tuple(f"adc{i}" for i in range(AN_WIRED))  # the raw codes of the wired ATD inputs
FW_TRACE_COLUMNS = TRACE_COLUMNS + PWM_COLUMNS + ADC_COLUMNS

# where each part of a row sits
STATE = slice(0, len(STATE_COLUMNS))
CONTROLLER = slice(STATE.stop, STATE.stop + len(CONTROLLER_COLUMNS))
PWM = slice(CONTROLLER.stop, CONTROLLER.stop + len(PWM_COLUMNS))
ADC = slice(PWM.stop, PWM.stop + len(ADC_COLUMNS))
_TRACE_STATE = np.array(TRACE_STATE)


def state_into(row: np.ndarray, t: float, s: np.ndarray) -> None:
    """The row's STATE part: t, then the plant state's TRACE_STATE entries."""
    row[0] = t
    row[1:STATE.stop] = s[_TRACE_STATE]


def trace_columns(engine: str) -> tuple[str, ...]:
    return FW_TRACE_COLUMNS if engine == "firmware" else TRACE_COLUMNS


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines a run; `summary.json` carries it whole."""

    preset: str = DEFAULT_PRESET
    overrides: dict[str, Any] = field(default_factory=dict)  # ControllerParams fields over the preset
    wind: str = "paper"
    D1: float = 1.0
    D2: float = 0.5
    omega: float = 2.0 * math.pi
    duration: float = 120.0
    dt_physics: float = 1e-3
    theta0: float = 0.1  # the paper's initial pitch
    payload_kg: float = 0.0
    payload_t: float = 0.0
    mode: str = Mode.HOVER.value  # autopilot.Mode's value
    heading: float = 0.0  # rad, world yaw the orientation mode turns to (mode "orient")
    vx: float = 0.0  # m/s, forward speed of the flying mode (40) (mode "fly")
    seed: int = 0  # recorded; the ideal engine itself draws no random numbers
    window_s: float = 30.0
    trace_hz: float = 50.0
    plant: dict[str, float] = field(default_factory=dict)  # QuadParams fields over Table 1
    engine: str = "ideal"  # "ideal": plant state to the float controller; "firmware": the emulated MCU
    arith: str = "fixed"  # firmware engine: the fixed-point port or the float reference
    sensors: str = "ideal"  # firmware engine: "ideal" (no noise, no bias) or "real"
    boot_s: float = 2.0  # firmware engine: held still while the firmware calibrates, then released
    noise_scale: float = 1.0  # firmware engine, real sensors: every sensor noise figure times this
    adc_bits: int = 10  # firmware engine: the ATD's resolution, 10 or 8 bits
    weight_bits: int = 32  # firmware engine, fixed point: the CMAC weights' storage word, 32 or 16 bits

    def controller_params(self) -> ControllerParams:
        return preset(self.preset).with_(**self.overrides)

    def quad_params(self) -> QuadParams:
        return QuadParams(**self.plant)


def physics_step(f_inner: float, engine: str) -> float:
    """The physics step for an inner-loop rate: 1 ms, or the largest step under it that divides the control
    period (ideal engine) or, in whole us, the firmware's sim frame, a quarter of its period (the ATD's
    sampling instants; the period is whole us, `firmware.check_inner_hz`)."""
    if engine != "firmware":
        return (1.0 / f_inner) / math.ceil(1e3 / f_inner - 1e-9)
    frame_us = check_inner_hz(f_inner) // SAMPLES_PER_TICK  # a rate the firmware cannot run: refused by name
    k = next(k for k in range(max(1, math.ceil(frame_us / 1000)), frame_us + 1) if frame_us % k == 0)
    return (frame_us // k) / 1e6


def check(cfg: RunConfig) -> None:
    """Refuse a run that cannot be flown, naming the option."""
    if not (cfg.duration > 0 and math.isfinite(cfg.duration)):
        raise ValueError(f"duration must be a positive number of seconds, got {cfg.duration}")
    if not (cfg.window_s > 0 and math.isfinite(cfg.window_s)):
        raise ValueError(f"window must be positive, got {cfg.window_s}")
    if not (cfg.dt_physics > 0 and cfg.dt_physics <= 0.02):
        raise ValueError(f"physics step must be in (0, 0.02] s, got {cfg.dt_physics}")
    for name in ("D1", "D2", "omega", "theta0", "payload_kg", "payload_t", "heading", "vx"):
        if not math.isfinite(getattr(cfg, name)):
            raise ValueError(f"{name} must be finite")
    if not (cfg.trace_hz > 0):
        raise ValueError("trace rate must be positive")
    for name, allowed in (("engine", ENGINES), ("arith", ARITHS), ("sensors", SENSOR_MODES),
                          ("mode", tuple(m.value for m in Mode))):
        if getattr(cfg, name) not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}, not {getattr(cfg, name)!r}")
    if not (cfg.noise_scale >= 0 and math.isfinite(cfg.noise_scale)):
        raise ValueError(f"noise scale must be a finite number >= 0, got {cfg.noise_scale}")
    check_bits(cfg.adc_bits)
    check_weight_bits(cfg.weight_bits)
    for name, default, what in (("adc_bits", 10, "the emulated chip's ATD"),
                                ("weight_bits", 32, "the fixed-point firmware's weight word")):
        if getattr(cfg, name) != default and cfg.engine != "firmware":
            raise ValueError(f"{name.replace('_', '-')} is {what}: it needs the firmware engine")
    if cfg.weight_bits != 32 and cfg.arith != "fixed":
        raise ValueError("weight-bits is the fixed-point port's: the float reference keeps its weights in "
                         "floating point")
    if not (cfg.boot_s > 0 and math.isfinite(cfg.boot_s)):  # the firmware engine: longer than a tick
        raise ValueError(f"boot time must be a positive number of seconds, got {cfg.boot_s}")


def summarise(
    cfg: RunConfig, cp: ControllerParams, qp: QuadParams, trace: np.ndarray, law: ControlLaw[Any, Any],
    sim_s: float, wall: float, unstable: bool, t_unstable: float | None, w_at: dict[str, list[float]],
) -> dict[str, Any]:
    """summary.json's figures: the steady-state window's RMS and max |error|, the weights, the chatter."""
    col = {n: i for i, n in enumerate(TRACE_COLUMNS)}
    t = trace[:, 0] if len(trace) else np.zeros(0)
    t_end = float(t[-1]) if len(t) else 0.0
    win = trace[t >= t_end - cfg.window_s] if len(t) else trace

    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(a * a))) if len(a) else float("nan")

    def mx(a: np.ndarray) -> float:
        return float(np.max(np.abs(a))) if len(a) else float("nan")

    chatter = []
    if len(win) > 2:
        dtt = float(np.median(np.diff(win[:, 0])))
        for i in range(4):
            du = np.diff(win[:, col[f"u{i + 1}"]]) / dtt
            chatter.append(float(np.std(du)))
    else:
        chatter = [float("nan")] * 4
    return {
        "config": {
            "run": asdict(cfg),
            "controller": cp.to_dict(),
            "plant": qp.to_dict(),
        },
        "sim_s": float(sim_s),
        "wall_s": float(wall),
        "rtf": float(sim_s / wall) if wall > 0 else float("inf"),
        "unstable": bool(unstable),
        "t_unstable": t_unstable,
        "window_s": float(cfg.window_s),
        "rms_m": {a: rms(win[:, col[a]]) for a in ("x", "y", "z")},
        "max_abs_m": {a: mx(win[:, col[a]]) for a in ("x", "y", "z")},
        "max_abs_w": law.max_abs_w(),
        "max_abs_p": law.max_abs_p(),
        "max_abs_w_at": w_at,
        "chatter": chatter,
        "cells": law.cells(),
    }
