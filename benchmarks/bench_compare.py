"""Before and after in one run: the speed at a git revision against this tree, interleaved.

    python benchmarks/bench_compare.py REV [--rounds N] [--duration S] [--processes]
    python benchmarks/bench_compare.py --without MODULE [...]

REV is checked out into a temporary git worktree. `--without MODULE` (repeatable) measures what a
dependency brings: the "before" runs this tree with MODULE made unimportable (a stand-in on PYTHONPATH
that raises ImportError, so a library that takes it when installed, as pymavlink takes fastcrc, falls
back), against this tree as installed; with REV too, the before is REV without MODULE.
Each round runs, for both trees in turn and each in a fresh process, the speed goal's flights: the ideal
engine (`--preset mcu --adapt alt --wind paper`, 120 s) and the firmware engine (`--engine firmware
--arith fixed --sensors real`), three times each, keeping the best; with `--processes`, also that
tree's own `bench_processes.py` at `--speed 0` (its first figure: the three processes through the AC4490
model with a GCS reading all telemetry).
Interleaving the trees round by round puts both through the same machine states (a shared machine's
speed wanders by 2x within minutes), so their ratio is the figure to read, not either speed alone.
Prints per flight each tree's best and median real-time factor and the ratio of this tree to REV.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_FLY = r"""
import sys
sys.path.insert(0, sys.argv[1])  # that tree's packages, not an installed copy
from quadsitl.engines.config import RunConfig
from quadsitl.engines import run
eng = sys.argv[2]
kw = {"engine": "firmware", "arith": "fixed", "sensors": "real"} if eng == "firmware" else {}
cfg = RunConfig(preset="mcu", overrides={"adapt": "alt"}, wind="paper", duration=float(sys.argv[3]), **kw)
run(cfg)  # the kernels loaded
print(max(run(cfg)[0]["rtf"] for _ in range(3)))
"""

FLIGHTS = ("ideal", "firmware")
_RTF = re.compile(r"([0-9.]+)x real time")


def _rtf(tree: Path, engine: str, duration: float, env: dict[str, str] | None = None) -> float:
    if engine == "processes":  # that tree's own benchmark: its first real-time factor is the --speed 0 one
        cmd = [sys.executable, str(tree / "benchmarks" / "bench_processes.py"), "--duration", str(duration),
               "--realtime", "5", "--commands", "1"]
    else:
        cmd = [sys.executable, "-c", _FLY, str(tree), engine, str(duration)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, cwd=tree, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"{tree}: {p.stderr.strip().splitlines()[-1] if p.stderr else p.returncode}")
    if engine == "processes":
        m = _RTF.search(p.stdout)
        if m is None:
            raise RuntimeError(f"{tree}: bench_processes printed no real-time factor: {p.stdout!r}")
        return float(m.group(1))
    return float(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rev", nargs="?", help="the revision to compare with (a commit, a tag, HEAD~3); "
                    "default: this tree (with --without)")
    ap.add_argument("--without", action="append", default=[], metavar="MODULE",
                    help="the before runs with this module unimportable (repeatable)")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--duration", type=float, default=120.0, help="seconds of flight per run")
    ap.add_argument("--processes", action="store_true", help="the three processes too (a minute a round)")
    a = ap.parse_args()
    if a.rev is None and not a.without:
        ap.error("give a revision, --without MODULE, or both")
    before = " ".join(filter(None, [a.rev, *(f"without {m}" for m in a.without)]))
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "rev"
        env = None
        if a.without:
            shim = Path(tmp) / "without"
            shim.mkdir()
            for m in a.without:
                (shim / f"{m}.py").write_text(f"raise ImportError('{m}: left out by bench_compare')\n")
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(shim),
                                                                         os.environ.get("PYTHONPATH")])))
        if a.rev is not None:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old), a.rev],
                           check=True, capture_output=True)
        try:
            got: dict[tuple[str, str], list[float]] = {}
            flights = FLIGHTS + (("processes",) if a.processes else ())
            for _ in range(a.rounds):
                for flight in flights:
                    for name, tree, e in (("rev", old if a.rev else ROOT, env), ("this", ROOT, None)):
                        got.setdefault((flight, name), []).append(_rtf(tree, flight, a.duration, e))
        finally:
            if a.rev is not None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                               capture_output=True)
    print(f"{a.rounds} rounds, {a.duration:g} s flights (the engines: best of 3 a run; the processes: one "
          f"flight a run); {before} against this tree")
    for flight in flights:
        r, t = got[(flight, "rev")], got[(flight, "this")]
        print(f"{flight:9s} {before}: best {max(r):6.1f}x median {statistics.median(r):6.1f}x   "
              f"this tree: best {max(t):6.1f}x median {statistics.median(t):6.1f}x   "
              f"ratio: best {max(t) / max(r):.2f}, median {statistics.median(t) / statistics.median(r):.2f}")


if __name__ == "__main__":
    main()
