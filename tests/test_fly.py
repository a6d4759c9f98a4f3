"""`quadsitl fly`: the three processes headless with a script. The example flight shows the paper's
comparison (alternate weights against e-modification under its disturbance) in its table and plot, and a
flight out of the radio's range loses the link, the GCS failsafe brings the aircraft back, and the
ground station says so and flies on."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from groundstation import record
from tests import ROOT
from tests.processes import run

pytestmark = pytest.mark.system


def _fly(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return run([sys.executable, "-m", "quadsitl.cli", "fly", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def test_the_example_shows_alternate_weights_beating_e_modification(tmp_path: Path) -> None:
    res = _fly("examples/hover_in_wind.gcs", "--out", str(tmp_path))
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "| phase | time s | law | wind | RMS X0 cm |" in res.stdout and "landed: disarmed" in res.stdout
    s = json.loads((tmp_path / "summary.json").read_text())
    phases = {p["name"]: p for p in s["phases"]}
    assert list(phases) == ["calm", "alt+paper", "emod+paper"] and s["exit_code"] == 0
    alt, emod = phases["alt+paper"], phases["emod+paper"]
    assert alt["laws"] == "alt" and emod["laws"] == "emod nu 50" and alt["wind"].startswith("paper")
    print("alternate weights", alt["rms_m"], "e-modification", emod["rms_m"])
    for k in range(3):  # every axis: the paper's Section 5 claim, on the emulated MCU through the radio
        assert alt["rms_m"][k] < emod["rms_m"][k]
    assert max(alt["rms_m"]) < 0.03 and max(emod["rms_m"]) > 0.05
    assert emod["max_w"] < 0.2 * alt["max_w"]  # nu = 50 holds the weights down: no learning, no drift
    import matplotlib.image as mpimg

    img = mpimg.imread(tmp_path / "hover_in_wind.png")
    assert float(np.std(img[..., :3])) > 0.05
    assert (tmp_path / "hover_in_wind.csv").stat().st_size > 10_000
    assert (tmp_path / "summary.md").read_text().count("| paper D1 1 D2 0.5") == 2


def test_out_of_range_the_link_is_lost_the_failsafe_brings_it_home_and_the_flight_goes_on(
        tmp_path: Path) -> None:
    script = tmp_path / "range.gcs"
    script.write_text("wait until disarmed timeout 60\nparam set FS_GCS_ENABLE 1\narm\ntakeoff 1\n"
                      "wait until hover timeout 30\nvel 0.5 0 0\nwait 40\nwait until n < 0.3 timeout 60\n"
                      "status\nland\nwait until disarmed timeout 60\n")
    # at a paced speed: as fast as it goes, a ground station starved of the CPU for a moment (the other
    # worker's flight) is silent for seconds of the vehicle's time, and its failsafe fires in range
    res = _fly(str(script), "--out", str(tmp_path), "--radio-range", "5", "--speed", "4")
    out = res.stdout
    assert res.returncode == 0, out[-3000:] + res.stderr[-3000:]
    lost, back = out.find("vehicle link lost"), out.find("vehicle link back after")
    assert 0 < lost < back < out.find("landed: disarmed"), out[-3000:]
    # the script never turned it round: out into the range's fading edge (and beyond, unseen), then home
    # by the failsafe alone (its STATUSTEXTs may be lost at the edge, as on a real link: the track tells)
    rec = record.load(tmp_path / "range.tlog")
    assert rec.pos[:, 1].max() > 4.0 and abs(rec.pos[rec.pos[:, 0] < rec.states[-2][0], 1][-1]) < 0.3
    row = json.loads((tmp_path / "summary.json").read_text())["phases"][0]
    assert row["lost"] > 20  # the packets that did not come while it was out of range


def test_the_square_plan_is_flown_as_a_mission_with_its_waypoint_table(tmp_path: Path) -> None:
    """examples/square.gcs: the .plan uploaded, the square flown in the paper's disturbance, each waypoint
    reached in order (the estimate within the 0.2 m acceptance radius, then held 2 s), landed."""
    res = _fly("examples/square.gcs", "--out", str(tmp_path))
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    head = "| item | command | N m | E m | D m | reached s | error when reached cm | closest cm |"
    assert head in res.stdout
    s = json.loads((tmp_path / "summary.json").read_text())
    wps = s["waypoints"]
    assert [w["seq"] for w in wps] == [2, 3, 4, 5]
    corners = [(4, 0), (4, 4), (0, 4), (0, 0)]
    times = [w["t_reached"] for w in wps]
    assert times == sorted(times) and all(np.isfinite(times))
    for w, (n, e) in zip(wps, corners, strict=True):
        assert np.allclose(w["target"], (n, e, -1.5), atol=0.02), w  # the plan's corners, about home
        assert w["closest_m"] < 0.2 and w["err_m"] < 0.3, w
    assert "| 5 | WAYPOINT |" in (tmp_path / "summary.md").read_text()
    assert "landed: disarmed" in res.stdout
