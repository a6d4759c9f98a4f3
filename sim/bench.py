"""The sim's bench endpoint (MAVLink 2, udpin:127.0.0.1:14555): the environment, set while flying.

The wind is not an aircraft command: it reaches the sim on this link and never through the firmware or
the radio. It takes the dialect's commands (the paper's disturbance, a physical wind, the
payload) and SIM_* parameters with ArduPilot's names where they exist; every command gets a COMMAND_ACK,
and NaN, infinite or out-of-range values are DENIED with a STATUSTEXT that names the limit. It sends a
HEARTBEAT (sysid 1, compid 25, MAV_TYPE_GENERIC, MAV_AUTOPILOT_INVALID) and QS_LOCKSTEP_STATUS at 1 Hz of
wall time, or of sim time when that runs faster: a ground station then has the sim's clock while the
vehicle is silent. Bytes in, bytes out: the process owns the socket.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavdialect import mavlink as ml
from mavdialect.receiver import parse_datagram
from mavdialect.wire import SIM, Result, SendTo, param_name
from sim.disturbance import Disturbance
from sim.vehicle import Vehicle
from sim.wind import LIMITS, Wind, WindSetting


@dataclass(frozen=True)
class SimParam:
    name: str
    lo: float
    hi: float
    doc: str
    integer: bool = False  # whole numbers only (a switch)
    least: float = 0.0  # the smallest value above zero that it takes (0: any)

    def fault(self, v: float) -> str | None:
        """Why v cannot be this parameter's value, else None."""
        why = _range(self.name, v, self.lo, self.hi)
        if why is None and self.integer and v != round(v):
            why = f"{self.name} takes whole numbers, got {v:g}"
        if why is None and 0 < v < self.least:
            why = f"{self.name} {v:g}: 0, or {self.least:g} .. {self.hi:g}"
        return why


PARAMS = (
    SimParam("SIM_WIND_SPD", *LIMITS["speed"], "mean wind speed, m/s"),
    SimParam("SIM_WIND_DIR", *LIMITS["direction"], "direction the wind blows from, deg clockwise from north"),
    SimParam("SIM_WIND_TURB", *LIMITS["turb"], "Dryden turbulence intensity, m/s"),
    SimParam("SIM_WIND_TC", *LIMITS["tc"], "time constant of wind changes, s"),
    SimParam("SIM_WIND_GUST", *LIMITS["gust"], "sinusoidal gust amplitude, m/s (project name)"),
    SimParam("SIM_WIND_GUSTHZ", *LIMITS["gust_hz"], "sinusoidal gust frequency, Hz (project name)"),
    SimParam("SIM_DIST_ENABLE", 0, 1, "the paper's disturbance d_i = D1 + D2 sin(w t): 0 off, 1 on", True),
    SimParam("SIM_DIST_D1", -20, 20, "its constant part"),
    SimParam("SIM_DIST_D2", -20, 20, "its sinusoid's amplitude"),
    SimParam("SIM_DIST_W", 0, 200, "its angular frequency, rad/s"),
    SimParam("SIM_PAYLOAD", 0, 2, "payload carried, kg"),
    SimParam("SIM_SPEED", 0, 1000, "target speed: 0 as fast as possible, 1 real time", least=0.01),
    # failures, named as ArduPilot's SITL names them where it has them
    SimParam("SIM_GYR_FAIL", 0, 2, "gyro failure: 0 none, 1 stuck at its reading, 2 railed at 5 V", True),
    SimParam("SIM_GYR_FAIL_MSK", 1, 7, "which gyros SIM_GYR_FAIL fails: 1 roll, 2 pitch, 4 yaw", True),
    SimParam("SIM_ACC_FAIL", 0, 2, "accelerometer failure (all three axes): 0 none, 1 stuck, 2 railed",
             True),
    SimParam("SIM_GPS_DISABLE", 0, 1, "1: the position fix stops (the last one stays)", True),
    SimParam("SIM_BATT_SOC", 0, 1, "the pack's state of charge, set now (a drained pack)"),
)
BY_NAME = {p.name: p for p in PARAMS}
PERIODS_KEPT = 1000
_WIND_FIELDS = {"SIM_WIND_SPD": "speed", "SIM_WIND_DIR": "direction", "SIM_WIND_TURB": "turb",
                "SIM_WIND_TC": "tc", "SIM_WIND_GUST": "gust", "SIM_WIND_GUSTHZ": "gust_hz"}


