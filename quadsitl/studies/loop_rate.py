"""`quadsitl study loop-rate --out DIR`: at which inner-loop rate do Table 2's gains become stable?

The paper flies Table 2's B^ and K at 50 Hz; held by a zero-order hold of period T, each channel's loop
(`quadsitl.studies.tune.poles`: its double integrator and the law's Lambda, K and B^) has poles that leave the
unit circle below some rate. This study finds that boundary per channel from the linear analysis, flies the
`paper-literal` preset (the ideal engine: the float law on the true state, the paper's disturbance) at
rates on both sides of it, and sets the two side by side. DIR gets results.md and loop_rate.png.

A held loop with a pole outside the unit circle diverges in the linear model; the aircraft's loop is not
linear: a rotor cannot pull (the mixer clips W^2 at zero), so a diverging channel's command saturates the
rotors and the divergence may end in a limit cycle rather than a loss. A flight is therefore one of three:
lost, a limit cycle (some rotor clipped at zero over most of the last half), or stable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.params import ControllerParams, preset
from quadsitl.engines.config import TRACE_COLUMNS, RunConfig, physics_step
from quadsitl.studies.tune import largest_poles
from quadsitl.sweeps.executor import Executor, Progress
from sim import QuadParams

PRESET = "paper-literal"
RATES = (50, 60, 75, 100, 125, 150, 200, 250, 300, 330, 340, 360, 400, 500, 1000)
CHANNELS = ("Z0", "roll", "pitch", "yaw")
DURATION_S = 20.0
LIMIT_CYCLE_SHARE = 0.5  # a rotor clipped at zero over more than this share of the last half
_COL = {n: i for i, n in enumerate(TRACE_COLUMNS)}


def boundary(cp: ControllerParams, channel: int, lo: float = 1.0, hi: float = 1e5) -> float:
    """The lowest rate from which the channel's held loop is stable (bisection on the rate: its largest
    |pole| falls through 1 once)."""
    if largest_poles(cp, hi)[channel] >= 1.0:
        return math.inf
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if largest_poles(cp, mid)[channel] < 1.0:
            hi = mid
        else:
            lo = mid
    return hi


def flight_config(f: float) -> RunConfig:
    cp = preset(PRESET)
    return RunConfig(preset=PRESET, overrides=cp.rate(f),
                     duration=DURATION_S, window_s=DURATION_S / 2, dt_physics=physics_step(f, "ideal"))


def clipped_share(u: np.ndarray) -> float:
    """The share of rows (u1..u4 each) whose mix M^-1 u asks some rotor for W^2 <= 0: a command the rotors
    cannot give, so the loop is saturated."""
    a, q = u[:, 0] / 4, u[:, 3] / 4
    w2 = np.stack([a - u[:, 2] / 2 + q, a - u[:, 1] / 2 - q, a + u[:, 2] / 2 + q, a + u[:, 1] / 2 - q])
    return float(np.mean((w2 <= 0).any(axis=0))) if len(u) else math.nan


def fly(f: float) -> dict[str, Any]:
    """One rate flown: lost or not (and when); over the last half, the attitude's largest |angle|, the share
    of it with a rotor clipped at zero, and the yaw command against the most the rotors can give (|u4| <=
    u1 while every W^2 >= 0), and the thrust command against hover's."""
    from quadsitl.engines import run

    s, tr = run(flight_config(f), warm=False)
    half = tr[tr[:, 0] >= tr[-1, 0] / 2] if len(tr) else tr
    amp = {n: float(np.max(np.abs(half[:, _COL[n]]))) if len(half) else math.nan
           for n in ("phi", "theta", "psi")}
    u = half[:, [_COL[n] for n in ("u1", "u2", "u3", "u4")]]
    clip = clipped_share(u)
    yaw_cmd = float(np.max(np.abs(u[:, 3]) / np.maximum(u[:, 0], 1e-9))) if len(u) else math.nan
    qp = QuadParams()
    thrust = float(np.mean(u[:, 0]) / (qp.m * qp.g / qp.b)) if len(u) else math.nan
    verdict = ("lost" if s["unstable"] else "limit cycle" if clip > LIMIT_CYCLE_SHARE else "stable")
    u1_min = float(np.min(tr[:, _COL["u1"]])) if len(tr) else math.nan  # the whole flight's, to its loss
    return {"rate": f, "unstable": bool(s["unstable"]), "t_unstable": s["t_unstable"],
            "rms_m": s["rms_m"], "amp": amp, "clipped": clip, "yaw_cmd": yaw_cmd, "thrust": thrust,
            "u1_min": u1_min, "verdict": verdict}


