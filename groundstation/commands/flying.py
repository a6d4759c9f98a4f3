"""Flying the aircraft: arming, the takeoff and landing, modes, setpoints, the CMAC's law and the payload
release.

A setpoint has no COMMAND_ACK, so it counts as done only when the vehicle reports holding it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from groundstation.commands.base import Base, Command, CommandError, UsageError, number, refused
from mavdialect import mavlink as ml
from mavdialect import modes
from mavdialect.wire import (
    ADAPT_CODES,
    FORCE_DISARM,
    MASK_POSITION,
    MASK_POSITION_YAW,
    MASK_VELOCITY,
    FlightState,
)


class Flying(Base):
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
        alt = number(a[0], "ALT")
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

    def c_goto(self, a: list[str]) -> str:
        self._argc(a, 3, 4)
        n, e, d = (number(s, w) for s, w in zip(a, "XYZ", strict=False))
        yaw = math.radians(number(a[3], "YAW")) if len(a) == 4 else None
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
        vn, ve, vd = (number(s, w) for s, w in zip(a, ("VX", "VY", "VZ"), strict=True))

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
                        raise refused(m.result, v.reason())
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
        nu = number(a[1], "NU") if len(a) == 2 else math.nan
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

    def c_gripper(self, a: list[str]) -> str:
        self._argc(a, 1)
        actions = {"release": ml.GRIPPER_ACTION_RELEASE, "grab": ml.GRIPPER_ACTION_GRAB}
        if a[0].lower() not in actions:
            raise UsageError(f"'{a[0]}' is not a gripper action (release, grab)")
        return self._vcmd(f"gripper {a[0].lower()}", ml.MAV_CMD_DO_GRIPPER, 1, actions[a[0].lower()])


COMMANDS: tuple[Command[Flying], ...] = (
    Command("arm", Flying.c_arm, "arm", "arm the motors (on the ground, after the boot calibration)"),
    Command("disarm", Flying.c_disarm, "disarm [force]", "disarm; in flight only with force"),
    Command("takeoff", Flying.c_takeoff, "takeoff ALT",
            "climb to ALT metres above the takeoff point, then hover"),
    Command("goto", Flying.c_goto, "goto X Y Z [YAW]",
            "hold the position X north, Y east, Z down (m, local NED; Z = -1 is 1 m up), YAW in degrees "
            "clockwise from north"),
    Command("vel", Flying.c_vel, "vel VX VY VZ",
            "move the setpoint at this velocity (m/s, NED) until `hold` or `goto`"),
    Command("hold", Flying.c_hold, "hold", "stop and hold the position where the aircraft is"),
    Command("land", Flying.c_land, "land", "descend and disarm on touchdown"),
    Command("rtl", Flying.c_rtl, "rtl", "return to the takeoff point at the height flown, then land"),
    Command("mode", Flying.c_mode, "mode NAME",
            "select a flight mode: hover (hold, loiter, guided), offboard (needs a setpoint stream), mission "
            "(auto), rtl (return), land", tuple(modes.NAMES)),
    Command("adapt", Flying.c_adapt, "adapt alt|emod [NU]",
            "the CMAC's update law: alternate weights, or e-modification with gain NU", tuple(ADAPT_CODES)),
    Command("learn", Flying.c_learn, "learn on|off", "let the weights learn, or freeze them",
            ("on", "off")),
    Command("gripper", Flying.c_gripper, "gripper release|grab",
            "the vehicle opens its payload release (what hangs from it falls) or closes it",
            ("release", "grab")),
)
