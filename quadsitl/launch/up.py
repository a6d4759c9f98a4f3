"""`quadsitl up`: start quadsitl-sim and quadsitl-fw, open the ground-station shell on them, stop all
together.

Instance N shifts every port by 10 N. The two processes run in their own session, so a Ctrl-C in the shell
stops the shell's command and not the aircraft; their logs go to files (`--logs DIR`, default out/up)
while the shell is open, or to this terminal, each line prefixed with its name, with `--no-shell` (then
any MAVLink GCS flies it, e.g. `mavproxy.py --master udpin:127.0.0.1:14550`). Leaving the shell, Ctrl-C
without it, or SIGTERM stops both cleanly; if one dies it is named, with its exit code, and the other is
stopped.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from firmware_model.app.control_task import ARITHS
from harness.options import (
    BENCH_PORT,
    HARNESS_PORT,
    VEHICLE_PORT,
    fraction,
    home_heading,
    instance,
    nonneg,
    port,
    positive,
    stop_on_signals,
)
from harness.pairing import ENV as PAIR_ENV
from harness.pairing import new_token
from sim.scenario import SENSOR_MODES

PR_SET_PDEATHSIG = 1


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--instance", type=instance, default=0, help="shifts every port by 10 per instance")
    ap.add_argument("--speed", type=nonneg, default=1.0, help="0: as fast as possible, 1: real time, N")
    add_vehicle_arguments(ap)
    ap.add_argument("--wind", choices=("none", "paper"), default="none",
                    help="the paper's disturbance from the start")
    ap.add_argument("--eeprom", default=None, help="the firmware's EEPROM image (default eeprom[-N].bin)")
    ap.add_argument("--no-shell", action="store_true", help="no ground-station shell: logs to this terminal")
    ap.add_argument("--logs", type=Path, default=Path("out/up"), metavar="DIR",
                    help="where the processes' logs go while the shell is open")


def add_vehicle_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--radio", choices=("ac4490", "ideal"), default="ac4490")
    ap.add_argument("--radio-loss", type=fraction, default=0.0, help="RF packet loss per attempt")
    ap.add_argument("--radio-range", type=positive, default=None, metavar="M",
                    help="the radio's range from the takeoff point (default unlimited)")
    ap.add_argument("--sensors", choices=SENSOR_MODES, default="real")
    ap.add_argument("--arith", choices=ARITHS, default="fixed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--home", type=home_heading, default=None, metavar="LAT,LON,ALT[,HDG]",
                    help="as ArduPilot SITL's: the home origin on the map, kept in the EEPROM (default "
                         "ArduPilot SITL's), and the heading the aircraft starts at (degrees clockwise from "
                         "north; default 0); a negative first value takes =: --home=-35.36,149.17,584,90")


def _die_with_parent() -> None:
    """In the child: SIGTERM when the launcher goes, even by SIGKILL (Linux), so no aircraft is orphaned."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _forward(name: str, stream: IO[str]) -> None:
    for line in stream:
        sys.stdout.write(f"[{name}] {line}")
        sys.stdout.flush()


def _child_env() -> dict[str, str]:
    """The children import the packages this process runs (the installed copy, or the tree it runs from),
    never another copy in the working directory, which `-m` would put first (the commands' `-P` keeps it
    out): a clone's sources next to an installed copy would otherwise run other code, and load other
    kernels than `load_kernels` loaded."""
    root = str(Path(__file__).resolve().parents[1])
    rest = os.environ.get("PYTHONPATH")
    return dict(os.environ, PYTHONPATH=root + os.pathsep + rest if rest else root)


def _pairing_env() -> dict[str, str]:
    """The children's environment with the lockstep's pairing token: the one given (a person's
    $QUADSITL_PAIR_TOKEN), else one drawn for this run. In the environment, not on the command line,
    which every user's `ps` shows."""
    env = _child_env()
    if not env.get(PAIR_ENV, "").strip():
        env[PAIR_ENV] = new_token()
    return env


