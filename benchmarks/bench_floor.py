"""The floor of the three-process path: the lockstep's harness traffic between two bare processes.

    python benchmarks/bench_floor.py [--duration S]

The same exchanges a flight of S seconds makes (200 frames a second; per 20 ms tick three frames posted
within the hold window and one waited for, the four in one datagram, as quadsitl-sim sends them at
`--speed 0`), with the harness codec and loopback UDP and nothing else: no plant, no sensors, no
firmware. The "sim" here encodes each sensor frame and sends a tick's in one datagram; a child process,
the "firmware", parses them (`parse_window`) and answers the tick frame with an actuator frame
(encoded), which acknowledges the frames before it as well (harness.udp's answers are cumulative); the
sim waits for that answer and parses it. Prints the real-time factor that traffic alone allows.
`bench_processes.py` prints the three processes' ratio to it.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.codec import ActuatorMessage, Framer, parse  # noqa: E402
from harness.frames import ActuatorFrame, SensorFrame  # noqa: E402

FRAME_US = 5000
PER_TICK = 4  # frames per 20 ms tick; the last of each is waited for

_FIRMWARE = r"""
import socket, sys
sys.path.insert(0, sys.argv[1])
from harness.codec import Framer, parse_window
from harness.frames import ActuatorFrame
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
out = Framer(1, 1)
per_tick = int(sys.argv[2])
while True:
    data, addr = s.recvfrom(2048)
    w = parse_window(data)
    if w is None:
        break
    m = w.messages[-1]  # the tick frame: its answer acknowledges the frames before it
    f = m.frame
    a = ActuatorFrame(f.seq, f.time_us, (3000, 3000, 3000, 3000), (20000,) * 4, (5e6,) * 4, f.time_us + 900,
                      f.time_us + 20000)
    s.sendto(out.actuators(a, 1, m.nonce), addr)
"""


def floor_s(duration_s: float) -> tuple[float, int]:
    """(wall seconds, frames) for the harness traffic of duration_s seconds of flight."""
    fw = subprocess.Popen([sys.executable, "-c", _FIRMWARE, str(ROOT), str(PER_TICK)], stdout=subprocess.PIPE,
                          text=True)
    try:
        assert fw.stdout is not None
        port = int(fw.stdout.readline())
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(5.0)
        peer = ("127.0.0.1", port)
        framer = Framer(255, 1)
        volts = tuple(2.5 + 0.01 * i for i in range(16))
        n = round(duration_s * 1e6 / FRAME_US)
        answered = 0
        t0 = time.perf_counter()
        window: list[bytes] = []
        for k in range(n):
            f = SensorFrame(k + 1, k * FRAME_US, volts, k // 4, (0.1, -0.2, 1.0, 0.05))
            window.append(framer.sensors(f, 1, 7))
            if k % PER_TICK == PER_TICK - 1:  # the tick frame: its answer, for it and the three before
                s.sendto(b"".join(window), peer)
                window.clear()
                while answered < k + 1:
                    m = parse(s.recv(2048))
                    if isinstance(m, ActuatorMessage) and isinstance(m.frame, ActuatorFrame):
                        answered = m.frame.seq
        wall = time.perf_counter() - t0
        s.sendto(b"stop", peer)
        s.close()
        return wall, n
    finally:
        fw.wait(10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=120.0, help="seconds of flight whose traffic is sent")
    a = ap.parse_args()
    wall, n = floor_s(a.duration)
    print(f"the floor: {n} harness frames ({n // PER_TICK} waited for) for {a.duration:g} s of flight in "
          f"{wall:.2f} s: {a.duration / wall:.0f}x real time, {wall / (n // PER_TICK) * 1e6:.0f} us a tick")


if __name__ == "__main__":
    main()
