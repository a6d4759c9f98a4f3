"""`quadsitl study embedded --out DIR [--quick]`: what each of the chip's choices costs the controller.

One factor at a time, from the firmware as built (10-bit ATD, 50 Hz, 32-bit weights, 512 slots, the real
sensors' noise, the update laws on the activated weights), each flown at every level over several seeds
through the emulated MC9S12XDP512 (fixed point, real sensors, the paper's disturbance), against the float
controller on the true state (the ideal engine: what the law does without the chip). The flights run on
the sweeps' executor (quadsitl.sweeps.executor). DIR gets results.parquet and results.csv (a row a flight),
results.md (a table a factor, and the smallest configuration that meets the paper's 1 cm in X0 and Y0 and
1.5 cm in Z0, or the closest and why) and a figure a factor.

An inner-loop rate changes the PIT's period alone: the preset's B^, Lambda and learning rates stay, so the
continuous-time loop is the same design and the rate is the one thing that differs (`quadsitl tune
--inner-hz` would instead keep the held pole per tick at 0.5, which at 500 Hz is a loop ten times as fast:
measured, its roll chatter grows 180-fold over 50 Hz's, the sensors' noise amplified). Each rate flies with
a physics step that divides its frame period; results.md gives the preset's held poles at each rate, and a
rate the firmware cannot run (its tick past the period, a fix latency past the estimator's history) is
refused, its row saying why.

The radio is in the loop only through the ground station: the firmware flies on its own sensors and fix,
and the AC4490 carries the commands and the telemetry. So its levels fly the three processes (`quadsitl
fly`, the same firmware with real sensors, a takeoff and a hover in the paper's disturbance, commanded
over the radio) and its table is its own: the hover's RMS as the ground station sees it, the telemetry
lost, and whether every command went through.

After the factors, the best level of each of the chip's and the design's choices (the closest to the
paper's accuracy, where it beats the built one by more than the seeds' spread) is flown together over the
same seeds, in pairs and all at once: the combined rows. The sensors' noise and the radio are what the
parts give, not choices.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from firmware_model.devices.ac4490 import RadioParams
from quadsitl.engines.config import RunConfig, physics_step
from quadsitl.studies.tune import largest_poles
from quadsitl.sweeps import results
from quadsitl.sweeps.executor import Executor, Progress

RADIO_TIMEOUT_S = 600.0  # one three-process radio flight, boot to landed, as fast as it goes
BAR_XY_M, BAR_Z_M = 0.01, 0.015  # the paper's accuracy (Section 5): 1 cm in X0 and Y0, 1.5 cm in Z0


@dataclass(frozen=True)
class Factor:
    """One of the chip's or the design's choices: its levels, the firmware's own first."""

    name: str
    what: str
    levels: tuple[Any, ...]
    built: Any  # the level the firmware is built with
    designed: bool = True  # a choice of the chip's build or the firmware's design (not the parts' noise)


_AS_BUILT = RunConfig(engine="firmware")  # the firmware engine's defaults: the chip as built
_CP = _AS_BUILT.controller_params()
FACTORS = (
    Factor("adc_bits", "the ATD's resolution, bits (the S12 ATD has two)", (8, 10), _AS_BUILT.adc_bits),
    Factor("inner_hz", "the inner loop's rate, Hz (the preset's B^)", (25, 50, 100, 200, 500, 1000),
           round(_CP.f_inner)),
    Factor("weight_bits", "the CMAC weights' storage word, bits (the HCS12X's word and long)", (16, 32),
           _AS_BUILT.weight_bits),
    Factor("hash_size", "CMAC slots a channel", (64, 128, 256, 512), _CP.hash_size),
    Factor("noise_scale", "every sensor noise figure times", (0.5, 1.0, 2.0, 4.0), _AS_BUILT.noise_scale,
           designed=False),
    Factor("scope", "the update laws' Gamma-free terms on", ("active", "all"), _CP.scope),
    Factor("radio_loss", f"the AC4490's RF loss per attempt (three processes, {RadioParams().retries} "
           "retries)", (0.0, 0.2, 0.4, 0.6), RadioParams().loss, designed=False),
)
RADIO = "radio_loss"
COMBINED = "combined"  # the best level of every in-process factor at once

