"""Interoperability: MAVProxy, headless, detects the vehicle, fetches its parameters, arms and takes off,
and gets the ACKs (its output is what a person would read). Each step waits for what MAVProxy prints, not
for a fixed time: the parameters cross a 57.6 kbps radio, and a loaded CI machine is slower."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

from firmware_model.params import TABLE
from mavdialect.wire import GCS
from tests.helpers import free_udp_port, running, start

MAVPROXY = shutil.which("mavproxy.py")


def _wait_for(log: Path, needle: str, mp: subprocess.Popen[str], timeout: float) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end and mp.poll() is None:
        text = log.read_text()
        if needle in text:
            return text
        time.sleep(0.1)
    text = log.read_text()
    assert needle in text, f"MAVProxy did not print {needle!r} in {timeout:.0f} s:\n{text[-3000:]}"
    return text


def test_mavproxy_flies_the_vehicle(tmp_path: Path) -> None:
    assert MAVPROXY is not None, "MAVProxy is not installed: the README's test command installs it headless"
    hport, vport = free_udp_port(), free_udp_port()
    log = tmp_path / "mavproxy.log"
    with running(tmp_path) as procs, log.open("w") as out:
        start(procs, tmp_path, "sim", "sim.process", "--harness-port", str(hport), "--bench", "none",
              "--speed", "1")
        start(procs, tmp_path, "fw", "firmware_model.process", "--sim-port", str(hport), "--link",
              f"udpout:127.0.0.1:{vport}", "--eeprom", str(tmp_path / "ee.bin"))
        mp = subprocess.Popen([MAVPROXY, f"--master=udpin:127.0.0.1:{vport}", f"--source-system={GCS.sysid}"],
                              cwd=tmp_path, stdin=subprocess.PIPE, stdout=out, stderr=subprocess.STDOUT,
                              text=True)
        try:
            assert mp.stdin is not None
            _wait_for(log, "Detected vehicle 1:1", mp, 30)
            _wait_for(log, f"Received {len(TABLE)} parameters", mp, 60)
            steps = ((None, "calibrated: ready to arm"),
                     ("arm throttle", "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED"),
                     ("takeoff 1", "Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED"),
                     (None, "takeoff complete"))
            for cmd, needle in steps:
                if cmd is not None:
                    mp.stdin.write(cmd + "\n")
                    mp.stdin.flush()
                _wait_for(log, needle, mp, 30)
            mp.stdin.close()  # MAVProxy leaves at the end of its input
            mp.wait(timeout=30)
        finally:
            if mp.poll() is None:
                mp.kill()
                mp.wait(timeout=10)
