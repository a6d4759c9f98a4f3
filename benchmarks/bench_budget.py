"""The time budget of one 20 ms tick (four ATD frames and one controller step), split by stage.

    python benchmarks/bench_budget.py [--duration S] [--arith fixed|float] [--sensors ideal|real]

The sim, the firmware, its vehicle link and the AC4490 model fly in one process, as the three processes
would run them but for the sockets and the harness codec: the paper's start and disturbance, the firmware
hovering (autostart), its telemetry at the design rates into the radio model and out to a ground station
that parses every byte with pymavlink. Each stage's entry point is wrapped in a timer (wall time,
`time.perf_counter`); a stage's own time is its calls' time less the wrapped stages called inside it, less
the wrappers' own cost, measured on a no-op and taken off per call (timing still costs some: the sum of
the stages is printed against the unwrapped tick). Printed per tick: each stage's microseconds, its share
of the sum, and its calls. The stages the flight in one process does not have are timed on
their own components, the same number of times the three processes would run them: the harness codec
(encode and parse: every sensor frame, and one cumulative answer per frame the sim waits for), and a
bare round trip between two processes on loopback UDP (the floor of the three-process path: sockets
only, one exchange per frame the lockstep must wait for).
Finally the flight again, unwrapped, for the true total.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this tree, not an installed copy

from firmware_model.app.control_task import FixedPointTask, FloatTask  # noqa: E402
from firmware_model.app.estimator import Estimator  # noqa: E402
from firmware_model.app.firmware import Firmware  # noqa: E402
from firmware_model.app.flight import Flight  # noqa: E402
from firmware_model.app.link import VehicleLink  # noqa: E402
from firmware_model.app.params import Params  # noqa: E402
from firmware_model.chip.atd import Atd  # noqa: E402
from firmware_model.chip.sci import Sci  # noqa: E402
from firmware_model.devices.ac4490 import Ac4490, RadioParams  # noqa: E402
from firmware_model.host.process import FirmwareHost  # noqa: E402
from harness import InMemoryTransport, Lockstep  # noqa: E402
from harness.codec import Framer, parse  # noqa: E402
from harness.frames import (  # noqa: E402
    FRAME_US,
    ActuatorFrame,
    SensorFrame,
)
from mavdialect import mavlink as ml  # noqa: E402
from mavdialect.wire import SIM, VEHICLE  # noqa: E402
from quadsitl.engines.config import RunConfig  # noqa: E402
from quadsitl.engines.firmware import firmware_config, scenario  # noqa: E402
from sim.runner import SimRunner  # noqa: E402
from sim.vehicle import Vehicle  # noqa: E402

FRAMES_PER_TICK = 4
# (stage, class, method): the entry points timed, in the order printed
STAGES: tuple[tuple[str, type, str], ...] = (
    ("sim: frame loop and lockstep (glue)", SimRunner, "step"),
    ("sim: plant, ESC and battery (RK4 kernel)", Vehicle, "advance"),
    ("sim: sensors (ATD voltages)", Vehicle, "adc_voltages"),
    ("sim: sensors, held at boot", Vehicle, "held_adc_voltages"),
    ("sim: position fix", Vehicle, "position_fix"),
    ("sim: pulses into the ESCs", Vehicle, "set_pulses"),
    ("lockstep: frame to float32 (in memory)", Lockstep, "_frame"),
    ("firmware host (glue)", FirmwareHost, "on_frame"),
    ("firmware: frame (glue)", Firmware, "on_frame"),
    ("firmware: ATD conversion", Atd, "convert"),
    ("firmware: tick (glue)", Firmware, "_tick"),
    ("firmware: estimator and battery, from the sums", Estimator, "tick"),
    ("firmware: estimator", Estimator, "update"),
    ("firmware: battery", Estimator, "battery"),
    ("firmware: monitor", Firmware, "_watch"),
    ("firmware: flight state machine", Flight, "tick"),
    ("firmware: controller and mixer, fixed point", FixedPointTask, "step_mix"),
    ("firmware: controller and mixer, float", FloatTask, "step_mix"),
    ("firmware: PWM registers and the bookings", Firmware, "_write_duties"),
    ("vehicle link: telemetry and its encoding", VehicleLink, "tick"),
    ("vehicle link: parsing what comes in", VehicleLink, "receive"),
    ("SCI: queue", Sci, "send"),
    ("SCI: line out", Sci, "drain"),
    ("radio model: host pump (glue)", FirmwareHost, "pump"),
    ("radio model: from the vehicle", Ac4490, "from_vehicle"),
    ("radio model: the air", Ac4490, "advance"),
)


class Timers:
    """Own time per stage: a stack of open calls, each call's time less its wrapped callees'."""

    def __init__(self) -> None:
        self.own: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[float] = []  # per open call: its callees' time

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        clock, stack, own, calls = time.perf_counter, self._stack, self.own, self.calls

        def timed(*a: Any, **k: Any) -> Any:
            stack.append(0.0)
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                dt = clock() - t0
                inner = stack.pop()
                own[name] += dt - inner
                calls[name] += 1
                if stack:
                    stack[-1] += dt
        return timed


def _overhead_s() -> float:
    """What one wrapped call costs beyond the call itself."""
    def g() -> None:
        return None

    f = Timers().wrap("noop", g)
    n = 200_000
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    wrapped = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(n):
        g()
    bare = time.perf_counter() - t0
    return (wrapped - bare) / n


class BudgetFlight:
    """One flight, built before it is timed (the host's boot warms its kernels up on frames of its own)."""

    def __init__(self, a: argparse.Namespace) -> None:
        cfg = RunConfig(engine="firmware", arith=a.arith, sensors=a.sensors, wind="paper",
                        duration=a.duration)
        scen = scenario(cfg)
        fc = replace(firmware_config(cfg, scen.sensor_params()), autostart=True)
        self.got: list[bytes] = []  # what reaches the ground station: the firmware host pumps the radio
        host = FirmwareHost(Params(None), fc, self.got.append, RadioParams())
        self.lock = Lockstep(InMemoryTransport(host))
        self.runner = SimRunner(scen.build(), self.lock, cfg.boot_s, FRAME_US)
        self.frames = self.runner.boot_frames + round(cfg.duration * 1e6 / FRAME_US)

    def fly(self) -> tuple[float, int]:
        """Its wall time, and the exchanges the lockstep waited for (the other frames are posted)."""
        runner, exchanges = self.runner, 0
        t0 = time.perf_counter()
        for _ in range(self.frames):
            last = runner.last
            runner.step()
            exchanges += runner.last is not last
        return time.perf_counter() - t0, exchanges


def _gcs_parse_s(data: bytes) -> tuple[float, int]:
    rx = ml.MAVLink(None)
    rx.robust_parsing = True
    t0 = time.perf_counter()
    msgs = rx.parse_buffer(data) or []
    return time.perf_counter() - t0, len(msgs)


def _codec_s(frames: int, answers: int) -> float:
    """Encode and parse a sensor frame `frames` times and an actuator frame `answers` times (what both
    ends do: every frame crosses, and one answer per frame the sim waits for, harness.udp's answers
    being cumulative)."""
    fs, fa = Framer(*SIM), Framer(*VEHICLE)
    sf = SensorFrame(1, 5000, tuple([2.5] * 16), 3, (0.1, 0.2, 1.0, 0.3))
    af = ActuatorFrame(1, 5000, (7500,) * 4, (12500,) * 4, (5e6,) * 4, 5000, 20000)
    t0 = time.perf_counter()
    for k in range(frames):
        parse(fs.sensors(sf._replace(seq=k + 1), 1, 7))
    for k in range(answers):
        parse(fa.actuators(af._replace(seq=k + 1), 1, 7))
    return time.perf_counter() - t0


ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
reply = bytes(80)
while True:
    data, addr = s.recvfrom(2048)
    if data == b"end":
        break
    s.sendto(reply, addr)
"""


def _round_trips_s(n: int) -> float:
    """`n` request-answer exchanges of harness-sized datagrams with another process on loopback."""
    p = subprocess.Popen([sys.executable, "-c", ECHO], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None
        port = int(p.stdout.readline())
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.connect(("127.0.0.1", port))
        frame = bytes(108)  # QS_HARNESS_SENSORS: 12 header + 94 payload + 2 CRC, about
        for _ in range(200):  # warm both ends
            s.send(frame)
            s.recv(2048)
        t0 = time.perf_counter()
        for _ in range(n):
            s.send(frame)
            s.recv(2048)
        dt = time.perf_counter() - t0
        s.send(b"end")
        s.close()
        return dt
    finally:
        p.wait(10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--arith", choices=("fixed", "float"), default="fixed")
    ap.add_argument("--sensors", choices=("ideal", "real"), default="real")
    a = ap.parse_args()
    BudgetFlight(argparse.Namespace(**{**vars(a), "duration": 1.0})).fly()  # every kernel loaded
    plain_s, exchanges = BudgetFlight(a).fly()
    timed = BudgetFlight(a)
    frames = timed.frames
    timers = Timers()
    originals = [(cls, meth, getattr(cls, meth)) for _, cls, meth in STAGES]
    for (name, cls, meth), (_, _, fn) in zip(STAGES, originals, strict=True):
        setattr(cls, meth, timers.wrap(name, fn))
    try:
        wrapped_s, _ = timed.fly()
    finally:
        for cls, meth, fn in originals:
            setattr(cls, meth, fn)
    got = b"".join(timed.got)
    over = _overhead_s()
    ticks = frames / FRAMES_PER_TICK
    gcs_s, n_msgs = _gcs_parse_s(got)
    codec_s = _codec_s(frames, exchanges)
    rtt_s = _round_trips_s(exchanges)
    rows = [(name, (timers.own[name] - over * timers.calls[name]) / ticks, timers.calls[name] / ticks)
            for name, _, _ in STAGES if timers.calls[name]]
    rows.append(("ground station: pymavlink parsing what came", gcs_s / ticks, n_msgs / ticks))
    total_us = plain_s / ticks * 1e6
    print(f"{a.duration:g} s of flight, firmware {a.arith}, sensors {a.sensors}, paper disturbance, vehicle "
          f"link and AC4490 model on: {frames} frames, {ticks:.0f} ticks, {exchanges} exchanges waited for")
    print(f"one tick: {total_us:.0f} us unwrapped ({20000 / total_us:.0f}x real time); wrapped "
          f"{wrapped_s / ticks * 1e6:.0f} us, the wrappers' own {over * 1e6:.2f} us a call taken off\n")
    accounted = sum(s for _, s, _ in rows) * 1e6
    print(f"{'stage':<46} {'us/tick':>8} {'share':>6} {'calls/tick':>10}")
    for name, s, c in rows:
        print(f"{name:<46} {s * 1e6:8.1f} {s * 1e6 / accounted:6.1%} {c:10.2f}")
    print(f"{'(the stages together; shares are of this)':<46} {accounted:8.1f} "
          f"{'':6} {'':10}  ({accounted / total_us:.2f}x the unwrapped tick: timing costs)")
    print("\nnot in the one-process flight, timed on their own, per tick:")
    print(f"{'harness codec: encode + parse, both ways':<46} {codec_s / ticks * 1e6:8.1f} "
          f"{'':6} {(frames + exchanges) / ticks:10.2f}")
    print(f"{'sockets: loopback round trip to a process':<46} {rtt_s / ticks * 1e6:8.1f} "
          f"{'':6} {exchanges / ticks:10.2f}")
    floor = (codec_s + rtt_s) / ticks * 1e6
    print(f"the three-process floor (codec and sockets alone): {floor:.0f} us a tick, "
          f"{20000 / floor:.0f}x real time")


if __name__ == "__main__":
    main()
