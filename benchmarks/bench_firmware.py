"""Speed of the firmware engine: sim + sensors + MC9S12XDP512 in one process, 120 s, paper disturbance.

    python benchmarks/bench_firmware.py [--repeat N]

One core, after the kernels are loaded. Prints the real-time factor of `--engine firmware --arith fixed`
(the goal: 50x) and, in the same run, of `--arith float` and of the ideal engine, so the ratios
come from one machine state.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from quadsitl.engines import run
from quadsitl.engines.config import RunConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=120.0)
    a = ap.parse_args()
    cases = (("firmware, fixed point", {"engine": "firmware", "arith": "fixed"}),
             ("firmware, float reference", {"engine": "firmware", "arith": "float"}),
             ("firmware, fixed point, real sensors",
              {"engine": "firmware", "arith": "fixed", "sensors": "real"}),
             ("ideal engine", {}))
    med = {}
    for name, kw in cases:
        rtfs = [run(RunConfig(duration=a.duration, **kw))[0]["rtf"] for _ in range(a.repeat)]  # type: ignore[arg-type]
        med[name] = statistics.median(rtfs)
        print(f"{name}: median {med[name]:.0f}x real time (best {max(rtfs):.0f}x, {a.repeat} runs of "
              f"{a.duration:.0f} s)")
    base = med["firmware, fixed point"]
    print("ratios to the fixed-point firmware: " + ", ".join(f"{n} {v / base:.2f}" for n, v in med.items()))


if __name__ == "__main__":
    main()
