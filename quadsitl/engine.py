"""The ideal engine: the paper's loop, plant state fed straight to the float controller.

One control period: sample the state, run the controller (inner loop, outer loop when due), mix to W^2,
hold it over the physics steps of the period. The run stops early, cleanly, when the aircraft is lost.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from autopilot import Controller, ControllerParams, Measurement, Setpoint, preset
from autopilot.params import DEFAULT_PRESET
from sim import Disturbance, Payload, Plant, QuadParams
from sim.mixer import rotor_rate_sum

TRACE_COLUMNS = (
    "t", "x", "y", "z", "phi", "theta", "psi", "phi_d", "theta_d",
    "u1", "u2", "u3", "u4", "z1", "z2", "z3", "z4",
    "wmax1", "wmax2", "wmax3", "wmax4", "pmax1", "pmax2", "pmax3", "pmax4",
    "c1", "c2", "c3", "c4",
)

ANGLE_LIMIT = 1.2  # rad: past this the B(phi, theta) of (7) is near singular, the aircraft is lost
POSITION_LIMIT = 100.0  # m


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
    mode: str = "hover"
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

    def controller_params(self) -> ControllerParams:
        return preset(self.preset).with_(**self.overrides)

    def quad_params(self) -> QuadParams:
        return QuadParams(**self.plant)


def _check(cfg: RunConfig) -> None:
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
    for name, allowed in (("engine", ("ideal", "firmware")), ("arith", ("fixed", "float")),
                          ("sensors", ("ideal", "real"))):
        if getattr(cfg, name) not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}, not {getattr(cfg, name)!r}")
    if not (cfg.boot_s >= 0.02 and math.isfinite(cfg.boot_s)):
        raise ValueError(f"boot time must be at least one 20 ms tick, got {cfg.boot_s}")


def run(cfg: RunConfig) -> tuple[dict[str, Any], np.ndarray]:
    """Fly one run; return (summary, trace array with TRACE_COLUMNS, or FW_TRACE_COLUMNS)."""
    _check(cfg)
    if cfg.engine == "firmware":
        from quadsitl.fw_engine import run_firmware

        return run_firmware(cfg)
    cp = cfg.controller_params()
    qp = cfg.quad_params()
    dist = Disturbance("paper" if cfg.wind == "paper" else "none", cfg.D1, cfg.D2, cfg.omega)
    x0 = np.zeros(12)
    x0[7] = cfg.theta0
    plant = Plant(qp, dist, Payload(cfg.payload_kg, cfg.payload_t), cfg.dt_physics, x0)
    ctrl = Controller(
        cp, mode=cfg.mode, setpoint=Setpoint(heading=cfg.heading, vx=cfg.vx if cfg.mode == "fly" else None)
    )
    dt_c = 1.0 / cp.f_inner
    sub = round(dt_c / cfg.dt_physics)
    if sub < 1 or abs(sub * cfg.dt_physics - dt_c) > 1e-9:
        raise ValueError(
            f"control period {dt_c} s must be a whole number of physics steps of {cfg.dt_physics} s"
        )
    n_ticks = round(cfg.duration * cp.f_inner)
    every = max(1, round(cp.f_inner / cfg.trace_hz))
    trace = np.zeros((n_ticks // every + 1, len(TRACE_COLUMNS)))
    rows = 0
    unstable = False
    t_unstable: float | None = None
    w_r = 0.0
    w_at: dict[str, list[float]] = {}
    next_w_at = 30.0
    jit0 = time.perf_counter()
    warm_up()
    jit_s = time.perf_counter() - jit0
    wall0 = time.perf_counter()
    t = 0.0
    for k in range(n_ticks):
        t = k * dt_c
        s = plant.x
        if (
            not np.all(np.isfinite(s))
            or abs(s[6]) > ANGLE_LIMIT
            or abs(s[7]) > ANGLE_LIMIT
            or max(abs(s[0]), abs(s[1]), abs(s[2])) > POSITION_LIMIT
        ):
            unstable, t_unstable = True, t
            break
        meas = Measurement.from_vec(s.tolist(), w_r)
        u = ctrl.step(meas)
        if not all(math.isfinite(v) for v in u):
            unstable, t_unstable = True, t
            break
        plant.command_u(np.array(u))
        w_r = rotor_rate_sum(plant.w2)
        if k % every == 0:
            r = ctrl.ref_now
            trace[rows, :9] = (t, s[0], s[1], s[2], s[6], s[7], s[8], r.phi, r.theta)
            trace[rows, 9:13] = u
            trace[rows, 13:17] = ctrl.z
            trace[rows, 17:21] = ctrl.max_abs_w()
            trace[rows, 21:25] = ctrl.max_abs_p()
            trace[rows, 25:29] = ctrl.c
            rows += 1
        plant.step(sub)
        if t + dt_c >= next_w_at - 1e-9:
            w_at[f"{next_w_at:g}"] = ctrl.max_abs_w()
            next_w_at += 30.0
    wall = time.perf_counter() - wall0
    sim_s = t_unstable if unstable and t_unstable is not None else n_ticks * dt_c
    trace = trace[:rows]
    summary = summarise(cfg, cp, qp, trace, ctrl, sim_s, wall, unstable, t_unstable, w_at)
    summary["jit_s"] = jit_s
    return summary, trace


def warm_up() -> None:
    """Load (or compile, the first time) the numba kernels, so `rtf` measures flying, not compiling."""
    p = Plant()
    p.step(1)
    c = Controller(preset(DEFAULT_PRESET))
    c.step(Measurement.from_vec([0.0] * 12))
    c = Controller(preset(DEFAULT_PRESET).with_(adapt="emod"))
    c.step(Measurement.from_vec([0.0] * 12))


def summarise(
    cfg: RunConfig, cp: ControllerParams, qp: QuadParams, trace: np.ndarray, ctrl: Controller,
    sim_s: float, wall: float, unstable: bool, t_unstable: float | None, w_at: dict[str, list[float]],
) -> dict[str, Any]:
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
        "max_abs_w": ctrl.max_abs_w(),
        "max_abs_p": ctrl.max_abs_p(),
        "max_abs_w_at": w_at,
        "chatter": chatter,
        "cells": ctrl.cells(),
    }
