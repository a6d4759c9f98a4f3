"""The paper's controller at a real aircraft's speeds and heights: the figures of docs/envelope.md.

    python benchmarks/bench_envelope.py [--speeds 2,5,8,10,12,15,20] [--heights 25,50] [--leg 100]
                                        [--seeds 4] [--climbs 2,5,12]
    python benchmarks/bench_envelope.py --plan FILE.plan [--seeds 4]

The fixed-point firmware with real sensors in the paper's disturbance (d_i = 1 + 0.5 sin 2 pi t on all
four channels), on the ground at the start: armed, a takeoff to the height (TKOFF_SPD 0.5 m/s), 10 s of
hover, then a rectangle of legs (north `leg`, west `leg`/2, south, east) flown as gotos at the speed
(WPNAV_SPEED set past its range for the speeds above the top, so the airframe's limit itself shows), each
leg followed by 15 s of hold. Per speed and height, the worst leg: how far the aircraft lags the moving
setpoint, its cross-track error, how far it overshoots the corner, its height error, its tilt, its
fastest speed, the time from the leg's start until it stays within 0.5 m of the corner, and the CMAC's
largest |weight| (against its value at the end of the climb: bounded or growing), the fixed-point
overflows counted, and whether it was lost. Then the climbs and descents: a velocity setpoint straight up
or down for 2.5 s at 40 m, the height error and tilt it gives.

With --plan, a QGroundControl `.plan` instead (MAVSDK-Python's example-mission.plan, in its examples
folder: a takeoff to 50 m, legs of about 100 m, a return): the home origin at its planned home, its
fence, rally points and mission uploaded through the vehicle link, flown from the ground (MISSION_START
armed) to its landing; what the vehicle said, when, and how far, high and fast the aircraft went.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from firmware_model.app.firmware import Firmware
from firmware_model.app.link import VehicleLink
from firmware_model.app.params import Params
from groundstation.missions import load_plan
from mavdialect import mavlink as ml
from mavdialect.wire import VEHICLE, FlightState
from quadsitl.engines.config import RunConfig
from sim.runner import SimRunner
from sim.vehicle import Vehicle
from tests.helpers import command, decode, encoder, fly_link, state_machine_flight

SETTLE_M = 0.5


class Flyer:
    """The firmware's flight state machine flown in process, its control ticks recorded on demand."""

    def __init__(self, seed: int) -> None:
        cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=3600.0, seed=seed)
        self.fw, self.veh, self.runner, _ = state_machine_flight(cfg, start="ground")
        self.flight = self.fw.flight
        self.rows: list[tuple[float, ...]] = []
        self.fly(0.1, record=False)
        while self.flight.state == FlightState.BOOT:
            self.fly(0.1, record=False)

    @property
    def lost(self) -> bool:
        return self.veh.lost()

    def fly(self, seconds: float, record: bool = True) -> None:
        fw: Firmware = self.fw
        runner: SimRunner = self.runner
        veh: Vehicle = self.veh
        for _ in range(round(seconds / 0.02)):
            for _ in range(4):
                runner.step()
            if record:
                s = veh.state
                self.rows.append((runner.t, *s[:9], *self.flight.sp[:3], max(fw.law.max_abs_w()), fw.ctr[1]))
            if veh.lost():
                return

    def climb(self, h: float) -> None:
        self.flight.arm(True)
        self.flight.takeoff(h, 0.0)
        while self.flight.state != FlightState.HOVER and not self.lost:
            self.fly(0.2, record=False)
        self.fly(10.0, record=False)


def rectangle(v: float, h: float, leg: float, seed: int) -> dict[str, Any]:
    f = Flyer(seed)
    f.flight.set_params(replace(f.flight.params, max_speed_mps=v))
    f.climb(h)
    w_climb = max(f.fw.law.max_abs_w())
    corners = [(0.0, 0.0), (leg, 0.0), (leg, -leg / 2), (0.0, -leg / 2), (0.0, 0.0)]
    worst: dict[str, float] = {}
    for k in range(1, len(corners)):
        (x0, y0), (x, y) = corners[k - 1], corners[k]
        assert f.flight.goto(x, y, h, None).result == 0
        t0, n0 = f.runner.t, len(f.rows)
        while f.flight.goal is not None and not f.lost:
            f.fly(0.02)
        f.fly(15.0)
        seg = np.array(f.rows[n0:])
        d = math.hypot(x - x0, y - y0)
        ux, uy = (x - x0) / d, (y - y0) / d
        px, py = seg[:, 1] - x, seg[:, 2] - y
        off = np.hypot(px, py)
        out = seg[off > SETTLE_M, 0]
        figures = {"lag": np.hypot(seg[:, 1] - seg[:, 10], seg[:, 2] - seg[:, 11]).max(),
                   "cross": np.abs(py * ux - px * uy).max(), "over": max(0.0, (px * ux + py * uy).max()),
                   "dz": np.abs(seg[:, 3] - h).max(), "tilt": math.degrees(np.abs(seg[:, 7:9]).max()),
                   "vmax": np.hypot(seg[:, 4], seg[:, 5]).max(),
                   "settle": (out[-1] - t0) if len(out) else 0.0}
        for key, val in figures.items():
            worst[key] = max(worst.get(key, 0.0), float(val))
        if f.lost:
            break
    r = np.array(f.rows)
    return {**worst, "w_climb": w_climb, "w_max": float(r[:, 13].max()), "overflows": int(r[-1, 14]),
            "lost": f.lost, "t_lost": f.runner.t if f.lost else math.nan, "leg_s": leg / v}


def vertical(vz: float, seed: int, h: float = 40.0) -> dict[str, Any]:
    f = Flyer(seed)
    f.flight.set_params(replace(f.flight.params, climb_mps=2.0))
    f.climb(h)
    f.flight.vel = (0.0, 0.0, vz)  # past the cap on purpose (a velocity setpoint is capped at TOP_VZ_MPS)
    f.flight.returning = False
    f.fly(2.5)
    f.flight.vel = None
    f.fly(10.0)
    r = np.array(f.rows)
    return {"vz_max": float(np.abs(r[:, 6]).max()), "dz": float(np.abs(r[:, 3] - r[:, 12]).max()),
            "tilt": math.degrees(float(np.abs(r[:, 7:9]).max())), "lost": f.lost}


def fly_plan(path: Path, seed: int) -> None:
    """A `.plan` flown through the vehicle link in process, its home origin at the plan's planned home."""
    lat, lon, alt = json.loads(path.read_text())["mission"]["plannedHomePosition"]
    cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=3600.0, seed=seed)
    fw, veh, runner, _ = state_machine_flight(cfg, start="ground")
    out: list[bytes] = []
    home = {"HOME_LAT": lat, "HOME_LON": lon, **({"HOME_ALT": alt} if alt is not None else {})}
    link = VehicleLink(fw, Params(None, home), out.append)
    g = encoder()
    while fw.flight.state == FlightState.BOOT:
        fly_link(link, runner, 0.1)
    decode(out)
    for mtype, items in load_plan(path).lists.items():
        link.receive(ml.MAVLink_mission_count_message(*VEHICLE, len(items), mtype).pack(g))
        got = decode(out)
        while got and got[0].get_type() == "MISSION_REQUEST_INT":
            link.receive(items[got[0].seq].int_message(got[0].seq, mtype, VEHICLE, False).pack(g))
            got = decode(out)
        acks = [ml.enums["MAV_MISSION_RESULT"][m.type].name for m in got if m.get_type() == "MISSION_ACK"]
        print(f"{ml.enums['MAV_MISSION_TYPE'][mtype].name}: {len(items)} items, {acks}")
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_MISSION_START, 0, 0))
    far = high = fast = 0.0
    while runner.t < cfg.duration and not veh.lost() and fw.flight.state != FlightState.DISARMED:
        fly_link(link, runner, 1.0)
        s = veh.state
        far, high, fast = max(far, math.hypot(s[0], s[1])), max(high, s[2]), max(fast, math.hypot(s[3], s[4]))
        for m in decode(out):
            if m.get_type() == "STATUSTEXT":
                print(f"  {runner.t:6.1f} s  {m.text}")
    s = veh.state
    print(f"lost: {veh.lost()}; {fw.flight.name} at {runner.t:.1f} s; furthest {far:.1f} m from home, "
          f"highest {high:.2f} m, fastest {fast:.2f} m/s; ended at x {s[0]:.2f} y {s[1]:.2f} z {s[2]:.2f} m "
          "(paper frame)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speeds", default="2,5,8,10,12,15,20")
    ap.add_argument("--heights", default="25,50")
    ap.add_argument("--leg", type=float, default=100.0)
    ap.add_argument("--seeds", default="4")
    ap.add_argument("--climbs", default="2,5,12")
    ap.add_argument("--plan", type=Path, help="a QGroundControl .plan to fly instead")
    a = ap.parse_args()
    if a.plan is not None:
        fly_plan(a.plan, int(a.seeds.split(",")[0]))
        return 0
    print("| speed m/s | height m | seed | lag m | cross-track m | overshoot m | height err m | tilt deg | "
          "fastest m/s | settled s (leg s) | max abs w (after climb) | overflows | lost |")
    print("|---" * 13 + "|")
    for h in (float(x) for x in a.heights.split(",")):
        for v in (float(x) for x in a.speeds.split(",") if x):
            for seed in (int(x) for x in a.seeds.split(",")):
                r = rectangle(v, h, a.leg, seed)
                lost = f"at {r['t_lost']:.1f} s" if r["lost"] else "no"
                print(f"| {v:g} | {h:g} | {seed} | {r['lag']:.2f} | {r['cross']:.2f} | {r['over']:.2f} | "
                      f"{r['dz']:.2f} | {r['tilt']:.1f} | {r['vmax']:.2f} | {r['settle']:.1f} "
                      f"({r['leg_s']:.1f}) | {r['w_max']:.3f} ({r['w_climb']:.3f}) | {r['overflows']} "
                      f"| {lost} |",
                      flush=True)
    if a.climbs:
        print("\n| vertical m/s | fastest m/s | height err m | tilt deg | lost |")
        print("|---" * 5 + "|")
        for vz in (float(x) for x in a.climbs.split(",")):
            for sign in (1.0, -1.0):
                r = vertical(sign * vz, int(a.seeds.split(",")[0]))
                print(f"| {sign * vz:+g} | {r['vz_max']:.2f} | {r['dz']:.2f} | {r['tilt']:.1f} | "
                      f"{'yes' if r['lost'] else 'no'} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
