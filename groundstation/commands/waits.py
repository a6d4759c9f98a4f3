"""Waiting and looking: the waits of a script, on the vehicle's clock, and what the vehicle is doing
(the status, the prompt's status line, the live watch), from the same telemetry."""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Callable

from groundstation import record
from groundstation.commands.base import Base, Command, CommandError, UsageError, number
from groundstation.commands.peers import ignored_note
from mavdialect import mavlink as ml
from mavdialect.wire import STATE_LABELS

WAIT_VARS = ("t", "alt", "n", "e", "d", "err", "wmax", "link", "battery", "speed")
OPS: dict[str, Callable[[float, float], bool]] = {"<": operator.lt, "<=": operator.le, ">": operator.gt,
                                                  ">=": operator.ge, "==": operator.eq, "!=": operator.ne}
DEFAULT_WAIT_TIMEOUT = 60.0


class Waits(Base):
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
        return qs + rs + ignored_note(st.vehicle)

    def _sim_line(self) -> str:
        b = self.st.bench
        if b is None:
            return "no bench link"
        ls = b.last.get("QS_LOCKSTEP_STATUS")
        if ls is None or not b.alive:
            return "bench silent" + ignored_note(b)
        tgt = "as fast as it goes" if ls.speed_target == 0 else f"target {ls.speed_target:g}x"
        return f"speed {self.st.sim_speed() or ls.speed:.1f}x ({tgt}); {self.st.env.label or 'calm'}" + \
            ignored_note(b)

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
        seconds = number(a[0], "SECONDS") if a else (math.inf if self.tty else 10.0)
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

    def c_wait(self, a: list[str]) -> str:
        if not a:
            raise UsageError("SECONDS, or until CONDITION")
        if a[0].lower() != "until":
            self._argc(a, 1)
            s = number(a[0], "SECONDS")
            if s < 0:
                raise UsageError("SECONDS must be at least 0")
            self.st.wait(s)
            return f"waited {s:g} s" + ("" if math.isnan(self.st.vtime) else f" (t {self.st.vtime:.1f} s)")
        cond = a[1:]
        timeout = DEFAULT_WAIT_TIMEOUT
        if len(cond) >= 2 and cond[-2].lower() == "timeout":
            timeout = number(cond[-1], "timeout")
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
            var, op, num = c[0].lower(), c[1], number(c[2], "the number")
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


COMMANDS: tuple[Command[Waits], ...] = (
    Command("status", Waits.c_status, "status",
            "the vehicle, its setpoint and error, the controller, the link and the sim"),
    Command("watch", Waits.c_watch, "watch [SECONDS]",
            "a live table of the key telemetry (Ctrl-C stops it)"),
    Command("wait", Waits.c_wait, "wait SECONDS | wait until CONDITION [timeout S]",
            "wait on the vehicle's clock; CONDITION is a state (" + ", ".join(STATE_LABELS) + ") or VAR OP "
            "NUMBER with VAR one of " + ", ".join(WAIT_VARS) + " and OP one of " + " ".join(OPS)
            + f" (default timeout {DEFAULT_WAIT_TIMEOUT:g} s)", ("until",)),
)
