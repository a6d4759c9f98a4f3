"""`quadsitl fly SCRIPT`: the three processes headless, one ground-station script, a summary and a plot.

The sim and the firmware start on free loopback ports (so a fly runs beside `quadsitl up` or another
fly) with a fresh EEPROM, the parameters at their defaults; this process is the ground station and runs
the script through the same command layer as the shell, logging everything to DIR/NAME.tlog. At the
end it writes DIR/NAME.csv, DIR/NAME.png (the plot), DIR/summary.md and summary.json (per phase: RMS
X0, Y0, Z0 error while hovering, max |w|, packets lost), and prints the table. The exit status is the
script's: 0, 1 when a command failed or a wait timed out, 2 for a wrong line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import socket
import sys
from pathlib import Path

from harness.options import nonneg
from quadsitl.launch.up import Processes, add_vehicle_arguments, commands, load_kernels


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("script", type=Path, help="ground-station commands, one a line (see examples/)")
    ap.add_argument("--out", type=Path, default=Path("out/fly"), metavar="DIR")
    ap.add_argument("--speed", type=nonneg, default=0.0, help="0: as fast as it goes (default), 1: real time")
    add_vehicle_arguments(ap)
    ap.add_argument("--connect-timeout", type=float, default=60.0,
                    help="wait this long (s) for the vehicle's first HEARTBEAT")


def _free_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


def main(a: argparse.Namespace) -> int:
    from groundstation import record
    from groundstation.commands import FAILED, Commands
    from groundstation.plot import plot
    from groundstation.shell import (
        Printer,
        exit_on_sigterm,
        log_faults_to,
        run_lines,
        script_lines,
        wait_for_vehicle,
    )
    from groundstation.station import Station

    lines = script_lines(a.script)  # ValueError, said by the CLI, if it cannot be read
    out: Path = a.out
    out.mkdir(parents=True, exist_ok=True)
    stem = a.script.stem
    eeprom = out / "eeprom.bin"
    eeprom.unlink(missing_ok=True)  # every fly starts from the default parameters
    a.wind, a.eeprom = "none", eeprom
    h, v, b = _free_ports(3)
    say = Printer(tty=False)
    exit_on_sigterm()
    log_faults_to(out / "gcs.log")
    st = Station(f"udpin:127.0.0.1:{v}", f"udpout:127.0.0.1:{b}", say)
    tlog = out / f"{stem}.tlog"
    procs: Processes | None = None
    stopped_at = ""
    try:
        st.start_log(tlog)  # this run's own directory: an earlier fly's log is replaced
        try:
            load_kernels(a.arith)
        except KeyboardInterrupt:  # a first run's compile is long enough to want out of
            print("quadsitl fly: stopped before the processes started", flush=True)
            return 130
        procs = Processes(commands(a, h, v, b), out)
        print(f"quadsitl fly {a.script}: sim and firmware on 127.0.0.1 (logs in {out}/: sim.log, fw.log, "
              f"gcs.log); flight log {tlog}", flush=True)
        if not wait_for_vehicle(st, a.connect_timeout):
            dead = procs.dead()
            why = f"quadsitl-{dead[0]} exited with code {dead[1]}" if dead else "no HEARTBEAT"
            print(f"quadsitl fly: the vehicle did not come up within {a.connect_timeout:g} s ({why})",
                  flush=True)
            code = FAILED
        else:
            cmds = Commands(st, say)
            cmds.log_locked = True
            code = run_lines(cmds, lines)
            stopped_at = cmds.stopped_at
    finally:
        st.close()
        if procs is not None:
            procs.stop()
    rec = record.load(tlog)
    rec.write_csv(tlog.with_suffix(".csv"))
    rows = rec.summary()
    table = record.format_table(rows)
    png = plot(rec, out / f"{stem}.png", title=f"quadsitl fly {a.script}") if len(rec.pos) else None
    wps = record.format_waypoints(rec.waypoints) if rec.waypoints else ""
    wp_md = (f"\n\nThe mission's waypoints: local NED about the takeoff point's frame; the error is the "
             f"vehicle's position estimate's distance from each.\n\n{wps}") if wps else ""
    (out / "summary.md").write_text(f"# quadsitl fly {a.script}\n\n{table}\n\nRMS while hovering, after each "
                                    f"phase's settling time; X0 north, Y0 west, Z0 up.{wp_md}\n")
    (out / "summary.json").write_text(json.dumps(
        {"script": str(a.script), "exit_code": code, "stopped_at": stopped_at,
         "phases": [dataclasses.asdict(r) for r in rows],
         "waypoints": [dataclasses.asdict(w) for w in rec.waypoints]},
        indent=2, allow_nan=True) + "\n")
    print(f"\n{table}\n" + (f"\n{wps}\n" if wps else ""))
    print(f"quadsitl fly: {'done' if code == 0 else f'the script stopped (exit {code})'}; log {tlog}, CSV "
          f"{tlog.with_suffix('.csv')}, plot {png or '(no position telemetry)'}, table {out / 'summary.md'}",
          flush=True)
    return code


def run(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="quadsitl fly", description=__doc__)
    add_arguments(ap)
    return main(ap.parse_args(sys.argv[1:] if argv is None else argv))
