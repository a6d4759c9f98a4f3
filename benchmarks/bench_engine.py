"""Speed of the ideal engine: the reference run (alternate weights, mcu preset, paper disturbance, 120 s).

    python benchmarks/bench_engine.py [--repeat N] [--profile N]

Runs in this one process (one core), after a warm-up that loads the compiled kernels, and prints the
real-time factor of each repeat and of the plant alone, so the ratio is measured in one run. `--profile N`
flies it once more under cProfile and prints the N functions with the most time of their own, and where
a tick's time goes by package (the profiler's own cost inflates every call alike).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from quadsitl.engines import run
from quadsitl.engines.config import RunConfig
from quadsitl.engines.ideal import warm_up
from sim import Disturbance, Plant, QuadParams


def plant_only(duration: float) -> float:
    p = Plant(disturbance=Disturbance("paper"))
    p.command_w2(np.full(4, QuadParams().hover_speed ** 2))
    t0 = time.perf_counter()
    for _ in range(int(duration * 50)):
        p.step(20)
    return duration / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="and a cProfile run: top N functions")
    a = ap.parse_args()
    warm_up()
    rtfs = []
    for i in range(a.repeat):
        s, _ = run(RunConfig(preset="mcu", overrides={"adapt": "alt"}, wind="paper", duration=a.duration))
        rtfs.append(s["rtf"])
        print(f"run {i + 1}: {a.duration:.0f} s simulated in {s['wall_s']:.2f} s wall "
              f"-> {s['rtf']:.0f}x real time")
    print(f"ideal engine, mcu, alternate weights, paper disturbance: median {statistics.median(rtfs):.0f}x "
          f"real time (best {max(rtfs):.0f}x) on one core")
    print(f"plant alone (RK4 at 1 kHz, no controller): {plant_only(a.duration):.0f}x real time")
    if a.profile:
        profile(a.duration, a.profile)


def profile(duration: float, top: int) -> None:
    cfg = RunConfig(preset="mcu", overrides={"adapt": "alt"}, wind="paper", duration=duration)
    prof = cProfile.Profile()
    prof.runcall(run, cfg)
    st = pstats.Stats(prof)
    ticks = duration * 50
    own: dict[str, float] = {}
    total = 0.0
    for (file, _, _), (_, _, tt, _, _) in st.stats.items():  # type: ignore[attr-defined]
        parts = Path(file).parts
        pkg = next((q for q in ("autopilot", "sim", "quadsitl") if q in parts), "numpy, numba, stdlib")
        own[pkg] = own.get(pkg, 0.0) + tt
        total += tt
    print(f"\nunder cProfile: {total / ticks * 1e6:.0f} us a 20 ms tick; own time by package:")
    for pkg, t in sorted(own.items(), key=lambda kv: -kv[1]):
        print(f"  {pkg:<22} {t / ticks * 1e6:7.1f} us  {t / total:6.1%}")
    st.sort_stats("tottime").print_stats(top)


if __name__ == "__main__":
    main()