class Bench:
    """The environment's state and the bench protocol. `tick` on every frame with sim and wall time."""

    def __init__(self, vehicle: Vehicle, wind: Wind, send: Callable[[bytes], None], speed: float = 0.0,
                 status: Callable[[], dict[str, float]] | None = None) -> None:
        self.vehicle = vehicle
        self.wind = wind
        self.mav = ml.MAVLink(SendTo(send), srcSystem=SIM.sysid, srcComponent=SIM.compid)
        self.rx = ml.MAVLink(None)
        self.rx.robust_parsing = True
        d = vehicle.plant.disturbance
        self.values: dict[str, float] = {
            "SIM_WIND_SPD": 0.0, "SIM_WIND_DIR": 0.0, "SIM_WIND_TURB": 0.0, "SIM_WIND_TC": 0.0,
            "SIM_WIND_GUST": 0.0, "SIM_WIND_GUSTHZ": 0.0,
            "SIM_DIST_ENABLE": 1.0 if d.kind == "paper" else 0.0, "SIM_DIST_D1": d.D1, "SIM_DIST_D2": d.D2,
            "SIM_DIST_W": d.omega, "SIM_PAYLOAD": 0.0, "SIM_SPEED": speed,
            "SIM_GYR_FAIL": 0.0, "SIM_GYR_FAIL_MSK": 1.0, "SIM_ACC_FAIL": 0.0, "SIM_GPS_DISABLE": 0.0,
            "SIM_BATT_SOC": vehicle.soc,
        }
        self.status = status or (lambda: {})
        self._next_hb = -1.0
        self._status_t = -1.0
        self._air: tuple[object, object] = (None, None)  # the air velocity and drag last set on the vehicle
        # (sim time, what changed): for logs and plots; the latest PERIODS_KEPT (a soak sets thousands)
        self.periods: deque[tuple[float, str]] = deque(maxlen=PERIODS_KEPT)
        self.now = 0.0

    @property
    def speed(self) -> float:
        return self.values["SIM_SPEED"]

    # ---- out
    def _send(self, msg: Any) -> None:
        self.mav.send(msg)

    def _text(self, severity: int, text: str) -> None:
        self._send(ml.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50], 0, 0))

    def tick(self, t: float, wall: float, flight_t: float | None = None) -> None:
        """Every frame: the wind's velocity into the plant; once a wall second, the status. `flight_t`
        (time since the release) stamps the environment changes, as the trace is stamped."""
        self.now = t if flight_t is None else flight_t
        v, drag = self.wind.velocity(t), self.wind.drag
        if v is not self._air[0] or drag is not self._air[1]:  # still air stays set: the same objects
            self.vehicle.set_air(v, drag)
            self._air = (v, drag)
        if wall >= self._next_hb or not t - 1.0 < self._status_t <= t:  # 1 Hz of wall or of sim time
            self._next_hb, self._status_t = wall + 1.0, t
            self._send(ml.MAVLink_heartbeat_message(ml.MAV_TYPE_GENERIC, ml.MAV_AUTOPILOT_INVALID, 0, 0,
                                                    ml.MAV_STATE_ACTIVE, 3))
            s = self.status()
            self._send(ml.MAVLink_qs_lockstep_status_message(
                round(t * 1e6), int(s.get("frames", 0)), int(s.get("resent", 0)), int(s.get("duplicates", 0)),
                int(s.get("stale", 0)), float(s.get("speed", 0.0)), self.speed, int(s.get("connected", 0))))

    def released(self, kg: float) -> None:
        """The firmware opened the payload release (PORTA0): what hung from it fell; SIM_PAYLOAD says so."""
        self.values = {**self.values, "SIM_PAYLOAD": 0.0}
        self._text(ml.MAV_SEVERITY_INFO, f"payload released: {kg:.2f} kg fell" if kg > 0.0 else
                   "payload release opened: nothing hung from it")

    def frames_made(self, t: float) -> None:
        """Frames were made up to the one at t in still air without a `tick` each (a window): the wind's
        clock goes there, as a tick a frame would have taken it, so that the wind's first step after a
        new setting is a frame long."""
        self.wind.velocity(t)

    # ---- in
    def receive(self, data: bytes) -> None:
        for m in parse_datagram(self.rx, data):  # a datagram on its own: junk never swallows the next
            t = m.get_type()
            if t in ("COMMAND_LONG", "COMMAND_INT") and m.target_system in (0, SIM.sysid) \
                    and m.target_component in (0, SIM.compid):
                res, text = self._command(m)
                self._send(ml.MAVLink_command_ack_message(m.command, res, 0, 0, 0, 0))
                if text:
                    severity = ml.MAV_SEVERITY_WARNING if res != Result.ACCEPTED else ml.MAV_SEVERITY_INFO
                    self._text(severity, text)
            elif t == "PARAM_REQUEST_LIST":
                for i in range(len(PARAMS)):
                    self._send(self._param_value(i))
            elif t == "PARAM_REQUEST_READ":
                name = param_name(m.param_id)
                i = m.param_index if 0 <= m.param_index < len(PARAMS) else \
                    next((k for k, p in enumerate(PARAMS) if p.name == name), -1)
                if i < 0:
                    self._text(ml.MAV_SEVERITY_WARNING, f"no sim parameter {name}")
                else:
                    self._send(self._param_value(i))
            elif t == "PARAM_SET":
                self._param_set(param_name(m.param_id), float(m.param_value))

    def _param_value(self, i: int) -> Any:
        p = PARAMS[i]
        return ml.MAVLink_param_value_message(p.name.encode(), self.values[p.name], ml.MAV_PARAM_TYPE_REAL32,
                                              len(PARAMS), i)

    def _param_set(self, name: str, v: float) -> None:
        p = BY_NAME.get(name)
        if p is None:
            self._text(ml.MAV_SEVERITY_WARNING, f"no sim parameter {name}")
            return
        why = p.fault(v)
        if why is None:
            new = dict(self.values)
            new[name] = v
            why = self._apply(new, f"{name} {v:g}", {name})
        if why:
            self._text(ml.MAV_SEVERITY_WARNING, why)
        self._send(self._param_value(PARAMS.index(p)))

    def _apply(self, new: dict[str, float], what: str, named: set[str] | None = None) -> str | None:
        """Make the environment what `new` says; None, or why not."""
        ws = WindSetting(**{f: new[n] for n, f in _WIND_FIELDS.items()})
        why = ws.check()
        if why:
            return why
        kind = "none" if new["SIM_DIST_ENABLE"] == 0.0 else "paper"
        dist = Disturbance(kind, new["SIM_DIST_D1"], new["SIM_DIST_D2"], new["SIM_DIST_W"])
        try:
            self.vehicle.set_payload(new["SIM_PAYLOAD"])
        except ValueError as e:
            return str(e)
        self.wind.set(ws)
        self.vehicle.set_disturbance(dist)
        v = self.vehicle
        old = self.values
        if (new["SIM_GYR_FAIL"], new["SIM_GYR_FAIL_MSK"]) != (old["SIM_GYR_FAIL"], old["SIM_GYR_FAIL_MSK"]):
            v.fail_gyros(int(new["SIM_GYR_FAIL"]), int(new["SIM_GYR_FAIL_MSK"]))
        if new["SIM_ACC_FAIL"] != old["SIM_ACC_FAIL"]:
            v.fail_accels(int(new["SIM_ACC_FAIL"]))
        if new["SIM_GPS_DISABLE"] != old["SIM_GPS_DISABLE"]:
            v.enable_fix(new["SIM_GPS_DISABLE"] == 0.0)
        if "SIM_BATT_SOC" in (named or ()):  # a setting of the pack, now: even to the value set before
            v.set_soc(new["SIM_BATT_SOC"])
        self.values = new
        self.periods.append((self.now, what))
        return None

    def _command(self, m: Any) -> tuple[Result, str]:
        c = m.command
        if m.get_type() == "COMMAND_INT":  # x and y are integers there: as numbers they mean the same
            p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y))
        else:
            p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6)
        new = dict(self.values)
        if c == ml.MAV_CMD_QS_SIM_DISTURBANCE:
            checks = [("enable", p[0], 0, 1), ("D1", p[1], -20, 20), ("D2", p[2], -20, 20),
                      ("omega", p[3], 0, 200)]
            for name, v, lo, hi in checks:
                why = _range(f"disturbance {name}", v, lo, hi)
                if why:
                    return Result.DENIED, why
            if p[0] not in (0.0, 1.0):
                return Result.DENIED, "disturbance enable must be 0 or 1"
            new.update(SIM_DIST_ENABLE=p[0], SIM_DIST_D1=p[1], SIM_DIST_D2=p[2], SIM_DIST_W=p[3])
            what = f"paper disturbance D1 {p[1]:g} D2 {p[2]:g} w {p[3]:g}" if p[0] else "disturbance off"
        elif c == ml.MAV_CMD_QS_SIM_WIND:
            names = ("SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_GUST", "SIM_WIND_GUSTHZ", "SIM_WIND_TURB",
                     "SIM_WIND_TC")
            for n, v in zip(names, p, strict=True):
                b = BY_NAME[n]
                why = _range(_WIND_FIELDS[n].replace("_", " "), v, b.lo, b.hi)
                if why:
                    return Result.DENIED, f"wind {why}"
                new[n] = v
            what = f"wind {p[0]:g} m/s from {p[1]:g} deg" if p[0] else "wind calm"
        elif c == ml.MAV_CMD_QS_SIM_PAYLOAD:
            why = _range("payload", p[0], 0, 2)
            if why:
                return Result.DENIED, why
            new["SIM_PAYLOAD"] = p[0]
            what = f"payload {p[0]:g} kg"
        else:
            return Result.UNSUPPORTED, f"command {c} is not a sim bench command"
        why = self._apply(new, what)
        return (Result.DENIED, why) if why else (Result.ACCEPTED, what)


def _range(name: str, v: float, lo: float, hi: float) -> str | None:
    if not math.isfinite(v):
        return f"{name} must be a finite number, got {v}"
    if not lo <= v <= hi:
        return f"{name} {v:g} outside {lo:g}..{hi:g}"
    return None

