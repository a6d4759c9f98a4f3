"""Start the project's processes for a test, on 127.0.0.1, bounded in time, and always clean them up."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Proc:
    def __init__(self, name: str, args: list[str], log: Path) -> None:
        self.name = name
        self.log = log
        self._f = log.open("w")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, stdout=self._f,
                                  stderr=subprocess.STDOUT, env=env)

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
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(timeout=10)
        self._f.close()


@contextmanager
def running(tmp: Path) -> Iterator[dict[str, Proc]]:
    """A registry of started processes, all stopped (SIGTERM, then SIGKILL) on the way out."""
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
