"""`quadsitl up`: both processes start, a GCS sees the vehicle, Ctrl-C stops everything cleanly, and a
process that dies is named and brings the rest down."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from harness.options import BENCH_PORT, HARNESS_PORT, VEHICLE_PORT, port
from tests import ROOT
from tests.helpers import Gcs
from tests.processes import children, free_instance, popen


def _up(tmp: Path, n: int) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "quadsitl.cli", "up", "--no-shell", "--instance", str(n), "--speed", "2",
           "--eeprom", str(tmp / "ee.bin")]
    return popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@contextmanager
def _up_running(tmp: Path) -> Iterator[tuple[subprocess.Popen[str], list[int], int]]:
    """`quadsitl up` with a GCS seeing the vehicle: the launcher, its two children's pids, the instance
    (no other run of the suite uses its ports)."""
    n = free_instance()
    gcs = Gcs(f"udpin:127.0.0.1:{port(VEHICLE_PORT, n)}")
    p = _up(tmp, n)
    try:
        assert gcs.wait_heartbeat(30) is not None
        yield p, children(p.pid), n
    finally:
        gcs.close()
        if p.poll() is None:
            p.kill()
            p.communicate(timeout=10)


def _all_gone(kids: list[int]) -> bool:
    time.sleep(0.5)
    return not [k for k in kids if Path(f"/proc/{k}").exists()]


@pytest.mark.system
def test_up_starts_both_and_ctrl_c_stops_all(tmp_path: Path) -> None:
    with _up_running(tmp_path) as (p, kids, n):
        assert len(kids) == 2
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
        assert p.returncode == 0
        assert f"udpin:127.0.0.1:{port(VEHICLE_PORT, n)}" in out and "[sim]" in out and "[fw]" in out
        assert "stopped" in out
        assert _all_gone(kids)


@pytest.mark.system
def test_a_dying_process_is_named_and_the_rest_stop(tmp_path: Path) -> None:
    with _up_running(tmp_path) as (p, kids, _):
        fw = [k for k in kids if "firmware_model" in Path(f"/proc/{k}/cmdline").read_text()]
        assert len(fw) == 1
        os.kill(fw[0], signal.SIGKILL)
        out, _ = p.communicate(timeout=30)
        assert p.returncode == 1 and "quadsitl-fw exited with code -9" in out
        assert _all_gone(kids)


@pytest.mark.system
def test_the_processes_run_the_launcher_s_packages_not_a_copy_in_the_working_directory(
        tmp_path: Path) -> None:
    """Started from a directory holding other sources of the same packages (a clone next to an installed
    copy), the sim and the firmware import what the launcher imports: here a decoy quadsitl-fw that
    would exit with code 99 is never run."""
    decoy = tmp_path / "firmware_model" / "host"
    decoy.mkdir(parents=True)
    for d in (decoy, decoy.parent):
        (d / "__init__.py").write_text("")
    (decoy / "process.py").write_text("import sys\nsys.exit(99)\n")  # where quadsitl-fw's module is
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    n = free_instance()
    cmd = [sys.executable, "-P", "-m", "quadsitl.cli", "up", "--no-shell", "--instance", str(n), "--speed",
           "2", "--eeprom", str(tmp_path / "ee.bin")]
    p = popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    gcs = Gcs(f"udpin:127.0.0.1:{port(VEHICLE_PORT, n)}")
    try:
        if gcs.wait_heartbeat(60) is None:
            p.kill()
            raise AssertionError(p.communicate(timeout=10)[0])
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
        assert p.returncode == 0 and "exited with code 99" not in out
    finally:
        gcs.close()
        if p.poll() is None:
            p.kill()
            p.communicate(timeout=10)


def test_a_southern_home_reaches_the_firmware_as_given() -> None:
    """`quadsitl up --home=-35.36,...`: the launcher hands the firmware the same origin (its command line
    says --home=..., so a negative latitude is not read as an option)."""
    from firmware_model.host.process import build_parser as fw_parser
    from mavdialect.geo import Origin
    from quadsitl.cli import build_parser
    from quadsitl.launch import up

    a = build_parser().parse_args(["up", "--home=-35.363261,149.16523,584"])
    fw = up.commands(a, 9002, 14550, 14555)["fw"]
    assert fw[:4] == [sys.executable, "-P", "-m", "firmware_model.host.process"]
    assert fw_parser().parse_args(fw[4:]).home == Origin(-35.363261, 149.16523, 584.0)
    # with ArduPilot's HDG: the origin to the firmware, the heading to the sim (where the aircraft stands)
    from sim.process import build_parser as sim_parser

    a = build_parser().parse_args(["up", "--home=-35.363261,149.16523,584,90"])
    cmds = up.commands(a, 9002, 14550, 14555)
    assert fw_parser().parse_args(cmds["fw"][4:]).home == Origin(-35.363261, 149.16523, 584.0)
    assert sim_parser().parse_args(cmds["sim"][4:]).heading == 90.0


def test_instance_n_adds_10_n_to_every_port() -> None:
    """As ArduPilot SITL numbers its instances (docs/architecture.md): the tests that start `--instance N`
    read its ports through `harness.options.port`, so the stride is checked here, against the numbers."""
    for n in (0, 1, 7, 100):
        assert (port(HARNESS_PORT, n), port(VEHICLE_PORT, n), port(BENCH_PORT, n)) == \
            (9002 + 10 * n, 14550 + 10 * n, 14555 + 10 * n)
    with pytest.raises(ValueError, match=r"instance must be 0\.\.100"):
        port(VEHICLE_PORT, 101)
