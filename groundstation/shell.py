"""quadsitl-gcs: the ground-station shell.

    quadsitl-gcs                                  # interactive, on udpin:127.0.0.1:14550 and the sim bench
    quadsitl-gcs --cmd "arm; takeoff 1; wait 10"  # commands, then exit (status 1 if one failed, 2 if wrong)
    quadsitl-gcs --script examples/hover_in_wind.gcs --log out/flight.tlog

Interactive, it is a shell in the MAVProxy tradition: line editing and history (readline, kept in
~/.quadsitl_gcs_history or $QUADSITL_GCS_HISTORY), tab completion of commands, their words, parameter names
and files, `help`, and a prompt that is the status line (mode, armed state, position error, link quality,
sim speed). A reader thread keeps both links read and prints the vehicle's messages and link loss as they
come. Ctrl-C stops a running command (`wait`, `watch`); Ctrl-D or `quit` leaves; the vehicle flies on.
"""

from __future__ import annotations

import argparse
import logging
import os
import shlex
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import FrameType

from groundstation.commands import FAILED, OK, USAGE, Commands, split_commands
from groundstation.files import read_text
from groundstation.station import Station
from harness.options import BENCH_PORT, VEHICLE_PORT, add_version, instance, port

FIRST_PROMPT_WAIT_S = 5.0  # for the vehicle, before the first prompt (Ctrl-C skips it)
HISTORY = Path(os.environ.get("QUADSITL_GCS_HISTORY", "~/.quadsitl_gcs_history")).expanduser()


class Printer:
    """Prints lines; while a person is typing at the prompt, above the line being typed."""

    def __init__(self, tty: bool) -> None:
        self.tty = tty
        self.prompt = ""
        self.prompting = False
        self._lock = threading.Lock()

    def __call__(self, text: str) -> None:
        with self._lock:
            if self.prompting and self.tty:
                import readline

                sys.stdout.write("\r\x1b[2K" + text + "\n" + self.prompt + readline.get_line_buffer())
            else:
                sys.stdout.write(text + "\n")
            sys.stdout.flush()


