"""The ground-station shell on real processes (sim and firmware on loopback UDP, the AC4490 model on):
refusals in the vehicle's words, parameters saved and loaded, a scripted flight in wind that ends landed
with a tlog mavlogdump.py reads and a plot, `quadsitl-gcs` exit codes, and a GCS killed mid-flight with
another taking over. The tests share one vehicle and run in order; each leaves it on the ground."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from firmware_model.app.params import TABLE
from groundstation import record
from groundstation.commands import FAILED, OK, USAGE, Commands
from groundstation.station import Station
from tests import ROOT
from tests.helpers import run_ok
from tests.processes import Stack, popen, run, running

pytestmark = pytest.mark.system


@dataclass
class Vehicle:
    vport: int
    bport: int
    tmp: Path


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Vehicle]:
    tmp = tmp_path_factory.mktemp("gcs")
    with running(tmp) as procs:  # the `vehicle_stack` fixture's stack, for the module
        stack = Stack(procs, tmp, speed="0", bench=True, sim_args=("--sensors", "real"), sim_first=True)
        assert stack.vehicle is not None and stack.bench is not None
        yield Vehicle(stack.vehicle, stack.bench, tmp)


@pytest.fixture
def gcs(vehicle: Vehicle) -> Iterator[Commands]:
    said: list[str] = []
    st = Station(f"udpin:127.0.0.1:{vehicle.vport}", f"udpout:127.0.0.1:{vehicle.bport}", said.append)
    cmds = Commands(st, said.append)
    cmds.said = said  # type: ignore[attr-defined]
    try:
        assert cmds.execute("wait until disarmed timeout 60") == OK, said
        yield cmds
    finally:
        if st.log is not None:
            st.stop_log()
        st.close()



def _answer(said: str) -> list[str]:
    """The command's own lines: what the vehicle says unasked ("vehicle: ...", such as the GCS back after a
    silence that a loaded machine gives a sim 50 times faster than real time) may come between them."""
    return [line for line in said.splitlines() if not line.startswith("vehicle: ")]


def _fails(cmds: Commands, line: str) -> str:
    said: list[str] = cmds.said  # type: ignore[attr-defined]
    n0 = len(said)
    assert cmds.execute(line) == FAILED, (line, said[n0:])
    return "\n".join(said[n0:])


def test_refused_commands_are_reported_with_the_vehicles_reason(gcs: Commands) -> None:
    assert "takeoff: DENIED: takeoff refused: disarmed; arm first" in _fails(gcs, "takeoff 1")
    assert "goto: DENIED: setpoint refused: not hovering or offboard (disarmed)" in _fails(gcs, "goto 0 0 -1")
    assert "land: DENIED: land refused: not flying (disarmed)" in _fails(gcs, "land")
    out = _fails(gcs, "param set CMAC_NU -5")
    assert "CMAC_NU stays 0.05" in out and "refused" in out
    assert "no parameter NOT_A_PARAM" in _fails(gcs, "param get NOT_A_PARAM")
    assert "wind: DENIED: disturbance D1 50 outside -20..20" in _fails(gcs, "wind paper 50 0.5 6")
    assert "payload: DENIED: payload 5 outside 0..2" in _fails(gcs, "payload 5")
    assert "DENIED: message interval: message 74 is not streamed" in _fails(gcs, "stream VFR_HUD 1")
    assert "not recorded" in run_ok(gcs, "phase x")  # no log: said, not failed


def test_parameters_are_saved_and_loaded(gcs: Commands, vehicle: Vehicle) -> None:
    f = vehicle.tmp / "saved.param"
    assert f"saved {len(TABLE)} parameters" in run_ok(gcs, f"param save {f}")
    text = f.read_text()
    assert "CMAC_NU          0.05" in text
    f.write_text(text.replace("CMAC_NU          0.05", "CMAC_NU          0.2"))
    assert f"1 set, {len(TABLE) - 1} unchanged" in run_ok(gcs, f"param load {f}")
    assert "CMAC_NU = 0.2" in run_ok(gcs, "param get CMAC_NU")
    assert _answer(run_ok(gcs, "param list cmac")) == [
        "CMAC_ADAPT       0", "CMAC_NU          0.2", "CMAC_LEARN       1"]
    assert "SIM_WIND_SPD" in run_ok(gcs, "param list SIM_WIND*")
    f.write_text("CMAC_NU 0.05\nFENCE_RADIUS 50000\n")
    out = _fails(gcs, f"param load {f}")
    assert "1 set, 0 unchanged, 1 refused: FENCE_RADIUS stays 20: param set refused: FENCE_RADIUS = 50000 "\
        "is outside 1 .. 10000" in out


def test_a_scripted_flight_in_wind_ends_landed_with_its_log_and_plot(gcs: Commands, vehicle: Vehicle) -> None:
    log = vehicle.tmp / "flight.tlog"
    out = run_ok(gcs, f"log start {log}", "arm", "takeoff 1", "wait until hover timeout 30",
               "goto 0 0 -1", "wait until err < 0.1 timeout 30", "phase calm", "wait 5",
               "wind set 2 90 gust 0.5 0.5 turb 0.2 tc 3", "phase windy settle 2", "wait 10", "wind show",
               "wind paper", "adapt emod 0.5", "phase paper", "wait 10", "learn off", "learn on",
               "payload 0.1", "vel 0.3 0 0", "wait 2", "hold", "goto 0 0 -1.2 90", "wait 5",
               "stream ATTITUDE 5", "link", "status", "watch 0.5", "phase end", "wind off", "land",
               "wait until disarmed timeout 60", "log stop", f"plot {log}")
    assert "takeoff complete" in out and "landed: disarmed" in out
    turned = re.search(r"turned: holding yaw (-?\d+) deg", out)  # the goto's yaw, flown (ORIENT's tolerance)
    assert "turning to yaw 90 deg" in out and turned and abs(int(turned.group(1)) - 90) <= 3, out
    assert "SIM_WIND_SPD     2" in out and "adapt: e-modification nu 0.5: ACCEPTED" in out
    assert "lockstep" in out and "rssi" in out and "max|w|" in out
    assert gcs.st.vehicle.state == "disarmed"
    # the tlog is MAVProxy's format: pymavlink's mavlogdump.py reads it (run as its module, so that no
    # PATH is needed)
    res = run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types",
               "LOCAL_POSITION_NED,COMMAND_LONG,HEARTBEAT", str(log)], capture_output=True, text=True,
              timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("LOCAL_POSITION_NED") > 100 and "COMMAND_LONG" in res.stdout
    rec = record.load(log)
    assert [p.name for p in rec.phases] == ["calm", "windy", "paper"]
    assert any(w.startswith("wind 2 m/s from 90 deg gust 0.5 turb 0.2") for _, _, w in rec.wind)
    assert any("paper" in w for _, _, w in rec.wind)
    rows = {r.name: r for r in rec.summary()}
    assert all(np.isfinite(rows[n].rms_m).all() and max(rows[n].rms_m) < 1.0 for n in rows)  # it held on
    assert rows["paper"].laws == "emod nu 0.5"
    assert (log.with_suffix(".csv")).read_text().count("\n") == len(rec.pos) + 1
    import matplotlib.image as mpimg

    img = mpimg.imread(log.with_suffix(".png"))
    assert float(np.std(img[..., :3])) > 0.05


def _gcs(vehicle: Vehicle, *args: str) -> subprocess.Popen[str]:
    return popen([sys.executable, "-m", "groundstation.shell", "--vehicle",
                  f"udpin:127.0.0.1:{vehicle.vport}", "--bench", f"udpout:127.0.0.1:{vehicle.bport}", *args],
                 cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_quadsitl_gcs_exit_codes(vehicle: Vehicle) -> None:
    ok = _gcs(vehicle, "--cmd", "status; wait 1")
    out, _ = ok.communicate(timeout=60)
    assert ok.returncode == 0 and "vehicle  disarmed" in out, out
    refused = _gcs(vehicle, "--cmd", "takeoff 1; wait 1")
    out, _ = refused.communicate(timeout=60)
    assert refused.returncode == 1 and "takeoff refused: disarmed" in out and "cmd> wait" not in out, out
    wrong = _gcs(vehicle, "--cmd", "takeoff one")
    out, _ = wrong.communicate(timeout=60)
    assert wrong.returncode == 2 and "usage: takeoff ALT" in out, out
    script = vehicle.tmp / "late.gcs"
    script.write_text("# waits for what will not come\nwait until hover timeout 2\nstatus\n")
    late = _gcs(vehicle, "--script", str(script))
    out, _ = late.communicate(timeout=60)
    assert late.returncode == 1 and f"{script}:2: stopped" in out and "timed out after 2 s" in out, out


def test_a_gcs_killed_in_flight_and_a_new_one_lands_it(vehicle: Vehicle) -> None:
    first = _gcs(vehicle, "--cmd", "wait until disarmed; arm; takeoff 1; wait until hover; wait 100000")
    assert first.stdout is not None
    end = time.monotonic() + 60
    seen = ""
    while time.monotonic() < end and "takeoff complete" not in seen:
        seen += first.stdout.readline()
    try:
        assert "takeoff complete" in seen, seen
    finally:
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=30)
    second = _gcs(vehicle, "--cmd",
                  "wait until hover timeout 5; status; land; wait until disarmed timeout 60")
    out, _ = second.communicate(timeout=120)
    assert second.returncode == 0, out
    assert "vehicle link connected: hover" in out and "landed: disarmed" in out


def test_a_plan_is_uploaded_listed_saved_flown_and_cleared(gcs: Commands, vehicle: Vehicle) -> None:
    """The example's .plan: mission, fence and rally uploaded; `wp list` and `wp save` give the mission
    back; a mission past the fence is refused with the vehicle's reason; `wp start` flies the square to its
    landing, the status line showing the progress; the lists cleared after."""
    plan = ROOT / "examples/square.plan"
    assert "uploaded fence 1 item, rally 1 item, mission 7 items" in run_ok(gcs, f"wp load {plan}")
    listing = run_ok(gcs, "wp list").splitlines()
    assert listing[0] == "mission: 7 items" and len(listing) == 8
    assert "NAV_TAKEOFF" in listing[1] and "DO_CHANGE_SPEED" in listing[2] and "p1=2" in listing[3]
    saved = vehicle.tmp / "square.waypoints"
    assert "saved 7 mission items" in run_ok(gcs, f"wp save {saved}")
    from groundstation.missions import MISSION, load_plan

    assert len(load_plan(saved).lists[MISSION]) == 7
    run_ok(gcs, "param set FENCE_ENABLE 1")  # the fence kept to (off by default, as on ArduPilot and PX4)
    far = vehicle.tmp / "far.waypoints"  # 30 m north: past FENCE_RADIUS, and outside the 12 m circle
    far.write_text("QGC WPL 110\n0\t1\t1\t16\t0\t0\t0\t0\t30\t0\t-1.5\t1\n")
    out = _fails(gcs, f"wp load {far}")
    assert "mission upload: INVALID_PARAM5_X (mission item 0 (NAV_WAYPOINT): 30.0 m from home" in out
    assert "cannot read" in _fails(gcs, "wp load /nonexistent.plan")
    run_ok(gcs, "arm", "wp start", "wait 3")  # 3 s of the vehicle's time: climbing
    assert " wp " in gcs.status_line() and gcs.status_line().startswith("mission")
    out = run_ok(gcs, "wait until disarmed timeout 120")
    assert "mission item 5 reached" in out and "landed: disarmed" in out
    assert "mission, fence and rally cleared" in run_ok(gcs, "wp clear all")
    assert _answer(run_ok(gcs, "wp list")) == ["mission: 0 items"]


def test_the_vehicle_releases_a_payload_the_bench_hung_on_it(gcs: Commands) -> None:
    """Across the processes: the bench hangs 0.2 kg; `gripper release` (DO_GRIPPER) opens PORTA0, the
    harness frame carries the pin, the sim drops the mass and its bench says so; SIM_PAYLOAD reads 0."""
    run_ok(gcs, "arm", "takeoff 1", "wait until hover timeout 30", "payload 0.2", "wait 3")
    out = run_ok(gcs, "gripper release", "wait 2", "param get SIM_PAYLOAD")
    assert "gripper release: ACCEPTED" in out and "sim: payload released: 0.20 kg fell" in out
    assert "SIM_PAYLOAD = 0" in out
    assert gcs.execute("gripper drop") == USAGE
    run_ok(gcs, "gripper grab", "land", "wait until disarmed timeout 60")
