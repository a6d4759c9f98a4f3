"""`quadsitl reproduce`: the simulation study of Section 5, for the `paper` and `mcu` presets.

Runs every case in parallel on the sweeps' executor (Dask: a local cluster, or `--scheduler`'s), then
checks each claim of the paper (docs/reproduction.md) against the
numbers, writes results.json, results.md and the figures 6-12. A claim that does not hold is reported
as such, with what happens instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.params import preset
from quadsitl.engines import run
from quadsitl.engines.config import TRACE_COLUMNS, RunConfig
from quadsitl.engines.output import write_json
from quadsitl.studies.tune import poles
from quadsitl.sweeps.executor import Executor, Progress
from sim import QuadParams

COL = {n: i for i, n in enumerate(TRACE_COLUMNS)}


@dataclass(frozen=True)
class Case:
    name: str
    cfg: RunConfig


def cases(quick: bool) -> list[Case]:
    """The study: per preset, no-disturbance pair, disturbance sweep, long drift pair; plus paper-literal."""
    out: list[Case] = []
    presets = ("mcu", "paper")
    for pr in presets:
        # the 1 kHz paper preset is 20x the work of mcu: only it is shortened in quick mode
        s = 40.0 if quick and pr == "paper" else 120.0
        lg = 120.0 if quick and pr == "paper" else 600.0
        def add(name: str, adapt: str, nu: float, wind: str, dur: float, pr: str = pr) -> None:
            w = min(30.0, dur / 2)
            ov: dict[str, Any] = {"adapt": adapt, "nu": nu}
            out.append(Case(f"{pr}/{name}", RunConfig(preset=pr, overrides=ov, wind=wind,
                                                        duration=dur, window_s=w)))
        add("nodist-emod-0.05", "emod", 0.05, "none", s)
        add("nodist-alt", "alt", 0.05, "none", s)
        for nu in (0.5, 5.0, 50.0):
            add(f"dist-emod-{nu:g}", "emod", nu, "paper", s)
        add("dist-alt", "alt", 0.05, "paper", s)
        add("long-emod-0.05", "emod", 0.05, "paper", lg)
        add("long-emod-0.5", "emod", 0.5, "paper", lg)
        add("long-alt", "alt", 0.05, "paper", lg)
    out.append(Case("paper-literal/dist-alt", RunConfig(preset="paper-literal", wind="paper",
                                                        duration=20.0, window_s=10.0)))
    out.append(Case("paper-literal/nodist-alt", RunConfig(preset="paper-literal", wind="none",
                                                          duration=20.0, window_s=10.0)))
    return out


def _one(case: Case) -> tuple[str, dict[str, Any], np.ndarray]:
    summary, trace = run(case.cfg, warm=False)  # the worker loaded the kernels when it joined
    summary["name"] = case.name
    return case.name, summary, trace


def run_all(cs: list[Case], workers: int | None = None, progress: bool = True,
            scheduler: str | None = None) -> dict[str, tuple[dict[str, Any], np.ndarray]]:
    """Every case on the sweeps' executor (quadsitl.sweeps.executor: a local cluster, or a scheduler's)."""
    res: dict[str, tuple[dict[str, Any], np.ndarray]] = {}
    bar = Progress(len(cs), progress, "runs")
    # longest first, so the workers are not left waiting on one long run at the end
    order = sorted(cs, key=lambda c: -c.cfg.duration * (20 if c.cfg.preset == "paper" else 1))
    with Executor(scheduler, workers) as ex:
        for _, (name, s, tr) in ex.map(_one, order):
            res[name] = (s, tr)
            bar.step(name)
    return res


# ----------------------------------------------------------------------------- claims
def _col(tr: np.ndarray, name: str) -> np.ndarray:
    return tr[:, COL[name]]


def _window(tr: np.ndarray, t0: float, t1: float) -> np.ndarray:
    t = tr[:, 0]
    return tr[(t >= t0) & (t < t1)]


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a * a))) if len(a) else float("nan")


def settle_time(tr: np.ndarray, cols: tuple[str, ...], tol: float) -> float:
    """First time after which every |col| stays below tol (inf if never)."""
    bad = np.zeros(len(tr), dtype=bool)
    for c in cols:
        bad |= np.abs(_col(tr, c)) >= tol
    idx = np.nonzero(bad)[0]
    if len(idx) == 0:
        return 0.0
    if idx[-1] == len(tr) - 1:
        return math.inf
    return float(tr[idx[-1] + 1, 0])


def _growth(tr: np.ndarray, t_from: float, channels: tuple[int, ...]) -> float:
    """Relative growth, from t_from to the end, of the summed largest |w| of the given channels (0-3)."""
    k = min(int(np.searchsorted(tr[:, 0], t_from)), len(tr) - 1)
    cols = [COL[f"wmax{i + 1}"] for i in channels]
    a, b = float(tr[k, cols].sum()), float(tr[-1, cols].sum())
    return (b - a) / a if a > 0 else math.inf


def wmax_growth(tr: np.ndarray, t_from: float) -> float:
    """Relative growth of the largest |w| summed over all channels."""
    return _growth(tr, t_from, (0, 1, 2, 3))


def channel_growth(tr: np.ndarray, t_from: float, i: int) -> float:
    """Relative growth of channel i's largest |w|."""
    return _growth(tr, t_from, (i,))


