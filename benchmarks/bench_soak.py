"""Soak: an hour of simulated flight over the three processes, as fast as they go, memory and speed watched.

    python benchmarks/bench_soak.py [--duration S] [--seed N]

quadsitl-sim at `--speed 0` with the paper's disturbance and a gusting wind, quadsitl-fw behind the AC4490
model with 5% RF loss, and a pymavlink GCS reading all telemetry that sends a random valid command every
few seconds of sim time (a position within the fence, with or without a yaw, a velocity, hold, the other
update law; the bench's wind changes too). Printed: each process's resident memory (VmRSS) at 100 s, 900 s
and the end of the flight, their growth from 100 s to 900 s (bar: within 3 MB), and the speed over each
stretch (it must stay flat: nothing slows down as the flight gets older).
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mavdialect import mavlink as ml  # noqa: E402
from mavdialect.wire import SIM, FlightState  # noqa: E402
from tests.helpers import Gcs  # noqa: E402
from tests.processes import free_udp_port, running, start  # noqa: E402

MARKS_S = (100.0, 900.0)


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _command(rng: random.Random, gcs: Gcs, bench: Gcs) -> str:
    k = rng.randrange(6)
    if k <= 1:
        n, e, d = rng.uniform(-3, 3), rng.uniform(-3, 3), -rng.uniform(0.7, 2.0)
        yaw = rng.uniform(-math.pi, math.pi)
        mask = 0x09F8 if k == 0 else 0x0DF8  # with a yaw, or without
        gcs.c.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, mask, n, e, d, 0, 0, 0,
                                                     0, 0, 0, yaw, 0)
        return "goto"
    if k == 2:
        gcs.c.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0,
                                                     rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0, 0, 0,
                                                     0, 0, 0)
        return "velocity"
    if k == 3:
        gcs.c.mav.command_long_send(1, 1, ml.MAV_CMD_DO_SET_MODE, 0, 1, FlightState.HOVER, 0, 0, 0, 0, 0)
        return "hold"
    if k == 4:
        gcs.c.mav.command_long_send(1, 1, ml.MAV_CMD_QS_SET_ADAPT, 0, rng.choice([0, 1]), 5.0, 0, 0, 0, 0, 0)
        return "law"
    bench.c.mav.command_long_send(*SIM, ml.MAV_CMD_QS_SIM_WIND, 0, rng.uniform(0, 2), rng.uniform(0, 360),
                                  rng.uniform(0, 0.5), 0.2, rng.uniform(0, 0.3), 2.0, 0)
    return "wind"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=3600.0, help="seconds of flight")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    hport, vport, bport = free_udp_port(), free_udp_port(), free_udp_port()
    with tempfile.TemporaryDirectory() as d, running(Path(d)) as procs:
        tmp = Path(d)
        gcs = Gcs(f"udpin:127.0.0.1:{vport}")
        bench = Gcs(f"udpout:127.0.0.1:{bport}", target=SIM)
        simp = start(procs, tmp, "sim", "sim.process", "--harness-port", str(hport), "--bench",
                    f"udpin:127.0.0.1:{bport}", "--speed", "0", "--wind", "paper", "--seed", str(a.seed),
                    "--summary", str(tmp / "summary.json"), "--trace", str(tmp / "trace.csv"))
        fw = start(procs, tmp, "fw", "firmware_model.host.process", "--sim-port", str(hport), "--link",
                   f"udpout:127.0.0.1:{vport}", "--radio-loss", "0.05", "--eeprom", str(tmp / "ee.bin"))
        try:
            assert gcs.wait_state(FlightState.DISARMED, 90), fw.text()
            assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, retries=3)[0] == ml.MAV_RESULT_ACCEPTED
            assert gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0, retries=3)[0] == \
                ml.MAV_RESULT_ACCEPTED
            bench.ping()
            marks: list[tuple[float, float, int, int]] = []  # sim s, wall s, sim RSS kB, fw RSS kB
            next_cmd, t, sent = 0.0, 0.0, 0
            todo = [*MARKS_S, a.duration]
            while todo:
                m = gcs.recv(None, 5.0)
                if m is not None and hasattr(m, "time_boot_ms"):
                    t = m.time_boot_ms / 1e3
                gcs.ping_if_due()
                bench.ping_if_due()
                bench.pump(0.0)
                if t >= next_cmd:
                    _command(rng, gcs, bench)
                    sent += 1
                    next_cmd = t + rng.uniform(2.0, 8.0)
                if t >= todo[0]:
                    marks.append((t, time.monotonic(), _rss_kb(simp.p.pid), _rss_kb(fw.p.pid)))
                    _, _, rs, rf = marks[-1]
                    print(f"t {t:7.1f} s: sim {rs / 1024:7.1f} MB, fw {rf / 1024:7.1f} MB", flush=True)
                    todo.pop(0)
                if simp.p.poll() is not None or fw.p.poll() is not None:
                    raise SystemExit(f"a process ended:\n{simp.text()[-2000:]}\n{fw.text()[-2000:]}")
        finally:
            gcs.close()
            bench.close()
    if len(marks) < 3:
        raise SystemExit(f"the flight must be longer than {MARKS_S[-1]:g} s to compare; got marks {marks}")
    (t1, w1, s1, f1), (t2, w2, s2, f2), (t3, w3, s3, f3) = marks
    print(f"memory from {t1:.0f} s to {t2:.0f} s of flight: sim {(s2 - s1) / 1024:+.2f} MB, fw "
          f"{(f2 - f1) / 1024:+.2f} MB (bar: within 3 MB); to {t3:.0f} s: sim {(s3 - s1) / 1024:+.2f} MB, "
          f"fw {(f3 - f1) / 1024:+.2f} MB")
    print(f"speed: {(t2 - t1) / (w2 - w1):.1f}x from {t1:.0f} s to {t2:.0f} s, {(t3 - t2) / (w3 - w2):.1f}x "
          f"from {t2:.0f} s to {t3:.0f} s; {sent} random commands")
    grown = max(s2 - s1, f2 - f1) / 1024
    if grown > 3.0:
        raise SystemExit(f"memory grew {grown:.2f} MB from {t1:.0f} s to {t2:.0f} s: over the 3 MB bar")


if __name__ == "__main__":
    main()
