"""The embedded study's analysis: each level's figures over its seeds, the best levels, results.md and a
figure a factor, all measured against the paper's accuracy."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadsitl.studies.embedded.planning import AS_BUILT_PARAMS, COMBINED, FACTORS, RADIO, base_config
from quadsitl.studies.tune import largest_poles
from quadsitl.sweeps import results

BAR_XY_M, BAR_Z_M = 0.01, 0.015  # the paper's accuracy (Section 5): 1 cm in X0 and Y0, 1.5 cm in Z0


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
             f"({cfg.preset} preset, {AS_BUILT_PARAMS.adapt} law), the fixed-point firmware with real "
             f"sensors over {n_seeds} seeds a level, one factor at a time from the firmware as built "
             f"({built}); RMS over the last {cfg.window_s:g} s, means over the seeds that held (spread: "
             "largest minus smallest; lost: flights in which the aircraft was lost). Growth: the largest "
             "attitude channel's max |w| at the end over the same at a quarter of the run.", "",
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
            held = ", ".join(f"{v:g} Hz {max(largest_poles(AS_BUILT_PARAMS, float(v))):.3f}"
                             for v in fa.levels)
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
