"""A flight read back from its tlog: time series on the vehicle's clock, the wind periods, the phases, and
the per-phase summary that `quadsitl fly` prints.

Time is the vehicle's (time_boot_ms, sim time), not the wall clock of the log's stamps: a flight at
`--speed 0` and one at real time then read the same. Position error is position minus the setpoint the
vehicle reports holding (POSITION_TARGET_LOCAL_NED), given in the paper's axes: X0 north, Y0 west, Z0 up
(the RMS does not care about the sign). Packets lost are gaps in the vehicle's MAVLink sequence numbers
(`seq.LossCounter`: long outages counted on the vehicle's clock).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from groundstation import tlog
from groundstation.seq import LossCounter
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.mission_items import MISSION, Item, here, local_position
from mavdialect.modes import state_label
from mavdialect.wire import ADAPT_NAMES, GCS, SIM, VEHICLE, FlightState, param_name

CHANNELS = ("Z0", "roll", "pitch", "yaw")


@dataclass
class Phase:
    name: str
    t0: float
    t1: float
    settle: float = 0.0


@dataclass
class PhaseSummary:
    name: str
    t0: float
    t1: float
    rms_m: tuple[float, float, float]  # X0, Y0, Z0 while hovering, after the phase's settling time
    max_w: float  # the largest max |w| of the four channels over the same window
    lost: int
    received: int
    laws: str
    wind: str


@dataclass
class Waypoint:
    """A mission item with a position, as flown: where it is (local NED, m), when it was reached (NaN:
    never), the estimate's distance from it then, and its closest while the item was the one flown."""

    seq: int
    command: str
    target: tuple[float, float, float]
    t_reached: float
    err_m: float
    closest_m: float


# the items whose position the aircraft flies to and is reached at
_FLOWN_TO = frozenset((ml.MAV_CMD_NAV_WAYPOINT, ml.MAV_CMD_NAV_LOITER_TIME, ml.MAV_CMD_NAV_LOITER_UNLIM))


