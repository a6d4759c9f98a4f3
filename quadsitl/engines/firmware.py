"""The firmware engine: sim (vehicle, sensors, ESCs) and firmware in one process, through the lockstep.

The sim's frame loop is `sim.runner.SimRunner`, the one the sim process runs over UDP: for the first
`boot_s` the aircraft is held still at its initial state (the firmware calibrates its gyros); flight time
0 is the release, with the rotors at the hover speed, as the ideal engine starts. This module adds the
trace and the summary, read from the firmware object it runs in the same process (its `law`, the
controller's `ControlLaw`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.firmware import Firmware, FirmwareConfig
from firmware_model.host.lockstep import LockstepEnd
from harness import InMemoryTransport, Lockstep
from harness.frames import AN_WIRED
from harness.lockstep import Transport
from quadsitl.engines.config import ADC, CONTROLLER, FW_TRACE_COLUMNS, PWM, RunConfig, state_into, summarise
from sim import Disturbance, Payload
from sim.runner import SimRunner
from sim.scenario import Scenario
from sim.sensors import SensorParams


def firmware_config(cfg: RunConfig, sensors: SensorParams) -> FirmwareConfig:
    """The firmware's build for a run: the estimator knows the fix latency and rate the sensors have."""
    latency = sensors.fix.latency_s if sensors.mode == "real" else 0.0
    est = EstimatorParams(fix_latency_s=latency, fix_rate_hz=sensors.fix.rate_hz, calib_s=cfg.boot_s)
    return FirmwareConfig(controller=cfg.controller_params(), arith=cfg.arith, estimator=est, mode=cfg.mode,
                          heading=cfg.heading, vx=cfg.vx, adc_bits=cfg.adc_bits, weight_bits=cfg.weight_bits)


def scenario(cfg: RunConfig) -> Scenario:
    """The sim's side of a run: what the sim process builds from the same options."""
    dist = Disturbance("paper" if cfg.wind == "paper" else "none", cfg.D1, cfg.D2, cfg.omega)
    return Scenario(cfg.quad_params(), dist, Payload(cfg.payload_kg, cfg.payload_t), cfg.sensors, cfg.theta0,
                    cfg.seed, cfg.dt_physics, cfg.boot_s, noise_scale=cfg.noise_scale)


def run_firmware(cfg: RunConfig, warm: bool = True) -> tuple[dict[str, Any], np.ndarray]:
    """Fly one run through the firmware; return (summary with `fw`, trace with FW_TRACE_COLUMNS). `warm`:
    a short flight first, which loads every kernel."""
    jit0 = time.perf_counter()
    if warm:
        fly(replace(cfg, duration=0.1, boot_s=max(0.04, 2.0 / cfg.controller_params().f_inner),
                    payload_kg=0.0))
    return fly(cfg, time.perf_counter() - jit0)


def in_memory(fw: Firmware) -> Transport:
    """The lockstep in one process: a hold window's frames to the firmware in one call."""
    return InMemoryTransport(LockstepEnd(fw))


def fly(cfg: RunConfig, jit_s: float = 0.0, transport: Callable[[Firmware], Transport] = in_memory,
        ) -> tuple[dict[str, Any], np.ndarray]:
    """One flight; `transport` joins the sim's lockstep end to the firmware (in memory by default; the
    UDP harness in the tests, to show both give the same flight)."""
    scen = scenario(cfg)
    sensors = scen.sensor_params()
    fw = Firmware(firmware_config(cfg, sensors))
    cp = fw.cfg.controller
    qp = scen.quad
    vehicle = scen.build()
    frame_us = fw.frame_us  # the ATD samples four times a tick: 200 Hz frames at 50 Hz
    steps = frame_us * 1e-6 / cfg.dt_physics
    if abs(steps - round(steps)) > 1e-9:
        fits = next(k for k in range(math.ceil(steps - 1e-9), frame_us + 1) if frame_us % k == 0)
        raise ValueError(f"at {cp.f_inner:g} Hz the ATD samples every {frame_us} us: the physics step "
                         f"({cfg.dt_physics:g} s) must divide it (--dt {frame_us // fits * 1e-6:g})")
    if round(cfg.boot_s * 1e6) <= fw.tick_us:
        raise ValueError(f"boot time must be longer than one tick ({fw.tick_us} us at {cp.f_inner:g} Hz): "
                         f"the tick at boot has a single sample and is discarded, got {cfg.boot_s:g} s")
    lock = Lockstep(transport(fw))
    runner = SimRunner(vehicle, lock, cfg.boot_s, frame_us)
    boot_frames = runner.boot_frames
    per_tick = fw.cfg.samples_per_tick
    n_frames = boot_frames + round(cfg.duration * 1e6 / frame_us)
    every = max(1, round(cp.f_inner / cfg.trace_hz)) * per_tick
    trace = np.zeros(((n_frames - boot_frames) // every + 1, len(FW_TRACE_COLUMNS)))
    rows = 0
    unstable, t_unstable = False, None
    w_at: dict[str, list[float]] = {}
    next_w_at = 30.0
    wall0 = time.perf_counter()
    while runner.k < n_frames:
        if runner.k < boot_frames:  # held on the stand: nothing to record
            if runner.run_to(boot_frames) is None:
                raise RuntimeError("the firmware did not answer a frame")
            continue
        # on to the next tick's frame (where the trace and the weights are read) in one go
        k = runner.k + (boot_frames - runner.k) % per_tick
        ans = runner.run_to(min(k + 1, n_frames))
        if ans is None:
            raise RuntimeError("the firmware did not answer a frame")
        t = runner.t
        s = vehicle.state
        if vehicle.lost():
            unstable, t_unstable = True, t
            break
        k = runner.k - 1  # the frame just made
        if (k - boot_frames) % every == 0:
            row = trace[rows]
            state_into(row, t, s)
            fw.law.trace_into(row[CONTROLLER])
            row[PWM] = ans.duty
            row[ADC] = fw.atd.results[:AN_WIRED]
            rows += 1
        if t + 1.0 / cp.f_inner >= next_w_at - 1e-9 and (k - boot_frames) % per_tick == 0:
            w_at[f"{next_w_at:g}"] = fw.law.max_abs_w()
            next_w_at += 30.0
    lock.flush()
    wall = time.perf_counter() - wall0
    sim_s = t_unstable if unstable and t_unstable is not None else cfg.duration
    trace = trace[:rows]
    summary = summarise(cfg, cp, qp, trace, fw.law, sim_s, wall, unstable, t_unstable, w_at)
    summary["jit_s"] = jit_s
    summary["fw"] = fw.report()
    summary["lockstep"] = {
        "frames": lock.frames, "unanswered": lock.unanswered, "mismatched": lock.mismatched}
    summary["config"]["firmware"] = fw.cfg.to_dict()
    summary["config"]["sensors"] = {"mode": sensors.mode}
    return summary, trace
