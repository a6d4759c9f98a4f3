"""The sweep executor's scaling and its own cost: the same 16-flight sweep on 1 and on 2 local workers.

    python benchmarks/bench_sweep.py [--flights N] [--duration S] [--workers N]

A firmware-engine sweep (`--arith fixed --sensors real`, the paper's disturbance, `--duration` s each,
seeds drawn) flown by `quadsitl.sweeps.sweep` on a local cluster of 1 worker, then of `--workers` (default 2),
each into a fresh directory, twice each, interleaved (the machine's speed wanders). Printed for each
run: the flights' wall time (first flight handed out to the last result in), the command's whole time
(the cluster's start and each worker's loading of the kernels included), the flights' own time summed,
and the executor's own time a flight (the workers' time not spent flying: scheduling, transfers, the
wait on the last flights); then the speed-up of the best wall times (the goal: 1.7 on 2 workers).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from quadsitl.sweeps.sweep import sweep

SPEC = """
[run]
engine = "firmware"
arith = "fixed"
sensors = "real"
duration = {duration}
window = 20

[random]
samples = {flights}
draw_seed = 3
seed = {{ integers = [0, 100000] }}
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=16)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.toml"
        spec.write_text(SPEC.format(duration=a.duration, flights=a.flights))
        walls: dict[int, float] = {}
        for i, n in enumerate((1, a.workers, 1, a.workers)):  # twice each, interleaved: the best of each
            t0 = time.perf_counter()
            st = sweep(spec, Path(tmp) / f"run{i}", workers=n, progress=False)
            whole = time.perf_counter() - t0
            assert st.flown == a.flights and not st.errors, st
            walls[n] = min(walls.get(n, st.wall_s), st.wall_s)
            print(f"{n} worker(s): {st.flown} flights of {a.duration:g} s in {st.wall_s:.2f} s "
                  f"({st.flown / st.wall_s * 60:.0f} a minute; the command {whole:.1f} s with the cluster's "
                  f"start); the flights' own time {st.flight_s:.2f} s, {st.flight_s / st.flown:.3f} s each; "
                  f"the executor's own time {st.overhead_s * 1000:.0f} ms a flight", flush=True)
    print(f"speed-up on {a.workers} workers (best wall of two each): {walls[1] / walls[a.workers]:.2f}x "
          f"(bar 1.7x on 2)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
