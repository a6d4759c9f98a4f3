"""quadsitl-sim and quadsitl-fw as real processes on loopback UDP: the lockstep between them."""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from quadsitl.engines.config import RunConfig
from quadsitl.engines.firmware import fly
from tests.helpers import read_trace
from tests.processes import Stack

pytestmark = pytest.mark.system

DURATION = 10.0
FW = ("--autostart",)  # the paper's run: flying from the end of the calibration (no vehicle link, no bench)
SIM = ("--start", "air", "--drag", "0")


@cache
def _in_process() -> np.ndarray:
    cfg = RunConfig(engine="firmware", sensors="ideal", wind="paper", duration=DURATION)
    return fly(cfg)[1][:, :7]


def _fly_processes(vehicle_stack: Callable[..., Stack], tmp: Path, *extra_sim: str,
                   fw_extra: tuple[str, ...] = ()) -> dict[str, object]:
    out = tmp / "summary.json"
    with vehicle_stack(link="none", sim_first=True,
                       sim_args=("--duration", str(DURATION), "--sensors", "ideal", "--wind", "paper",
                                 "--summary", str(out), "--trace", str(tmp / "trace.csv"), *SIM, *extra_sim),
                       fw_args=("--fix-latency-ms", "0", *FW, *fw_extra)) as stack:
        assert stack.sim.wait(120) == 0, stack.sim.text()
    s: dict[str, object] = json.loads(out.read_text())
    return s


def test_the_processes_fly_the_in_process_flight_exactly(tmp_path: Path,
                                                         vehicle_stack: Callable[..., Stack]) -> None:
    s = _fly_processes(vehicle_stack, tmp_path)
    tr = read_trace(tmp_path / "trace.csv")
    ref = _in_process()
    assert tr.shape == ref.shape
    assert np.array_equal(tr, ref)  # bit for bit: the same code on both sides of the UDP harness
    st = s["lockstep"]
    assert st["frames"] == round((2.0 + DURATION) * 200)  # type: ignore[index]
    # in flight, as fast as it goes: a datagram a control tick (its frames up to the hold), not a frame
    assert st["sent"] - st["resent"] < round(2.0 * 200 + DURATION * 50) + 20, st  # type: ignore[index,operator]


def test_five_percent_harness_loss_leaves_the_flight_unchanged(tmp_path: Path,
                                                               vehicle_stack: Callable[..., Stack]) -> None:
    s = _fly_processes(vehicle_stack, tmp_path, "--harness-loss", "0.05", fw_extra=("--harness-loss", "0.05"))
    assert np.array_equal(read_trace(tmp_path / "trace.csv"), _in_process())
    st = s["lockstep"]
    assert st["resent"] > 0.05 * st["frames"] and st["dropped"] > 0  # type: ignore[index,operator]


def test_a_restarted_sim_reboots_the_firmware(tmp_path: Path, vehicle_stack: Callable[..., Stack]) -> None:
    with vehicle_stack(link="none", fw_args=FW, start=False) as stack:
        fw = stack.start_fw()
        sim1 = stack.start_sim("sim1", "--duration", "3", *SIM)
        assert sim1.wait(60) == 0, sim1.text()
        sim2 = stack.start_sim("sim2", "--duration", "1", "--summary", str(tmp_path / "s2.json"), *SIM)
        assert sim2.wait(60) == 0, sim2.text()
        assert fw.wait_for("rebooting the firmware", 10), fw.text()
        s2 = json.loads((tmp_path / "s2.json").read_text())
        assert s2["fw_boot"] == 1 and not s2["lost"]
        assert "the sim restarted" in fw.text() or "backwards" in fw.text()


def test_a_missing_firmware_is_waited_for_and_reported(vehicle_stack: Callable[..., Stack]) -> None:
    with vehicle_stack(link="none", sim_args=("--duration", "1", *SIM), fw_args=FW, start=False) as stack:
        sim = stack.start_sim()
        assert sim.wait_for("waiting for the firmware", 15), sim.text()
        assert sim.p.poll() is None  # still there, waiting
        stack.start_fw()
        assert sim.wait(60) == 0, sim.text()
