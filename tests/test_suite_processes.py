"""The suite's own process handling: the port blocks two runs at once never share, and no process a test
starts outliving the run, even one stopped from outside (tests/stopped_from_outside.py, in a child
pytest)."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from harness.options import BENCH_PORT, HARNESS_PORT, VEHICLE_PORT, port
from tests import ROOT
from tests.processes import BLOCK_PORTS, BLOCKS, LOCK_NAME, PortBlock, popen, port_block, stop_process


def _held_here_too(lock_dir: Path) -> list[int]:
    """The blocks that live runs hold in the real lock directory (this run's workers among them), held in
    `lock_dir` as well, so that the blocks the test takes there have ports no running test uses; the open
    lock files (kept by the caller)."""
    fds = []
    for k in range(BLOCKS):
        real = Path(tempfile.gettempdir()) / LOCK_NAME.format(k)
        try:
            fd = os.open(real, os.O_RDWR | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(fd, fcntl.LOCK_UN)
            held = False
        except OSError:
            held = True
        os.close(fd)
        if held:
            mine = os.open(lock_dir / LOCK_NAME.format(k), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
            fcntl.flock(mine, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fds.append(mine)
    return fds


def test_two_blocks_are_disjoint_and_a_block_is_free_again_when_its_holder_ends(tmp_path: Path) -> None:
    live = _held_here_too(tmp_path)  # (else block 0 here is a running worker's block 0, ports in use)
    a, b = PortBlock(tmp_path), PortBlock(tmp_path)
    try:
        assert a.index != b.index and not set(a.ports) & set(b.ports)
        assert a.instance != b.instance
        assert not set(a.instance_ports) & set(b.instance_ports) and not set(a.instance_ports) & set(b.ports)
        handed = [a.port() for _ in range(BLOCK_PORTS)]
        assert sorted(handed) == list(a.ports)  # every port once, then round again
        assert a.instance_ports == (port(HARNESS_PORT, a.instance), port(VEHICLE_PORT, a.instance),
                                    port(BENCH_PORT, a.instance))
        # a port something holds is passed over
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", b.first))
            assert b.port() == b.first + 1
        # another process, holding its block: not ours to take; ended, its block is
        code = ("import sys, time; from pathlib import Path; from tests.processes import PortBlock; "
                f"b = PortBlock(Path({str(tmp_path)!r})); print(b.index, flush=True); time.sleep(60)")
        other = popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        try:
            assert other.stdout is not None
            theirs = int(other.stdout.readline())
            assert theirs not in (a.index, b.index)
            c = PortBlock(tmp_path)
            assert c.index not in (a.index, b.index, theirs)
            c.close()
        finally:
            stop_process(other)
        d = PortBlock(tmp_path)
        assert d.index == theirs  # the lowest free one, released with its holder
        d.close()
        b.close()
        e = PortBlock(tmp_path)
        assert e.index == b.index  # closed: free again
        e.close()
    finally:
        a.close()
        b.close()
        for fd in live:
            os.close(fd)


def test_this_process_hands_out_ports_of_its_block() -> None:
    block = port_block()
    assert block is port_block()
    from tests.processes import free_instance, free_udp_port

    assert free_udp_port() in block.ports and free_instance() == block.instance


def _started(pid: int) -> str | None:
    """A process's start time (its identity, as pids are reused); None if it is gone or a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if stat[0] in ("Z", "X") else stat[19]


@pytest.mark.system
@pytest.mark.parametrize("workers, sig",
                         [("0", signal.SIGTERM), ("1", signal.SIGTERM), ("1", signal.SIGKILL)],
                         ids=["pytest-sigterm", "xdist-sigterm", "xdist-sigkill"])
def test_a_run_stopped_from_outside_leaves_no_process_behind(workers: str, sig: int, tmp_path: Path) -> None:
    """A child pytest (-n 0: the tests in it; -n 1: a controller and its worker) runs a vehicle stack and
    `quadsitl up`; once they run, the child pytest gets `sig`. SIGTERM: its handler stops them (and the
    worker's, passed on); SIGKILL: the worker's PR_SET_PDEATHSIG does. Either way every process it started
    is gone within 30 s."""
    pids_file = tmp_path / "pids.json"
    env = dict(os.environ, QUADSITL_TEST_PIDS=str(pids_file), PYTHONUNBUFFERED="1")
    child = popen([sys.executable, "-m", "pytest", "tests/stopped_from_outside.py", "-n", workers,
                   "-p", "no:cacheprovider", f"--basetemp={tmp_path / 'child'}"],
                  cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    started: dict[int, str] = {}
    try:
        end = time.monotonic() + 120
        while not pids_file.exists():
            assert child.poll() is None and time.monotonic() < end, child.communicate(timeout=30)[0]
            time.sleep(0.2)
        pids: dict[str, int] = json.loads(pids_file.read_text())
        started = {pid: s for pid in pids.values() if (s := _started(pid)) is not None}
        assert len(started) == len(pids) >= 6, pids  # the worker, sim, fw, quadsitl up and its two
        child.send_signal(sig)
        end = time.monotonic() + 30
        left = dict(pids)
        while left and time.monotonic() < end:
            time.sleep(0.2)
            left = {k: pid for k, pid in pids.items() if _started(pid) == started[pid]}
        assert not left, f"still running {left}"
        out, _ = child.communicate(timeout=30)
        if sig == signal.SIGTERM:
            assert child.returncode != 0 and "KeyboardInterrupt" in out, out
    finally:
        stop_process(child)
        for pid, s in started.items():  # a failed run leaves nothing either
            if _started(pid) == s:
                os.kill(pid, signal.SIGKILL)
