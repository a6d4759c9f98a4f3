"""The sim's bench: the wind, the payload and the sim's speed, the environment the vehicle cannot set (the
vehicle's own payload release is `gripper`, with the flying commands)."""

from __future__ import annotations

import math

from groundstation.commands.base import Base, Command, CommandError, UsageError, number
from mavdialect import mavlink as ml


class Bench(Base):
    def c_wind(self, a: list[str]) -> str:
        if not a:
            raise UsageError("what: paper, set, off or show")
        sub, rest = a[0].lower(), a[1:]
        if sub == "paper":
            if len(rest) not in (0, 3):
                raise UsageError("`wind paper` alone, or with all of D1 D2 W")
            d1, d2, w = (number(s, n) for s, n in zip(rest, ("D1", "D2", "W"), strict=True)) if rest else \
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
        speed, direction = number(a[0], "SPEED"), number(a[1], "DIR")
        gust = gust_hz = turb = tc = 0.0
        k = 2
        while k < len(a):
            key = a[k].lower()
            if key == "gust":
                if len(a) - k < 3:
                    raise UsageError("gust needs AMP and FREQ")
                gust, gust_hz = number(a[k + 1], "gust AMP"), number(a[k + 2], "gust FREQ")
                k += 3
            elif key in ("turb", "tc"):
                if len(a) - k < 2:
                    raise UsageError(f"{key} needs a value")
                v = number(a[k + 1], f"{key} value")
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
        kg = number(a[0], "KG")
        return self._bcmd(f"payload {kg:g} kg", ml.MAV_CMD_QS_SIM_PAYLOAD, kg)

    def c_speed(self, a: list[str]) -> str:
        self._argc(a, 1)
        x = number(a[0], "X")
        return self._set_param("SIM_SPEED", x)


COMMANDS: tuple[Command[Bench], ...] = (
    Command("wind", Bench.c_wind,
            "wind paper [D1 D2 W] | set SPEED DIR [gust AMP FREQ] [turb I] [tc S] | off | show",
            "the environment on the sim bench: the paper's disturbance d = D1 + D2 sin(W t) (default 1 0.5 "
            "6.283), a physical wind (m/s, from DIR degrees, gusts in m/s at Hz, Dryden turbulence in m/s, "
            "time constant in s), all off, or what is set", ("paper", "set", "off", "show")),
    Command("payload", Bench.c_payload, "payload KG",
            "the sim bench hangs a payload of KG on the aircraft's release (0 takes it off)"),
    Command("speed", Bench.c_speed, "speed X",
            "the sim's target speed: 1 real time, N times faster, 0 as fast as it goes"),
)
