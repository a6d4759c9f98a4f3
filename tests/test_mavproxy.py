"""Interoperability: MAVProxy, headless, detects the vehicle, fetches its parameters, arms and takes off,
and gets the ACKs (its output is what a person would read); it loads a WPL mission, lists it back and
flies it with `mode auto`. Each step waits for what MAVProxy prints, not for a fixed time: the parameters
cross a 57.6 kbps radio, and a loaded CI machine is slower."""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from firmware_model.app.params import TABLE
from mavdialect.wire import GCS
from tests import ROOT
from tests.processes import Stack, popen, stop_process

pytestmark = pytest.mark.system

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


@contextmanager
def _mavproxy(vehicle_stack: Callable[..., Stack], tmp_path: Path,
              speed: str) -> Iterator[tuple[subprocess.Popen[str], Path]]:
    """The sim and the firmware at `speed`, MAVProxy headless on their vehicle link (its output in
    mavproxy.log); MAVProxy ends at the end of its input, or is killed."""
    assert MAVPROXY is not None, "MAVProxy is not installed: the README's test command installs it headless"
    log = tmp_path / "mavproxy.log"
    with vehicle_stack(speed=speed) as stack, log.open("w") as out:
        mp = popen([MAVPROXY, f"--master={stack.gcs_url}", f"--source-system={GCS.sysid}"], cwd=tmp_path,
                   stdin=subprocess.PIPE, stdout=out, stderr=subprocess.STDOUT, text=True)
        try:
            assert mp.stdin is not None
            yield mp, log
            mp.stdin.close()  # MAVProxy leaves at the end of its input
            mp.wait(timeout=30)
        finally:
            stop_process(mp)


def _steps(mp: subprocess.Popen[str], log: Path, steps: tuple[tuple[str | None, str], ...],
           timeout: float) -> None:
    """Each command typed (None: none), then what MAVProxy must print after it."""
    assert mp.stdin is not None
    for cmd, needle in steps:
        if cmd is not None:
            mp.stdin.write(cmd + "\n")
            mp.stdin.flush()
        _wait_for(log, needle, mp, timeout)


def test_mavproxy_flies_the_vehicle(tmp_path: Path, vehicle_stack: Callable[..., Stack]) -> None:
    with _mavproxy(vehicle_stack, tmp_path, "1") as (mp, log):
        _wait_for(log, "Detected vehicle 1:1", mp, 30)
        _wait_for(log, f"Received {len(TABLE)} parameters", mp, 60)
        _steps(mp, log, ((None, "calibrated: ready to arm"),
                         ("arm throttle", "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED"),
                         ("takeoff 1", "Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED"),
                         (None, "takeoff complete")), 30)


def test_mavproxy_loads_lists_and_flies_a_wpl_mission(tmp_path: Path,
                                                      vehicle_stack: Callable[..., Stack]) -> None:
    """`wp load` of examples/square.waypoints (QGC WPL 110), `wp list` gives the seven items back (its
    way.txt holds them), `arm throttle` and `mode auto` (ArduCopter's AUTO, 3, for a generic quadrotor)
    fly the square to its landing. The sim runs at 4x: MAVProxy keeps up."""
    with _mavproxy(vehicle_stack, tmp_path, "4") as (mp, log):
        _wait_for(log, f"Received {len(TABLE)} parameters", mp, 60)
        wpl = ROOT / "examples/square.waypoints"
        _steps(mp, log, ((f"wp load {wpl}", "Got MISSION_ACK: TYPE_MISSION: ACCEPTED"),
                         ("wp list", "Saved 7 waypoints"),
                         (None, "calibrated: ready to arm"),
                         ("arm throttle", "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED"),
                         ("mode auto", "Got COMMAND_ACK: DO_SET_MODE: ACCEPTED"),
                         (None, "mission item 5 reached"),
                         (None, "landed: disarmed")), 60)
    text = log.read_text()
    assert "Loaded 7 waypoints" in text and "Sent all 7 waypoints" in text
    listed = [line for line in text.splitlines() if line.startswith(("16 3", "22 3", "21 3", "178 2"))]
    assert len(listed) == 7, listed  # the listing: command, frame, position, parameters
    saved = (tmp_path / "way.txt").read_text().splitlines()
    assert saved[0] == "QGC WPL 110" and len(saved) == 8
