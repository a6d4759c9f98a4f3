"""The project's processes as the tests start them, on 127.0.0.1: bounded in time, always cleaned up, gone
with the test process however it ends (`popen`, `run`, `Proc`; `Stack`, the sim and the firmware), on
ports no other run of the suite hands out (`PortBlock`)."""

from __future__ import annotations

import ctypes
import fcntl
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from harness.options import BENCH_PORT, HARNESS_PORT, VEHICLE_PORT, port
from harness.pairing import new_token
from tests import ROOT

# Ports. Each test process (an xdist worker, or pytest itself with -n 0) holds one block under an
# exclusive lock for its whole life, so two runs of the suite on one machine never hand out the same
# port: a block is BLOCK_PORTS ports from PORT_BASE (above every instance's ports, below the kernel's
# ephemeral range, 32768 up, where binding port 0 lands) and one `--instance`, whose three ports
# (harness/options.py: 9002, 14550, 14555 + 10 N) are the block's too.
PORT_BASE = 20000
BLOCK_PORTS = 100
FIRST_INSTANCE = 20  # instances 0..19 stay a person's (quadsitl up's default is 0)
BLOCKS = 101 - FIRST_INSTANCE  # the instances go to 100
LOCK_NAME = "quadsitl-tests-ports-{}.lock"


def _bindable(port: int, kind: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


class PortBlock:
    """A block of loopback ports and an instance number that only this object hands out, until `close`
    or the end of its process (the lock is the open file's: the kernel drops it with the process)."""

    def __init__(self, lock_dir: Path | None = None) -> None:
        lock_dir = lock_dir or Path(tempfile.gettempdir())
        for k in range(BLOCKS):
            try:
                fd = os.open(lock_dir / LOCK_NAME.format(k), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
            except PermissionError:  # another user's lock file: that user's block
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self.index, self._fd = k, fd
            break
        else:
            raise RuntimeError(f"all {BLOCKS} port blocks are taken (lock files {lock_dir}/"
                               f"{LOCK_NAME.format('*')})")
        self.first = PORT_BASE + BLOCK_PORTS * self.index
        self.instance = FIRST_INSTANCE + self.index
        self._next = 0

    @property
    def ports(self) -> range:
        return range(self.first, self.first + BLOCK_PORTS)

    @property
    def instance_ports(self) -> tuple[int, int, int]:
        """The harness, vehicle and bench ports of `instance`."""
        return (port(HARNESS_PORT, self.instance), port(VEHICLE_PORT, self.instance),
                port(BENCH_PORT, self.instance))

    def port(self) -> int:
        """The block's next port that UDP and TCP can both bind now (round the block, skipping any that
        something still holds)."""
        for _ in range(BLOCK_PORTS):
            p = self.first + self._next
            self._next = (self._next + 1) % BLOCK_PORTS
            if _bindable(p, socket.SOCK_DGRAM) and _bindable(p, socket.SOCK_STREAM):
                return p
        raise RuntimeError(f"no free port left in {self.ports}")

    def free_instance(self, timeout: float = 15.0) -> int:
        """`instance`, once its three ports are free (the last test's processes may still be going)."""
        end = time.monotonic() + timeout
        while not all(_bindable(p, socket.SOCK_DGRAM) for p in self.instance_ports):
            if time.monotonic() > end:
                raise RuntimeError(f"instance {self.instance}'s ports {self.instance_ports} stay taken")
            time.sleep(0.1)
        return self.instance

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)  # the lock goes with the file
            self._fd = -1


_BLOCK: list[PortBlock] = []


def port_block() -> PortBlock:
    """This process's block, taken at the first call."""
    if not _BLOCK:
        _BLOCK.append(PortBlock())
    return _BLOCK[0]


def free_udp_port() -> int:
    """A port of this process's block, free for UDP (and TCP)."""
    return port_block().port()


def free_tcp_port() -> int:
    return port_block().port()


def free_instance() -> int:
    """An `--instance` whose ports no other run of the suite uses (the same for every call in a process:
    one `quadsitl up` at a time)."""
    return port_block().free_instance()


# Every process a test starts: its own process group (a signal for the suite's terminal is not its), and
# SIGTERM when the test process goes, even by SIGKILL (PR_SET_PDEATHSIG, Linux; as quadsitl up's children
# have). Registered, so that a SIGTERM to the test process stops them all (`stop_all`, conftest.py).
PR_SET_PDEATHSIG = 1
try:
    _PRCTL: Callable[..., int] | None = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):
    _PRCTL = None
