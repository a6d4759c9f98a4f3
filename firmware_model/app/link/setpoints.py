"""Setpoints from the link: SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT (position, velocity, yaw) to the
flight state machine. They have no acknowledgement of their own: one taken shows in
POSITION_TARGET_LOCAL_NED, one refused is answered by QS_SETPOINT_ACK with its MAV_RESULT, and the first of
an episode of refusals for one cause by a STATUSTEXT that says why (nothing for the taken ones: clients
stream setpoints, and the radio is 57.6 kbps)."""

from __future__ import annotations

from typing import Any

from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import Answer, Refusal
from firmware_model.app.link.out import Out
from firmware_model.app.link.repetition import same
from mavdialect import mavlink as ml
from mavdialect import ned
from mavdialect.geo import Origin
from mavdialect.mission_items import GLOBAL_FRAMES, global_to_ned
from mavdialect.wire import POS_IGNORED, VEL_IGNORED, YAW_IGNORED, Result

EPISODE_GAP_US = 2_000_000  # refused setpoints this far apart are a new episode (a person, not a stream)
SETPOINT_FIELDS = ("coordinate_frame", "type_mask", "x", "y", "z", "lat_int", "lon_int", "alt", "vx", "vy",
                   "vz", "yaw")


class Setpoints:
    """The position and velocity setpoints a link streams."""

    def __init__(self, out: Out, fw: Firmware, origin: Origin) -> None:
        self.out = out
        self.fw = fw
        self.origin = origin
        # the refused setpoints' episode (its cause, the flight state, the setpoint's fields) and its
        # latest refusal: a client streaming a setpoint into a refusal hears why once, until a setpoint is
        # taken, the cause, the state or the setpoint changes, or the refusals pause
        self._said: tuple[tuple[Any, ...], int] | None = None

    def position_target(self, m: Any) -> None:
        fl = self.fw.flight
        mask = m.type_mask
        heading = None if mask & YAW_IGNORED else ned.yaw_from_ned(m.yaw)  # NaN if not finite: refused
        pos = self._ned(m)
        if pos is None:
            use = f"LOCAL_NED ({ml.MAV_FRAME_LOCAL_NED})" if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" \
                else "GLOBAL_*_INT"
            ans = Answer(Result.DENIED, f"setpoint refused: frame {m.coordinate_frame}, use {use}",
                         Refusal.FRAME)
        elif not mask & POS_IGNORED:
            x, y, z = ned.from_ned(*pos)
            ans = fl.goto(x, y, z, heading)
        elif not mask & VEL_IGNORED:
            vx, vy, vz = ned.from_ned(m.vx, m.vy, m.vz)
            ans = fl.velocity(vx, vy, vz, heading)
        else:
            ans = Answer(Result.DENIED, "setpoint refused: neither position nor velocity given",
                         Refusal.EMPTY)
        if ans.result == Result.ACCEPTED:
            self._said = None  # the refusals' episode is over
            return
        now_us = self.out.now_us
        self.out.send(ml.MAVLink_qs_setpoint_ack_message(self.out.t_ms, ans.result, m.coordinate_frame & 0xFF,
                                                         mask & 0xFFFF))
        episode = (ans.cause, fl.state, *(same(getattr(m, f, 0.0)) for f in SETPOINT_FIELDS))
        said = self._said
        if said is None or said[0] != episode or now_us - said[1] > EPISODE_GAP_US:
            self.out.statustext(ml.MAV_SEVERITY_WARNING, ans.text)  # a stream refused for one cause: once
        self._said = (episode, now_us)

    def _ned(self, m: Any) -> tuple[float, float, float] | None:
        """A setpoint's position in local NED, m (None: a frame not taken). A global one goes through the
        home origin; its altitude is above mean sea level (GLOBAL), or above home (RELATIVE_ALT), which on
        the sim's flat ground at home's height is also above the terrain (TERRAIN_ALT)."""
        f = m.coordinate_frame
        if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            return (m.x, m.y, m.z) if f == ml.MAV_FRAME_LOCAL_NED else None
        return global_to_ned(self.origin, f, m.lat_int, m.lon_int, m.alt) if f in GLOBAL_FRAMES else None
