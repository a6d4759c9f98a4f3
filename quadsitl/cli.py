"""The `quadsitl` command: `run` (one headless flight) and `reproduce` (the paper's study)."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from autopilot.params import DEFAULT_PRESET, PRESETS


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def _nonneg(text: str) -> float:
    v = _finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadsitl", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="fly one headless run; writes DIR/summary.json and DIR/trace.csv")
    r.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    r.add_argument("--adapt", choices=("alt", "emod"), default="alt",
                   help="alternate weights (27)-(28) or e-modification (21)")
    r.add_argument("--nu", type=_nonneg, default=None, help="e-modification gain (default 0.05)")
    r.add_argument("--wind", choices=("none", "paper"), default="paper",
                   help="disturbance: none, or the paper's d_i = D1 + D2 sin(w t) on all four channels")
    r.add_argument("--D1", type=_finite, default=1.0)
    r.add_argument("--D2", type=_finite, default=0.5)
    r.add_argument("--omega", type=_finite, default=2 * math.pi, help="rad/s")
    r.add_argument("--duration", type=_positive, default=120.0, help="simulated seconds")
    r.add_argument("--window", type=_positive, default=30.0, help="steady-state window, s")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--payload", type=_finite, default=0.0, help="kg added (or dropped if < 0)")
    r.add_argument("--payload-t", type=_nonneg, default=0.0, help="when the payload changes, s")
    r.add_argument("--mode", choices=("hover", "orient", "fly"), default="hover")
    r.add_argument("--heading", type=_finite, default=0.0, help="rad; orientation mode turns to it")
    r.add_argument("--vx", type=_finite, default=0.0, help="m/s; forward speed of the flying mode")
    r.add_argument("--dt", type=_positive, default=1e-3, help="physics step, s")
    r.add_argument("--out", type=Path, default=Path("out/run"), metavar="DIR")

    p = sub.add_parser("reproduce", help="run the study of Section 5; writes results, table, figures")
    p.add_argument("--quick", action="store_true", help="shorter runs (CI); under two minutes")
    p.add_argument("--out", type=Path, default=Path("out/reproduce"), metavar="DIR")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel runs")
    p.add_argument("--no-progress", action="store_true")
    return ap


def _cmd_run(a: argparse.Namespace) -> int:
    from quadsitl.engine import RunConfig, run
    from quadsitl.output import write_run

    overrides: dict[str, object] = {"adapt": a.adapt}
    if a.nu is not None:
        overrides["nu"] = a.nu
    cfg = RunConfig(
        preset=a.preset, overrides=overrides, wind=a.wind, D1=a.D1, D2=a.D2, omega=a.omega,
        duration=a.duration, window_s=a.window, seed=a.seed, payload_kg=a.payload,
        payload_t=a.payload_t, mode=a.mode, heading=a.heading, vx=a.vx, dt_physics=a.dt,
    )
    summary, trace = run(cfg)
    write_run(a.out, summary, trace)
    rm = summary["rms_m"]
    state = f"UNSTABLE at t = {summary['t_unstable']:.2f} s" if summary["unstable"] else "stable"
    print(
        f"{a.preset} {a.adapt} wind={a.wind}: {state}; RMS over last {a.window:g} s "
        f"X0 {rm['x'] * 100:.2f} cm, Y0 {rm['y'] * 100:.2f} cm, Z0 {rm['z'] * 100:.2f} cm; "
        f"{summary['sim_s']:.0f} s simulated at {summary['rtf']:.0f}x real time -> {a.out}"
    )
    return 0


def _cmd_reproduce(a: argparse.Namespace) -> int:
    from quadsitl.study import reproduce

    if a.jobs < 1:
        raise ValueError("--jobs must be at least 1")
    reproduce(a.out, quick=a.quick, jobs=a.jobs, progress=not a.no_progress)
    print(f"results: {a.out / 'results.md'}, {a.out / 'results.json'}, figures in {a.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        if a.cmd == "run":
            return _cmd_run(a)
        return _cmd_reproduce(a)
    except (ValueError, OSError) as e:
        print(f"quadsitl {a.cmd}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