class Processes:
    """quadsitl-sim and quadsitl-fw as children: logs forwarded (or to DIR/NAME.log), stopped together."""

    def __init__(self, cmds: dict[str, list[str]], logdir: Path | None = None) -> None:
        env = _pairing_env()  # the sim and the firmware pair by it: no third process takes the lockstep
        self.procs: dict[str, subprocess.Popen[str]] = {}
        self.logs: dict[str, Path] = {}
        self._files: list[IO[str]] = []
        try:
            for name, cmd in cmds.items():
                if logdir is None:
                    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                         bufsize=1, start_new_session=True, preexec_fn=_die_with_parent,
                                         env=env)
                    assert p.stdout is not None
                    threading.Thread(target=_forward, args=(name, p.stdout), daemon=True).start()
                else:
                    logdir.mkdir(parents=True, exist_ok=True)
                    self.logs[name] = logdir / f"{name}.log"
                    f = self.logs[name].open("w")
                    self._files.append(f)
                    p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, text=True,
                                         start_new_session=True, preexec_fn=_die_with_parent, env=env)
                self.procs[name] = p
        except BaseException:
            self.stop()
            raise

    def dead(self) -> tuple[str, int] | None:
        for k, p in self.procs.items():
            if p.poll() is not None:
                return k, p.returncode
        return None

    def stop(self, say: bool = True) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for k, p in self.procs.items():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                if say:
                    print(f"quadsitl: quadsitl-{k} did not stop; killing it", flush=True)
                p.kill()
                p.wait(timeout=10)
        for f in self._files:
            f.close()


def load_kernels(arith: str = "fixed") -> None:
    """Load the compiled kernels the two processes run before they start: from numba's cache in about a
    second, but the first run after installing compiles them, a minute or more on a small machine, and a
    process doing that would miss the ground station's wait for its first HEARTBEAT. A child does it
    (`load_kernels_here`), so that a Ctrl-C in the compile ends it at once and cleanly (here it raises
    KeyboardInterrupt); the processes then load what it put in the cache. Says so when it takes long."""
    notice = threading.Timer(3.0, print, ("quadsitl: compiling the numba kernels (once after installing; a "
                                          "minute or two on a small machine)",), {"flush": True})
    notice.daemon = True
    notice.start()
    try:
        code = subprocess.run([sys.executable, "-P", "-c",
                               "from quadsitl.launch.up import load_kernels_here; "
                               f"load_kernels_here({arith!r})"], env=_child_env()).returncode
    finally:
        notice.cancel()
    if code == -signal.SIGINT:
        raise KeyboardInterrupt
    if code != 0:  # the processes will say what fails; they may compile for themselves
        print(f"quadsitl: loading the kernels failed (exit {code}); starting the processes anyway",
              flush=True)


