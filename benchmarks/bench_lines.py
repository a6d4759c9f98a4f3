"""The Python a 20 ms tick executes: lines and calls per tick, by module and by function.

    python benchmarks/bench_lines.py [--engine firmware|ideal|processes] [--process fw|sim] [--top N]
                                     [--short S] [--long S] [--kernels]

Flies the reference flight (`--engine firmware --arith fixed --sensors real`, or the ideal engine's
`--preset mcu --adapt alt --wind paper`) twice under `sys.settrace`, for `--short` and `--long` seconds,
and prints the difference divided by the difference in ticks: what one more tick of flight costs in
Python, with the set-up and the boot counted out. Compiled kernels run no Python lines, so the count is
the glue around them. Unlike a time, it does not wander with the shared machine's speed; a change to the
glue shows in it exactly (docs/performance.md uses it to say what the speed bars need).

`--kernels` adds the other half of a tick's budget, over the same ticks (the long flight less the
short): their wall time unprofiled (each flight the best of three), and the numba dispatchers' own
times under cProfile, which are the compiled work (their dispatch included).

`--engine processes` counts the quadsitl-fw process instead (or with `--process sim` quadsitl-sim), in
`bench_processes.py`'s flight (`--speed 0`, the AC4490 model, a GCS reading all telemetry; arm, take off
to 1 m, the paper's disturbance): its frames, its tick, its vehicle link, its SCI and radio, its harness
end, a tick (the process runs itself under the same counter, `--child`, and writes its counts at the
end).
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import pstats
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from types import CodeType, FrameType
from typing import Any, TypeVar

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from quadsitl.engines import run
from quadsitl.engines.config import RunConfig

ROOT = Path(__file__).resolve().parents[1]
TICK_S = 0.02
T = TypeVar("T")


def _config(engine: str, duration: float) -> RunConfig:
    if engine == "firmware":
        return RunConfig(engine="firmware", arith="fixed", sensors="real", duration=duration)
    return RunConfig(preset="mcu", overrides={"adapt": "alt"}, wind="paper", duration=duration)


_WHERE: dict[CodeType, tuple[str, str]] = {}


def _where(frame: FrameType) -> tuple[str, str]:
    """(module, function) of a frame's code, worked out once a code object (a path's resolve is slow)."""
    code = frame.f_code
    got = _WHERE.get(code)
    if got is None:
        try:
            module = str(Path(code.co_filename).resolve().relative_to(ROOT))
        except ValueError:
            module = "(outside: " + Path(code.co_filename).name + ")"
        got = _WHERE[code] = (module, code.co_qualname)
    return got


Counts = tuple[Counter[tuple[str, str]], Counter[tuple[str, str]]]


def _counted(fn: Callable[[], T]) -> tuple[T, Counts]:
    """fn's result, and the lines and calls per (module, function) it ran."""
    lines: Counter[tuple[str, str]] = Counter()
    calls: Counter[tuple[str, str]] = Counter()

    def trace(frame: FrameType, event: str, arg: Any) -> Any:
        if event == "call":
            calls[_where(frame)] += 1
            return trace
        if event == "line":
            lines[_where(frame)] += 1
        return trace

    sys.settrace(trace)
    try:
        out = fn()
    finally:
        sys.settrace(None)
    return out, (lines, calls)


def count(cfg: RunConfig) -> Counts:
    """Lines and calls per (module, function) in one flight."""
    return _counted(lambda: run(cfg))[1]


def _child(which: str, out: str, argv: list[str]) -> int:
    """quadsitl-fw's main (`which` "fw") or quadsitl-sim's ("sim") under the counter; its counts to `out`
    (JSON) when it stops."""
    import json

    main = importlib.import_module("firmware_model.host.process" if which == "fw" else "sim.process").main
    rc, (lines, calls) = _counted(lambda: main(argv))
    Path(out).write_text(json.dumps({"lines": [[*k, v] for k, v in lines.items()],
                                     "calls": [[*k, v] for k, v in calls.items()]}))
    return rc


def count_processes(duration: float, which: str = "fw") -> Counts:
    """Lines and calls per (module, function) of the firmware process (`which` "fw") or the sim's ("sim")
    in one three-process flight."""
    import json
    import signal
    import tempfile

    from benchmarks.bench_processes import hover_in_disturbance
    from mavdialect.wire import SIM, FlightState
    from tests.helpers import Gcs
    from tests.processes import free_udp_port, running, start

    with tempfile.TemporaryDirectory() as d, running(Path(d)) as procs:
        tmp = Path(d)
        hport, vport, bport = free_udp_port(), free_udp_port(), free_udp_port()
        gcs, bench = Gcs(f"udpin:127.0.0.1:{vport}"), Gcs(f"udpout:127.0.0.1:{bport}", target=SIM)
        with gcs, bench:
            counted = ("benchmarks.bench_lines", "--child", which, str(tmp / "counts.json"))
            start(procs, tmp, "sim", *(counted if which == "sim" else ("sim.process",)), "--harness-port",
                  str(hport), "--bench", f"udpin:127.0.0.1:{bport}", "--speed", "0", "--duration",
                  str(duration))
            start(procs, tmp, "fw", *(counted if which == "fw" else ("firmware_model.host.process",)),
                  "--sim-port", str(hport), "--link", f"udpout:127.0.0.1:{vport}", "--eeprom",
                  str(tmp / "ee.bin"))
            if not gcs.wait_state(FlightState.DISARMED, 120):
                raise RuntimeError(f"no vehicle: {procs['fw'].text()[-2000:]}")
            hover_in_disturbance(procs, gcs, bench)
            if which == "fw":  # the sim stops at the end of its flight; the firmware when told
                procs["fw"].p.send_signal(signal.SIGINT)  # it stops cleanly and writes its counts
                procs["fw"].p.wait(60)
        got = json.loads((tmp / "counts.json").read_text())
    return Counter({(m, f): n for m, f, n in got["lines"]}), Counter({(m, f): n for m, f, n in got["calls"]})


