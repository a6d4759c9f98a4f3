"""The ground station's commands: parse a line, do it on the links, say the outcome in words.

Every command either succeeds with a sentence, fails with the vehicle's (or the sim's) own reason, or is
refused here with its usage when the line is wrong. `execute` returns OK, FAILED or USAGE, which the
scripts turn into exit codes. Units are SI; positions and velocities are local NED (x north, y east, z
down: `goto 0 0 -1` is 1 m above the takeoff point), angles typed by a person are in degrees.
"""

from __future__ import annotations

import fnmatch
import logging
import math
import operator
import re
import shlex
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from groundstation import record
from groundstation.link import Link, Reply
from groundstation.missions import MISSION, TYPES, MissionClient, PlanError, load_plan, wpl_text
from groundstation.missions import result_name as mission_result
from groundstation.station import Station
from mavdialect import mavlink as ml
from mavdialect import modes
from mavdialect.mission_items import GLOBAL_FRAMES, Item, xy_scale
from mavdialect.wire import (
    ADAPT_CODES,
    FORCE_DISARM,
    MASK_POSITION,
    MASK_POSITION_YAW,
    MASK_VELOCITY,
    STATE_LABELS,
    TELEMETRY,
    FlightState,
    result_name,
)

log = logging.getLogger("quadsitl-gcs")
OK, FAILED, USAGE = 0, 1, 2
T = TypeVar("T")
CUSTOM_MODE = float(ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
FRAME_WORDS = {ml.MAV_FRAME_GLOBAL: "alt amsl", ml.MAV_FRAME_GLOBAL_INT: "alt amsl",
               ml.MAV_FRAME_GLOBAL_RELATIVE_ALT: "alt", ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "alt",
               ml.MAV_FRAME_GLOBAL_TERRAIN_ALT: "agl", ml.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "agl",
               ml.MAV_FRAME_LOCAL_NED: "D", ml.MAV_FRAME_MISSION: "z"}
WAIT_VARS = ("t", "alt", "n", "e", "d", "err", "wmax", "link", "battery", "speed")
OPS: dict[str, Callable[[float, float], bool]] = {"<": operator.lt, "<=": operator.le, ">": operator.gt,
                                                  ">=": operator.ge, "==": operator.eq, "!=": operator.ne}
DEFAULT_WAIT_TIMEOUT = 60.0
PHASE_NAME = re.compile(r"[A-Za-z0-9_+.\-]{1,24}")  # one ASCII word: it is a mark in the log


class UsageError(Exception):
    """The line is wrong: the message says how, and the usage follows."""


class CommandError(Exception):
    """The command was understood but did not happen: the reason, in words."""


@dataclass(frozen=True)
class Command:
    name: str
    run: Callable[[Commands, list[str]], str]  # the handler: its words after the name, its sentence
    usage: str
    help: str
    words: tuple[str, ...] = ()  # what the first argument may be, for tab completion




def _refused(result: int, texts: list[str]) -> CommandError:
    """A refusal in words: the vehicle's MAV_RESULT, then its reason."""
    why = "; ".join(texts)
    return CommandError(result_name(result) + (f": {why}" if why else ""))


def _num(s: str, what: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise UsageError(f"{what} must be a number, got '{s}'") from None
    if not math.isfinite(v):
        raise UsageError(f"{what} must be a finite number, got '{s}'")
    if abs(v) > 1e9:  # beyond any setting of this vehicle, and near float32's limits
        raise UsageError(f"{what} {s} is out of range")
    return v


def _pname(name: str) -> str:
    n = name.upper()
    if len(n) > 16 or not n.replace("_", "").isalnum():
        raise UsageError(f"'{name}' is not a parameter name (letters, digits and _, at most 16)")
    return n


class Commands:
    """The command layer over a Station. `say` prints; `tty` says whether a person watches a terminal."""

    def __init__(self, st: Station, say: Callable[[str], None], tty: bool = False) -> None:
        self.st = st
        self.say = say
        self.tty = tty
        self.quit = False
        self.log_locked = False  # quadsitl fly: the run's own log, which a script may not stop
        self.stopped_at = ""  # the script line that stopped a run of lines ("where> command"), if one did

    # ---- entry
    def execute(self, line: str) -> int:
        """Run one line (several commands may be separated by ';'); stop at the first that fails."""
        for part in split_commands(line):
            code = self._one(part)
            if code != OK or self.quit:
                return code
        return OK

    def _one(self, line: str) -> int:
        try:
            words = shlex.split(line, comments=True)
        except ValueError as e:
            self.say(f"error: {e}")
            return USAGE
        if not words:
            return OK
        name = ALIASES.get(words[0].lower(), words[0].lower())
        cmd = BY_NAME.get(name)
        if cmd is None:
            close = [c.name for c in COMMANDS if c.name.startswith(name[:2])]
            hint = f"; did you mean {' or '.join(close)}?" if close else ""
            self.say(f"unknown command '{words[0]}'{hint} (`help` lists them)")
            return USAGE
        try:
            with self.st.lock:
                text = cmd.run(self, words[1:])
        except UsageError as e:
            self.say(f"{name}: {e}\nusage: {cmd.usage}")
            return USAGE
        except CommandError as e:
            self.say(f"{name}: {e}")
            return self._then_the_rest(FAILED)
        except KeyboardInterrupt:
            self.say(f"{name}: interrupted")
            return self._then_the_rest(FAILED)
        except Exception as e:  # a fault of ours must not end the shell (and the flight with it)
            log.exception("command %r", line)
            self.say(f"{name}: failed inside the ground station: {type(e).__name__}: {e}")
            return self._then_the_rest(FAILED)
        if text:
            self.say(text)
        return self._then_the_rest(OK)

    def _then_the_rest(self, code: int) -> int:
        """After a command's own words, what else the vehicle said while it ran."""
        with self.st.lock:
            self.st.flush_texts()
        return code

    # ---- helpers
    def _argc(self, a: list[str], lo: int, hi: int | None = None) -> None:
        hi = lo if hi is None else hi
        if not lo <= len(a) <= hi:
            want = f"{lo}" if lo == hi else f"{lo} to {hi}"
            raise UsageError(f"takes {want} argument{'s' if hi != 1 else ''}, got {len(a)}")

    def _bench(self) -> Link:
        if self.st.bench is None:
            raise CommandError("no sim bench link (the ground station was started with --bench none)")
        return self.st.bench

    def _reply(self, what: str, r: Reply, link: Link) -> str:
        texts = "; ".join(r.texts)
        if r.result is None:
            who = "vehicle" if link is self.st.vehicle else "sim"
            down = "" if link.alive else f" (the {who} link is down)"
            raise CommandError(f"no answer{down}")
        if not r.ok:
            raise _refused(r.result, r.texts)
        return f"{what}: {result_name(r.result)}" + (f" ({texts})" if texts else "")

    def _vcmd(self, what: str, cmd: int, *p: float, new_state: bool = False) -> str:
        text = self._reply(what, self.st.vehicle.command(cmd, *p), self.st.vehicle)
        if new_state:  # the next HEARTBEAT (at most a second away) tells the new state to the status line
            self.st.vehicle.pump(1.2, "HEARTBEAT")
        return text

    def _bcmd(self, what: str, cmd: int, *p: float) -> str:
        b = self._bench()
        return self._reply(what, b.command(cmd, *p), b)

    # ---- flying
    def c_status(self, a: list[str]) -> str:
        self._argc(a, 0)
        st, v = self.st, self.st.vehicle
        last = v.last
        lines = []
        hb = last.get("HEARTBEAT")
        armed = bool(hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED) if hb is not None else False
        t = f"t {st.vtime:.1f} s" if not math.isnan(st.vtime) else "no clock yet"
        sysst = last.get("SYS_STATUS")
        batt = f", battery {sysst.voltage_battery / 1000:.2f} V" if sysst is not None else ""
        linkword = "up" if v.alive else "DOWN"
        lines.append(f"vehicle  {v.state}, {'armed' if armed else 'disarmed'}, {t}{batt}; link {linkword}")
        p = last.get("LOCAL_POSITION_NED")
        s = last.get("POSITION_TARGET_LOCAL_NED")
        if p is not None:
            lines.append(f"position N {p.x:+.3f} E {p.y:+.3f} D {p.z:+.3f} m, velocity {p.vx:+.2f} "
                         f"{p.vy:+.2f} {p.vz:+.2f} m/s")
        if s is not None:
            e = st.position_error()
            err = f", error {math.sqrt(sum(x * x for x in e)) * 100:.1f} cm" if e else ""
            lines.append(f"setpoint N {s.x:+.3f} E {s.y:+.3f} D {s.z:+.3f} m, yaw "
                         f"{math.degrees(s.yaw):.1f} deg{err}")
        at = last.get("ATTITUDE")
        if at is not None:
            lines.append(f"attitude roll {math.degrees(at.roll):+.2f} pitch {math.degrees(at.pitch):+.2f} "
                         f"yaw {math.degrees(at.yaw):+.2f} deg")
        c = last.get("QS_CMAC_STATUS")
        if c is not None:
            law = "e-modification" if c.law == ml.QS_ADAPT_LAW_EMOD else "alternate weights"
            nu = st.vparams.get("CMAC_NU")
            nus = f" (nu {nu:g})" if c.law == ml.QS_ADAPT_LAW_EMOD and nu is not None else ""
            ws = " ".join(f"{n} {w:.3g}" for n, w in zip(record.CHANNELS, c.w_max, strict=True))
            lines.append(f"cmac     {law}{nus}, learning {'on' if c.learning else 'off'}; max|w| {ws}")
        lines.append("link     " + self._link_line())
        lines.append("sim      " + self._sim_line())
        return "\n".join(lines)

    def _link_line(self) -> str:
        st = self.st
        q = st.link_quality()
        qs = f"{q * 100:.1f}% of packets ({st.loss.lost} lost)" if q is not None else "no packets yet"
        r = st.vehicle.last.get("RADIO_STATUS")
        rs = f", rssi {r.rssi}/{r.remrssi}" if r is not None else ""
        return qs + rs

    def _sim_line(self) -> str:
        b = self.st.bench
        if b is None:
            return "no bench link"
        ls = b.last.get("QS_LOCKSTEP_STATUS")
        if ls is None or not b.alive:
            return "bench silent"
        tgt = "as fast as it goes" if ls.speed_target == 0 else f"target {ls.speed_target:g}x"
        return f"speed {self.st.sim_speed() or ls.speed:.1f}x ({tgt}); {self.st.env.label or 'calm'}"

    def c_arm(self, a: list[str]) -> str:
        self._argc(a, 0)
        return self._vcmd("arm", ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, new_state=True)

    def c_disarm(self, a: list[str]) -> str:
        self._argc(a, 0, 1)
        if a and a[0] != "force":
            raise UsageError(f"the only option is 'force', got '{a[0]}'")
        return self._vcmd("disarm", ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_DISARM if a else 0.0,
                          new_state=True)

    def c_takeoff(self, a: list[str]) -> str:
        self._argc(a, 1)
        alt = _num(a[0], "ALT")
        return self._vcmd(f"takeoff to {alt:g} m", ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt,
                          new_state=True)

    def c_land(self, a: list[str]) -> str:
        self._argc(a, 0)
        return self._vcmd("land", ml.MAV_CMD_NAV_LAND, new_state=True)

    def c_hold(self, a: list[str]) -> str:
        self._argc(a, 0)
        return self._set_mode("hold", FlightState.HOVER)

    def c_rtl(self, a: list[str]) -> str:
        self._argc(a, 0)
        return self._vcmd("return to launch", ml.MAV_CMD_NAV_RETURN_TO_LAUNCH, new_state=True)

    def c_mode(self, a: list[str]) -> str:
        self._argc(a, 1)
        state = modes.NAMES.get(a[0].lower())
        if state is None:
            raise UsageError(f"'{a[0]}' is not a mode ({', '.join(modes.NAMES)})")
        return self._set_mode(f"mode {a[0].lower()}", state)

    def _set_mode(self, what: str, state: FlightState) -> str:
        """DO_SET_MODE in the mode table's own layout (PX4's main and sub mode)."""
        m = modes.BY_STATE[state]
        return self._vcmd(what, ml.MAV_CMD_DO_SET_MODE, CUSTOM_MODE, float(m.main), float(m.sub),
                          new_state=True)

    def c_goto(self, a: list[str]) -> str:
        self._argc(a, 3, 4)
        n, e, d = (_num(s, w) for s, w in zip(a, "XYZ", strict=False))
        yaw = math.radians(_num(a[3], "YAW")) if len(a) == 4 else None
        yaw_ned = math.remainder(yaw, 2 * math.pi) if yaw is not None else 0.0

        def done(m: Any) -> bool:
            same = abs(m.x - n) < 1e-3 and abs(m.y - e) < 1e-3 and abs(m.z - d) < 1e-3
            return same and (yaw is None or abs(math.remainder(m.yaw - yaw_ned, 2 * math.pi)) < 1e-3)

        mask = MASK_POSITION if yaw is None else MASK_POSITION_YAW
        self._setpoint(mask, (n, e, d), (0.0, 0.0, 0.0), yaw_ned, done)
        ys = f", yaw {math.degrees(yaw_ned):g} deg" if yaw is not None else ""
        return f"goto: holding N {n:g} E {e:g} D {d:g} m{ys}"

    def c_vel(self, a: list[str]) -> str:
        self._argc(a, 3)
        vn, ve, vd = (_num(s, w) for s, w in zip(a, ("VX", "VY", "VZ"), strict=True))

        def done(m: Any) -> bool:
            return bool(abs(m.vx - vn) < 1e-3 and abs(m.vy - ve) < 1e-3 and abs(m.vz - vd) < 1e-3)

        self._setpoint(MASK_VELOCITY, (0.0, 0.0, 0.0), (vn, ve, vd), 0.0, done)
        return f"vel: moving N {vn:g} E {ve:g} D {vd:g} m/s" if (vn, ve, vd) != (0, 0, 0) else "vel: stopped"

    def _setpoint(self, mask: int, pos: tuple[float, float, float], vel: tuple[float, float, float],
                  yaw: float, done: Callable[[Any], bool]) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: the vehicle answers it with QS_SETPOINT_ACK (a refusal's reason in
        the STATUSTEXT that follows) and confirms it by the setpoint it reports holding
        (POSITION_TARGET_LOCAL_NED, stamped after it was sent); resent twice, as setpoints are idempotent."""
        v = self.st.vehicle
        for _ in range(3):
            t_sent = self.st.vtime
            v.c.mav.set_position_target_local_ned_send(0, v.target[0], v.target[1], ml.MAV_FRAME_LOCAL_NED,
                                                       mask, *pos, *vel, 0, 0, 0, yaw, 0)
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                m = v.pump(end - time.monotonic(), ["POSITION_TARGET_LOCAL_NED", "QS_SETPOINT_ACK"])
                if m is None or not (math.isnan(t_sent) or m.time_boot_ms / 1000 >= t_sent):
                    continue
                if m.get_type() == "QS_SETPOINT_ACK":
                    if m.type_mask == mask:  # refused (an accepted setpoint shows in what the vehicle holds)
                        raise _refused(m.result, v.reason())
                elif (math.isnan(t_sent) or m.time_boot_ms / 1000 > t_sent) and done(m):
                    return
        raise CommandError("no confirmation: the vehicle did not report the new setpoint"
                     + ("" if v.alive else " (the vehicle link is down)"))

    def c_adapt(self, a: list[str]) -> str:
        self._argc(a, 1, 2)
        law = ADAPT_CODES.get(a[0].lower())
        if law is None:
            raise UsageError(f"the law is alt or emod, got '{a[0]}'")
        if len(a) == 2 and law == ADAPT_CODES["alt"]:
            raise UsageError("NU is the e-modification gain: `adapt emod NU`")
        nu = _num(a[1], "NU") if len(a) == 2 else math.nan
        if nu < 0:
            raise UsageError(f"NU must be at least 0, got {nu:g}")
        name = "alternate weights" if law == ADAPT_CODES["alt"] else \
            "e-modification" + (f" nu {nu:g}" if len(a) == 2 else "")
        text = self._vcmd(f"adapt: {name}", ml.MAV_CMD_QS_SET_ADAPT, law, nu)
        self.st.mark(f"adapt {a[0].lower()}" + (f" {nu:g}" if len(a) == 2 else ""))
        return text

    def c_learn(self, a: list[str]) -> str:
        self._argc(a, 1)
        on = {"on": 1.0, "off": 0.0}.get(a[0].lower())
        if on is None:
            raise UsageError(f"on or off, got '{a[0]}'")
        return self._vcmd(f"learning {a[0].lower()}", ml.MAV_CMD_QS_SET_LEARNING, on)

    # ---- the environment
    def c_wind(self, a: list[str]) -> str:
        if not a:
            raise UsageError("what: paper, set, off or show")
        sub, rest = a[0].lower(), a[1:]
        if sub == "paper":
            if len(rest) not in (0, 3):
                raise UsageError("`wind paper` alone, or with all of D1 D2 W")
            d1, d2, w = (_num(s, n) for s, n in zip(rest, ("D1", "D2", "W"), strict=True)) if rest else \
                (1.0, 0.5, 2 * math.pi)
            return self._bcmd(f"wind paper D1 {d1:g} D2 {d2:g} W {w:g}", ml.MAV_CMD_QS_SIM_DISTURBANCE, 1,
                              d1, d2, w)
        if sub == "set":
            return self._wind_set(rest)
        if sub == "off":
            if rest:
                raise UsageError("`wind off` takes no arguments")
            sp = self.st.sparams
            t1 = self._bcmd("disturbance off", ml.MAV_CMD_QS_SIM_DISTURBANCE, 0, sp.get("SIM_DIST_D1", 1.0),
                            sp.get("SIM_DIST_D2", 0.5), sp.get("SIM_DIST_W", 2 * math.pi))
            t2 = self._bcmd("wind calm", ml.MAV_CMD_QS_SIM_WIND, 0, 0, 0, 0, 0, 0)
            return f"{t1}; {t2}"
        if sub == "show":
            if rest:
                raise UsageError("`wind show` takes no arguments")
            vals = self._bench().params(timeout=5.0)
            if not vals:
                raise CommandError("the sim bench did not send its parameters")
            self.st.sparams.update(vals)
            return "\n".join(f"{k:<16} {v:g}" for k, v in vals.items()
                             if k.startswith(("SIM_WIND", "SIM_DIST")))
        raise UsageError(f"unknown wind command '{a[0]}'")

    def _wind_set(self, a: list[str]) -> str:
        if len(a) < 2:
            raise UsageError("SPEED and DIR are needed")
        speed, direction = _num(a[0], "SPEED"), _num(a[1], "DIR")
        gust = gust_hz = turb = tc = 0.0
        k = 2
        while k < len(a):
            key = a[k].lower()
            if key == "gust":
                if len(a) - k < 3:
                    raise UsageError("gust needs AMP and FREQ")
                gust, gust_hz = _num(a[k + 1], "gust AMP"), _num(a[k + 2], "gust FREQ")
                k += 3
            elif key in ("turb", "tc"):
                if len(a) - k < 2:
                    raise UsageError(f"{key} needs a value")
                v = _num(a[k + 1], f"{key} value")
                if key == "turb":
                    turb = v
                else:
                    tc = v
                k += 2
            else:
                raise UsageError(f"unknown option '{a[k]}' (gust, turb or tc)")
        return self._bcmd(f"wind {speed:g} m/s from {direction:g} deg", ml.MAV_CMD_QS_SIM_WIND, speed,
                          direction, gust, gust_hz, turb, tc)

    def c_payload(self, a: list[str]) -> str:
        self._argc(a, 1)
        kg = _num(a[0], "KG")
        return self._bcmd(f"payload {kg:g} kg", ml.MAV_CMD_QS_SIM_PAYLOAD, kg)

    def c_gripper(self, a: list[str]) -> str:
        self._argc(a, 1)
        actions = {"release": ml.GRIPPER_ACTION_RELEASE, "grab": ml.GRIPPER_ACTION_GRAB}
        if a[0].lower() not in actions:
            raise UsageError(f"'{a[0]}' is not a gripper action (release, grab)")
        return self._vcmd(f"gripper {a[0].lower()}", ml.MAV_CMD_DO_GRIPPER, 1, actions[a[0].lower()])

    def c_speed(self, a: list[str]) -> str:
        self._argc(a, 1)
        x = _num(a[0], "X")
        return self._set_param("SIM_SPEED", x)

    # ---- parameters
    def c_param(self, a: list[str]) -> str:
        if not a:
            raise UsageError("what: list, get, set, save or load")
        sub, rest = a[0].lower(), a[1:]
        if sub == "list":
            self._argc(rest, 0, 1)
            pat = rest[0].upper() if rest else "*"
            if not any(ch in pat for ch in "*?["):
                pat += "*"
            vals = self._all_params()
            shown = [f"{k:<16} {v:g}" for k, v in vals.items() if fnmatch.fnmatchcase(k, pat)]
            if not shown:
                raise CommandError(f"no parameter matches {pat}")
            return "\n".join(shown)
        if sub == "get":
            self._argc(rest, 1)
            name = _pname(rest[0])
            link = self._param_link(name)
            v = link.get_param(name, timeout=3.0)
            if v is None:
                raise CommandError(f"no parameter {name}" + ("" if link.alive else " (the link is down)"))
            return f"{name} = {v:g}"
        if sub == "set":
            self._argc(rest, 2)
            return self._set_param(_pname(rest[0]), _num(rest[1], "VALUE"))
        if sub == "save":
            self._argc(rest, 1)
            vals = self.st.vehicle.params(timeout=20.0)
            if not vals:
                raise CommandError("the vehicle sent no parameters")
            path = Path(rest[0])
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text("# quadsitl vehicle parameters: NAME VALUE\n"
                                + "".join(f"{k:<16} {v:.9g}\n" for k, v in vals.items()))
            except OSError as e:
                raise CommandError(f"cannot write {path}: {e.strerror}") from None
            return f"saved {len(vals)} parameters to {path}"
        if sub == "load":
            self._argc(rest, 1)
            return self._load_params(Path(rest[0]))
        raise UsageError(f"unknown param command '{a[0]}'")

    # ---- missions
    def c_wp(self, a: list[str]) -> str:
        if not a:
            raise UsageError("what: load, list, save, clear, start or set")
        sub, rest = a[0].lower(), a[1:]
        client = MissionClient(self.st.vehicle)
        if sub == "load":
            self._argc(rest, 1)
            try:
                plan = load_plan(Path(rest[0]))
            except PlanError as e:
                raise CommandError(str(e)) from None
            done: list[str] = []
            for mtype, items in plan.lists.items():
                r = client.upload(mtype, items)
                if not r.ok:
                    raise CommandError(f"{TYPES[mtype]} upload: {mission_result(r.result)}"
                                       + (f" ({'; '.join(r.texts)})" if r.texts else "")
                                       + (f"; uploaded before it: {', '.join(done)}" if done else ""))
                done.append(f"{TYPES[mtype]} {len(items)} item{'s' if len(items) != 1 else ''}")
            return f"wp load {rest[0]}: uploaded {', '.join(done)}"
        if sub in ("list", "save"):
            self._argc(rest, 0 if sub == "list" else 1)
            r = client.download(MISSION)
            if not r.ok:
                raise CommandError(f"mission download: {mission_result(r.result)}"
                                   + (f" ({'; '.join(r.texts)})" if r.texts else ""))
            if sub == "list":
                return "\n".join([f"mission: {len(r.items)} items", *(_item_line(k, it) for k, it in
                                                                    enumerate(r.items))])
            path = Path(rest[0])
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(wpl_text(r.items))
            except OSError as e:
                raise CommandError(f"cannot write {path}: {e.strerror}") from None
            return f"saved {len(r.items)} mission items to {path}"
        if sub == "clear":
            self._argc(rest, 0, 1)
            which = rest[0].lower() if rest else "mission"
            lists = {name: t for t, name in TYPES.items()} | {"all": ml.MAV_MISSION_TYPE_ALL}
            if which not in lists:
                raise UsageError(f"clear what: {', '.join(lists)}")
            r = client.clear(lists[which])
            if not r.ok:
                raise CommandError(f"{which} clear: {mission_result(r.result)}"
                                   + (f" ({'; '.join(r.texts)})" if r.texts else ""))
            return f"{'mission, fence and rally' if which == 'all' else which} cleared"
        if sub == "start":
            self._argc(rest, 0)
            return self._set_mode("wp start", FlightState.MISSION)
        if sub == "set":
            self._argc(rest, 1)
            n = _num(rest[0], "N")
            return self._vcmd(f"next item {n:g}", ml.MAV_CMD_DO_SET_MISSION_CURRENT, n)
        raise UsageError(f"unknown wp command '{a[0]}'")

    def _all_params(self) -> dict[str, float]:
        vals = self.st.vehicle.params(timeout=20.0)
        if not vals:
            raise CommandError("the vehicle sent no parameters" + ("" if self.st.vehicle.alive else
                                                              " (the vehicle link is down)"))
        if self.st.bench is not None and self.st.bench.alive:
            vals.update(self.st.bench.params(timeout=5.0))
        return vals

    def _param_link(self, name: str) -> Link:
        return self._bench() if name.startswith("SIM_") else self.st.vehicle

    def _set_param(self, name: str, value: float) -> str:
        link = self._param_link(name)
        known = self.st.sparams if link is self.st.bench else self.st.vparams
        if name not in known:
            known.update(link.params(timeout=10.0))
            if name not in known:
                raise CommandError(f"no parameter {name}" + ("" if link.alive else " (the link is down)"))
        v, texts = link.set_param(name, value, timeout=3.0)
        said = "; ".join(texts)
        if v is None:
            raise CommandError(f"{name}: no answer" + (f" ({said})" if said else ""))
        if not math.isclose(v, value, rel_tol=1e-6, abs_tol=1e-6):
            raise CommandError(f"{name} stays {v:g}" + (f": {said}" if said else ""))
        return f"{name} = {v:g}" + (f" ({said})" if said else "")

    def _load_params(self, path: Path) -> str:
        lines = _read_text(path).splitlines()
        todo: list[tuple[str, float]] = []
        for k, raw in enumerate(lines, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 2:
                raise UsageError(f"{path}:{k}: expected NAME VALUE, got '{raw.strip()}'")
            try:
                todo.append((_pname(parts[0]), _num(parts[1], f"{path}:{k}: the value")))
            except UsageError as e:
                raise UsageError(f"{path}:{k}: {e}") from None
        current = self.st.vehicle.params(timeout=20.0)
        changed, same, refused = 0, 0, []
        for name, value in todo:
            if name in current and math.isclose(current[name], value, rel_tol=1e-6, abs_tol=1e-6):
                same += 1
                continue
            try:
                self._set_param(name, value)
                changed += 1
            except CommandError as e:
                refused.append(str(e))
        text = f"loaded {path}: {changed} set, {same} unchanged"
        if refused:
            raise CommandError(f"{text}, {len(refused)} refused: " + "; ".join(refused))
        return text

    def c_stream(self, a: list[str]) -> str:
        self._argc(a, 2)
        name = a[0].upper()
        mid = int(name) if name.isascii() and name.isdigit() else getattr(ml, f"MAVLINK_MSG_ID_{name}", None)
        if mid is None:
            raise UsageError(f"no message {a[0]} (streamed: {', '.join(TELEMETRY)})")
        hz = _num(a[1], "RATE")
        if hz != 0 and not 1 / 60 <= hz <= 500:  # the vehicle's intervals: 2 ms to 60 s
            raise UsageError("RATE is 0 (off) or 0.0167 to 500 Hz")
        interval = -1.0 if hz == 0 else 1e6 / hz
        what = f"stream {name} {'off' if hz == 0 else f'at {hz:g} Hz'}"
        return self._vcmd(what, ml.MAV_CMD_SET_MESSAGE_INTERVAL, float(mid), interval)

    # ---- looking
    def c_link(self, a: list[str]) -> str:
        self._argc(a, 0)
        st, v = self.st, self.st.vehicle
        hb_age = f"{time.monotonic() - v.heard_at:.1f} s ago" if v.heard_at is not None else "never"
        lines = [f"vehicle  {v.url}: {'up' if v.alive else 'DOWN'}, last HEARTBEAT {hb_age}; "
                 f"{st.loss.received} packets, {st.loss.lost} lost by sequence"
                 f" ({100 * st.loss.lost / max(1, st.loss.lost + st.loss.received):.2f}%), "
                 f"{v.c.mav.total_receive_errors} bad frames"]
        r = v.last.get("RADIO_STATUS")
        if r is not None:
            lines.append(f"radio    rssi {r.rssi} remrssi {r.remrssi}, tx buffer {r.txbuf}% free, noise "
                         f"{r.noise}/{r.remnoise}, rx errors {r.rxerrors}, corrected {r.fixed}")
        s = v.last.get("SYS_STATUS")
        if s is not None:
            lines.append(f"vehicle  bad frames received {s.errors_comm}, telemetry dropped at the SCI "
                         f"{s.errors_count1}, refused for signing {s.errors_count2}")
        b = st.bench
        ls = b.last.get("QS_LOCKSTEP_STATUS") if b is not None else None
        if b is None:
            lines.append("sim      no bench link")
        elif ls is None:
            lines.append(f"sim      {b.url}: silent")
        else:
            lines.append(f"lockstep {ls.frames} frames, {ls.resent} resent, {ls.duplicates} duplicates, "
                         f"{ls.stale} stale; firmware {'answering' if ls.fw_connected else 'NOT answering'}; "
                         f"speed {ls.speed:.2f}x (target {ls.speed_target:g})")
        return "\n".join(lines)

    def status_line(self) -> str:
        """The prompt's one line: mode, armed state, position error, link quality, sim speed."""
        st, v = self.st, self.st.vehicle
        if not v.alive:
            return "NO VEHICLE"
        hb = v.last.get("HEARTBEAT")
        armed = hb is not None and bool(hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
        e = st.position_error()
        err = f"err {math.sqrt(sum(x * x for x in e)) * 100:.1f} cm" if e is not None and armed else "err -"
        q = st.recent_link_quality()
        link = f"link {q * 100:.0f}%" if q is not None else "link -"
        speed = st.sim_speed()
        sim = f"sim {speed:.1f}x" if speed is not None else "sim -"
        mc = v.last.get("MISSION_CURRENT")
        wp = f" wp {min(mc.seq + 1, mc.total)}/{mc.total}" if mc is not None and mc.total else ""
        return f"{v.state}{wp} {'ARMED' if armed else 'SAFE'} | {err} | {link} | {sim}"

    def c_watch(self, a: list[str]) -> str:
        self._argc(a, 0, 1)
        seconds = _num(a[0], "SECONDS") if a else (math.inf if self.tty else 10.0)
        head = (f"{'t s':>7} {'state':<8} {'N':>7} {'E':>7} {'D':>7} {'err cm':>6} {'roll':>6} {'pitch':>6} "
                f"{'max|w| Z0 r p y':>23} {'PWM us':>19} {'link':>5}")
        self.say(head)
        start = time.monotonic()
        end = start + seconds
        rows = 0
        try:
            while time.monotonic() < end:
                self.st.pump(min(0.5 if self.tty else 1.0, max(0.0, end - time.monotonic())))
                row = self._watch_row()
                self.say("\x1b[1A\x1b[2K" + row if self.tty and rows else row)  # a terminal: one live row
                rows += 1
        except KeyboardInterrupt:
            pass
        return f"watched {time.monotonic() - start:.0f} s"

    def _watch_row(self) -> str:
        st, last = self.st, self.st.vehicle.last
        p, at, c, sv = (last.get(k) for k in ("LOCAL_POSITION_NED", "ATTITUDE", "QS_CMAC_STATUS",
                                              "SERVO_OUTPUT_RAW"))
        e = st.position_error()
        q = st.recent_link_quality()
        pos = f"{p.x:7.3f} {p.y:7.3f} {p.z:7.3f}" if p is not None else f"{'-':>7} {'-':>7} {'-':>7}"
        err = f"{math.sqrt(sum(x * x for x in e)) * 100:6.1f}" if e is not None else f"{'-':>6}"
        att = f"{math.degrees(at.roll):6.2f} {math.degrees(at.pitch):6.2f}" if at is not None else \
            f"{'-':>13}"
        w = " ".join(f"{x:5.2f}" for x in c.w_max) if c is not None else f"{'-':>23}"
        pwm = " ".join(f"{x:4d}" for x in (sv.servo1_raw, sv.servo2_raw, sv.servo3_raw, sv.servo4_raw)) \
            if sv is not None else f"{'-':>19}"
        lk = f"{q * 100:4.0f}%" if q is not None else f"{'-':>5}"
        t = f"{st.vtime:7.1f}" if not math.isnan(st.vtime) else f"{'-':>7}"
        return f"{t} {st.vehicle.state:<8} {pos} {err} {att} {w} {pwm} {lk}"

    # ---- logs and plots
    def c_log(self, a: list[str]) -> str:
        if not a:
            raise UsageError("start FILE or stop")
        sub = a[0].lower()
        if self.log_locked and sub in ("start", "stop"):
            raise CommandError("this run keeps its own log (quadsitl fly): phases mark it")
        if sub == "start":
            self._argc(a[1:], 1)
            path = Path(a[1])
            if not path.name:
                raise CommandError(f"{a[1]} is not a file name")
            if path.exists():
                raise CommandError(f"{path} exists: logs are not overwritten, give another name")
            try:
                self.st.start_log(path)
            except RuntimeError as e:
                raise CommandError(str(e)) from None
            except OSError as e:
                raise CommandError(f"cannot write {path}: {e.strerror}") from None
            return f"logging to {path}"
        if sub == "stop":
            self._argc(a[1:], 0)
            done = self.st.stop_log()
            if done is None:
                raise CommandError("no log is being written")
            return self._export(done)
        raise UsageError(f"unknown log command '{a[0]}'")

    def c_plot(self, a: list[str]) -> str:
        if not a or len(a) not in (1, 3) or (len(a) == 3 and a[1] != "--out"):
            raise UsageError("a LOG, and optionally --out PNG")
        log = Path(a[0])
        if len(a) == 3 and Path(a[2]).suffix.lower() != ".png":
            raise UsageError(f"the plot is a PNG: --out {a[2]} should end in .png")
        if not log.is_file():
            raise CommandError(f"{log} is not a file" if log.exists() else f"no file {log}")
        if self.st.log is not None and self.st.log.path.resolve() == log.resolve():
            raise CommandError(f"{log} is still being written: `log stop` first")
        out = Path(a[2]) if len(a) == 3 else log.with_suffix(".png")
        from groundstation.plot import plot

        rec = self._background(lambda: record.load(log), f"cannot read {log}")
        if not len(rec.pos):
            raise CommandError(f"{log} has no position telemetry to plot")
        self._background(lambda: plot(rec, out, title=str(log)), f"cannot write {out}")
        return f"plot: {out}"

    def _export(self, path: Path) -> str:
        """The CSV beside a finished tlog (its name with .csv)."""
        csv = path.with_suffix(".csv") if path.suffix != ".csv" else path.with_name(path.name + ".csv")
        rec = self._background(lambda: record.load(path), f"cannot read {path}")
        self._background(lambda: rec.write_csv(csv), f"the log {path} is kept, but its CSV cannot be "
                                                     f"written to {csv}")
        return f"log stopped: {path} ({len(rec.pos)} position samples), CSV {csv}"

    def _background(self, work: Callable[[], T], failure: str) -> T:
        """Slow work (reading a long log, drawing) in a thread while this one keeps both links read and
        the heartbeat going: the vehicle's GCS failsafe must not see a silent ground station."""
        box: list[Any] = []

        def run() -> None:
            try:
                box.append((True, work()))
            except Exception as e:  # handed back to the command's thread
                box.append((False, e))

        t = threading.Thread(target=run, daemon=True)
        t.start()
        while t.is_alive():
            self.st.pump(0.05)
        ok, value = box[0]
        if not ok:
            e = value
            why = e.strerror if isinstance(e, OSError) and e.strerror else f"{type(e).__name__}: {e}"
            raise CommandError(f"{failure}: {why}")
        return value  # type: ignore[no-any-return]

    def c_phase(self, a: list[str]) -> str:
        self._argc(a, 1, 3)
        if a[0] == "end":
            self._argc(a, 1)
            self.st.mark("end")
            return "phase ended"
        settle = 0.0
        if len(a) == 3:
            if a[1] != "settle":
                raise UsageError(f"expected 'settle S', got '{a[1]}'")
            settle = _num(a[2], "settle S")
        elif len(a) == 2:
            raise UsageError("expected 'settle S'")
        if not PHASE_NAME.fullmatch(a[0]) or a[0] == "end":
            raise UsageError(f"NAME is one word of at most 24 letters, digits and _+-., got '{a[0]}'")
        if settle < 0:
            raise UsageError("settle S must be at least 0")
        t = f" at t {self.st.vtime:.1f} s" if not math.isnan(self.st.vtime) else ""
        if self.st.log is None:  # a script run without a log still runs
            return f"phase {a[0]}{t} (not logging: the phase is not recorded)"
        self.st.mark(record.phase_mark(a[0], settle))
        return f"phase {a[0]}{t}"

    # ---- scripts
    def c_wait(self, a: list[str]) -> str:
        if not a:
            raise UsageError("SECONDS, or until CONDITION")
        if a[0].lower() != "until":
            self._argc(a, 1)
            s = _num(a[0], "SECONDS")
            if s < 0:
                raise UsageError("SECONDS must be at least 0")
            self.st.wait(s)
            return f"waited {s:g} s" + ("" if math.isnan(self.st.vtime) else f" (t {self.st.vtime:.1f} s)")
        cond = a[1:]
        timeout = DEFAULT_WAIT_TIMEOUT
        if len(cond) >= 2 and cond[-2].lower() == "timeout":
            timeout = _num(cond[-1], "timeout")
            cond = cond[:-2]
        test, what = self._condition(cond)
        t0 = self.st.vtime
        if not self.st.wait(timeout, until=test):
            raise CommandError(f"timed out after {timeout:g} s waiting for {what} ({self._now(cond)})")
        took = f" after {self.st.vtime - t0:.1f} s" if self.st.vtime >= t0 else ""
        return f"{what}{took}"

    def _condition(self, c: list[str]) -> tuple[Callable[[], bool], str]:
        v = self.st.vehicle
        if len(c) == 2 and c[0].lower() == "mode":
            c = c[1:]
        if len(c) == 1:
            state = c[0].lower()
            if state not in STATE_LABELS:
                raise UsageError(f"'{c[0]}' is not a state ({', '.join(STATE_LABELS)})")
            return (lambda: v.alive and v.state == state), state
        if len(c) == 3:
            var, op, num = c[0].lower(), c[1], _num(c[2], "the number")
            if var not in WAIT_VARS:
                raise UsageError(f"'{c[0]}' is not a variable ({', '.join(WAIT_VARS)})")
            if op not in OPS:
                raise UsageError(f"'{op}' is not a comparison ({' '.join(OPS)})")
            f = OPS[op]

            def test() -> bool:
                x = self.value(var)
                return x is not None and v.alive and f(x, num)

            return test, " ".join(c)
        raise UsageError("CONDITION is a state, or VAR OP NUMBER")

    def _now(self, c: list[str]) -> str:
        if len(c) == 3 and c[0].lower() in WAIT_VARS:
            x = self.value(c[0].lower())
            return f"{c[0]} is {'unknown' if x is None else f'{x:.4g}'}"
        return f"state is {self.st.vehicle.state}" + ("" if self.st.vehicle.alive else ", vehicle link down")

    def value(self, var: str) -> float | None:
        """A `wait until` variable's present value (None: not known yet)."""
        st, last = self.st, self.st.vehicle.last
        p = last.get("LOCAL_POSITION_NED")
        if var == "t":
            return None if math.isnan(st.vtime) else st.vtime
        if var in ("alt", "n", "e", "d"):
            if p is None:
                return None
            return float({"alt": -p.z, "n": p.x, "e": p.y, "d": p.z}[var])
        if var == "err":
            e = st.position_error()
            return None if e is None else math.sqrt(sum(x * x for x in e))
        if var == "wmax":
            c = last.get("QS_CMAC_STATUS")
            return None if c is None else max(c.w_max)
        if var == "link":
            q = st.recent_link_quality()
            return None if q is None else 100 * q
        if var == "battery":
            s = last.get("SYS_STATUS")
            return None if s is None else s.voltage_battery / 1000
        if var == "speed":
            return st.sim_speed()
        raise UsageError(f"no variable {var}")

    # ---- the shell itself
    def c_help(self, a: list[str]) -> str:
        self._argc(a, 0, 1)
        if a:
            c = BY_NAME.get(ALIASES.get(a[0].lower(), a[0].lower()))
            if c is None:
                raise UsageError(f"no command '{a[0]}'")
            return f"usage: {c.usage}\n  {c.help}"
        width = max(len(c.usage) for c in COMMANDS if len(c.usage) < 40)
        lines = ["commands (`help COMMAND` for one):"]
        for c in COMMANDS:
            u = c.usage if len(c.usage) < 40 else f"{c.name} ..."
            lines.append(f"  {u:<{width}}  {c.help.split(';')[0].split(':')[0]}")
        return "\n".join(lines)

    def c_quit(self, a: list[str]) -> str:
        self._argc(a, 0)
        self.quit = True
        return "leaving the ground station"

    # ---- completion
    def complete(self, line: str, text: str) -> list[str]:
        """Words that complete `text`, the word being typed at the end of `line`."""
        words = line.split()
        if line.endswith(" "):
            words.append("")
        if len(words) <= 1:
            names = [c.name for c in COMMANDS]
            return [n + " " for n in names if n.startswith(text.lower())]
        cmd = BY_NAME.get(ALIASES.get(words[0].lower(), words[0].lower()))
        if cmd is None:
            return []
        if len(words) == 2:
            if cmd.name == "help":
                opts = [c.name for c in COMMANDS]
            elif cmd.name == "plot":
                return _paths(text)
            else:
                opts = list(cmd.words)
            return [o + " " for o in opts if o.lower().startswith(text.lower())]
        sub = words[1].lower()
        if cmd.name == "param" and sub in ("get", "set") and len(words) == 3:
            names = sorted({*self.st.vparams, *self.st.sparams})
            return [n + " " for n in names if n.startswith(text.upper())]
        if (cmd.name == "param" and sub in ("save", "load")) or (cmd.name == "log" and sub == "start") \
                or cmd.name == "plot":
            return _paths(text)
        if cmd.name == "wait" and sub == "until" and len(words) == 3:
            return [o + " " for o in (*STATE_LABELS, *WAIT_VARS, "mode") if o.startswith(text.lower())]
        if cmd.name == "wind" and sub == "set" and len(words) > 4:
            return [o + " " for o in ("gust", "turb", "tc") if o.startswith(text.lower())]
        return []


# the shell's command table: what `help` lists, what Tab completes, and the method that runs each
COMMANDS = (
    Command("status", Commands.c_status, "status",
            "the vehicle, its setpoint and error, the controller, the link and the sim"),
    Command("arm", Commands.c_arm, "arm", "arm the motors (on the ground, after the boot calibration)"),
    Command("disarm", Commands.c_disarm, "disarm [force]", "disarm; in flight only with force"),
    Command("takeoff", Commands.c_takeoff, "takeoff ALT",
            "climb to ALT metres above the takeoff point, then hover"),
    Command("goto", Commands.c_goto, "goto X Y Z [YAW]",
            "hold the position X north, Y east, Z down (m, local NED; Z = -1 is 1 m up), YAW in degrees "
            "clockwise from north"),
    Command("vel", Commands.c_vel, "vel VX VY VZ",
            "move the setpoint at this velocity (m/s, NED) until `hold` or `goto`"),
    Command("hold", Commands.c_hold, "hold", "stop and hold the position where the aircraft is"),
    Command("land", Commands.c_land, "land", "descend and disarm on touchdown"),
    Command("rtl", Commands.c_rtl, "rtl", "return to the takeoff point at the height flown, then land"),
    Command("wp", Commands.c_wp,
            "wp load FILE | list | save FILE | clear [mission|fence|rally|all] | start | set N",
            "missions: upload a QGroundControl .plan (mission, fence, rally) or a QGC WPL file (MAVProxy's), "
            "list or save the vehicle's mission (WPL), clear a list, fly the mission (mode mission), or fly "
            "item N next",
            ("load", "list", "save", "clear", "start", "set")),
    Command("mode", Commands.c_mode, "mode NAME",
            "select a flight mode: hover (hold, loiter, guided), offboard (needs a setpoint stream), mission "
            "(auto), rtl (return), land", tuple(modes.NAMES)),
    Command("adapt", Commands.c_adapt, "adapt alt|emod [NU]",
            "the CMAC's update law: alternate weights, or e-modification with gain NU", tuple(ADAPT_CODES)),
    Command("learn", Commands.c_learn, "learn on|off", "let the weights learn, or freeze them",
            ("on", "off")),
    Command("wind", Commands.c_wind,
            "wind paper [D1 D2 W] | set SPEED DIR [gust AMP FREQ] [turb I] [tc S] | off | show",
            "the environment on the sim bench: the paper's disturbance d = D1 + D2 sin(W t) (default 1 0.5 "
            "6.283), a physical wind (m/s, from DIR degrees, gusts in m/s at Hz, Dryden turbulence in m/s, "
            "time constant in s), all off, or what is set", ("paper", "set", "off", "show")),
    Command("payload", Commands.c_payload, "payload KG",
            "the sim bench hangs a payload of KG on the aircraft's release (0 takes it off)"),
    Command("gripper", Commands.c_gripper, "gripper release|grab",
            "the vehicle opens its payload release (what hangs from it falls) or closes it",
            ("release", "grab")),
    Command("param", Commands.c_param,
            "param list [PATTERN] | get NAME | set NAME VALUE | save FILE | load FILE",
            "vehicle parameters (SIM_* are the sim's); files are NAME VALUE lines as MAVProxy writes them",
            ("list", "get", "set", "save", "load")),
    Command("stream", Commands.c_stream, "stream MSG RATE",
            "the rate of a telemetry message in Hz (0 stops it)", TELEMETRY),
    Command("link", Commands.c_link, "link", "radio, MAVLink sequence and lockstep statistics"),
    Command("watch", Commands.c_watch, "watch [SECONDS]",
            "a live table of the key telemetry (Ctrl-C stops it)"),
    Command("log", Commands.c_log, "log start FILE | stop",
            "record a tlog (MAVProxy's format) to a new FILE; stop also writes its CSV (the name with .csv)",
            ("start", "stop")),
    Command("plot", Commands.c_plot, "plot LOG [--out PNG]",
            "draw a tlog: position error, max |w| and |p|, PWM, link; wind periods shaded"),
    Command("phase", Commands.c_phase, "phase NAME [settle S] | phase end",
            "mark the start of a phase in the log (for the summary); its first S seconds are not in the RMS"),
    Command("wait", Commands.c_wait, "wait SECONDS | wait until CONDITION [timeout S]",
            "wait on the vehicle's clock; CONDITION is a state (" + ", ".join(STATE_LABELS) + ") or VAR OP "
            "NUMBER with VAR one of " + ", ".join(WAIT_VARS) + " and OP one of " + " ".join(OPS)
            + f" (default timeout {DEFAULT_WAIT_TIMEOUT:g} s)", ("until",)),
    Command("speed", Commands.c_speed, "speed X",
            "the sim's target speed: 1 real time, N times faster, 0 as fast as it goes"),
    Command("help", Commands.c_help, "help [COMMAND]", "the commands, or one command's usage"),
    Command("quit", Commands.c_quit, "quit",
            "leave the ground station (the vehicle flies on; in `quadsitl up` the sim and firmware stop "
            "too)"),
)
BY_NAME = {c.name: c for c in COMMANDS}
ALIASES = {"exit": "quit", "?": "help"}


def _paths(text: str) -> list[str]:
    p = Path(text or ".")
    base = p if text.endswith("/") or not text else p.parent
    stem = "" if text.endswith("/") or not text else p.name
    try:
        entries = sorted(base.iterdir())
    except OSError:
        return []
    bare = not text or (base == Path(".") and not text.startswith("./"))
    prefix = "" if bare else str(base).rstrip("/") + "/"
    return [prefix + e.name + ("/" if e.is_dir() else " ") for e in entries if e.name.startswith(stem)]


def split_commands(line: str) -> list[str]:
    """Commands separated by ';' (outside quotes)."""
    out, cur, quote = [], "", ""
    for ch in line:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == ";":
            out.append(cur)
            cur = ""
            continue
        cur += ch
    out.append(cur)
    return [s for s in out if s.strip()]


def _read_text(path: Path) -> str:
    try:
        return path.read_text()
    except UnicodeDecodeError:
        raise CommandError(f"{path} is not a text file") from None
    except OSError as e:
        raise CommandError(f"cannot read {path}: {e.strerror}") from None


def _item_line(k: int, it: Item) -> str:
    """One mission item, as `wp list` shows it: its command, where (degrees or local metres), its height."""
    e = ml.enums["MAV_CMD"].get(it.command)
    name = e.name.removeprefix("MAV_CMD_") if e is not None else str(it.command)
    frame = FRAME_WORDS.get(it.frame, f"frame {it.frame}")
    unit = xy_scale(it.frame)
    if it.frame in GLOBAL_FRAMES:
        where = "here" if it.x == it.y == 0 else f"{it.x / unit:.7f} {it.y / unit:.7f}"
    elif it.frame == ml.MAV_FRAME_LOCAL_NED:
        where = f"N {it.x / unit:+.2f} E {it.y / unit:+.2f}"
    else:
        where = ""
    params = " ".join(f"p{i}={v:g}" for i, v in enumerate((it.param1, it.param2, it.param3, it.param4), 1)
                      if v != 0)
    return f"{k:3d} {name:<22} {where:<24} {frame} {it.z:g} m {params}".rstrip()