@dataclass
class FlightRecord:
    pos: np.ndarray  # t, n, e, d, vn, ve, vd
    err: np.ndarray  # t, X0, Y0, Z0 error (m), NaN before the first setpoint
    att: np.ndarray  # t, roll, pitch, yaw (rad, NED)
    cmac: np.ndarray  # t, max|w| x4, max|p| x4, law, learning
    servo: np.ndarray  # t, pwm x4 (us)
    packets: np.ndarray  # t, packets lost just before it (sequence gap): one row per vehicle message
    rssi: np.ndarray  # t, rssi, remrssi
    states: list[tuple[float, str]] = field(default_factory=list)
    wind: list[tuple[float, float, str]] = field(default_factory=list)  # periods with wind, and what
    phases: list[Phase] = field(default_factory=list)
    marks: list[tuple[float, str]] = field(default_factory=list)
    nu: list[tuple[float, str]] = field(default_factory=list)  # CMAC_NU as the vehicle reported it
    t_end: float = 0.0
    waypoints: list[Waypoint] = field(default_factory=list)  # the mission's, as flown

    def summary(self) -> list[PhaseSummary]:
        return [self._phase_summary(p) for p in (self.phases or [Phase("flight", 0.0, self.t_end)])]

    def _phase_summary(self, p: Phase) -> PhaseSummary:
        e = self.err
        sel = self._within(e[:, 0], p.t0 + p.settle, p.t1) & ~np.isnan(e[:, 1]) & self._hovering(e[:, 0])
        rms = tuple(float(np.sqrt(np.mean(e[sel, k] ** 2))) if sel.any() else math.nan for k in (1, 2, 3))
        c = self.cmac[self._within(self.cmac[:, 0], p.t0, p.t1)]
        pk = self.packets[self._within(self.packets[:, 0], p.t0, p.t1)]
        settled = c[c[:, 0] >= p.t0 + p.settle]  # the law over the RMS window
        laws = sorted({self._law_name(v, t) for t, v in zip(settled[:, 0], settled[:, 9], strict=True)})
        winds = [w for (a, b, w) in self.wind if a < p.t1 and b > p.t0]
        return PhaseSummary(p.name, p.t0, p.t1, (rms[0], rms[1], rms[2]),
                            float(settled[:, 1:5].max()) if len(settled) else math.nan, int(pk[:, 1].sum()),
                            len(pk), "+".join(laws) or "-",
                            "; ".join(dict.fromkeys(winds)) or "calm")

    def _within(self, t: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """t0 <= t < t1, and the record's last instant belongs to the phase that ends there."""
        return (t >= t0) & ((t < t1) | (t1 >= self.t_end))

    def link_per_second(self) -> np.ndarray:
        """Whole seconds of vehicle time: t, packets received, packets lost."""
        if not len(self.packets):
            return np.zeros((0, 3))
        sec = np.floor(self.packets[:, 0]).astype(int)
        ks = np.unique(sec)
        return np.array([(k, np.sum(sec == k), self.packets[sec == k, 1].sum()) for k in ks], dtype=float)

    def _law_name(self, law: float, t: float) -> str:
        if law != ml.QS_ADAPT_LAW_EMOD:
            return "alt"
        nu = self._at(self.nu, t)
        return f"emod nu {nu}" if nu else "emod"

    def _hovering(self, t: np.ndarray) -> np.ndarray:
        """Samples taken in the hover state: the RMS is a hover error, not a takeoff's or a landing's."""
        out = np.zeros(len(t), dtype=bool)
        if not self.states:  # no HEARTBEAT from the vehicle (it never came up): never hovering
            return out
        ends = [*(te for te, _ in self.states[1:]), math.inf]
        for (t0, name), t1 in zip(self.states, ends, strict=True):
            if name == FlightState.HOVER.label:
                out |= (t >= t0) & (t < t1)
        return out

    def write_csv(self, path: Path) -> None:
        """One row per position sample, the other telemetry held at its latest value."""
        cols = ["t_s", "n_m", "e_m", "d_m", "vn_mps", "ve_mps", "vd_mps", "err_x0_m", "err_y0_m", "err_z0_m",
                "roll_rad", "pitch_rad", "yaw_rad", *[f"wmax_{c}" for c in CHANNELS],
                *[f"pmax_{c}" for c in CHANNELS], "law", "learning", "pwm1_us", "pwm2_us", "pwm3_us",
                "pwm4_us", "state", "phase", "wind"]
        t = self.pos[:, 0]

        def held(a: np.ndarray, width: int) -> np.ndarray:
            if not len(a):
                return np.full((len(t), width), np.nan)
            i = np.searchsorted(a[:, 0], t, side="right") - 1
            out = a[np.clip(i, 0, None), 1:1 + width].astype(float)
            out[i < 0] = np.nan
            return out

        err = self.err[:, 1:4]
        att, cm, sv = held(self.att, 3), held(self.cmac, 10), held(self.servo, 4)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for k in range(len(t)):
                row: list[Any] = [f"{t[k]:.3f}", *(f"{v:.4f}" for v in self.pos[k, 1:])]
                row += [f"{v:.4f}" for v in err[k]] + [f"{v:.5f}" for v in att[k]]
                row += [f"{v:.4f}" for v in cm[k, :8]]
                row += [_law(cm[k, 8]), "" if np.isnan(cm[k, 9]) else int(cm[k, 9])]
                row += ["" if np.isnan(v) else int(v) for v in sv[k]]
                row += [self._at(self.states, t[k]), self.phase_at(t[k]), self.wind_at(t[k])]
                w.writerow(row)

    @staticmethod
    def _at(events: list[tuple[float, str]], t: float) -> str:
        last = ""
        for te, v in events:
            if te > t:
                break
            last = v
        return last

    def phase_at(self, t: float) -> str:
        return next((p.name for p in self.phases if p.t0 <= t < p.t1), "")

    def wind_at(self, t: float) -> str:
        return next((w for a, b, w in self.wind if a <= t < b), "")


def _law(v: float) -> str:
    return "" if np.isnan(v) else ADAPT_NAMES.get(int(v), f"{v:g}")


class Environment:
    """The sim's environment as the log tells it: accepted bench commands and the bench's parameters."""

    def __init__(self) -> None:
        self.dist = ""
        self.wind = ""
        self.pending: dict[int, tuple[float, ...]] = {}

    @property
    def label(self) -> str:
        return " + ".join(x for x in (self.dist, self.wind) if x)

    def sent(self, m: Any) -> None:
        self.pending[m.command] = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6)

    def acked(self, m: Any) -> None:
        p = self.pending.pop(m.command, None)
        if p is None or m.result != ml.MAV_RESULT_ACCEPTED:
            return
        if m.command == ml.MAV_CMD_QS_SIM_DISTURBANCE:
            self.dist = f"paper D1 {p[1]:g} D2 {p[2]:g} w {p[3]:.3g}" if p[0] == 1.0 else ""
        elif m.command == ml.MAV_CMD_QS_SIM_WIND:
            self.wind = _wind_label(p[0], p[1], p[2], p[4])

    def param(self, name: str, v: float, values: dict[str, float]) -> None:
        values[name] = v
        if name.startswith("SIM_DIST_"):
            on = values.get("SIM_DIST_ENABLE", 0.0) == 1.0
            self.dist = (f"paper D1 {values.get('SIM_DIST_D1', 1):g} D2 {values.get('SIM_DIST_D2', 0.5):g} "
                         f"w {values.get('SIM_DIST_W', 2 * math.pi):.3g}") if on else ""
        elif name.startswith("SIM_WIND_"):
            self.wind = _wind_label(values.get("SIM_WIND_SPD", 0), values.get("SIM_WIND_DIR", 0),
                                    values.get("SIM_WIND_GUST", 0), values.get("SIM_WIND_TURB", 0))


