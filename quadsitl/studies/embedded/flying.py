"""The embedded study's flights: each on a worker of the sweeps' executor (the firmware engine in process,
or for a radio level the three processes), a row each, then the best levels together."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from quadsitl.studies.embedded.planning import (
    COMBINED,
    RADIO,
    RADIO_SCRIPT,
    Flight,
    base_config,
    combinations,
    combine,
    describe,
    plan,
    seeds,
)
from quadsitl.studies.embedded.reporting import best_levels, figures, results_md
from quadsitl.sweeps import results
from quadsitl.sweeps.executor import Executor, Progress

RADIO_TIMEOUT_S = 600.0  # one three-process radio flight, boot to landed, as fast as it goes


def growth(summary: dict[str, Any]) -> list[float]:
    """Each channel's largest |w| at the end over the same at a quarter of the run (the 30 s samples; NaN
    for a flight lost before two of them)."""
    at = summary["max_abs_w_at"]
    times = sorted(at, key=float)
    if len(times) < 2:
        return [math.nan] * 4
    end = times[-1]
    start = next((t for t in times if float(t) >= float(end) / 4), times[0])
    return [b / a if a > 0 else math.nan for a, b in zip(at[start], at[end], strict=True)]


def fly_processes(flight: Flight) -> dict[str, Any]:
    """A radio level: the three processes flying the radio script (`python -m quadsitl fly`, its own
    processes on free loopback ports); the hover phase's figures as the ground station measured them."""
    script = Path(flight.script)
    out = script.parent / f"radio_{flight.level}_{flight.seed}"
    (out / "summary.json").unlink(missing_ok=True)  # an earlier study's flight is not this one
    proc = subprocess.run(  # -P: the installed packages, as the launcher runs its processes
        [sys.executable, "-P", "-m", "quadsitl", "fly", str(script), "--out", str(out), "--radio-loss",
         str(flight.level), "--seed", str(flight.seed)], capture_output=True, text=True,
        timeout=RADIO_TIMEOUT_S)
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError) as e:
        raise RuntimeError(f"quadsitl fly gave no summary (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-200:]}") from e
    hover = next((p for p in summary["phases"] if p["name"] == "hover"), None)
    where = summary["stopped_at"]  # "SCRIPT:LINE> command": the script's own name for the table
    stopped = {"script_exit": summary["exit_code"],
               "stopped_at": where.removeprefix(f"{script.parent}/") if where else ""}
    if hover is None:  # the script stopped before its hover
        return {**results.no_metrics(), "unstable": False, "telemetry_received": 0, "telemetry_lost": 0,
                **stopped}
    x, y, z = hover["rms_m"]
    return {**results.no_metrics(), "rms_x_m": x, "rms_y_m": y, "rms_z_m": z, "unstable": False,
            "telemetry_received": hover["received"], "telemetry_lost": hover["lost"], **stopped}


def fly(flight: Flight) -> dict[str, Any]:
    """One flight on a worker: its figures, or its error."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"factor": flight.factor, "level": str(flight.level), "seed": flight.seed}
    if flight.factor == RADIO:
        try:
            row |= fly_processes(flight) | {f"growth{i + 1}": None for i in range(4)} | {"error": ""}
        except Exception as e:  # the processes could not fly it: the row says why
            row |= results.no_metrics() | {f"growth{i + 1}": None for i in range(4)} | {
                "error": f"{type(e).__name__}: {e}"}
        return row | {"flight_s": time.perf_counter() - t0}
    try:
        from quadsitl.engines import run

        summary, _ = run(flight.cfg, warm=False)
        g = growth(summary)
        row |= results.metrics(summary) | {f"growth{i + 1}": g[i] for i in range(4)} | {"error": ""}
    except Exception as e:  # a level the chip cannot fly: its row says why
        row |= results.no_metrics() | {f"growth{i + 1}": None for i in range(4)} | {
            "error": f"{type(e).__name__}: {e}"}
    return row | {"flight_s": time.perf_counter() - t0}


def _lost(flight: Flight, e: Exception) -> dict[str, Any]:
    return {"factor": flight.factor, "level": str(flight.level), "seed": flight.seed, **results.no_metrics(),
            **{f"growth{i + 1}": None for i in range(4)}, "error": f"not flown: {type(e).__name__}: {e}",
            "flight_s": 0.0}


def run_study(out: Path, quick: bool = False, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, factors: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Fly the study (every factor, or those named); write the table, results.md and the figures into
    `out`; return the rows."""
    flights = plan(quick, factors)
    out.mkdir(parents=True, exist_ok=True)
    radio = [f for f in flights if f.factor == RADIO]
    if radio:  # the hover the radio levels hold is their flights' duration
        script = out / "radio_hover.gcs"
        hold = radio[0].cfg.duration
        script.write_text(RADIO_SCRIPT.format(settle=hold / 3, hold=hold))
        flights = [replace(f, script=str(script.resolve())) if f.factor == RADIO else f for f in flights]
    rows: list[dict[str, Any]] = []
    bar = Progress(len(flights), progress)
    with Executor(scheduler, workers) as ex:
        for _, row in ex.map(fly, flights, _lost):
            rows.append(row)
            bar.step(f"{row['factor']}={row['level']}")
        both = [Flight(COMBINED, describe(c), seed, replace(combine(base_config(quick), c), seed=seed))
                for c in combinations(best_levels(rows)) for seed in seeds(quick)]
        bar.total += len(both)
        for _, row in ex.map(fly, both, _lost):
            rows.append(row)
            bar.step(f"{COMBINED}={row['level']}")
    flights += both
    order = {(f.factor, str(f.level), f.seed): i for i, f in enumerate(flights)}
    rows.sort(key=lambda r: order[(r["factor"], r["level"], r["seed"])])
    results.write(out, rows)
    figs = figures(out, rows)
    (out / "results.md").write_text(results_md(rows, quick, [p.name for p in figs]))
    return rows