_LIVE: list[subprocess.Popen[Any]] = []


def die_with_parent(parent: int) -> None:
    """In a child, before it runs its program: SIGTERM when `parent` (the test process) ends. Started
    from that process's main thread (the signal is tied to the thread that forked)."""
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the parent went before the line above: go now
        os._exit(1)


def popen(args: list[str], *, preexec: Callable[[], None] | None = None, new_session: bool = False,
          **kw: Any) -> subprocess.Popen[Any]:
    """subprocess.Popen, the child in a process group of its own (a session with `new_session`), dying
    with this process, and registered; `preexec` runs in the child after that."""
    parent = os.getpid()

    def child() -> None:
        die_with_parent(parent)
        if preexec is not None:
            preexec()

    _LIVE[:] = [p for p in _LIVE if p.returncode is None]
    if new_session:
        kw["start_new_session"] = True
    else:
        kw["process_group"] = 0
    p = subprocess.Popen(args, preexec_fn=child, **kw)
    _LIVE.append(p)
    return p


def stop_process(p: subprocess.Popen[Any], timeout: float = 10.0) -> None:
    """SIGTERM to its process group, then SIGKILL; reaped."""
    if p.poll() is None:
        _signal_group(p, signal.SIGTERM)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _signal_group(p, signal.SIGKILL)
            p.wait(timeout=10)


def _signal_group(p: subprocess.Popen[Any], sig: int) -> None:
    try:
        os.killpg(p.pid, sig)  # (not yet reaped: the group's id is still its own)
    except OSError:
        pass


def run(args: list[str], timeout: float, capture_output: bool = False,
        **kw: Any) -> subprocess.CompletedProcess[Any]:
    """subprocess.run through `popen`: killed (its group) on the timeout, or when the test is stopped."""
    if capture_output:
        kw["stdout"] = kw["stderr"] = subprocess.PIPE
    p = popen(args, **kw)
    try:
        out, err = p.communicate(timeout=timeout)
    except BaseException:
        _signal_group(p, signal.SIGKILL)
        p.communicate()
        raise
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def stop_all() -> None:
    """SIGTERM to every process started here that has not been reaped (no waiting: from a signal
    handler); the fixtures' own stops then wait for them."""
    for p in list(_LIVE):
        if p.returncode is None:
            _signal_group(p, signal.SIGTERM)


def children(pid: int) -> list[int]:
    """The pids whose parent is `pid`, from /proc."""
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(d.name))
    return kids


