"""The ideal engine: the paper's loop, plant state fed straight to the float controller.

One control period: sample the state, run the controller (inner loop, outer loop when due), mix to W^2,
hold it over the physics steps of the period. The run stops early, cleanly, when the aircraft is lost.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from autopilot import Controller, Measurement, Mode, Setpoint, preset
from autopilot.params import DEFAULT_PRESET
from quadsitl.engines.config import CONTROLLER, TRACE_COLUMNS, RunConfig, state_into, summarise
from sim import Disturbance, Payload, Plant
from sim.plant import THETA, lost


def run_ideal(cfg: RunConfig, warm: bool = True) -> tuple[dict[str, Any], np.ndarray]:
    """The ideal engine's flight: (summary, trace with TRACE_COLUMNS); `warm` as `quadsitl.engines.run`'s."""
    cp = cfg.controller_params()
    qp = cfg.quad_params()
    dist = Disturbance("paper" if cfg.wind == "paper" else "none", cfg.D1, cfg.D2, cfg.omega)
    x0 = np.zeros(12)
    x0[THETA] = cfg.theta0
    plant = Plant(qp, dist, Payload(cfg.payload_kg, cfg.payload_t), cfg.dt_physics, x0)
    ctrl = Controller(
        cp, mode=cfg.mode, setpoint=Setpoint(heading=cfg.heading, vx=cfg.vx if cfg.mode == Mode.FLY else None)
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
    if warm:
        warm_up()
    jit_s = time.perf_counter() - jit0
    wall0 = time.perf_counter()
    t = 0.0
    for k in range(n_ticks):
        t = k * dt_c
        s = plant.x
        if lost(s):
            unstable, t_unstable = True, t
            break
        u = ctrl.step_state(s, w_r)
        if not (math.isfinite(u[0]) and math.isfinite(u[1]) and math.isfinite(u[2])
                and math.isfinite(u[3])):
            unstable, t_unstable = True, t
            break
        w_r = plant.command_u(u)
        if k % every == 0:
            row = trace[rows]
            state_into(row, t, s)
            ctrl.trace_into(row[CONTROLLER])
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