def run_study(out: Path, workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              rates: Sequence[float] = RATES) -> list[dict[str, Any]]:
    out.mkdir(parents=True, exist_ok=True)
    cp = preset(PRESET)
    rows = []
    bar = Progress(len(rates), progress)
    with Executor(scheduler, workers) as ex:
        for f, r in ex.map(fly, list(rates)):
            rows.append(r | {"poles": largest_poles(cp, f)})
            bar.step(f"{f:g} Hz")
    rows.sort(key=lambda r: r["rate"])
    edges = [boundary(cp, i) for i in range(4)]
    (out / "results.md").write_text(results_md(rows, edges))
    figure(out / "loop_rate.png", rows, edges)
    return rows


def _predicted(r: dict[str, Any]) -> str:
    p = r["poles"]
    return "stable" if max(p) < 1 else "unstable (" + ", ".join(
        c for c, v in zip(CHANNELS, p, strict=True) if v >= 1) + ")"


def results_md(rows: Sequence[dict[str, Any]], edges: Sequence[float]) -> str:
    lines = ["# The loop-rate question: Table 2's gains against the inner loop's rate", "",
             f"`{PRESET}` (Table 2's B^ and K, Lambda {preset(PRESET).lam[0]:g}) on the ideal engine, the "
             f"paper's disturbance, {DURATION_S:g} s a rate. The linear analysis holds each channel's loop "
             "over the period (`quadsitl tune`): its stability boundary, the lowest rate with every pole "
             "inside the unit circle, is "
             + ", ".join(f"{c} {e:.1f} Hz" for c, e in zip(CHANNELS, edges, strict=True)) + ". "
             "A flight is lost, a limit cycle (a rotor clipped at zero over more than "
             f"{LIMIT_CYCLE_SHARE:.0%} of the last half), or stable; |u4|/u1 above 1 is a yaw command the "
             "rotors cannot give; mean u1 / hover is the thrust command over m g / b (the disturbance's "
             f"constant D1 = {RunConfig().D1:g} m/s^2 on Z0 asks (g + D1) / g = "
             f"{(QuadParams().g + RunConfig().D1) / QuadParams().g:.2f} of it).",
             "", "| rate Hz | largest pole Z0 | roll | pitch | yaw | predicted | flown | rotor clipped, "
             "last half | max \\|u4\\|/u1 | mean u1 / hover | max angle, last half (roll, pitch, yaw) rad |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r["poles"]
        held = not r["unstable"]
        flown = f"lost at {r['t_unstable']:.2f} s" if not held else r["verdict"]
        a = r["amp"]
        amp = f"{a['phi']:.3f}, {a['theta']:.3f}, {a['psi']:.3f}" if held else "-"
        clip = f"{r['clipped']:.0%}" if held else "-"
        yaw = f"{r['yaw_cmd']:.2f} | {r['thrust']:.2f}" if held else "- | -"
        lines.append(f"| {r['rate']:g} | {p[0]:.3f} | {p[1]:.3f} | {p[2]:.3f} | {p[3]:.3f} | {_predicted(r)} "
                     f"| {flown} | {clip} | {yaw} | {amp} |")
    agree = [r for r in rows if (max(r["poles"]) < 1) == (r["verdict"] == "stable")]
    lines += ["", f"The analysis and the flights agree at {len(agree)} of {len(rows)} rates: every rate "
              "predicted unstable is lost or in a limit cycle, every rate predicted stable flies clean."
              if len(agree) == len(rows) else
              f"The analysis and the flights agree at {len(agree)} of {len(rows)} rates; they differ at "
              + ", ".join(f"{r['rate']:g} Hz (predicted {_predicted(r)}, flown {r['verdict']})"
                          for r in rows if r not in agree) + "."]
    cycles = [r for r in rows if r["verdict"] == "limit cycle"]
    if cycles:
        outside = sorted({c for r in cycles for c, v in zip(CHANNELS, r["poles"], strict=True) if v >= 1},
                         key=CHANNELS.index)
        which = f"only the {outside[0]} loop's pole is" if len(outside) == 1 else \
            f"the {', '.join(outside)} loops' poles are"
        lost_same = [r for r in rows if r["unstable"] and
                     {c for c, v in zip(CHANNELS, r["poles"], strict=True) if v >= 1} == set(outside)]
        below = [r for r in lost_same if r["u1_min"] < 0]
        lines += ["", "Where the analysis says unstable and the aircraft still flies, the instability is "
                  "there but bounded: at " + ", ".join(f"{r['rate']:g}" for r in cycles) + f" Hz {which} "
                  "outside the circle, its command alternates tick by tick and grows until it asks a rotor "
                  "to pull; the mixer clips W^2 at zero (the paper's airframe has no other limit), so the "
                  "torque saturates at what the rotors can give and the divergence ends in a limit cycle: "
                  f"a rotor clipped in at least {min(r['clipped'] for r in cycles):.0%} of the last half, a "
                  f"yaw command {min(r['yaw_cmd'] for r in cycles):.1f}x to "
                  f"{max(r['yaw_cmd'] for r in cycles):.1f}x what the rotors can give, the angles within "
                  f"{max(max(r['amp'].values()) for r in cycles) * 1000:.1f} mrad (the torque flips faster "
                  "than the airframe turns). The clipped rotors deliver more thrust than u1 asks (the sum of "
                  "the clipped W^2 exceeds u1 once |u4| > u1), so the altitude loop holds height with a "
                  f"thrust command of {min(r['thrust'] for r in cycles):.2f} to "
                  f"{max(r['thrust'] for r in cycles):.2f} of hover's."
                  + (" With a larger pole in the same loops (" + ", ".join(
                      f"{max(r['poles']):.1f} at {r['rate']:g} Hz" for r in lost_same) + ") the aircraft is "
                     "lost" + (f"; in {len(below)} of them the altitude loop drove u1 below zero against "
                               "the extra thrust" if below else "") + "." if lost_same else "")]
    clean = [r["rate"] for r in rows if r["verdict"] == "stable"]
    if clean:
        lines += ["", f"Flown, Table 2's gains hold clean from {min(clean):g} Hz; the analysis puts the "
                  f"boundary at {max(edges):.1f} Hz (the {CHANNELS[int(np.argmax(edges))]} loop)."]
    paper = next((r for r in rows if r["rate"] == preset(PRESET).f_inner), None)
    if paper is not None:
        lines.append(f"At the paper's {paper['rate']:g} Hz the analysis says {_predicted(paper)} and the "
                     f"aircraft is {'lost' if paper['unstable'] else paper['verdict']}.")
    return "\n".join(lines) + "\n"


def figure(path: Path, rows: Sequence[dict[str, Any]], edges: Sequence[float]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6))
    rates = [r["rate"] for r in rows]
    for i, c in enumerate(CHANNELS):
        ax.semilogx(rates, [r["poles"][i] for r in rows], "o-", label=f"{c}: largest |pole|")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    for r in rows:
        colour = {"lost": "tab:red", "limit cycle": "tab:orange", "stable": "tab:green"}[r["verdict"]]
        ax.axvline(r["rate"], color=colour, alpha=0.15, lw=6)
    ax.set_xlabel("inner-loop rate, Hz (flown: green stable, orange limit cycle, red lost)")
    ax.set_ylabel("largest |pole|")
    ax.set_ylim(0, 3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)

