"""A sweep's results table: one row a flight (its id, its options, its figures, its error), kept as
results.parquet (pyarrow) and results.csv, and the statistics over a grid point's draws.

A row's figures are the run summary's, flat: the RMS and largest |error| of the steady-state window, whether
and when the aircraft was lost, the real-time factor, each channel's largest |w| and chatter, and for the
firmware engine the chip's RAM, worst CPU load and overflow count (empty for the ideal engine).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

PARQUET, CSV = "results.parquet", "results.csv"
CHANNELS = 4
METRICS = ("rms_x_m", "rms_y_m", "rms_z_m", "max_abs_m", "unstable", "t_unstable", "rtf",
           *(f"max_w{i + 1}" for i in range(CHANNELS)), *(f"chatter{i + 1}" for i in range(CHANNELS)),
           "ram_bytes", "cpu_load_max", "overflows")
TIMING = ("rtf",)  # what the machine's speed sets, not the flight: it differs run to run


def metrics(summary: dict[str, Any]) -> dict[str, Any]:
    """A run summary's figures as the table's columns."""
    rms, mx = summary["rms_m"], summary["max_abs_m"]
    out: dict[str, Any] = {"rms_x_m": rms["x"], "rms_y_m": rms["y"], "rms_z_m": rms["z"],
                           "max_abs_m": max(mx.values()), "unstable": summary["unstable"],
                           "t_unstable": summary["t_unstable"], "rtf": summary["rtf"]}
    for i in range(CHANNELS):
        out[f"max_w{i + 1}"] = summary["max_abs_w"][i]
        out[f"chatter{i + 1}"] = summary["chatter"][i]
    fw = summary.get("fw")
    out["ram_bytes"] = fw["ram_bytes"] if fw else None
    out["cpu_load_max"] = fw["cpu_load_max"] if fw else None
    out["overflows"] = fw["overflows"] if fw else None
    return out


def no_metrics() -> dict[str, Any]:
    """A flight that did not fly: every figure empty."""
    return dict.fromkeys(METRICS)


def read(out: Path) -> list[dict[str, Any]]:
    """The rows of DIR/results.parquet; none if it is not there yet."""
    path = out / PARQUET
    if not path.exists():
        return []
    rows: list[dict[str, Any]] = pq.read_table(path).to_pylist()
    return rows


def write(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    """The table as DIR/results.parquet and DIR/results.csv, each replaced whole (a reader never finds
    half a table: written beside, then renamed)."""
    out.mkdir(parents=True, exist_ok=True)
    columns: dict[str, None] = {}
    for r in rows:
        columns |= dict.fromkeys(r)
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
    for name, put in ((PARQUET, pq.write_table), (CSV, pacsv.write_csv)):
        tmp = out / f".{name}.tmp"
        put(table, tmp)
        os.replace(tmp, out / name)


def finite(values: Sequence[Any]) -> np.ndarray:
    """The figures of a column that flights gave: not empty, not NaN or infinite."""
    v = np.array([float(x) for x in values if x is not None], dtype=float)
    out: np.ndarray = v[np.isfinite(v)]
    return out


def spread(values: Sequence[float | None]) -> tuple[float, float, float]:
    """Mean, standard deviation and 95th percentile of the finite values (NaN where there are none)."""
    v = finite(values)
    if not len(v):
        return math.nan, math.nan, math.nan
    return float(v.mean()), float(v.std()), float(np.percentile(v, 95))


def groups(rows: Sequence[dict[str, Any]],
           axes: Sequence[str]) -> dict[tuple[Any, ...], list[dict[str, Any]]]:
    """The rows by their values of the axes, in the order they first come."""
    out: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(tuple(r.get(a) for a in axes), []).append(r)
    return out