# the radio's flight: the ground station's script, its hover phase measured after the settling time
RADIO_SCRIPT = """\
# the embedded study's radio flight: a takeoff and a hover in the paper's disturbance, over the AC4490
wait until disarmed timeout 60
arm
takeoff 1
wait until hover timeout 30
goto 0 0 -1
wind paper 1 0.5 6.283
phase hover settle {settle}
wait {hold}
phase end
wind off
land
wait until disarmed timeout 60
"""


def level_config(base: RunConfig, factor: str, level: Any) -> RunConfig:
    """The firmware as built (`base`) with one factor at one level: the built level is `base` itself."""
    if level == next(fa.built for fa in FACTORS if fa.name == factor):
        return base
    ov = dict(base.overrides)
    if factor == "inner_hz":
        f = float(level)
        ov |= base.controller_params().rate(f)
        return replace(base, overrides=ov, dt_physics=physics_step(f, "firmware"))
    if factor in ("hash_size", "scope"):
        return replace(base, overrides=ov | {factor: level})
    return replace(base, **{factor: level})


@dataclass(frozen=True)
class Flight:
    factor: str  # "" for the ideal baseline
    level: Any
    seed: int
    cfg: RunConfig  # for the radio, its duration is the hover the script holds
    script: str = ""  # the radio's: where its ground-station script is


def combine(base: RunConfig, choice: dict[str, Any]) -> RunConfig:
    """The firmware as built with every factor of `choice` at its level."""
    cfg = base
    for name, level in choice.items():
        one = level_config(base, name, level)
        cfg = replace(cfg, overrides=cfg.overrides | one.overrides,
                      **{k: getattr(one, k) for k in ("adc_bits", "weight_bits", "noise_scale", "dt_physics")
                         if getattr(one, k) != getattr(base, k)})
    return cfg


def base_config(quick: bool) -> RunConfig:
    duration = 60.0 if quick else 300.0
    return RunConfig(engine="firmware", sensors="real", duration=duration, window_s=min(30.0, duration / 2))


def seeds(quick: bool) -> tuple[int, ...]:
    return (1, 2) if quick else (1, 2, 3, 4)


def plan(quick: bool, factors: Sequence[str] | None = None) -> list[Flight]:
    """The baseline, then every factor's levels (or those of `factors`) over the seeds."""
    unknown = set(factors or ()) - {fa.name for fa in FACTORS}
    if unknown:
        raise ValueError(f"no factor {', '.join(sorted(unknown))}; the factors: "
                         f"{', '.join(fa.name for fa in FACTORS)}")
    base = base_config(quick)
    out = [Flight("", "float, true state", 0, RunConfig(duration=base.duration, window_s=base.window_s))]
    for fa in FACTORS:
        if factors and fa.name not in factors:
            continue
        for level in fa.levels:
            for seed in seeds(quick):
                if fa.name == RADIO:
                    cfg = replace(base, seed=seed, duration=base.duration / 2)
                    out.append(Flight(RADIO, level, seed, cfg))
                else:
                    out.append(Flight(fa.name, level, seed, replace(level_config(base, fa.name, level),
                                                                    seed=seed)))
    return out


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