def _wind_label(speed: float, direction: float, gust: float, turb: float) -> str:
    if speed == 0 and gust == 0 and turb == 0:
        return ""
    extra = (f" gust {gust:g}" if gust else "") + (f" turb {turb:g}" if turb else "")
    return f"wind {speed:g} m/s from {direction:g} deg{extra}"



def load(path: Path) -> FlightRecord:
    """Read a tlog into a FlightRecord."""
    pos: list[tuple[float, ...]] = []
    err: list[tuple[float, ...]] = []
    att: list[tuple[float, ...]] = []
    cmac: list[tuple[float, ...]] = []
    servo: list[tuple[float, ...]] = []
    rssi: list[tuple[float, ...]] = []
    packets: list[tuple[float, ...]] = []
    states: list[tuple[float, str]] = []
    nu: list[tuple[float, str]] = []
    marks: list[tuple[float | None, str]] = []
    env, env_changes = Environment(), [(0.0, "")]
    bench_values: dict[str, float] = {}
    t = math.nan  # the vehicle's clock, s
    offset, last_raw = 0.0, -math.inf
    counter = LossCounter()
    target: tuple[float, float, float] | None = None
    uploaded: dict[int, Item] = {}  # the mission the vehicle last accepted from the ground station, by seq
    sending: dict[int, Item] = {}  # an upload under way
    reached: list[tuple[float, int]] = []
    home: Any = None
    for _, m in tlog.read(path):
        src = (m.get_srcSystem(), m.get_srcComponent())
        typ = m.get_type()
        if src == VEHICLE:
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None:
                raw = tb / 1000.0
                if raw < last_raw - 1.0:  # the vehicle rebooted: keep the record's time going on
                    offset += last_raw
                last_raw = raw
                t = raw + offset
            packets.append((t, counter.feed(m.get_seq(), None if tb is None else t)))
            if typ == "LOCAL_POSITION_NED":
                pos.append((t, m.x, m.y, m.z, m.vx, m.vy, m.vz))
                if target is None:
                    err.append((t, math.nan, math.nan, math.nan))
                else:
                    err.append((t, m.x - target[0], -(m.y - target[1]), -(m.z - target[2])))
            elif typ == "POSITION_TARGET_LOCAL_NED":
                target = (m.x, m.y, m.z)
            elif typ == "ATTITUDE":
                att.append((t, m.roll, m.pitch, m.yaw))
            elif typ == "QS_CMAC_STATUS":
                cmac.append((t, *m.w_max, *m.p_max, m.law, m.learning))
            elif typ == "SERVO_OUTPUT_RAW":
                servo.append((t, m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw))
            elif typ == "PARAM_VALUE" and param_name(m.param_id) == "CMAC_NU":
                nu.append((0.0 if math.isnan(t) else t, f"{m.param_value:.4g}"))
            elif typ == "MISSION_ITEM_REACHED":
                reached.append((t, m.seq))
            elif typ == "MISSION_ACK" and m.mission_type == MISSION and m.type == ml.MAV_MISSION_ACCEPTED:
                uploaded = sending  # (a refused upload leaves the mission the vehicle had)
            elif typ == "HOME_POSITION":
                home = m
            elif typ == "HEARTBEAT":
                name = state_label(m)
                if not states or states[-1][1] != name:
                    states.append((t, name))
        elif typ == "RADIO_STATUS":
            rssi.append((t, m.rssi, m.remrssi))
        before = env.label
        if src == GCS and typ == "COMMAND_LONG" and (m.target_system, m.target_component) == SIM:
            env.sent(m)
        elif src == SIM and typ == "COMMAND_ACK":
            env.acked(m)
        elif src == SIM and typ == "PARAM_VALUE":
            env.param(param_name(m.param_id), float(m.param_value), bench_values)
        elif src == GCS and typ == "MISSION_COUNT" and m.mission_type == MISSION:
            sending = {}
        elif src == GCS and typ in ("MISSION_ITEM_INT", "MISSION_ITEM") and m.mission_type == MISSION:
            sending[m.seq] = Item.from_message(m)
        elif src == GCS and typ == "STATUSTEXT" and m.text.startswith(tlog.MARK_PREFIX):
            marks.append((None if math.isnan(t) else t, m.text[len(tlog.MARK_PREFIX):]))
        if env.label != before:
            env_changes.append((0.0 if math.isnan(t) else t, env.label))
    t_end = 0.0 if math.isnan(t) else t
    t0 = pos[0][0] if pos else 0.0
    fixed_marks = [(t0 if tm is None else tm, text) for tm, text in marks]
    states = [(t0 if math.isnan(ts) else ts, name) for ts, name in states]  # heard before the first clock
    wind = [(a, b, label) for (a, label), (b, _) in zip(env_changes, [*env_changes[1:], (t_end, "")],
                                                          strict=True) if label and b > a]
    posa = _arr(pos, 7)
    return FlightRecord(
        pos=posa, err=_arr(err, 4), att=_arr(att, 4), cmac=_arr(cmac, 11), servo=_arr(servo, 5),
        packets=_arr([(t0 if math.isnan(tp) else tp, n) for tp, n in packets], 2), rssi=_arr(rssi, 3),
        states=states, wind=wind, phases=_phases(fixed_marks, t_end), marks=fixed_marks, nu=nu, t_end=t_end,
        waypoints=_waypoints(uploaded, reached, home, posa))


def _waypoints(items: dict[int, Item], reached: list[tuple[float, int]], home: Any,
               pos: np.ndarray) -> list[Waypoint]:
    """The mission's positions as flown. HOME_POSITION places the local frame on the map (its latitude,
    longitude and altitude at its local x, y, z); an item is current from the previous one's reaching."""
    if home is None or not items:
        return []
    at_home = geo.Origin(home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1000)
    origin = geo.Origin(*geo.to_global(at_home, -home.x, -home.y, -home.z))
    when = {seq: tr for tr, seq in reached}
    out = []
    for seq in sorted(items):
        it = items[seq]
        if it.command not in _FLOWN_TO or here(it):
            continue
        target = local_position(it, origin)
        t1 = when.get(seq, math.nan)
        t0 = max((tr for s, tr in when.items() if s < seq), default=-math.inf)
        window = (pos[:, 0] >= t0) & (pos[:, 0] <= (t1 if not math.isnan(t1) else math.inf))
        d = np.linalg.norm(pos[window, 1:4] - np.array(target), axis=1) if window.any() else np.zeros(0)
        at = math.nan
        if not math.isnan(t1) and len(pos):
            k = int(np.searchsorted(pos[:, 0], t1, side="right")) - 1
            at = float(np.linalg.norm(pos[max(k, 0), 1:4] - np.array(target)))
        e = ml.enums["MAV_CMD"].get(it.command)
        out.append(Waypoint(seq, e.name.removeprefix("MAV_CMD_NAV_") if e is not None else str(it.command),
                            target, t1, at, float(d.min()) if len(d) else math.nan))
    return out


def format_waypoints(wps: list[Waypoint]) -> str:
    """The waypoint table (Markdown): the error at each waypoint, on the vehicle's estimate."""
    lines = ["| item | command | N m | E m | D m | reached s | error when reached cm | closest cm |",
             "|---|---|---|---|---|---|---|---|"]
    for w in wps:
        reached = "-" if math.isnan(w.t_reached) else f"{w.t_reached:.1f}"
        n, e, d = w.target
        lines.append(f"| {w.seq} | {w.command} | {n:+.2f} | {e:+.2f} | {d:+.2f} | {reached} "
                     f"| {_cm(w.err_m)} | {_cm(w.closest_m)} |")
    return "\n".join(lines)


def _arr(rows: list[tuple[float, ...]], width: int) -> np.ndarray:
    return np.array(rows, dtype=float) if rows else np.zeros((0, width))


def phase_mark(name: str, settle: float) -> str:
    return f"phase {name}" + (f" settle {settle:g}" if settle else "")


def _phases(marks: list[tuple[float, str]], t_end: float) -> list[Phase]:
    starts: list[tuple[float, str, float]] = []
    for t, text in marks:
        w = text.split()
        if w and w[0] == "phase" and len(w) >= 2:
            try:  # a mark someone else wrote may not parse: the phase then has no settling time
                settle = float(w[3]) if len(w) == 4 and w[2] == "settle" else 0.0
            except ValueError:
                settle = 0.0
            starts.append((t, w[1], settle if math.isfinite(settle) and settle >= 0 else 0.0))
        elif w and w[0] == "end":  # `phase end`: no phase from here
            starts.append((t, "", 0.0))
    out = []
    for k, (t, name, settle) in enumerate(starts):
        t1 = starts[k + 1][0] if k + 1 < len(starts) else t_end
        if name:
            out.append(Phase(name, t, t1, settle))
    return out


def format_table(rows: list[PhaseSummary]) -> str:
    """The per-phase table (Markdown, so it reads in a terminal and in a file)."""
    head = ("| phase | time s | law | wind | RMS X0 cm | RMS Y0 cm | RMS Z0 cm | max abs(w) "
            "| packets lost |\n|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        pct = f" ({100 * r.lost / (r.lost + r.received):.1f}%)" if r.lost + r.received else ""
        lines.append(f"| {r.name} | {r.t0:.0f}-{r.t1:.0f} | {r.laws} | {r.wind} | {_cm(r.rms_m[0])} | "
                     f"{_cm(r.rms_m[1])} | {_cm(r.rms_m[2])} | {r.max_w:.3g} | {r.lost}{pct} |")
    return "\n".join(lines)


def _cm(v: float) -> str:
    return "-" if math.isnan(v) else f"{v * 100:.2f}"
