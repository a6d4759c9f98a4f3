"""What every process shares: the instance's ports, the number checks, the stop signals, the heap settled
before the loop and the log format.

Instance N shifts every port by 10 N, as ArduPilot SITL does (docs/architecture.md).
"""

from __future__ import annotations

import argparse
import gc
import logging
import math
import signal
import socket
import sys
import threading

from mavdialect.geo import Origin, check_heading, parse_home, parse_origin
from mavdialect.wire import VERSION

HARNESS_PORT = 9002  # sim's lockstep server
VEHICLE_PORT = 14550  # the GCS listens; the firmware sends there
BENCH_PORT = 14555  # the sim's bench endpoint: 5 off the vehicle port, so no two instances collide
INSTANCE_STRIDE = 10


def add_version(ap: argparse.ArgumentParser) -> None:
    """`--version`: every command says which release it is."""
    ap.add_argument("--version", action="version", version=f"%(prog)s {VERSION}")


def port(base: int, instance: int) -> int:
    if not (0 <= instance <= 100):
        raise ValueError(f"instance must be 0..100, got {instance}")
    return base + INSTANCE_STRIDE * instance


def bind_towards(sock: socket.socket, host: str) -> None:
    """Bind an unbound UDP socket to the local address that reaches `host` (loopback for 127.0.0.1), so
    that it cannot be reached on any other interface."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect((socket.gethostbyname(host), 9))  # no datagram is sent: this only picks the route
        local = probe.getsockname()[0]
    finally:
        probe.close()
    sock.bind((local, 0))


def exclusive(sock: socket.socket) -> None:
    """Clear SO_REUSEADDR on a bound UDP server socket (mavutil's udpin sets it): with it, another local
    process could bind the same port and be handed its datagrams."""
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)


def finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def positive(text: str) -> float:
    v = finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def nonneg(text: str) -> float:
    v = finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return v


def fraction(text: str) -> float:
    v = finite(text)
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text!r}")
    return v


def home(text: str) -> Origin:
    """--home LAT,LON,ALT: the home origin (mavdialect.geo), refused with the reason."""
    try:
        return parse_origin(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def home_heading(text: str) -> tuple[Origin, float | None]:
    """--home LAT,LON,ALT[,HDG], as ArduPilot SITL's: the origin and the heading the aircraft starts at."""
    try:
        return parse_home(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def heading(text: str) -> float:
    """--heading DEG: clockwise from north, 0 .. 360."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    why = check_heading(v)
    if why:
        raise argparse.ArgumentTypeError(why)
    return v


def instance(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 0 <= n <= 100:
        raise argparse.ArgumentTypeError(f"instance must be 0..100, got {text!r}")
    return n


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM: every process stops cleanly on either."""
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def settle_heap() -> None:
    """After start-up, before the loop: collect once and move what lives on out of the collector's sight
    (`gc.freeze`), so a full collection in flight scans only what the flight makes. Its pauses were tens
    of milliseconds, long enough for the lockstep to resend frames."""
    gc.collect()
    gc.freeze()


def setup_logging(prog: str, level: str) -> None:
    logging.basicConfig(level=level, format=f"%(asctime)s {prog} %(levelname)s %(message)s",
                        stream=sys.stderr)
