"""Run outputs: summary.json and trace.csv."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from quadsitl.engines.config import TRACE_COLUMNS


def _clean(o: Any) -> Any:
    """JSON has no NaN or infinity: write them as null."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, float | np.floating):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    return o


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n")


def write_trace(path: Path, trace: np.ndarray, columns: tuple[str, ...] = TRACE_COLUMNS) -> None:
    if trace.ndim != 2 or trace.shape[1] != len(columns):
        raise ValueError(f"trace has {trace.shape[-1]} columns, the header {len(columns)}")
    np.savetxt(path, trace, delimiter=",", header=",".join(columns), comments="", fmt="%.9g")


def write_run(out: Path, summary: dict[str, Any], trace: np.ndarray,
              columns: tuple[str, ...] = TRACE_COLUMNS) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", summary)
    write_trace(out / "trace.csv", trace, columns)
