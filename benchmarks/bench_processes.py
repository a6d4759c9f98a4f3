"""Speed of the three processes: quadsitl-sim, quadsitl-fw (fixed point, AC4490 radio model) and a GCS.

    python benchmarks/bench_processes.py [--duration S] [--realtime S] [--commands N]

1. `--speed 0`: a 120 s flight (arm, take off to 1 m, hover in the paper disturbance) as fast as the
   lockstep goes, with a pymavlink GCS reading all telemetry: the real-time factor (bar: 100x), through the
   AC4490 model and again with `--radio ideal` (bar: 120x).
2. The floor of that path (`bench_floor.py`): the same harness exchanges between two bare processes,
   sockets and codec only, and the three processes' ratio to it.
3. `--speed 1`: sim time against wall time over 60 s (bar: within 2%).
4. At `--speed 1`, the GCS's command-to-ACK latency through the default radio (wall clock): N arm/disarm
   commands, median and worst. It is the radio's physics, not a CPU figure: it must not drop as the
   emulation gets faster.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.bench_floor import floor_s  # noqa: E402
from groundstation.link import Link  # noqa: E402
from mavdialect import mavlink as ml  # noqa: E402
from mavdialect.wire import SIM, FlightState  # noqa: E402
from quadsitl.launch.up import load_kernels  # noqa: E402
from tests.helpers import Gcs  # noqa: E402
from tests.processes import Proc, free_udp_port, running, start  # noqa: E402


def hover_in_disturbance(procs: dict[str, Proc], gcs: Gcs, bench: Gcs) -> int:
    """The benchmarks' flight once the vehicle is up: arm, take off to 1 m, the paper's disturbance, and
    all telemetry read as a GCS does until the sim's flight ends; returns the messages read."""
    gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
    bench.ping()
    bench.command(ml.MAV_CMD_QS_SIM_DISTURBANCE, 1, 1.0, 0.5, 6.283185307179586)
    n = 0
    while procs["sim"].p.poll() is None:
        if gcs.recv(None, 1.0) is not None:
            n += 1
    return n


def _flight(tmp: Path, speed: float, duration: float, commands: int,
            radio: str = "ac4490") -> dict[str, float]:
    hport, vport, bport = free_udp_port(), free_udp_port(), free_udp_port()
    out = tmp / f"summary-{speed:g}-{radio}.json"
    with running(tmp) as procs:
        gcs = Gcs(f"udpin:127.0.0.1:{vport}")
        bench = Gcs(f"udpout:127.0.0.1:{bport}", target=SIM)
        try:
            start(procs, tmp, "sim", "sim.process", "--harness-port", str(hport), "--bench",
                  f"udpin:127.0.0.1:{bport}", "--speed", str(speed), "--duration", str(duration),
                  "--summary", str(out))
            start(procs, tmp, "fw", "firmware_model.host.process", "--sim-port", str(hport), "--link",
                  f"udpout:127.0.0.1:{vport}", "--eeprom", str(tmp / f"ee-{speed:g}-{radio}.bin"), "--radio",
                  radio)
            assert gcs.wait_heartbeat(60) is not None
            assert gcs.wait_state(FlightState.DISARMED, 60)
            lat = []
            for _ in range(commands):
                for on in (1, 0):
                    r = Link.command(gcs, ml.MAV_CMD_COMPONENT_ARM_DISARM, on, retries=0)
                    if r.ok and r.latency_s is not None:
                        lat.append(r.latency_s)
            n = hover_in_disturbance(procs, gcs, bench)
            procs["sim"].wait(30)
        finally:
            gcs.close()
            bench.close()
    s = json.loads(out.read_text())
    return {"rtf": s["rtf"], "sim_s": s["sim_s"], "wall_s": s["wall_s"], "messages": n,
            "ack_ms_median": 1e3 * statistics.median(lat) if lat else float("nan"),
            "ack_ms_max": 1e3 * max(lat) if lat else float("nan"), "acks": len(lat)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--realtime", type=float, default=60.0)
    ap.add_argument("--commands", type=int, default=10)
    a = ap.parse_args()
    load_kernels()  # untimed: on a fresh tree a child compiling them would miss the GCS's wait
    with tempfile.TemporaryDirectory() as tmp:
        fast = _flight(Path(tmp), 0.0, a.duration, 2)
        print(f"--speed 0, AC4490 model: {fast['sim_s']:.0f} s of flight in {fast['wall_s']:.1f} s: "
              f"{fast['rtf']:.1f}x real time (bar 100x); the GCS read {fast['messages']} messages")
        ideal = _flight(Path(tmp), 0.0, a.duration, 2, "ideal")
        print(f"--speed 0, --radio ideal: {ideal['sim_s']:.0f} s of flight in {ideal['wall_s']:.1f} s: "
              f"{ideal['rtf']:.1f}x real time (bar 120x); the GCS read {ideal['messages']} messages")
        wall, n = floor_s(a.duration)
        floor = a.duration / wall
        print(f"the floor (bench_floor.py: the same {n} harness frames between two bare processes): "
              f"{floor:.0f}x real time; the three processes run at {fast['rtf'] / floor:.2f} of it "
              f"({ideal['rtf'] / floor:.2f} with the ideal radio)")
        rt = _flight(Path(tmp), 1.0, a.realtime, a.commands)
        err = 100.0 * (rt["rtf"] - 1.0)
        print(f"--speed 1: {rt['sim_s']:.1f} s of sim time in {rt['wall_s']:.2f} s of wall time: "
              f"{rt['rtf']:.4f}x ({err:+.2f}%, bar within 2%)")
        print(f"command to COMMAND_ACK through the AC4490 model at --speed 1: median "
              f"{rt['ack_ms_median']:.0f} ms, worst {rt['ack_ms_max']:.0f} ms over {rt['acks']} commands")


if __name__ == "__main__":
    main()
