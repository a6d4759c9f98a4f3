"""Not a file of the suite (pytest collects test_*.py): the run tests/test_suite_processes.py starts as a
child pytest and stops from outside. Its one test starts a vehicle stack and `quadsitl up --no-shell`,
writes the pids of everything it started once they run to the file QUADSITL_TEST_PIDS names, and waits
to be stopped."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests import ROOT
from tests.processes import Stack, children, free_instance, popen

PIDS_ENV = "QUADSITL_TEST_PIDS"


def test_a_stack_and_quadsitl_up_run_until_stopped(vehicle_stack: Callable[..., Stack],
                                                   tmp_path: Path) -> None:
    stack = vehicle_stack(speed="1", link="none")
    up = popen([sys.executable, "-m", "quadsitl.cli", "up", "--no-shell", "--instance", str(free_instance()),
                "--speed", "1", "--eeprom", str(tmp_path / "up.bin")], cwd=ROOT, stdout=subprocess.DEVNULL,
               stderr=subprocess.STDOUT)
    assert stack.sim.wait_for("firmware at", 60), stack.sim.text()
    end = time.monotonic() + 60
    while len(children(up.pid)) < 2:  # its sim and its firmware (after its kernel loader has gone)
        assert time.monotonic() < end and up.poll() is None, "quadsitl up did not start its processes"
        time.sleep(0.2)
    pids = {"worker": os.getpid(), "sim": stack.sim.p.pid, "fw": stack.fw.p.pid, "up": up.pid,
            **{f"up's {k}": pid for k, pid in enumerate(children(up.pid))}}
    out = Path(os.environ[PIDS_ENV])
    out.with_suffix(".tmp").write_text(json.dumps(pids))
    out.with_suffix(".tmp").rename(out)
    time.sleep(120)
    pytest.fail("not stopped from outside within 120 s")