def total_rms(s: dict[str, Any]) -> float:
    r = s["rms_m"]
    return math.sqrt(r["x"] ** 2 + r["y"] ** 2 + r["z"] ** 2)


def _cm(v: float) -> str:
    return f"{v * 100:.2f} cm"


Claim = dict[str, Any]
# the drift claim's bars, in each attitude channel: alternate weights' max|w| grows at most 1.2x from 120 s
# to the end of the 600 s run, e-mod's (nu = 0.05) at least 1.5x, and e-mod chatters at least 10x more
DRIFT_FROM_S, ALT_GROWTH_MAX, EMOD_GROWTH_MIN, CHATTER_RATIO_MIN = 120.0, 1.2, 1.5, 10.0
CHANNELS = ("Z0", "roll", "pitch", "yaw")


def claims_for(pr: str, res: dict[str, tuple[dict[str, Any], np.ndarray]]) -> list[Claim]:
    out: list[Claim] = []
    def get(n: str) -> tuple[dict[str, Any], np.ndarray]:
        return res[f"{pr}/{n}"]
    def add(key: str, claim: str, paper: str, ours: str, holds: bool, why: str = "") -> None:
        out.append({"preset": pr, "id": key, "claim": claim, "paper": paper, "ours": ours,
                    "holds": bool(holds), "why_not": "" if holds else why})

    # --- no disturbance
    (se, te), (sa, ta) = get("nodist-emod-0.05"), get("nodist-alt")
    ts_e = settle_time(te, ("x", "y"), 0.02)
    ts_a = settle_time(ta, ("x", "y"), 0.02)
    add("nodist-xy-10s", "No disturbance: X0 (and Y0) back to zero in about 10 s",
        "X0 adjusts back to zero in 10 s (Fig. 6)",
        f"|X0|,|Y0| < 2 cm from t = {ts_e:.1f} s (e-mod), {ts_a:.1f} s (alternate)",
        ts_e <= 10.0 and ts_a <= 10.0 and not se["unstable"] and not sa["unstable"],
        "the outer loop gains K1, K2 (not given by the paper) set how fast X0 returns")
    def z_after(tr: np.ndarray, t0: float) -> float:
        w = tr[tr[:, 0] >= t0]
        return float(np.max(np.abs(_col(w, "z")))) if len(w) else math.nan
    t_mass = min(60.0, 0.5 * float(ta[-1, 0]))
    ze, za = z_after(te, t_mass), z_after(ta, t_mass)
    add("nodist-mass-60s", "No disturbance: the unknown mass is learned within about 60 s",
        "the approximator adapts to the mass within 60 s (Fig. 6)",
        f"max |Z0| after {t_mass:.0f} s: {_cm(ze)} (e-mod), {_cm(za)} (alternate)",
        ze < 0.05 and za < 0.05,
        "the Z0 loop learns more slowly: see the Z0 traces in fig6")
    d = min(len(te), len(ta))
    diff = _rms(_col(te[:d], "x") - _col(ta[:d], "x"))
    add("nodist-same-transient", "No disturbance: both methods give nearly the same transient",
        "nearly identical transient response (Fig. 6)",
        f"RMS difference of the X0 traces {_cm(diff)}; peak |X0| {_cm(float(np.max(np.abs(_col(te, 'x')))))}"
        f" vs {_cm(float(np.max(np.abs(_col(ta, 'x')))))}",
        diff < 0.02, "the alternate-weights law learns the Z0 channel differently (leakage eta on p)")
    ge = wmax_growth(te, float(te[-1, 0]) - se["window_s"])
    ga = wmax_growth(ta, float(ta[-1, 0]) - sa["window_s"])
    add("nodist-weights-converge", "No disturbance: the weights converge to constant values",
        "weights converge, so bursting never occurs",
        f"growth of sum max|w| over the last window: {ge * 100:.1f}% (e-mod), {ga * 100:.1f}% (alternate)",
        abs(ge) < 0.05 and abs(ga) < 0.05, "weights still moving at the end of the run")

    # --- e-modification with disturbance
    s05, t05 = get("dist-emod-0.5")
    s5, t5 = get("dist-emod-5")
    s50, t50 = get("dist-emod-50")
    sal, tal = get("dist-alt")
    e_early = _rms(np.hypot(_col(_window(t05, 20, 30), "x"), _col(_window(t05, 20, 30), "y")))
    sl, _ = get("long-emod-0.5")
    e_late = math.hypot(sl["rms_m"]["x"], sl["rms_m"]["y"])
    add("emod-0.5-diverges", "e-mod nu = 0.5: good for ~30 s, then weight drift makes performance diverge",
        "error driven toward zero in the first 30 s, then diverging (Fig. 7)",
        f"horizontal RMS 20-30 s {_cm(e_early)}, last window {_cm(e_late)}; max|w| "
        f"{[round(v, 3) for v in s05['max_abs_w']]}",
        e_late > 2.0 * e_early and not math.isnan(e_early),
        "with nu = 0.5 the leakage nu ||z|| w already holds the weights: no divergence within the run")
    z_sag = -float(np.mean(_col(_window(t5, float(t5[-1, 0]) - s5["window_s"], 1e9), "z")))
    xy5 = math.hypot(s5["rms_m"]["x"], s5["rms_m"]["y"])
    add("emod-5-sag", "e-mod nu = 5: about 25 cm lost in Z0, X0 and Y0 do not converge",
        "~25 cm sag in Z0; X0, Y0 do not converge (Fig. 7)",
        f"mean Z0 sag {_cm(z_sag)}; horizontal RMS {_cm(xy5)}",
        0.10 <= z_sag <= 0.5 and xy5 > 0.02,
        "sag and horizontal error differ in size from the paper (see table)")
    xy50 = (s50["rms_m"]["x"] + s50["rms_m"]["y"]) / 2
    g50 = wmax_growth(t50, float(t50[-1, 0]) - s50["window_s"])
    add("emod-50-steady-error", "e-mod nu = 50: drift halted, about 20 cm steady error in X0 and Y0",
        "~20 cm steady-state error in X0 and Y0, no weight drift (Figs. 7, 8)",
        f"RMS X0/Y0 {_cm(xy50)}; weight growth over the last window {g50 * 100:.1f}%",
        0.10 <= xy50 <= 0.40 and g50 < 0.05,
        "the steady error differs from 20 cm (table)")
    # --- alternate weights with disturbance
    r = sal["rms_m"]
    gal = wmax_growth(tal, float(tal[-1, 0]) - sal["window_s"])
    add("alt-accuracy", "Alternate weights: about 1 cm error in X0, Y0 and 1.5 cm in Z0, drift halted",
        "1 cm in X0, Y0, 1.5 cm in Z0, no weight drift (Figs. 10, 11)",
        f"RMS X0 {_cm(r['x'])}, Y0 {_cm(r['y'])}, Z0 {_cm(r['z'])}; weight growth over the last window "
        f"{gal * 100:.1f}%",
        r["x"] <= 0.015 and r["y"] <= 0.015 and r["z"] <= 0.025 and gal < 0.05 and not sal["unstable"],
        "Z0 holds a steady offset: the leakage eta p of (27) needs a standing z1 to hold the large "
        "gravity weight; the offset scales with eta |c1| / Lambda1")
    ratio = total_rms(s50) / total_rms(sal)
    add("alt-10x-better", "Alternate weights: error more than ten times smaller than e-mod (nu = 50)",
        "more than ten times smaller", f"total RMS e-mod nu=50 / alternate = {ratio:.1f}x",
        ratio >= 10.0, f"the ratio is {ratio:.1f}x, not 10x")
    # --- drift over a long run: max|w| from DRIFT_FROM_S (once the weights have learnt) to the end
    (sle, tle), (sla, tla) = get("long-emod-0.05"), get("long-alt")
    t_end = float(tle[-1, 0])
    t0 = DRIFT_FROM_S if t_end >= 2 * DRIFT_FROM_S else t_end / 4
    gle = [1 + channel_growth(tle, t0, i) for i in range(4)]
    gla = [1 + channel_growth(tla, t0, i) for i in range(4)]
    ch = [sle["chatter"][i] / sla["chatter"][i] if sla["chatter"][i] > 0 else math.inf for i in range(4)]
    # the attitude channels carry the comparison: channel 1's du/dt is mostly the response to d1's 1 Hz
    # sinusoid in both laws
    alt_ok = max(gla[1:]) <= ALT_GROWTH_MAX
    emod_drifts = min(gle[1:]) >= EMOD_GROWTH_MIN
    chatters = min(ch[1:]) >= CHATTER_RATIO_MIN
    worst = 1 + int(np.argmax(gla[1:]))
    # a channel still learning slows down; a drift does not: its growth early in the window and late
    seg = float(round((t_end - t0) / 4))
    early = channel_growth(_window(tla, 0, t0 + seg), t0, worst)
    late = channel_growth(tla, t_end - seg, worst)
    how = (f"still converging: {early * 100:.1f}% in {t0:g}-{t0 + seg:g} s, {late * 100:.1f}% in the last "
           f"{seg:g} s" if late < early / 4 else "growing steadily")
    why = [f"alternate weights grew {gla[worst]:.2f}x in {CHANNELS[worst]} (bar {ALT_GROWTH_MAX}x), {how}"
           if not alt_ok else "",
           f"e-mod grew only {min(gle[1:]):.2f}x (bar {EMOD_GROWTH_MIN}x)" if not emod_drifts else "",
           f"e-mod chatters only {min(ch[1:]):.1f}x more (bar {CHATTER_RATIO_MIN:g}x)" if not chatters
           else ""]
    add("drift-chatter", "Long run with disturbance: e-mod (small nu) weights drift and its controls "
        "chatter; alternate weights level off with no visible chatter",
        "e-mod weights drift, severe chatter (Figs. 8, 12); alternate: no drift, no chatter (Figs. 11, 12)",
        f"max|w| from {t0:g} s to {t_end:g} s per channel (Z0, roll, pitch, yaw): e-mod "
        f"{[f'{v:.2f}x' for v in gle]}, alternate {[f'{v:.2f}x' for v in gla]}; "
        f"chatter ratio e-mod/alt per channel {[round(v, 1) for v in ch]}",
        alt_ok and emod_drifts and chatters, "; ".join(w for w in why if w))
    return out


