"""Setpoints from the link: SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT (position, velocity, yaw) and
SET_ATTITUDE_TARGET (roll, pitch, yaw and thrust) to the flight state machine. They have no
acknowledgement of their own: one taken shows in POSITION_TARGET_LOCAL_NED, one refused is answered by
QS_SETPOINT_ACK with its MAV_RESULT (an attitude's with MAV_FRAME_BODY_FRD and its ATTITUDE_TARGET type
mask), and the first of an episode of refusals for one cause by a STATUSTEXT that says why (nothing for
the taken ones: clients stream setpoints, and the radio is 57.6 kbps).

The local frames as common.xml defines them, as PX4 and ArduPilot take them: LOCAL_NED; LOCAL_OFFSET_NED,
a position from where the aircraft is; BODY_NED, a position as LOCAL_NED and a velocity forward, right,
down along the aircraft's heading (MAVSDK's set_velocity_body); BODY_OFFSET_NED, both from the aircraft
along its heading. A yaw is the heading in NED in every frame, within one turn (one past it is refused, not
wrapped); a global position's latitude and longitude are on the Earth. A yaw rate is refused: the paper's
law turns only to a heading, level and still (ORIENT)."""

from __future__ import annotations

import math
from typing import Any

from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import Answer, Refusal
from firmware_model.app.link.out import Out
from firmware_model.app.link.repetition import same
from mavdialect import geo, ned
from mavdialect import mavlink as ml
from mavdialect.geo import Origin
from mavdialect.mission_items import GLOBAL_FRAMES, global_to_ned
from mavdialect.wire import POS_IGNORED, VEL_IGNORED, YAW_IGNORED, YAW_RATE_IGNORED, Result

EPISODE_GAP_US = 2_000_000  # refused setpoints this far apart are a new episode (a person, not a stream)
SETPOINT_FIELDS = ("coordinate_frame", "type_mask", "x", "y", "z", "lat_int", "lon_int", "alt", "vx", "vy",
                   "vz", "yaw", "yaw_rate")
ATTITUDE_FIELDS = ("type_mask", "q", "body_roll_rate", "body_pitch_rate", "body_yaw_rate", "thrust")
OFFSET_FRAMES = frozenset((ml.MAV_FRAME_LOCAL_OFFSET_NED, ml.MAV_FRAME_BODY_OFFSET_NED))  # from the aircraft
BODY_FRAMES = frozenset((ml.MAV_FRAME_BODY_NED, ml.MAV_FRAME_BODY_OFFSET_NED))  # a velocity along the heading
LOCAL_FRAMES = frozenset((ml.MAV_FRAME_LOCAL_NED, *OFFSET_FRAMES, *BODY_FRAMES))
RATES = (("body_roll_rate", ml.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE),
         ("body_pitch_rate", ml.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE),
         ("body_yaw_rate", ml.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE))
QUAT_TOL = 1e-3  # |q| this far from 1 is not a rotation (float32 rounding is 1e-7)


