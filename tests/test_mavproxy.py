"""Interoperability: MAVProxy, headless, detects the vehicle, fetches its parameters, arms and takes off,
and gets the ACKs (its output is what a person would read); it loads a WPL mission, lists it back and
flies it with `mode auto`. Each step waits for what MAVProxy prints, not for a fixed time: the parameters
cross a 57.6 kbps radio, and a loaded CI machine is slower."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

from firmware_model.params import TABLE
from mavdialect.wire import GCS
from tests.helpers import ROOT, free_udp_port, running, start_vehicle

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
    vport = free_udp_port()
    log = tmp_path / "mavproxy.log"
    with running(tmp_path) as procs, log.open("w") as out:
        start_vehicle(procs, tmp_path, vport, speed="1")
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


def test_mavproxy_loads_lists_and_flies_a_wpl_mission(tmp_path: Path) -> None:
    """`wp load` of examples/square.waypoints (QGC WPL 110), `wp list` gives the seven items back (its
    way.txt holds them), `arm throttle` and `mode auto` (ArduCopter's AUTO, 3, for a generic quadrotor)
    fly the square to its landing. The sim runs at 4x: MAVProxy keeps up."""
    assert MAVPROXY is not None, "MAVProxy is not installed: the README's test command installs it headless"
    vport = free_udp_port()
    log = tmp_path / "mavproxy.log"
    with running(tmp_path) as procs, log.open("w") as out:
        start_vehicle(procs, tmp_path, vport, speed="4")
        mp = subprocess.Popen([MAVPROXY, f"--master=udpin:127.0.0.1:{vport}", f"--source-system={GCS.sysid}"],
                              cwd=tmp_path, stdin=subprocess.PIPE, stdout=out, stderr=subprocess.STDOUT,
                              text=True)
        try:
            assert mp.stdin is not None
            _wait_for(log, f"Received {len(TABLE)} parameters", mp, 60)
            wpl = ROOT / "examples/square.waypoints"
            steps = ((f"wp load {wpl}", "Got MISSION_ACK: TYPE_MISSION: ACCEPTED"),
                     ("wp list", "Saved 7 waypoints"),
                     (None, "calibrated: ready to arm"),
                     ("arm throttle", "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED"),
                     ("mode auto", "Got COMMAND_ACK: DO_SET_MODE: ACCEPTED"),
                     (None, "mission item 5 reached"),
                     (None, "landed: disarmed"))
            for cmd, needle in steps:
                if cmd is not None:
                    mp.stdin.write(cmd + "\n")
                    mp.stdin.flush()
                _wait_for(log, needle, mp, 60)
            mp.stdin.close()
            mp.wait(timeout=30)
        finally:
            if mp.poll() is None:
                mp.kill()
                mp.wait(timeout=10)
    text = log.read_text()
    assert "Loaded 7 waypoints" in text and "Sent all 7 waypoints" in text
    listed = [line for line in text.splitlines() if line.startswith(("16 3", "22 3", "21 3", "178 2"))]
    assert len(listed) == 7, listed  # the listing: command, frame, position, parameters
    saved = (tmp_path / "way.txt").read_text().splitlines()
    assert saved[0] == "QGC WPL 110" and len(saved) == 8