class Proc:
    """One of the project's processes (`python -m MODULE ARGS`), its output in a log file."""

    def __init__(self, name: str, args: list[str], log: Path) -> None:
        self.name = name
        self.log = log
        self._f = log.open("w")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = popen([sys.executable, "-m", *args], cwd=ROOT, stdout=self._f, stderr=subprocess.STDOUT,
                       env=env)

    def text(self) -> str:
        if not self._f.closed:
            self._f.flush()
        return self.log.read_text()

    def wait_for(self, needle: str, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if needle in self.text():
                return True
            if self.p.poll() is not None:
                return needle in self.text()
            time.sleep(0.05)
        return False

    def wait(self, timeout: float) -> int:
        return self.p.wait(timeout=timeout)

    def stop(self) -> None:
        stop_process(self.p)
        self._f.close()


@contextmanager
def running(tmp: Path) -> Iterator[dict[str, Proc]]:
    """A registry of started processes, all stopped (SIGTERM, then SIGKILL) on the way out. The `procs`
    fixture of conftest.py is this, for a whole test."""
    procs: dict[str, Proc] = {}
    try:
        yield procs
    finally:
        for p in procs.values():
            p.stop()


def start(procs: dict[str, Proc], tmp: Path, name: str, module: str, *args: str) -> Proc:
    p = Proc(name, [module, *args], tmp / f"{name}.log")
    procs[name] = p
    return p


class Stack:
    """quadsitl-sim and quadsitl-fw on ports of this process's block: what the `vehicle_stack` fixture
    of conftest.py starts. The sim serves the lockstep on `harness`, and the bench link on `bench` with
    `bench=True` (else none); the firmware's vehicle link goes to udpout:127.0.0.1:`vehicle` (where a
    GCS listens: `gcs_url`) with link="udp", nowhere with "none", or to any other mavutil string (a
    serial device); its EEPROM image is `eeprom` (default TMP/ee.bin). `speed` is the sim's --speed
    (None: its default); `sim_args` and `fw_args` go after the rest. `sim_first`: the firmware starts
    once the sim serves the harness. Both pair by a token in TMP/pair.token, as `quadsitl up`'s do, unless
    `pair=False` (open). Started at once unless `start=False` (then `start()`: say when a GCS must listen
    before the firmware talks); a context manager that stops both."""

    def __init__(self, procs: dict[str, Proc], tmp: Path, *, speed: str | None = None, bench: bool = False,
                 link: str = "udp", eeprom: Path | None = None, sim_args: tuple[str, ...] = (),
                 fw_args: tuple[str, ...] = (), sim_first: bool = False, start: bool = True,
                 pair: bool = True) -> None:
        self.procs, self.tmp = procs, tmp
        self.pairing: tuple[str, ...] = ()
        if pair:
            token = tmp / "pair.token"
            token.write_text(new_token() + "\n")
            token.chmod(0o600)
            self.pairing = ("--pair-file", str(token))
        self.harness = free_udp_port()
        self.vehicle = free_udp_port() if link == "udp" else None
        self.bench = free_udp_port() if bench else None
        self.eeprom = eeprom or tmp / "ee.bin"
        self.sim_args = [*(["--speed", speed] if speed is not None else []), *sim_args]
        self.fw_args = list(fw_args)
        self.link = f"udpout:127.0.0.1:{self.vehicle}" if self.vehicle is not None else link
        self.sim_first = sim_first
        self.names: list[str] = []
        if start:
            self.start()

    @property
    def gcs_url(self) -> str:
        assert self.vehicle is not None, "the vehicle link is not UDP"
        return f"udpin:127.0.0.1:{self.vehicle}"

    @property
    def bench_url(self) -> str:
        assert self.bench is not None, "no bench: bench=True"
        return f"udpout:127.0.0.1:{self.bench}"

    @property
    def sim(self) -> Proc:
        return self.procs["sim"]

    @property
    def fw(self) -> Proc:
        return self.procs["fw"]

    def start(self) -> Stack:
        sim = self.start_sim()
        if self.sim_first:
            assert sim.wait_for("harness on udp", 60), sim.text()
        self.start_fw()
        return self

    def start_sim(self, name: str = "sim", *args: str) -> Proc:
        """A sim on the stack's ports: the stack's options, or these `args` instead of `sim_args`."""
        bench = f"udpin:127.0.0.1:{self.bench}" if self.bench is not None else "none"
        return self._start(name, "sim.process", "--harness-port", str(self.harness), "--bench", bench,
                           *self.pairing, *(args or self.sim_args))

    def start_fw(self, name: str = "fw", *args: str) -> Proc:
        """A firmware on the stack's ports and EEPROM: the stack's options, or these `args` instead of
        `fw_args`."""
        return self._start(name, "firmware_model.host.process", "--sim-port", str(self.harness), "--link",
                           self.link, "--eeprom", str(self.eeprom), *self.pairing, *(args or self.fw_args))

    def _start(self, name: str, module: str, *args: str) -> Proc:
        assert name not in self.procs, f"a process named {name} runs already"
        self.names.append(name)
        return start(self.procs, self.tmp, name, module, *args)

    def stop(self) -> None:
        for name in self.names:
            self.procs[name].stop()

    def __enter__(self) -> Stack:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


