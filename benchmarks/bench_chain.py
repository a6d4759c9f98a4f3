"""Where a tick's wall time goes in the three processes: the lockstep's chain, end to end.

    python benchmarks/bench_chain.py [--duration S]

The sim waits for the firmware's answer before it can integrate on, and the firmware waits for the sim's
frames, so a tick's wall time is a chain: the sim makes the next window and encodes and sends it; the
firmware wakes, receives and parses it and checks it, runs it (its tick), and sends the answer; the sim
wakes and takes it. The firmware's link, SCI and radio work comes after its answer and runs beside the
sim's next window. This flies `bench_processes.py`'s flight (`--speed 0`, the AC4490 model, a GCS reading
all telemetry; arm, take off to 1 m, the paper's disturbance) with quadsitl-sim and quadsitl-fw each
under a recorder (`--child`: the process's own main, with time stamps taken around the harness's calls,
on the machine's monotonic clock that both processes share), and prints the median of each link of the
chain over the middle half of the flight's windows.
"""

from __future__ import annotations

import argparse
import atexit
import json
import signal
import statistics
import sys
import tempfile
import time
from bisect import bisect_left
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

STAMPS: dict[str, list[float]] = {}


def _stamped(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """fn, recording its start (`name`.in) and its end (`name`.out) on the monotonic clock."""
    ins, outs = STAMPS.setdefault(f"{name}.in", []), STAMPS.setdefault(f"{name}.out", [])

    def wrapped(*a: Any, **k: Any) -> Any:
        ins.append(time.perf_counter())
        r = fn(*a, **k)
        outs.append(time.perf_counter())
        return r
    return wrapped


def _child(which: str, out: str, argv: list[str]) -> int:
    """quadsitl-fw's main (`which` "fw") or quadsitl-sim's ("sim") with the recorder; stamps to `out`."""
    from harness import udp

    atexit.register(lambda: Path(out).write_text(json.dumps(STAMPS)))
    if which == "sim":
        import sim.process

        end = udp.UdpSimEnd
        end.post_many = _stamped("send", end.post_many)  # type: ignore[method-assign]
        end._wait = _stamped("wait", end._wait)  # type: ignore[method-assign]
        return sim.process.main(argv)
    import firmware_model.host.process as fwp

    real_select = fwp.select.select

    class _Select:  # the process's select, its return stamped: the firmware's wake-up
        @staticmethod
        def select(*a: Any) -> Any:
            r = real_select(*a)
            STAMPS.setdefault("woke", []).append(time.perf_counter())
            return r

    fwp.select = _Select  # type: ignore[assignment]
    fe = udp.UdpFirmwareEnd
    fe._serve_window = _stamped("window", fe._serve_window)  # type: ignore[method-assign]
    host = fwp.FirmwareHost
    host.answer_window = _stamped("run", host.answer_window)  # type: ignore[method-assign]
    host.after_window = _stamped("after", host.after_window)  # type: ignore[method-assign]
    fe._send = _stamped("answer", fe._send)  # type: ignore[method-assign]
    return fwp.main(argv)


def chain(duration: float) -> dict[str, float]:
    """The median of each link of a tick's chain, µs, and the windows it is taken over."""
    from benchmarks.bench_processes import hover_in_disturbance
    from mavdialect.wire import SIM, FlightState
    from tests.helpers import Gcs
    from tests.processes import free_udp_port, running, start

    with tempfile.TemporaryDirectory() as d, running(Path(d)) as procs:
        tmp = Path(d)
        hport, vport, bport = free_udp_port(), free_udp_port(), free_udp_port()
        with Gcs(f"udpin:127.0.0.1:{vport}") as gcs, Gcs(f"udpout:127.0.0.1:{bport}", target=SIM) as bench:
            start(procs, tmp, "sim", "benchmarks.bench_chain", "--child", "sim", str(tmp / "sim.json"),
                  "--harness-port", str(hport), "--bench", f"udpin:127.0.0.1:{bport}", "--speed", "0",
                  "--duration", str(duration))
            start(procs, tmp, "fw", "benchmarks.bench_chain", "--child", "fw", str(tmp / "fw.json"),
                  "--sim-port", str(hport), "--link", f"udpout:127.0.0.1:{vport}", "--eeprom",
                  str(tmp / "ee.bin"))
            if not gcs.wait_state(FlightState.DISARMED, 120):
                raise RuntimeError(f"no vehicle: {procs['fw'].text()[-2000:]}")
            hover_in_disturbance(procs, gcs, bench)
            procs["fw"].p.send_signal(signal.SIGINT)  # it stops cleanly and writes its stamps
            procs["fw"].p.wait(60)
        s, f = (json.loads((tmp / n).read_text()) for n in ("sim.json", "fw.json"))
    return links(s, f)


def links(s: dict[str, list[float]], f: dict[str, list[float]]) -> dict[str, float]:
    """A tick's chain from the stamps: for each window the firmware ran, the sim's send before it, the
    firmware's wake-up and answer around it and the sim's return from its wait after."""
    woke, answers = f["woke"], f["answer.in"]
    rows = []
    for w_in, r_in, r_out, a_in, a_out in zip(f["window.in"], f["run.in"], f["run.out"], f["after.in"],
                                              f["after.out"], strict=False):
        i = bisect_left(s["send.out"], w_in) - 1  # the sim's send that this window is
        j = bisect_left(woke, w_in) - 1  # the firmware's wake-up that received it
        k = bisect_left(answers, r_out)  # its answer's send
        m = bisect_left(s["wait.out"], r_out)  # the sim's wait that took the answer
        if min(i, j) < 0 or k >= len(answers) or m >= len(s["wait.out"]):
            continue
        nxt = bisect_left(s["send.in"], s["wait.out"][m])  # the sim's next send
        rows.append({
            "sim: encode and send the window": s["send.out"][i] - s["send.in"][i],
            "the send to the firmware's wake-up": woke[j] - s["send.out"][i],
            "firmware: receive, parse and check it": r_in - woke[j],
            "firmware: run it (its tick)": r_out - r_in,
            "firmware: frame and send the answer": f["answer.out"][k] - r_out,
            "the answer to the sim's return from its wait": s["wait.out"][m] - f["answer.out"][k],
            "sim: the answer applied, the next window made": s["send.in"][nxt] - s["wait.out"][m]
            if nxt < len(s["send.in"]) else float("nan"),
            "firmware, beside the sim: its link, SCI and radio": a_out - a_in,
        })
    mid = rows[len(rows) // 4: 3 * len(rows) // 4]
    out = {name: 1e6 * statistics.median(r[name] for r in mid) for name in mid[0]} if mid else {}
    out["windows"] = float(len(mid))
    return out


def main() -> None:
    if sys.argv[1:2] == ["--child"]:
        sys.exit(_child(sys.argv[2], sys.argv[3], sys.argv[4:]))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of flight")
    a = ap.parse_args()
    from quadsitl.launch.up import load_kernels

    load_kernels()
    got = chain(a.duration)
    n = int(got.pop("windows", 0))
    print(f"a tick of the three processes, the median of {n} windows (the middle half of a {a.duration:g} s "
          f"flight), µs:")
    beside = "firmware, beside the sim: its link, SCI and radio"
    total = sum(v for k, v in got.items() if k != beside)
    for name, us in got.items():
        if name != beside:
            print(f"  {us:7.1f}  {name}")
    print(f"  {total:7.1f}  the chain (the medians summed: about a tick's wall time)")
    print(f"  {got[beside]:7.1f}  ({beside})")


if __name__ == "__main__":
    main()