def literal_claim(res: dict[str, tuple[dict[str, Any], np.ndarray]]) -> Claim:
    s, _ = res["paper-literal/dist-alt"]
    s0, _ = res["paper-literal/nodist-alt"]
    lit = preset("paper-literal")
    worst = [max(abs(p) for p in ch) for ch in poles(lit, QuadParams(), lit.f_inner)]
    return {
        "preset": "paper-literal", "id": "literal-50hz-unstable",
        "claim": ("Table 2's B^ and K with the paper's 50 Hz inner loop (docs/reproduction.md: the 50 Hz "
                  "problem)"),
        "paper": "the paper reports a stable 50 Hz simulation with these numbers",
        "ours": (f"unstable at t = {s['t_unstable']} s (disturbance), t = {s0['t_unstable']} s (none); "
                 f"the held loops' largest |pole| (quadsitl tune's analysis) {worst[1]:.2f}, {worst[2]:.2f}, "
                 f"{worst[3]:.2f} for roll, pitch, yaw"),
        "holds": bool(s["unstable"] and s0["unstable"]),
        "why_not": "",
        "note": "holds means: our model confirms the instability the analysis predicts, so the paper's "
                "simulation cannot have sampled its inner loop at 50 Hz with Table 2's B^",
    }


# ----------------------------------------------------------------------------- report
def results_md(runs: list[dict[str, Any]], claims: list[Claim], quick: bool) -> str:
    lines = ["# Reproduction of Coza et al. 2011, Section 5", ""]
    if quick:
        lines += ["**Quick mode**: shortened runs (CI). Claims about long-run behaviour are judged on",
                  "shorter runs than the paper's; run `quadsitl reproduce` for the full study.", ""]
    lines += ["## Runs", "",
              "| run | s | stable | RMS X0 cm | RMS Y0 cm | RMS Z0 cm | max abs w (Z, roll, pitch, yaw) | "
              "chatter (std du/dt) | rtf |",
              "|---|---|---|---|---|---|---|---|---|"]
    for s in runs:
        r = s["rms_m"]
        st = "no (t={:.2f} s)".format(s["t_unstable"]) if s["unstable"] else "yes"
        lines.append(
            f"| {s['name']} | {s['sim_s']:.0f} | {st} | {r['x'] * 100:.2f} | {r['y'] * 100:.2f} | "
            f"{r['z'] * 100:.2f} | {', '.join(f'{v:.3g}' for v in s['max_abs_w'])} | "
            f"{', '.join(f'{v:.3g}' for v in s['chatter'])} | {s['rtf']:.0f} |"
        )
    lines += ["", "## Claims", "", "| preset | claim | paper | ours | holds |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c['preset']} | {c['claim']} | {c['paper']} | {c['ours']} | "
                     f"{'yes' if c['holds'] else '**no**'} |")
    bad = [c for c in claims if not c["holds"]]
    if bad:
        lines += ["", "## Claims that do not hold, and why", ""]
        for c in bad:
            lines.append(f"- **{c['preset']}: {c['claim']}**: {c['ours']}. {c['why_not']}.")
    lines += ["", "The literal 50 Hz configuration goes unstable because every attitude loop gain "
              "b_i / b_i^ times the 20 ms period exceeds 2 (see docs/reproduction.md).", "",
              "Figures: fig6..fig12 per preset (`*_mcu.png`, `*_paper.png`).", ""]
    return "\n".join(lines)


def reproduce(out: Path, quick: bool = False, workers: int | None = None, progress: bool = True,
              figures: Callable[..., object] | None = None, scheduler: str | None = None) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    cs = cases(quick)
    res = run_all(cs, workers, progress, scheduler)
    runs = [res[c.name][0] for c in cs]
    claims: list[Claim] = []
    for pr in ("paper", "mcu"):
        claims += claims_for(pr, res)
    claims.append(literal_claim(res))
    doc = {"quick": quick, "runs": runs, "claims": claims}
    write_json(out / "results.json", doc)
    (out / "results.md").write_text(results_md(runs, claims, quick))
    if figures is None:
        from quadsitl.studies.figures import make_figures

        figures = make_figures
    for pr in ("paper", "mcu"):
        figures(out, pr, {k.split("/", 1)[1]: v for k, v in res.items() if k.startswith(pr + "/")})
    return doc
