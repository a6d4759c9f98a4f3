"""The suite's shared fixtures, and what makes sure no process a test starts outlives the run: a SIGTERM to
pytest or to one of its xdist workers stops them (the fixtures' own stops then run, as on Ctrl-C), and
a worker ends with its controller, however that ends. The functions they build on are in
tests/processes.py and tests/helpers.py; tests/README.md says what runs in which tier."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import Any

import pytest

from tests.processes import Proc, Stack, children, die_with_parent, running, stop_all

# The MAVSDK client flows run gRPC in a worker that then forks the next tests' processes with a
# preexec_fn, which runs gRPC's after-fork hook in the child before exec; with a call in flight on
# another thread, that hook aborted the child (SIGABRT, "epoll_wait error: Bad file descriptor").
# Without fork support gRPC installs no hook: the child only execs. Set before anything imports grpc.
os.environ.setdefault("GRPC_ENABLE_FORK_SUPPORT", "false")

_TERMINATED: list[int] = []


def _on_sigterm(signum: int, _frame: FrameType | None) -> None:
    """Stop every process started here, pass the signal on to this process's children (an xdist
    controller's workers, which do the same), and unwind as Ctrl-C does: the fixtures' finally blocks
    wait for the processes. Once: a second SIGTERM does not interrupt that cleanup."""
    if _TERMINATED:
        return
    _TERMINATED.append(signum)
    stop_all()
    for pid in children(os.getpid()):
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    raise KeyboardInterrupt


def _install() -> None:
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) is not _on_sigterm:
        signal.signal(signal.SIGTERM, _on_sigterm)


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput"):  # an xdist worker: SIGTERM when the controller goes, even by SIGKILL
        die_with_parent(os.getppid())
    _install()


def pytest_runtest_setup(item: pytest.Item) -> None:
    """Again before each test: code a test ran in process may have set its own SIGTERM handler."""
    _install()


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[dict[str, Proc]]:
    """The processes a test starts (`processes.start(procs, tmp_path, ...)`), all stopped when it ends."""
    with running(tmp_path) as registry:
        yield registry


@pytest.fixture
def vehicle_stack(procs: dict[str, Proc], tmp_path: Path) -> Callable[..., Stack]:
    """Starts quadsitl-sim and quadsitl-fw with the options a test gives (`processes.Stack`: speed, bench,
    link, eeprom, sim_args, fw_args, sim_first, start), on ports of this worker's block; stopped when the
    test ends, or earlier by `Stack.stop` or its `with`."""

    def make(**options: Any) -> Stack:
        return Stack(procs, tmp_path, **options)

    return make
