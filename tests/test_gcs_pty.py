"""`quadsitl up` as a person uses it: in a pseudo-terminal, with the shell's prompt as the status line, Tab
completion, Ctrl-C stopping a command and not the aircraft, history kept, and `quit` stopping all."""

from __future__ import annotations

import fcntl
import os
import pty
import select
import signal
import sys
import termios
import time
from pathlib import Path

import pytest

from tests import ROOT
from tests.processes import free_instance, popen

pytestmark = pytest.mark.system

def _controlling_terminal() -> None:
    """In the child, a session leader: the pty becomes its terminal, so Ctrl-C sends SIGINT. SIGINT at its
    default, as a terminal's shell starts a foreground program: a suite started in the background of a
    non-interactive shell has SIGINT ignored, the child would inherit that, and Python would then install
    no KeyboardInterrupt (the CI failure of `wait: interrupted`, reproduced with `trap '' INT`)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class Terminal:
    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        self.master, slave = pty.openpty()
        self.p = popen(args, cwd=ROOT, stdin=slave, stdout=slave, stderr=slave, env=env, new_session=True,
                       preexec=_controlling_terminal)
        os.close(slave)
        self.out = ""

    def type(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def expect(self, text: str, timeout: float = 60.0, since: int = 0) -> int:
        """Read until `text` appears after position `since`; where it ends."""
        end = time.monotonic() + timeout
        while True:
            at = self.out.find(text, since)
            if at >= 0:
                return at + len(text)
            left = end - time.monotonic()
            assert left > 0, f"no {text!r} in:\n{self.out[since:][-3000:]}"
            r, _, _ = select.select([self.master], [], [], min(left, 0.5))
            if r:
                try:
                    self.out += os.read(self.master, 65536).decode(errors="replace")
                except OSError:  # the child closed the terminal
                    assert text in self.out[since:], self.out[since:][-3000:]

    def close(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(timeout=10)
        os.close(self.master)


def test_a_person_flies_through_quadsitl_up(tmp_path: Path) -> None:
    env = dict(os.environ, TERM="xterm", QUADSITL_GCS_HISTORY=str(tmp_path / "history"),
               PYTHONUNBUFFERED="1")
    term = Terminal([sys.executable, "-m", "quadsitl.cli", "up", "--instance", str(free_instance()),
                     "--speed", "0", "--eeprom", str(tmp_path / "ee.bin"), "--logs", str(tmp_path)], env)
    try:
        at = term.expect("`quit` stops everything.")
        at = term.expect(" > ", since=at)
        term.type("wait until disarmed timeout 60\r")
        at = term.expect("disarmed SAFE | err - | link", since=at)  # the prompt is the status line
        term.type("he\t")  # Tab completes the command
        at = term.expect("help ", since=at)
        term.type("wind\r")
        at = term.expect("usage: wind paper [D1 D2 W]", since=at)
        term.type("bogus 1\r")
        at = term.expect("unknown command 'bogus'", since=at)
        term.type("arm\r")
        at = term.expect("arm: ACCEPTED", since=at)
        term.type("takeoff 1\r")
        at = term.expect("takeoff to 1 m: ACCEPTED", since=at)
        term.type("wait until hover timeout 30\r")
        at = term.expect("hover ARMED | err ", since=at)
        term.type("wait 100000\r")
        time.sleep(1.0)
        term.type("\x03")  # Ctrl-C: the wait stops, the aircraft flies on
        at = term.expect("wait: interrupted", since=at)
        term.type("status\r")
        at = term.expect("vehicle  hover, armed", since=at)
        term.type("land\r")
        term.type("wait until disarmed timeout 60\r")
        at = term.expect("landed: disarmed", since=at)
        term.type("quit\r")
        term.expect("quadsitl up: stopped", since=at)
        assert term.p.wait(timeout=30) == 0
    finally:
        term.close()
    history = (tmp_path / "history").read_text()
    assert "takeoff 1" in history and "wait until hover timeout 30" in history
    assert "quadsitl-fw" in (tmp_path / "fw.log").read_text()  # the processes logged to files, not the shell
