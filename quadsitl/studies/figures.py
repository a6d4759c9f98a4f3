"""The paper's Figs. 6-12 redrawn from our runs (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from quadsitl.engines.config import TRACE_COLUMNS

COL = {n: i for i, n in enumerate(TRACE_COLUMNS)}
Runs = dict[str, tuple[dict[str, Any], np.ndarray]]


def _c(tr: np.ndarray, n: str) -> np.ndarray:
    return tr[:, COL[n]]


def _positions(ax_row: Any, tr: np.ndarray, label: str, style: str = "-") -> None:
    for ax, n in zip(ax_row, ("x", "y", "z"), strict=True):
        ax.plot(_c(tr, "t"), _c(tr, n), style, lw=0.9, label=label)
        ax.set_ylabel(f"{n.upper()}0 (m)")
        ax.grid(True, alpha=0.3)


def _save(fig: Any, path: Path, title: str) -> None:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def make_figures(out: Path, preset: str, runs: Runs) -> list[Path]:
    paths: list[Path] = []
    def p(n: int) -> Path:
        q = out / f"fig{n}_{preset}.png"
        paths.append(q)
        return q

    # Fig. 6: no disturbance, both methods
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    _positions(axs, runs["nodist-emod-0.05"][1], "e-modification nu=0.05")
    _positions(axs, runs["nodist-alt"][1], "alternate weights", "--")
    axs[0].legend()
    axs[-1].set_xlabel("t (s)")
    _save(fig, p(6), f"Fig. 6 ({preset}): no disturbance, both methods")

    # Fig. 7: e-mod positions for several nu
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for nu in ("0.5", "5", "50"):
        _positions(axs, runs[f"dist-emod-{nu}"][1], f"nu={nu}")
    axs[0].legend()
    axs[-1].set_xlabel("t (s)")
    _save(fig, p(7), f"Fig. 7 ({preset}): e-modification with disturbance")

    # Fig. 8: e-mod weights (largest |w| per channel)
    fig, axs = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    names = ("Z0", "roll", "pitch", "yaw")
    for nu in ("0.5", "5", "50"):
        tr = runs[f"dist-emod-{nu}"][1]
        for i, ax in enumerate(axs.flat):
            ax.plot(_c(tr, "t"), _c(tr, f"wmax{i + 1}"), lw=0.9, label=f"nu={nu}")
    tr = runs["long-emod-0.05"][1]
    for i, ax in enumerate(axs.flat):
        ax.plot(_c(tr, "t"), _c(tr, f"wmax{i + 1}"), lw=0.9, label="nu=0.05 (long)")
        ax.set_title(f"max |w|, {names[i]}")
        ax.grid(True, alpha=0.3)
    axs[0, 0].legend(fontsize=7)
    _save(fig, p(8), f"Fig. 8 ({preset}): e-modification weights with disturbance")

    # Fig. 9: augmented errors z2..z4, e-mod nu=5 vs alternate
    fig, axs = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for k, (name, lab) in enumerate((("dist-emod-5", "e-mod nu=5"), ("dist-alt", "alternate"))):
        tr = runs[name][1]
        for i in range(3):
            axs[i, k].plot(_c(tr, "t"), _c(tr, f"z{i + 2}"), lw=0.6)
            axs[i, k].set_ylabel(f"z{i + 2}")
            axs[i, k].grid(True, alpha=0.3)
        axs[0, k].set_title(lab)
    _save(fig, p(9), f"Fig. 9 ({preset}): augmented errors with disturbance")

    # Fig. 10: alternate positions
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    _positions(axs, runs["dist-alt"][1], "alternate weights")
    axs[-1].set_xlabel("t (s)")
    _save(fig, p(10), f"Fig. 10 ({preset}): alternate weights with disturbance")

    # Fig. 11: alternate weights (w and p)
    fig, axs = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    tr = runs["long-alt"][1]
    for i, ax in enumerate(axs.flat):
        ax.plot(_c(tr, "t"), _c(tr, f"wmax{i + 1}"), lw=0.9, label="max |w|")
        ax.plot(_c(tr, "t"), _c(tr, f"pmax{i + 1}"), "--", lw=0.9, label="max |p|")
        ax.set_title(names[i])
        ax.grid(True, alpha=0.3)
    axs[0, 0].legend(fontsize=7)
    _save(fig, p(11), f"Fig. 11 ({preset}): alternate weights with disturbance (long run)")

    # Fig. 12: control signals, e-mod (long, small nu) vs alternate, last 5 s
    fig, axs = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for name, lab, st in (("long-emod-0.05", "e-mod nu=0.05", "--"), ("long-alt", "alternate", "-")):
        tr = runs[name][1]
        t = _c(tr, "t")
        sel = t >= t[-1] - 5.0
        for i, ax in enumerate(axs):
            ax.plot(t[sel], _c(tr, f"u{i + 1}")[sel], st, lw=0.8, label=lab)
            ax.set_ylabel(f"u{i + 1}")
            ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize=7)
    axs[-1].set_xlabel("t (s)")
    _save(fig, p(12), f"Fig. 12 ({preset}): control signals at the end of the long run")
    return paths
