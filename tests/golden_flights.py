"""The golden flights: fixed scenarios whose results must not change unless a change means them to.

Each scenario flies one flight and reduces it to hashes: of its trace.csv (as `quadsitl run` writes it),
of the trace's float64 bytes (stricter than the CSV's nine digits), and of the summary's results
(everything but the wall-clock figures and the configuration echo). `tests/golden/flights.json` holds
the hashes recorded on the code as it stood before the refactor that gave every fact one home (its
history is in CHANGELOG.md); `test_golden.py` asserts them bit for bit.

    python3 -m tests.golden_flights            # print the hashes of this tree
    python3 -m tests.golden_flights --write    # record them (only where a flight is meant to change:
                                               # say which and why in the commit)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

RECORD = Path(__file__).resolve().parent / "golden" / "flights.json"

STATE_COLUMNS = ("t", "x", "y", "z", "phi", "theta", "psi")
WALL_CLOCK = ("wall_s", "rtf", "jit_s", "config")


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _canonical(o: Any) -> Any:
    """JSON-stable: floats by repr (exact), NaN and infinities named."""
    if isinstance(o, dict):
        return {str(k): _canonical(v) for k, v in sorted(o.items(), key=lambda kv: str(kv[0]))}
    if isinstance(o, list | tuple):
        return [_canonical(v) for v in o]
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, float | np.floating):
        f = float(o)
        return repr(f) if not math.isfinite(f) else f
    if isinstance(o, np.ndarray):
        return _canonical(o.tolist())
    return o


def trace_hashes(trace: np.ndarray, columns: tuple[str, ...], tmp: Path) -> dict[str, str]:
    from quadsitl.engines.output import write_trace

    path = tmp / "trace.csv"
    write_trace(path, trace, columns)
    return {"trace_csv_sha256": _sha(path.read_bytes()),
            "trace_f64_sha256": _sha(np.ascontiguousarray(trace, dtype=np.float64).tobytes()),
            "rows": str(len(trace))}


def results_hash(summary: dict[str, Any]) -> str:
    res = {k: v for k, v in summary.items() if k not in WALL_CLOCK}
    return _sha(json.dumps(_canonical(res), sort_keys=True).encode())


def _engine(**kw: Any) -> Callable[[Path], dict[str, str]]:
    """A `quadsitl run` flight in process (the engine the CLI calls)."""
    def fly(tmp: Path) -> dict[str, str]:
        from quadsitl.engines import run
        from quadsitl.engines.config import RunConfig, trace_columns
        cfg = RunConfig(**kw)
        summary, trace = run(cfg)
        out = trace_hashes(trace, trace_columns(cfg.engine), tmp)
        out["results_sha256"] = results_hash(summary)
        return out
    return fly


def _three_processes(tmp: Path) -> dict[str, str]:
    """quadsitl-sim and quadsitl-fw as processes on loopback UDP, 5% of the harness datagrams lost each
    way: the paper's start in the air, real sensors, the paper's disturbance."""
    from tests.helpers import read_trace
    from tests.processes import Stack, running

    out = tmp / "summary.json"
    with running(tmp) as procs:
        stack = Stack(procs, tmp, link="none", sim_first=True,
                      sim_args=("--duration", "20", "--sensors", "real", "--wind", "paper", "--start", "air",
                                "--harness-loss", "0.05", "--seed", "7", "--summary", str(out),
                                "--trace", str(tmp / "trace.csv")),
                      fw_args=("--autostart", "--harness-loss", "0.05", "--seed", "7"))
        assert stack.sim.wait(180) == 0, stack.sim.text()
    s = json.loads(out.read_text())
    assert s["lockstep"]["resent"] > 0, s["lockstep"]  # the loss really happened
    return trace_hashes(read_trace(tmp / "trace.csv"), STATE_COLUMNS, tmp)


def _vehicle_link(tmp: Path) -> dict[str, str]:
    """The firmware with its vehicle link in process, flown by MAVLink commands at fixed sim times: a
    ground start, arm, takeoff, a position with yaw, a velocity, hold, e-modification, land."""
    from autopilot.params import preset
    from firmware_model.app.firmware import FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.host.process import FirmwareHost
    from harness import InMemoryTransport, Lockstep
    from mavdialect import mavlink as ml
    from mavdialect.wire import VEHICLE
    from sim.runner import SimRunner
    from sim.scenario import Scenario
    from tests.helpers import encoder

    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False),
                        lambda b: None, None)
    scen = Scenario(sensors="real", seed=3, start="ground")
    vehicle = scen.build()
    runner = SimRunner(vehicle, Lockstep(InMemoryTransport(host)), scen.hold_s)
    g = encoder()

    def cmd(c: int, *p: float) -> bytes:
        args = [*p] + [0.0] * (7 - len(p))
        return bytes(ml.MAVLink_command_long_message(*VEHICLE, c, 0, *args).pack(g))

    def target(mask: int, pos: tuple[float, float, float], vel: tuple[float, float, float],
               yaw: float) -> bytes:
        return bytes(ml.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, 0, 0, 0, yaw, 0).pack(g))

    script = {
        3.0: cmd(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        3.5: cmd(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0),
        10.0: target(0x09F8, (1.0, 0.5, -1.2), (0.0, 0.0, 0.0), math.radians(30)),
        20.0: target(0x0DC7, (0.0, 0.0, 0.0), (0.2, 0.0, 0.0), 0.0),
        25.0: cmd(ml.MAV_CMD_DO_SET_MODE, 1, 4, 0),
        30.0: cmd(ml.MAV_CMD_QS_SET_ADAPT, 1, 50),
        35.0: cmd(ml.MAV_CMD_NAV_LAND),
    }
    rows = []
    n = round(45.0 * 1e6 / runner.frame_us)
    for k in range(n):
        t = k * runner.frame_us / 1e6
        for when, data in script.items():
            if abs(t - when) < 1e-9:
                host.gcs_in(data + bytes(ml.MAVLink_heartbeat_message(
                    ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, ml.MAV_STATE_ACTIVE, 3).pack(g)))
        assert runner.step() is not None
        if k % 4 == 0:
            s = vehicle.state
            rows.append((t, s[0], s[1], s[2], s[6], s[7], s[8]))
    assert host.fw.flight.state == 1, host.fw.flight.state  # landed and disarmed: the script flew
    return trace_hashes(np.array(rows), STATE_COLUMNS, tmp)


SCENARIOS: dict[str, Callable[[Path], dict[str, str]]] = {
    # the four every refactor must keep: ideal, firmware fixed with real sensors, float, three processes
    "ideal": _engine(duration=60.0),
    "firmware-fixed-real": _engine(engine="firmware", arith="fixed", sensors="real", seed=5, duration=30.0),
    "firmware-float": _engine(engine="firmware", arith="float", duration=30.0),
    "three-processes-5pct-loss": _three_processes,
    # the paths the refactor touches besides: modes, the other law, a payload, the vehicle link
    "ideal-orient": _engine(mode="orient", heading=0.6, duration=20.0),
    "ideal-fly-emod-payload": _engine(mode="fly", vx=0.4, duration=20.0, payload_kg=0.05, payload_t=5.0,
                                      overrides={"adapt": "emod", "nu": 5.0}),
    "ideal-1khz": _engine(preset="paper", duration=10.0),
    "firmware-fixed-orient": _engine(engine="firmware", mode="orient", heading=-0.5, duration=20.0),
    "firmware-fixed-fly-emod": _engine(engine="firmware", mode="fly", vx=0.3, duration=20.0, payload_kg=0.04,
                                       payload_t=4.0, overrides={"adapt": "emod", "nu": 50.0}),
    "firmware-float-orient": _engine(engine="firmware", arith="float", mode="orient", heading=0.4,
                                     duration=15.0),
    "vehicle-link-in-process": _vehicle_link,
}
PROCESSES = {"three-processes-5pct-loss"}  # the scenarios that start real processes (the `system` tier)


def compute(names: list[str] | None = None) -> dict[str, dict[str, str]]:
    out = {}
    for name in names or list(SCENARIOS):
        with tempfile.TemporaryDirectory() as d:
            out[name] = SCENARIOS[name](Path(d))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", action="store_true", help=f"record the hashes in {RECORD}")
    ap.add_argument("names", nargs="*", help="scenarios (default: all)")
    a = ap.parse_args()
    got = compute(a.names or None)
    print(json.dumps(got, indent=2))
    if a.write:
        RECORD.parent.mkdir(exist_ok=True)
        RECORD.write_text(json.dumps(got, indent=2, sort_keys=True) + "\n")
        print(f"wrote {RECORD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