def add_link_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--instance", type=instance, default=0, help="shifts the default ports by 10 a step")
    ap.add_argument("--vehicle", default=None, metavar="URL",
                    help=f"the vehicle link, any mavutil string (default "
                         f"udpin:127.0.0.1:{VEHICLE_PORT}; a serial "
                         "device such as /dev/ttyUSB0 with --baud)")
    ap.add_argument("--baud", type=int, default=57600, help="serial vehicle links: the line rate")
    ap.add_argument("--bench", default=None, metavar="URL",
                    help=f"the sim's bench link (default udpout:127.0.0.1:{BENCH_PORT}; 'none': no sim)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadsitl-gcs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version(ap)
    add_link_arguments(ap)
    ap.add_argument("--cmd", default=None, help="commands separated by ';': run them and exit")
    ap.add_argument("--script", type=Path, default=None, help="a file of commands, one a line: run it, exit")
    ap.add_argument("--log", type=Path, default=None, metavar="TLOG", help="log the session from the start")
    ap.add_argument("--fault-log", type=Path, default=None, metavar="FILE",
                    help="where the ground station's own faults go, with tracebacks (default: nowhere)")
    ap.add_argument("--connect-timeout", type=float, default=30.0,
                    help="--cmd/--script: wait this long (s) for the vehicle before the first command")
    return ap


def station_from(a: argparse.Namespace, say: Callable[[str], None]) -> Station:
    vehicle = a.vehicle or f"udpin:127.0.0.1:{port(VEHICLE_PORT, a.instance)}"
    bench = a.bench or f"udpout:127.0.0.1:{port(BENCH_PORT, a.instance)}"
    return Station(vehicle, None if bench == "none" else bench, say, baud=a.baud)


def wait_for_vehicle(st: Station, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not st.vehicle.alive:
        st.pump(0.1)
    return st.vehicle.alive


def run_lines(cmds: Commands, lines: Iterable[tuple[str, str]]) -> int:
    """Run (where, line) pairs in order; stop at the first that fails and return its code (and say where
    in `cmds.stopped_at`)."""
    cmds.stopped_at = ""
    for where, line in lines:
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        t = cmds.st.vtime
        cmds.say(f"[{'-' if t != t else f'{t:.1f}'}] {where}> {text}")
        code = cmds.execute(text)
        if code != OK:
            cmds.stopped_at = f"{where}> {text}"
            cmds.say(f"{where}: stopped ({'usage error' if code == USAGE else 'command failed'})")
            return code
        if cmds.quit:
            break
    return OK


def script_lines(path: Path) -> list[tuple[str, str]]:
    """(where, line) for each line of a script; ValueError (files.FileError) if it cannot be read as text
    within groundstation.files' bounds."""
    text = read_text(path, "a script")
    return [(f"{path}:{k}", line) for k, line in enumerate(text.splitlines(), 1)]


class Shell:
    """The interactive loop over a command layer."""

    def __init__(self, cmds: Commands, printer: Printer, history: Path = HISTORY) -> None:
        self.cmds = cmds
        self.printer = printer
        self.history = history
        self.stop = threading.Event()
        self._reader = threading.Thread(target=self._read_links, daemon=True)

    def _read_links(self) -> None:
        while not self.stop.is_set():
            try:
                self.cmds.st.pump(0.2)
            except Exception as e:  # a link that breaks must not end the shell silently
                self.printer(f"link error: {type(e).__name__}: {e}")
                time.sleep(1.0)

    def _setup_readline(self) -> None:
        try:
            import readline
        except ImportError:
            return
        try:
            readline.read_history_file(self.history)
        except OSError:
            pass
        readline.set_history_length(1000)
        readline.set_completer_delims(" \t;")
        readline.set_completer(self._complete)
        if "libedit" in (readline.__doc__ or ""):
            readline.parse_and_bind("bind ^I rl_complete")
        else:
            readline.parse_and_bind("tab: complete")

    def _complete(self, text: str, state: int) -> str | None:
        import readline

        try:
            line = readline.get_line_buffer()[:readline.get_endidx()]
            opts = self.cmds.complete(line, text)
        except Exception:  # completion must never break the prompt
            return None
        return opts[state] if state < len(opts) else None

    def _save_history(self) -> None:
        try:
            import readline

            self.history.parent.mkdir(parents=True, exist_ok=True)
            readline.write_history_file(self.history)
        except (ImportError, OSError):
            pass

    def _one(self) -> int:
        """Prompt (the status line), read a line, run it."""
        with self.cmds.st.lock:
            status = self.cmds.status_line()
        self.printer.prompt = f"{status} > "
        self.printer.prompting = True
        try:
            line = input(self.printer.prompt)
        except EOFError:
            self.printer.prompting = False
            self.printer("")
            raise
        self.printer.prompting = False
        return self.cmds.execute(line)

    def loop(self, banner: str = "") -> int:
        self._setup_readline()
        if banner:
            self.printer(banner)
        self._reader.start()
        code = OK
        try:
            end = time.monotonic() + FIRST_PROMPT_WAIT_S  # a first prompt that shows the vehicle
            while not self.cmds.st.vehicle.alive and time.monotonic() < end:
                time.sleep(0.05)
        except KeyboardInterrupt:
            pass
        try:
            while not self.cmds.quit and not self.stop.is_set():
                try:
                    code = self._one()
                except EOFError:
                    break
                except KeyboardInterrupt:  # at the prompt, or between a command and the next prompt
                    self.printer.prompting = False
                    self.printer("")
                except Exception as e:  # nothing of ours may end the shell while the aircraft flies
                    self.printer.prompting = False
                    self.printer(f"error: {type(e).__name__}: {e}")
        finally:
            self.stop.set()
            self._reader.join(timeout=2.0)
            self._save_history()
        return code


def log_faults_to(path: Path | None) -> None:
    """The ground station's own faults (a command that failed inside) with their tracebacks: to a file
    when there is one (`quadsitl up`, `quadsitl fly`), otherwise nowhere; the terminal gets one line."""
    logger = logging.getLogger("quadsitl-gcs")
    logger.propagate = False
    for h in list(logger.handlers):
        logger.removeHandler(h)
    if path is None:
        logger.addHandler(logging.NullHandler())
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    h = logging.FileHandler(path)
    h.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
    logger.addHandler(h)


def exit_on_sigterm() -> None:
    """SIGTERM leaves like `quit`: the finally blocks close the log and stop what was started."""
    def on_term(signum: int, _frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    interactive = a.cmd is None and a.script is None
    printer = Printer(tty=interactive and sys.stdin.isatty() and sys.stdout.isatty())
    exit_on_sigterm()
    log_faults_to(a.fault_log)
    try:
        st = station_from(a, printer)
    except (OSError, ValueError) as e:
        print(f"quadsitl-gcs: cannot open a link: {e}", file=sys.stderr)
        return FAILED
    cmds = Commands(st, printer, tty=printer.tty)
    try:
        if a.log is not None and cmds.execute(f"log start {shlex.quote(str(a.log))}") != OK:
            return FAILED
        if interactive:
            banner = (f"quadsitl-gcs: vehicle {st.vehicle.url}, sim bench "
                      f"{st.bench.url if st.bench else 'none'}. `help` lists the commands; Tab completes.")
            return Shell(cmds, printer).loop(banner)
        if a.script is not None:
            try:
                lines = script_lines(a.script)
            except ValueError as e:
                print(f"quadsitl-gcs: {e}", file=sys.stderr)
                return USAGE
        else:
            lines = [("cmd", part) for part in split_commands(a.cmd)]
        if not wait_for_vehicle(st, a.connect_timeout):
            printer(f"no HEARTBEAT from the vehicle on {st.vehicle.url} within {a.connect_timeout:g} s")
            return FAILED
        return run_lines(cmds, lines)
    except KeyboardInterrupt:
        return FAILED
    finally:
        if st.log is not None:  # the log is closed and exported as `log stop` would
            cmds.execute("log stop")
        st.close()


if __name__ == "__main__":
    sys.exit(main())
