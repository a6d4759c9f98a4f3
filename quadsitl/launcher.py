"""`quadsitl up`: start quadsitl-sim and quadsitl-fw together, forward their logs, stop them together.

Instance N shifts every port by 10 N. It prints the endpoints a ground station needs, prefixes each
process's log lines with its name, and on Ctrl-C (SIGINT) or SIGTERM stops both cleanly; if one dies it
says which, with its exit code, and stops the other. Until the ground-station shell exists, fly it from
any MAVLink GCS on the vehicle link (e.g. `mavproxy.py --master udpin:127.0.0.1:14550`).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import IO

from harness.options import (
    BENCH_PORT,
    HARNESS_PORT,
    VEHICLE_PORT,
    fraction,
    instance,
    nonneg,
    port,
    stop_on_signals,
)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--instance", type=instance, default=0, help="shifts every port by 10 per instance")
    ap.add_argument("--speed", type=nonneg, default=1.0, help="0: as fast as possible, 1: real time, N")
    ap.add_argument("--radio", choices=("ac4490", "ideal"), default="ac4490")
    ap.add_argument("--radio-loss", type=fraction, default=0.0)
    ap.add_argument("--sensors", choices=("ideal", "real"), default="real")
    ap.add_argument("--arith", choices=("fixed", "float"), default="fixed")
    ap.add_argument("--wind", choices=("none", "paper"), default="none",
                    help="the paper's disturbance from the start")
    ap.add_argument("--eeprom", default=None, help="the firmware's EEPROM image (default eeprom[-N].bin)")
    ap.add_argument("--seed", type=int, default=0)


def _forward(name: str, stream: IO[str]) -> None:
    for line in stream:
        sys.stdout.write(f"[{name}] {line}")
        sys.stdout.flush()


def main(a: argparse.Namespace) -> int:
    n = a.instance
    sim_cmd = [sys.executable, "-m", "sim.process", "--instance", str(n), "--speed", str(a.speed),
               "--sensors", a.sensors, "--wind", a.wind, "--seed", str(a.seed)]
    fw_cmd = [sys.executable, "-m", "firmware_model.process", "--instance", str(n), "--radio", a.radio,
              "--radio-loss", str(a.radio_loss), "--arith", a.arith, "--seed", str(a.seed)]
    if a.eeprom:
        fw_cmd += ["--eeprom", a.eeprom]
    print(f"quadsitl up (instance {n}): vehicle link udpin:127.0.0.1:{port(VEHICLE_PORT, n)} (a GCS listens "
          f"there), sim bench udpout:127.0.0.1:{port(BENCH_PORT, n)}, harness udp 127.0.0.1:"
          f"{port(HARNESS_PORT, n)}; Ctrl-C stops all", flush=True)
    procs: dict[str, subprocess.Popen[str]] = {}
    stop = stop_on_signals()
    for name, cmd in (("sim", sim_cmd), ("fw", fw_cmd)):
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        procs[name] = p
        assert p.stdout is not None
        threading.Thread(target=_forward, args=(name, p.stdout), daemon=True).start()
    code = 0
    while not stop.is_set():
        dead = [(k, p.returncode) for k, p in procs.items() if p.poll() is not None]
        if dead:
            k, rc = dead[0]
            print(f"quadsitl up: quadsitl-{k} exited with code {rc}; stopping the rest", flush=True)
            code = 1
            break
        time.sleep(0.1)
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for k, p in procs.items():
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            print(f"quadsitl up: quadsitl-{k} did not stop; killing it", flush=True)
            p.kill()
            p.wait(timeout=10)
    print("quadsitl up: stopped", flush=True)
    return code


def run(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="quadsitl up", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap)
    return main(ap.parse_args(argv))