def best_levels(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Each designed factor's level closest to the paper's accuracy, where it beats the built level by
    more than the seeds' spread (a factor that does not help stays as built); empty if none does."""
    lv = levels([r for r in rows if r["factor"] != RADIO])
    choice: dict[str, Any] = {}
    for fa in FACTORS:
        if not fa.designed:
            continue
        mine = [x for x in lv if x.factor == fa.name]
        built = next((x for x in mine if x.level == str(fa.built)), None)
        if not mine or built is None:
            continue
        best = min(mine, key=lambda x: x.distance)
        if built.distance - best.distance > max(best.spread, built.spread):
            choice[fa.name] = next(v for v in fa.levels if str(v) == best.level)
    return choice


def combinations(choice: dict[str, Any]) -> list[dict[str, Any]]:
    """The best levels flown together: every pair of them, and all of them (a level alone is its own
    factor's row), so where the whole does worse than its best part the pairs say which two interact."""
    names = list(choice)
    pairs = [{a: choice[a], b: choice[b]} for i, a in enumerate(names) for b in names[i + 1:]]
    return pairs + ([choice] if len(names) > 2 else [])


def describe(choice: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v}" for k, v in choice.items())


# ---------------------------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class Level:
    """A level's figures over its seeds: means (None where no flight flew), its flights and errors."""

    factor: str
    level: str
    n: int
    lost: int  # flights in which the aircraft was lost
    errors: list[str]
    rms: tuple[float, float, float]
    rms_spread: tuple[float, float, float]  # the largest minus the smallest over the seeds
    growth: float  # the largest attitude channel's max|w| growth over the run
    chatter: float  # roll's
    ram: float
    load: float
    overflows: float

    @property
    def meets(self) -> bool:
        x, y, z = self.rms
        return not self.errors and not self.lost and x <= BAR_XY_M and y <= BAR_XY_M and z <= BAR_Z_M

    @property
    def distance(self) -> float:
        """How far from the paper's accuracy: the worst of X0/1 cm, Y0/1 cm, Z0/1.5 cm (1 meets it)."""
        ratios = _to_bars(self.rms)
        return math.inf if self.errors or self.lost or any(math.isnan(r) for r in ratios) else max(ratios)

    @property
    def spread(self) -> float:
        """The seeds' spread in the same units: the largest of the three channels' over their bars."""
        return max((r for r in _to_bars(self.rms_spread) if not math.isnan(r)), default=0.0)


def _to_bars(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """X0, Y0, Z0 figures over the paper's bars (1 cm, 1 cm, 1.5 cm)."""
    return v[0] / BAR_XY_M, v[1] / BAR_XY_M, v[2] / BAR_Z_M


def levels(rows: Sequence[dict[str, Any]]) -> list[Level]:
    """Every (factor, level) of the rows, in order, with its figures over the seeds."""
    keys: list[tuple[str, str]] = []
    for r in rows:
        if (r["factor"], r["level"]) not in keys:
            keys.append((r["factor"], r["level"]))
    out = []
    for fa, lv in keys:
        rs = [r for r in rows if (r["factor"], r["level"]) == (fa, lv)]
        flown = [r for r in rs if not r["error"]]
        held = [r for r in flown if not r["unstable"]]  # a lost flight's figures are its fall's
        mean, spread = _stat(held, np.mean), _stat(held, lambda v: np.max(v) - np.min(v))
        g = [mean(f"growth{i}") for i in (2, 3, 4)]
        lost = sum(1 for r in flown if r["unstable"])
        out.append(Level(fa, lv, len(rs), lost, sorted({r["error"] for r in rs if r["error"]}),
                         (mean("rms_x_m"), mean("rms_y_m"), mean("rms_z_m")),
                         (spread("rms_x_m"), spread("rms_y_m"), spread("rms_z_m")),
                         max(g) if not all(math.isnan(v) for v in g) else math.nan, mean("chatter2"),
                         mean("ram_bytes"), mean("cpu_load_max"), mean("overflows")))
    return out


def _stat(rows: Sequence[dict[str, Any]], fn: Callable[[np.ndarray], Any]) -> Callable[[str], float]:
    """A column's statistic over the rows' finite values (NaN if none)."""
    def of(col: str) -> float:
        v = results.finite([r[col] for r in rows])
        return float(fn(v)) if len(v) else math.nan
    return of


def _f(v: float, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _pct(v: float) -> str:
    return "-" if v is None or math.isnan(v) else f"{v * 100:.1f}%"


_HEAD = ("| level | flights | lost | RMS X0 cm | RMS Y0 cm | RMS Z0 cm | spread X0 cm | growth | "
         "chatter (roll) | RAM bytes | worst tick load | overflows | refused |")


def _row(x: Level, mark: str = "") -> str:
    return (f"| {x.level}{mark} | {x.n} | {x.lost} | {_f(x.rms[0] * 100, '.2f')} | "
            f"{_f(x.rms[1] * 100, '.2f')} | {_f(x.rms[2] * 100, '.2f')} | "
            f"{_f(x.rms_spread[0] * 100, '.2f')} | {_f(x.growth, '.2f')} | "
            f"{_f(x.chatter, '.3g')} | {_f(x.ram, '.0f')} | {_pct(x.load)} | "
            f"{_f(x.overflows, '.0f')} | {'; '.join(x.errors)[:120]} |")


def radio_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The radio's levels: what the ground station measured of the hover, and what the link lost."""
    fa = next(f for f in FACTORS if f.name == RADIO)
    lines = [f"## {RADIO}: {fa.what}", "",
             "The three processes (`quadsitl fly`): takeoff, then a hover in the paper's disturbance "
             "commanded over the radio; RMS as the ground station measured it from the telemetry it "
             "received.", "",
             "| loss per attempt | flights | RMS X0 cm | RMS Y0 cm | RMS Z0 cm | spread X0 cm | "
             "telemetry lost | scripts failed | errors, where a script stopped |", "|---" * 9 + "|"]
    for lv in fa.levels:
        rs = [r for r in rows if r["factor"] == RADIO and r["level"] == str(lv)]
        if not rs:
            continue
        ok = [r for r in rs if not r["error"]]
        mean, spread = _stat(ok, np.mean), _stat(ok, lambda v: np.max(v) - np.min(v))
        got = sum(r["telemetry_received"] or 0 for r in ok)
        lost = sum(r["telemetry_lost"] or 0 for r in ok)
        failed = sum(1 for r in ok if r["script_exit"])
        mark = " (built)" if lv == fa.built else ""
        errors = "; ".join(sorted({r["error"] for r in rs if r["error"]}
                                  | {f"stopped at {r['stopped_at']}" for r in ok if r["stopped_at"]}))[:160]
        lines.append(f"| {lv:g}{mark} | {len(rs)} | {_f(mean('rms_x_m') * 100, '.2f')} | "
                     f"{_f(mean('rms_y_m') * 100, '.2f')} | {_f(mean('rms_z_m') * 100, '.2f')} | "
                     f"{_f(spread('rms_x_m') * 100, '.2f')} | "
                     f"{_pct(lost / (got + lost) if got + lost else math.nan)} | {failed} | {errors} |")
    return [*lines, ""]


def results_md(rows: Sequence[dict[str, Any]], quick: bool, figs: Sequence[str]) -> str:
    lv = levels([r for r in rows if r["factor"] != RADIO])
    base = next(x for x in lv if x.factor == "")
    n_seeds = max(x.n for x in lv if x.factor) if any(x.factor for x in lv) else 0
    cfg = base_config(quick)
    built = ", ".join(f"{fa.name} {fa.built}" for fa in FACTORS if fa.name != RADIO)
    lines = ["# What the chip costs the controller", "",
             f"{'Quick' if quick else 'Full'} study: {cfg.duration:g} s flights in the paper's disturbance "
             f"({cfg.preset} preset, {_CP.adapt} law), the fixed-point firmware with real sensors over "
             f"{n_seeds} seeds a level, one factor at a time from the firmware as built ({built}); RMS over "
             f"the last {cfg.window_s:g} s, means over the seeds that held (spread: largest minus "
             "smallest; lost: flights in which the aircraft was lost). Growth: the largest attitude "
             "channel's max |w| at the end over the same at a quarter of the run.", "",
             f"Baseline, the float law on the true state (the ideal engine): X0 {base.rms[0] * 100:.3f} cm, "
             f"Y0 {base.rms[1] * 100:.3f} cm, Z0 {base.rms[2] * 100:.3f} cm, growth {base.growth:.2f}x, "
             f"roll chatter {base.chatter:.3g}.", ""]
    for fa in FACTORS:
        if fa.name == RADIO:
            if any(r["factor"] == RADIO for r in rows):
                lines += radio_table(rows)
            continue
        if not any(x.factor == fa.name for x in lv):
            continue
        lines += [f"## {fa.name}: {fa.what}", "", _HEAD, "|---" * 13 + "|"]
        lines += [_row(x, " (built)" if x.level == str(fa.built) else "") for x in lv if x.factor == fa.name]
        if fa.name == "inner_hz":
            held = ", ".join(f"{v:g} Hz {max(largest_poles(_CP, float(v))):.3f}" for v in fa.levels)
            lines += ["", "The preset's B^ held at each rate (`quadsitl tune`'s linear loops): largest "
                      f"|pole| {held} (above 1 the loop the preset was tuned for no longer holds)."]
        lines.append("")
    combined = [x for x in lv if x.factor == COMBINED]
    if combined:
        lines += [f"## {COMBINED}: the best levels together (each pair, and all)", "", _HEAD,
                  "|---" * 13 + "|", *(_row(x) for x in combined), ""]
    lines += ["## The smallest configuration that meets the paper's accuracy", ""]
    designed = {fa.name for fa in FACTORS if fa.designed} | {COMBINED}  # the parts' noise is no choice
    chip = [x for x in lv if x.factor in designed]
    ok = [x for x in chip if x.meets]
    if ok:
        best = min(ok, key=lambda x: (x.ram, x.load))
        lines.append(f"{best.factor} = {best.level}: X0 {best.rms[0] * 100:.2f} cm, Y0 "
                     f"{best.rms[1] * 100:.2f} cm, Z0 {best.rms[2] * 100:.2f} cm, {best.ram:.0f} bytes of "
                     f"RAM, {best.load * 100:.1f}% of the worst tick.")
    elif chip:
        best = min(chip, key=lambda x: x.distance)
        name = f"{best.level}" if best.factor == COMBINED else f"{best.factor} = {best.level}"
        why = [f"No configuration meets 1 cm in X0 and Y0 and 1.5 cm in Z0. The closest is {name} "
               f"(X0 {best.rms[0] * 100:.2f} cm, Y0 {best.rms[1] * 100:.2f} cm, Z0 "
               f"{best.rms[2] * 100:.2f} cm: {best.distance:.2f} times the bar at its worst)."]
        if base.rms[2] > BAR_Z_M:
            why.append(f"The law itself does not meet the Z0 bar in this preset: on the true state, in "
                       f"float, it holds {base.rms[2] * 100:.2f} cm (the leakage of (27) needs a standing z1 "
                       "to hold the gravity weight; docs/reproduction.md), so no chip can.")
        if base.rms[0] <= BAR_XY_M * 1.01 < best.rms[0]:
            why.append("In X0 and Y0 the law on the true state is at the bar; the chip's measurement chain "
                       "(its sampling, the estimator and the tick's delays) takes it past.")
        lines.append(" ".join(why))
    lines += [""] + [f"![{name}]({name})" for name in figs]
    return "\n".join(lines) + "\n"


def figures(out: Path, rows: Sequence[dict[str, Any]]) -> list[Path]:
    """A figure a factor: RMS X0 and Z0 per level, each seed a dot and the mean a line, the bars dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = [r for r in rows if r["factor"] == "" and not r["error"] and not r["unstable"]]
    paths = []
    for fa in FACTORS:
        if not any(r["factor"] == fa.name for r in rows):
            continue
        labels = [str(v) for v in fa.levels]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
        for ax, col, bar, name in ((axes[0], "rms_x_m", BAR_XY_M, "X0"),
                                   (axes[1], "rms_z_m", BAR_Z_M, "Z0")):
            means = []
            for k, lv in enumerate(labels):
                v = results.finite([r[col] for r in rows if r["factor"] == fa.name and r["level"] == lv
                                    and not r["error"] and not r["unstable"]]) * 100
                ax.plot([k] * len(v), v, "o", color="tab:blue", alpha=0.5)
                means.append(float(np.mean(v)) if len(v) else math.nan)
                if not len(v):  # no flight held: say why at the level
                    refused = any(r["error"] for r in rows if r["factor"] == fa.name and r["level"] == lv)
                    ax.annotate("refused" if refused else "lost", (k, 0.02), ha="center",
                                xycoords=("data", "axes fraction"), color="tab:red", fontsize=8)
            ax.plot(range(len(labels)), means, "-", color="tab:blue", label="chip (fixed, real sensors)")
            ax.axhline(bar * 100, ls="--", color="k", lw=0.8, label="the paper's bar")
            if base:
                ax.axhline(base[0][col] * 100, ls=":", color="tab:green", label="float law, true state")
            ax.set_xticks(range(len(labels)), labels)
            ax.set_xlabel(fa.name)
            ax.set_ylabel(f"RMS {name}, cm")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{fa.name}: {fa.what}", fontsize=9)
        fig.tight_layout()
        path = out / f"embedded_{fa.name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths
