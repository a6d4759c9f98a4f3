"""`quadsitl-sim`: the plant as a process, time master of the lockstep over UDP (docs/processes.md).

It serves the harness on 127.0.0.1:9002 (+10 per instance), waits for the firmware, and flies: one frame
per 5 ms of sim time, paced to `--speed` (0: as fast as the lockstep goes, 1: real time, N: N times).
It says what it listens on, reports the achieved speed every few seconds, and stops cleanly on SIGINT or
SIGTERM, or after `--duration` seconds of flight; `--summary FILE` then writes the flight's figures and
`--trace FILE` has the 50 Hz state trace, written as it flies (the process keeps only the summary's RMS
window in memory, so a day-long run does not grow).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import select
import sys
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil

from harness.lockstep import Lockstep
from harness.options import (
    BENCH_PORT,
    HARNESS_PORT,
    add_version,
    exclusive,
    finite,
    fraction,
    heading,
    instance,
    nonneg,
    port,
    positive,
    settle_heap,
    setup_logging,
    stop_on_signals,
)
from harness.pairing import ENV as PAIR_ENV
from harness.pairing import PairingError
from harness.pairing import load_said as load_pairing
from harness.udp import UdpSimEnd
from mavdialect import use
from mavdialect.wire import SIM
from sim.bench import BY_NAME, Bench
from sim.disturbance import Disturbance
from sim.plant import TRACE_STATE, TRACE_STATE_NAMES
from sim.runner import SimRunner
from sim.scenario import SENSOR_MODES, Scenario
from sim.wind import DRAG_N_PER_MPS2, Wind

log = logging.getLogger("quadsitl-sim")
use()  # mavutil on the project's dialect


BENCH_FORGET_S = 10.0


def bench_link(url: str) -> Any:
    """The bench's connection. On udpin, a client not heard from for BENCH_FORGET_S is forgotten (the last
    one stays): thousands of senders once heard must not cost every bench message a send each."""
    conn = mavutil.mavlink_connection(url, source_system=SIM.sysid, source_component=SIM.compid,
                                      udp_timeout=BENCH_FORGET_S)
    if url.startswith("udpin:"):
        exclusive(conn.port)  # no other process may bind the bench's port and take what it is sent
    return conn


def _speed(text: str) -> float:
    v = nonneg(text)
    why = BY_NAME["SIM_SPEED"].fault(v)
    if why:
        raise argparse.ArgumentTypeError(why)
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadsitl-sim", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version(ap)
    ap.add_argument("--instance", type=instance, default=0, help="shifts every port by 10 per instance")
    ap.add_argument("--harness-port", type=int, default=None,
                    help=f"lockstep server port (default {HARNESS_PORT})")
    ap.add_argument("--bench", default=None, metavar="URL",
                    help=f"bench link, a mavutil connection string (default "
                         f"udpin:127.0.0.1:{BENCH_PORT}); 'none'")
    ap.add_argument("--speed", type=_speed, default=0.0,
                    help="0: as fast as possible, 1: real time, N (0.01 .. 1000)")
    ap.add_argument("--duration", type=nonneg, default=0.0, help="seconds of flight, then stop (0: run on)")
    ap.add_argument("--start", choices=("ground", "air"), default="ground",
                    help="on the ground at the origin (take off by command), or the paper's start in the air")
    ap.add_argument("--boot", type=nonneg, default=2.0,
                    help="air start: held still while the firmware calibrates, s")
    ap.add_argument("--sensors", choices=SENSOR_MODES, default="real")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--theta0", type=finite, default=0.1, help="initial pitch, rad (the paper's 0.1)")
    ap.add_argument("--heading", type=heading, default=0.0, metavar="DEG",
                    help="the heading the aircraft starts at, degrees clockwise from north (--home's HDG)")
    ap.add_argument("--wind", choices=("none", "paper"), default="none",
                    help="the paper's disturbance from the start (the bench link sets it in flight)")
    ap.add_argument("--D1", type=finite, default=1.0)
    ap.add_argument("--D2", type=finite, default=0.5)
    ap.add_argument("--omega", type=finite, default=2 * math.pi)
    ap.add_argument("--dt", type=positive, default=1e-3, help="physics step, s")
    ap.add_argument("--drag", type=nonneg, default=DRAG_N_PER_MPS2,
                    help="airframe drag, N per (m/s)^2, through which the wind acts (0: the paper's model)")
    ap.add_argument("--harness-timeout-ms", type=positive, default=5.0, help="resend a frame after this")
    ap.add_argument("--harness-loss", type=fraction, default=0.0, help="drop this fraction of frames sent")
    ap.add_argument("--summary", type=Path, default=None, metavar="FILE", help="write the figures at exit")
    ap.add_argument("--trace", type=Path, default=None, metavar="FILE",
                    help="the 50 Hz state trace as CSV (t and the plant's state), written as it flies")
    ap.add_argument("--window", type=positive, default=30.0, help="RMS window of the summary, s")
    ap.add_argument("--pair-file", type=Path, default=None, metavar="FILE",
                    help=f"the lockstep's pairing token (its first line; default ${PAIR_ENV}, else open)")
    ap.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return ap


class _Pacer:
    """Holds sim time to `speed` x wall time and measures the speed achieved."""

    def __init__(self, speed: float) -> None:
        self.speed = speed
        self.wall0 = time.monotonic()
        self.sim0 = 0.0
        self._mark = (self.wall0, 0.0)
        self.achieved = 0.0

    def start(self, sim_s: float) -> None:
        """The firmware answered: pace (and measure) from here, not from the wait for it."""
        self.wall0 = time.monotonic()
        self.sim0 = sim_s
        self._mark = (self.wall0, sim_s)

    def pace(self, sim_s: float) -> None:
        now = time.monotonic()
        if self.speed > 0:
            ahead = (sim_s - self.sim0) / self.speed - (now - self.wall0)
            if ahead > 0:
                time.sleep(min(ahead, 0.1))  # short: signals and the bench are served in between
                now = time.monotonic()
        w, s = self._mark
        if now - w >= 1.0:
            self.achieved = (sim_s - s) / (now - w)
            self._mark = (now, sim_s)


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    setup_logging("quadsitl-sim", a.log_level)
    dist = Disturbance("paper" if a.wind == "paper" else "none", a.D1, a.D2, a.omega)
    scen = Scenario(disturbance=dist, sensors=a.sensors, theta0=a.theta0, seed=a.seed, dt=a.dt, boot_s=a.boot,
                    start=a.start, heading_deg=a.heading)
    vehicle = scen.build()
    hport = a.harness_port if a.harness_port is not None else port(HARNESS_PORT, a.instance)
    try:
        pairing = load_pairing(a.pair_file, log)
    except PairingError:
        return 2
    try:
        end = UdpSimEnd("127.0.0.1", hport, timeout_s=a.harness_timeout_ms / 1e3, loss=a.harness_loss,
                        seed=a.seed + 101, pairing=pairing)
    except OSError as e:
        log.error("cannot listen on udp 127.0.0.1:%d: %s", hport, e)
        return 2
    stopping = stop_on_signals()
    end.stop = stopping.is_set
    runner = SimRunner(vehicle, Lockstep(end), scen.hold_s)
    pacer = _Pacer(a.speed)
    burl = a.bench or f"udpin:127.0.0.1:{port(BENCH_PORT, a.instance)}"
    bconn = None
    if burl != "none":
        try:
            bconn = bench_link(burl)
        except Exception as e:  # the port taken, a bad string: say so and stop before flying
            log.error("bench link %s: %s", burl, e)
            end.close()
            return 2

    def status() -> dict[str, float]:
        st = end.stats
        return {"frames": st.frames, "resent": st.resent, "duplicates": st.duplicates, "stale": st.stale,
                "speed": pacer.achieved, "connected": 1.0 if end.connected else 0.0}

    bench = Bench(vehicle, Wind(a.seed + 303, a.drag), bconn.write if bconn is not None else (lambda b: None),
                  a.speed, status)
    per_trace = 4  # 50 Hz rows: t and the plant's TRACE_STATE
    trace_idx = list(TRACE_STATE)
    k_end = runner.boot_frames + round(a.duration * 1e6 / runner.frame_us) if a.duration else sys.maxsize
    window: deque[tuple[float, ...]] = deque(maxlen=round(a.window * 50) + 1)  # the summary's RMS window
    trace_file = None
    if a.trace is not None:
        try:
            trace_file = a.trace.open("w")
        except OSError as e:
            log.error("trace file %s: %s", a.trace, e)
            end.close()
            return 2
        trace_file.write(",".join(("t", *TRACE_STATE_NAMES)) + "\n")
    settle_heap()
    last_say = time.monotonic()
    t_start = time.monotonic()
    wait_s = 0.0
    why_lost = ""
    print(f"quadsitl-sim: harness on udp 127.0.0.1:{end.address[1]}, {end.pairing_said}; bench link {burl}; "
          f"speed {'as fast as possible' if a.speed == 0 else f'{a.speed:g}x'}", flush=True)
    while not stopping.is_set():
        try:
            if bconn is not None and (bconn.fd is None or select.select([bconn.fd], [], [], 0.0)[0]):
                data = bconn.recv()  # (asked only when something has come: a recv that finds none costs more)
                if data:
                    bench.receive(bytes(data) if not isinstance(data, str) else data.encode("latin-1"))
            bench.tick(runner.time_us / 1e6, time.monotonic(), max(0.0, runner.time_us / 1e6 - scen.hold_s))
            while runner.released_kg:  # the firmware opened the payload release
                bench.released(runner.released_kg.pop(0))
        except Exception:  # the bench must never stop the flight
            log.exception("bench link")
        if bench.speed != pacer.speed:  # SIM_SPEED in flight: pace from here at the new speed
            pacer.speed = bench.speed
            pacer.start(runner.time_us / 1e6)
        if pacer.speed == 0.0 and bench.wind.still and runner.last is not None \
                and runner.k > runner.boot_frames:
            # as fast as it goes, in still air: on to the next trace row in windows (`run_to`: the
            # frames up to the firmware's hold in one compiled call and one datagram). Paced, frame by
            # frame, so that the firmware's radio runs on the wall clock at the frames' own times.
            ans = runner.run_to(min(runner.k + per_trace - (runner.k - 1 - runner.boot_frames) % per_trace,
                                    k_end))
            bench.frames_made((runner.time_us - runner.frame_us) / 1e6)
        else:
            ans = runner.step()
        if ans is None:
            break
        if runner.k == 1:
            wait_s = time.monotonic() - t_start
            pacer.start(runner.time_us / 1e6)
        if not runner.flying:
            continue
        s = vehicle.state
        if vehicle.lost():
            why_lost = f"the aircraft is lost at t = {runner.t:.3f} s (state {np.round(s[:9], 3).tolist()})"
            log.error(why_lost)
            break
        if (runner.k - 1 - runner.boot_frames) % per_trace == 0:
            row = (runner.t, *s[trace_idx].tolist())
            window.append(row)
            if trace_file is not None:
                trace_file.write(",".join(map(repr, row)) + "\n")  # repr: every bit of the double
        pacer.pace(runner.time_us / 1e6)
        now = time.monotonic()
        if now - last_say >= 5.0:
            st = end.stats
            log.info("t %.1f s, speed %.1fx, frames %d, resent %d, duplicates %d, stale %d", runner.t,
                     pacer.achieved, st.frames, st.resent, st.duplicates, st.stale)
            last_say = now
        if runner.k >= k_end:
            break
    if not stopping.is_set():
        runner.lock.flush()
    wall = time.monotonic() - pacer.wall0
    if trace_file is not None:
        trace_file.close()
    end.close()
    if bconn is not None:
        bconn.close()
    if a.summary is not None:
        tr = np.array(window) if window else np.zeros((0, 1 + len(TRACE_STATE)))
        win = tr[tr[:, 0] >= tr[-1, 0] - a.window] if len(tr) else tr
        summary = {
            "sim_s": runner.t, "wall_s": wall, "wait_s": wait_s,
            "rtf": (runner.time_us / 1e6 - pacer.sim0) / wall if wall > 0 else 0.0,
            "lost": why_lost, "lockstep": end.stats.as_dict(), "fw_boot": end.fw_boot,
            "environment": [list(p) for p in bench.periods],
            "rms_m": {ax: float(np.sqrt(np.mean(win[:, i + 1] ** 2))) if len(win) else None
                      for i, ax in enumerate("xyz")},
            "trace_file": str(a.trace) if a.trace is not None else None,
        }
        a.summary.write_text(json.dumps(summary))
    log.info("stopped at t %.2f s after %.1f s of wall time", runner.t, wall)
    return 3 if why_lost else 0


if __name__ == "__main__":
    sys.exit(main())