def _kernel_times(cfg: RunConfig) -> dict[str, float]:
    """Each numba kernel's own time (s) in one flight under cProfile, its dispatch included."""
    from numba.core.registry import CPUDispatcher

    prof = cProfile.Profile()
    prof.runcall(run, cfg)
    out: dict[str, float] = {}
    for (path, line, name), row in pstats.Stats(prof).stats.items():  # type: ignore[attr-defined]
        try:
            module = str(Path(path).resolve().relative_to(ROOT).with_suffix("")).replace("/", ".")
            obj = getattr(importlib.import_module(module), name, None)
        except (ValueError, ImportError):
            continue
        # the kernel defined there (not a method of the same name, nor a kernel imported from elsewhere)
        if isinstance(obj, CPUDispatcher) and obj.py_func.__code__.co_firstlineno == line:
            out[f"{module}.{name}"] = out.get(f"{module}.{name}", 0.0) + row[2]
    return out


def kernels(short: RunConfig, long: RunConfig) -> tuple[float, list[tuple[float, str]]]:
    """One more tick of flight, as the line count takes it (the long flight less the short, so set-up,
    warm-up and boot drop out): its wall time unprofiled (s, each flight the best of three) and each
    numba kernel's own time in it under cProfile (s)."""
    ticks = round((long.duration - short.duration) / TICK_S)
    walls = [min(run(c)[0]["wall_s"] for _ in range(3)) for c in (short, long)]
    k0, k1 = _kernel_times(short), _kernel_times(long)
    per = [((k1[name] - k0.get(name, 0.0)) / ticks, name) for name in k1]
    return (walls[1] - walls[0]) / ticks, sorted(per, reverse=True)


def main() -> None:
    if sys.argv[1:2] == ["--child"]:
        sys.exit(_child(sys.argv[2], sys.argv[3], sys.argv[4:]))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--engine", choices=("firmware", "ideal", "processes"), default="firmware")
    ap.add_argument("--process", choices=("fw", "sim"), default="fw",
                    help="with --engine processes: the process counted")
    ap.add_argument("--short", type=float, default=10.0, help="the shorter flight, s")
    ap.add_argument("--long", type=float, default=30.0, help="the longer flight, s")
    ap.add_argument("--top", type=int, default=25, help="functions listed")
    ap.add_argument("--kernels", action="store_true", help="also time the compiled kernels (cProfile)")
    a = ap.parse_args()
    if not 0 < a.short < a.long:
        ap.error("need 0 < --short < --long")
    if a.kernels and a.engine == "processes":
        ap.error("--kernels times the engines in this process, not the three processes")
    if a.engine == "processes":
        (l0, c0), (l1, c1) = count_processes(a.short, a.process), count_processes(a.long, a.process)
        what = f"the three processes' quadsitl-{a.process}"
    else:
        run(_config(a.engine, 1.0))  # every kernel loaded before counting
        (l0, c0), (l1, c1) = count(_config(a.engine, a.short)), count(_config(a.engine, a.long))
        what = f"{a.engine} engine"
    ticks = round((a.long - a.short) / TICK_S)
    lines = {k: (l1[k] - l0.get(k, 0)) / ticks for k in l1}
    calls = {k: (c1[k] - c0.get(k, 0)) / ticks for k in c1}
    print(f"{what}: {sum(lines.values()):.0f} Python lines and {sum(calls.values()):.0f} calls a "
          f"20 ms tick ({a.long:g} s less {a.short:g} s of flight, {ticks} ticks)")
    by_module: Counter[str] = Counter()
    for (module, _), n in lines.items():
        by_module[module] += round(n * ticks)
    print("\nlines a tick, by module:")
    for module, n in by_module.most_common():
        if n / ticks >= 0.5:
            print(f"  {n / ticks:7.1f}  {module}")
    print(f"\nthe {a.top} functions with the most lines a tick (lines, calls):")
    for key in sorted(lines, key=lambda k: -lines[k])[:a.top]:
        print(f"  {lines[key]:7.1f} {calls.get(key, 0.0):6.2f}  {key[0]}: {key[1]}")
    if a.kernels:
        tick_s, ks = kernels(_config(a.engine, a.short), _config(a.engine, a.long))
        total = sum(t for t, _ in ks)
        print(f"\na tick unprofiled: {tick_s * 1e6:.1f} us ({TICK_S / tick_s:.0f}x real time); its compiled "
              f"kernels, cProfile's own times: {total * 1e6:.1f} us; the rest, "
              f"{(tick_s - total) * 1e6:.1f} us, is the Python above")
        for t, name in ks:
            if t >= 0.05e-6:
                print(f"  {t * 1e6:7.1f} us  {name}")


if __name__ == "__main__":
    main()
