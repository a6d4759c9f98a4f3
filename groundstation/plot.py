"""`plot LOG`: the flight on one page, on the vehicle's clock: position error X0 Y0 Z0, max |w| and |p| per
CMAC channel, the four PWM outputs, and the link quality, with the wind periods shaded and the phases
marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from groundstation.record import CHANNELS, FlightRecord

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot(rec: FlightRecord, out: Path, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    e = rec.err
    for k, name in enumerate(("X0", "Y0", "Z0")):
        ax[0].plot(e[:, 0], e[:, 1 + k] * 100, lw=0.8, color=COLOURS[k], label=name)
    ax[0].set_ylabel("position error, cm")
    c = rec.cmac
    for k, name in enumerate(CHANNELS):
        ax[1].plot(c[:, 0], c[:, 1 + k], lw=1.0, color=COLOURS[k], label=f"max|w| {name}")
        ax[1].plot(c[:, 0], c[:, 5 + k], lw=0.8, ls="--", color=COLOURS[k], label=f"max|p| {name}")
    ax[1].set_ylabel("CMAC weights")
    s = rec.servo
    for k in range(4):
        ax[2].plot(s[:, 0], s[:, 1 + k], lw=0.6, color=COLOURS[k], label=f"PWM{k + 1}")
    ax[2].set_ylabel("pulse width, us")
    lk = rec.link_per_second()
    if len(lk):
        total = lk[:, 1] + lk[:, 2]
        ok = np.where(total > 0, 100.0 * lk[:, 1] / np.maximum(total, 1), np.nan)
        ax[3].step(lk[:, 0], ok, where="post", color="tab:blue", label="packets received, %")
    if len(rec.rssi):
        ax[3].plot(rec.rssi[:, 0], rec.rssi[:, 1] / 2.55, lw=0.8, color="tab:gray", label="rssi, % of 255")
    ax[3].set_ylabel("link, %")
    ax[3].set_ylim(0, 105)
    ax[3].set_xlabel("vehicle time, s")
    for a in ax:
        for t0, t1, _ in rec.wind:
            a.axvspan(t0, t1, color="tab:cyan", alpha=0.15, lw=0, label="_wind")
        for p in rec.phases:
            a.axvline(p.t0, color="k", lw=0.5, ls=":")
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=7, ncol=4)
    for p in rec.phases:
        ax[0].annotate(p.name, (p.t0, 1.0), xycoords=("data", "axes fraction"), fontsize=8, va="bottom",
                       rotation=0)
    winds = "; ".join(dict.fromkeys(w for _, _, w in rec.wind))
    fig.suptitle((title + "\n" if title else "") + (f"shaded: {winds}" if winds else "no wind"), fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