def quaternion_euler(q: list[float]) -> tuple[float, float, float] | None:
    """Roll, pitch, yaw (NED, ZYX Euler, rad) of a unit quaternion w, x, y, z; None if it is not one."""
    n = math.sqrt(sum(c * c for c in q))
    if not (math.isfinite(n) and abs(n - 1.0) <= QUAT_TOL):
        return None
    w, x, y, z = (c / n for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


class Setpoints:
    """The position, velocity and attitude setpoints a link streams."""

    def __init__(self, out: Out, fw: Firmware, origin: Origin) -> None:
        self.out = out
        self.fw = fw
        self.origin = origin
        # the refused setpoints' episode (its cause, the flight state, the setpoint's fields) and its
        # latest refusal: a client streaming a setpoint into a refusal hears why once, until a setpoint is
        # taken, the cause, the state or the setpoint changes, or the refusals pause
        self._said: tuple[tuple[Any, ...], int] | None = None

    def position_target(self, m: Any) -> None:
        self._answer(self._position(m), m, m.coordinate_frame, m.type_mask, SETPOINT_FIELDS)

    def attitude_target(self, m: Any) -> None:
        """SET_ATTITUDE_TARGET, as PX4's offboard attitude takes it: an attitude (q) and a thrust 0..1; body
        rates are refused (the law flies to an attitude), a thrust ignored holds the height."""
        fl, mask = self.fw.flight, m.type_mask
        rates = [getattr(m, f) for f, bit in RATES if not mask & bit]
        euler = quaternion_euler(list(m.q))
        if mask & ml.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            ans = Answer(Result.DENIED, "attitude refused: body rates alone are not flown (the law flies to "
                                        "an attitude)", Refusal.ATTITUDE)
        elif any(r != 0.0 for r in rates):
            ans = Answer(Result.DENIED, "attitude refused: body rates are not flown (the law flies to an "
                                        "attitude: ignore them in type_mask)", Refusal.ATTITUDE)
        elif euler is None:
            ans = Answer(Result.DENIED, "attitude refused: q is not a unit quaternion", Refusal.ATTITUDE)
        else:
            phi, theta, psi = ned.attitude_from_ned(*euler)
            thrust = fl.params.hover_thrust if mask & ml.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE \
                else m.thrust
            ans = fl.attitude(phi, theta, ned.wrap_pi(psi), thrust,
                              math.asin(self.fw.cfg.controller.asin_clip))
        self._answer(ans, m, ml.MAV_FRAME_BODY_FRD, mask, ATTITUDE_FIELDS)

    def _position(self, m: Any) -> Answer:
        fl = self.fw.flight
        mask = m.type_mask
        heading = None if mask & YAW_IGNORED else ned.yaw_from_ned(m.yaw)  # NaN if not finite: refused
        local = m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
        f = m.coordinate_frame
        if not (f in LOCAL_FRAMES if local else f in GLOBAL_FRAMES):
            use = f"LOCAL_NED ({ml.MAV_FRAME_LOCAL_NED})" if local else "GLOBAL_*_INT"  # (a STATUSTEXT's 50)
            return Answer(Result.DENIED, f"setpoint refused: frame {f}, use {use}", Refusal.FRAME)
        if not mask & YAW_RATE_IGNORED and m.yaw_rate != 0.0:
            if not math.isfinite(m.yaw_rate):
                return Answer(Result.DENIED, "setpoint refused: not a finite number", Refusal.NOT_FINITE)
            return Answer(Result.DENIED, "setpoint refused: a yaw rate; the law takes a yaw",  # (ORIENT's)
                          Refusal.YAW_RATE)
        if not mask & YAW_IGNORED and math.isfinite(m.yaw) and not ned.is_yaw(m.yaw):  # (NaN: NOT_FINITE)
            return Answer(Result.DENIED, f"setpoint refused: yaw {m.yaw:.3g} rad, past a turn",
                          Refusal.OUT_OF_RANGE)
        if not local and not mask & POS_IGNORED and not (geo.is_latitude(m.lat_int / 1e7)
                                                         and geo.is_longitude(m.lon_int / 1e7)):
            return Answer(Result.DENIED, f"setpoint refused: latitude {m.lat_int / 1e7:.7g}, longitude "
                                         f"{m.lon_int / 1e7:.7g} are not on Earth", Refusal.OUT_OF_RANGE)
        e = self.fw.est.state_float()
        here = ned.to_ned(e["x"], e["y"], e["z"])
        yaw = ned.yaw_to_ned(e["psi"])  # where the aircraft's nose points: the body frames' forward
        if not mask & POS_IGNORED:
            x, y, z = self._ned(m, here, yaw)
            return fl.goto(*ned.from_ned(x, y, z), heading)
        if not mask & VEL_IGNORED:
            vn, ve, vd = m.vx, m.vy, m.vz
            if local and f in BODY_FRAMES:
                vn, ve = _rotate(vn, ve, yaw)
            return fl.velocity(*ned.from_ned(vn, ve, vd), heading)
        return Answer(Result.DENIED, "setpoint refused: neither position nor velocity given", Refusal.EMPTY)

    def _answer(self, ans: Answer, m: Any, frame: int, mask: int, fields: tuple[str, ...]) -> None:
        """A refusal answered (QS_SETPOINT_ACK), and said once an episode; a setpoint taken ends one."""
        if ans.result == Result.ACCEPTED:
            self._said = None  # the refusals' episode is over
            return
        fl = self.fw.flight
        now_us = self.out.now_us
        self.out.send(ml.MAVLink_qs_setpoint_ack_message(self.out.t_ms, ans.result, frame & 0xFF,
                                                         mask & 0xFFFF))
        episode = (ans.cause, fl.state, m.get_type(), *_fields(m, fields))
        said = self._said
        if said is None or said[0] != episode or now_us - said[1] > EPISODE_GAP_US:
            self.out.statustext(ml.MAV_SEVERITY_WARNING, ans.text)  # a stream refused for one cause: once
        self._said = (episode, now_us)

    def _ned(self, m: Any, here: tuple[float, float, float], yaw: float) -> tuple[float, float, float]:
        """A setpoint's position in local NED, m, in a frame taken. A global one goes through the home
        origin; its altitude is above mean sea level (GLOBAL), or above home (RELATIVE_ALT), which on the
        sim's flat ground at home's height is also above the terrain (TERRAIN_ALT)."""
        f = m.coordinate_frame
        if m.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
            return global_to_ned(self.origin, f, m.lat_int, m.lon_int, m.alt)
        if f not in OFFSET_FRAMES:
            return m.x, m.y, m.z
        dn, de = _rotate(m.x, m.y, yaw) if f in BODY_FRAMES else (m.x, m.y)
        return here[0] + dn, here[1] + de, here[2] + m.z


def _rotate(fwd: float, right: float, yaw: float) -> tuple[float, float]:
    """Forward and right along a heading (NED yaw) as north and east."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * fwd - s * right, s * fwd + c * right


def _fields(m: Any, names: tuple[str, ...]) -> list[float | str]:
    """A message's fields as a repetition is compared (an array's entries one by one)."""
    out: list[float | str] = []
    for n in names:
        v = getattr(m, n, 0.0)
        out.extend(same(float(c)) for c in (v if isinstance(v, list | tuple) else [v]))
    return out