def load_kernels_here(arith: str) -> None:
    """`load_kernels`' child: a firmware flight of a second (the sim's and the firmware's kernels), the
    build with the monitor, the AC4490's serial line."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends it at once, without a traceback
    from autopilot.params import preset
    from firmware_model.app.firmware import FirmwareConfig, warm_up
    from firmware_model.devices.ac4490 import Ac4490, RadioParams
    from quadsitl.engines import run
    from quadsitl.engines.config import RunConfig

    run(RunConfig(engine="firmware", arith=arith, sensors="real", duration=0.1))  # (it warms up first)
    warm_up(FirmwareConfig(controller=preset("mcu"), arith=arith, autostart=False))
    radio = Ac4490(RadioParams())
    radio.from_vehicle(bytes(64), 0.0)
    radio.advance(1.0)


def commands(a: argparse.Namespace, harness: int, vehicle: int, bench: int) -> dict[str, list[str]]:
    """The sim's and the firmware's command lines on these ports."""
    sim = [sys.executable, "-P", "-m", "sim.process", "--harness-port", str(harness), "--bench",
           f"udpin:127.0.0.1:{bench}", "--speed", str(a.speed), "--sensors", a.sensors, "--wind", a.wind,
           "--seed", str(a.seed)]
    fw = [sys.executable, "-P", "-m", "firmware_model.host.process", "--sim-port", str(harness), "--link",
          f"udpout:127.0.0.1:{vehicle}", "--radio", a.radio, "--radio-loss", str(a.radio_loss), "--arith",
          a.arith, "--seed", str(a.seed)]
    if a.eeprom:
        fw += ["--eeprom", str(a.eeprom)]
    if a.radio_range is not None:
        fw += ["--radio-range", str(a.radio_range)]
    if a.home is not None:
        origin, hdg = a.home
        fw += [f"--home={origin.lat!r},{origin.lon!r},{origin.alt!r}"]  # = : a southern latitude is no flag
        if hdg is not None:
            sim += ["--heading", repr(hdg)]
    return {"sim": sim, "fw": fw}


def main(a: argparse.Namespace) -> int:
    n = a.instance
    if a.eeprom is None:
        a.eeprom = "eeprom.bin" if n == 0 else f"eeprom-{n}.bin"
    h, v, b = port(HARNESS_PORT, n), port(VEHICLE_PORT, n), port(BENCH_PORT, n)
    print(f"quadsitl up (instance {n}): vehicle link udpin:127.0.0.1:{v} (a GCS listens there), sim bench "
          f"udpout:127.0.0.1:{b}, harness udp 127.0.0.1:{h} (paired by a token for this run)", flush=True)
    try:
        load_kernels(a.arith)
    except KeyboardInterrupt:  # a first run's compile is long enough to want out of
        print("quadsitl up: stopped before the processes started", flush=True)
        return 130
    if a.no_shell:
        return _headless(Processes(commands(a, h, v, b)))
    return _with_shell(a, Processes(commands(a, h, v, b), a.logs), v, b)


def _headless(procs: Processes) -> int:
    print("quadsitl up: Ctrl-C stops all", flush=True)
    stop = stop_on_signals()
    code = 0
    while not stop.is_set():
        dead = procs.dead()
        if dead:
            print(f"quadsitl up: quadsitl-{dead[0]} exited with code {dead[1]}; stopping the rest",
                  flush=True)
            code = 1
            break
        time.sleep(0.1)
    procs.stop()
    print("quadsitl up: stopped", flush=True)
    return code


def _with_shell(a: argparse.Namespace, procs: Processes, vport: int, bport: int) -> int:
    from groundstation.commands import Commands
    from groundstation.shell import Printer, Shell, exit_on_sigterm, log_faults_to
    from groundstation.station import Station

    print(f"quadsitl up: sim, firmware and ground-station logs in {a.logs}/ (sim.log, fw.log, gcs.log)",
          flush=True)
    printer = Printer(tty=sys.stdin.isatty() and sys.stdout.isatty())
    exit_on_sigterm()
    log_faults_to(a.logs / "gcs.log")
    try:
        st = Station(f"udpin:127.0.0.1:{vport}", f"udpout:127.0.0.1:{bport}", printer)
    except (OSError, ValueError) as e:
        print(f"quadsitl up: cannot open the ground station's links: {e}; stopping", flush=True)
        procs.stop()
        return 1
    shell = Shell(Commands(st, printer, tty=printer.tty), printer)
    died: list[tuple[str, int]] = []

    def watchdog() -> None:
        while not shell.stop.is_set():
            dead = procs.dead()
            if dead:
                died.append(dead)
                printer(f"quadsitl up: quadsitl-{dead[0]} exited with code {dead[1]} (its log: "
                        f"{procs.logs[dead[0]]}); `quit` stops the rest")
                return
            time.sleep(0.2)

    threading.Thread(target=watchdog, daemon=True).start()
    try:
        shell.loop("quadsitl-gcs: `help` lists the commands, Tab completes, `quit` stops everything.")
    except KeyboardInterrupt:
        pass
    finally:
        if st.log is not None:
            shell.cmds.execute("log stop")
        st.close()
        procs.stop()
        print("quadsitl up: stopped", flush=True)
    return 1 if died else 0


def run(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="quadsitl up", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap)
    return main(ap.parse_args(argv))
