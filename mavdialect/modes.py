"""The flight modes: the one table between the vehicle's flight states and the custom modes a ground
station selects (DO_SET_MODE, SET_MODE) and reads (HEARTBEAT's custom_mode).

A generic autopilot's custom_mode is its own to define, and the two clients read it differently:
- MAVSDK, for any autopilot that is not ArduPilot, sends and reads PX4's layout (main mode in bits 16-23,
  sub mode in bits 24-31; DO_SET_MODE param2 the main mode, param3 the sub mode). Its Offboard plugin stops
  streaming as soon as a HEARTBEAT does not say OFFBOARD, so HEARTBEAT reports this layout.
- MAVProxy, for a generic quadrotor, sends ArduCopter's mode numbers (`mode auto` is DO_SET_MODE param2 =
  3, param3 = 0) and names HEARTBEAT's custom_mode by them. DO_SET_MODE takes those numbers too, where they
  do not collide with PX4's: 6 is ArduCopter's RTL and PX4's OFFBOARD, and PX4's is taken (MAVProxy's
  `rtl` command is MAV_CMD_NAV_RETURN_TO_LAUNCH, which is not ambiguous). No one custom_mode reads right
  in both, so MAVProxy shows this vehicle's modes as numbers; the vehicle says each change in a STATUSTEXT.

SET_MODE carries the whole 32-bit custom mode, so its two layouts never collide (PX4's has the low 16 bits
zero and a main mode above them). docs/modes.md has the table.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from mavdialect import mavlink as ml
from mavdialect.mission_items import whole
from mavdialect.wire import FlightState


class Main(IntEnum):
    """PX4's main modes this vehicle flies (px4_custom_mode.h)."""

    POSCTL = 3
    AUTO = 4
    OFFBOARD = 6


class Sub(IntEnum):
    """PX4's AUTO sub modes this vehicle flies; NONE for a main mode without one."""

    NONE = 0
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class PosctlSub(IntEnum):
    """PX4's POSCTL sub modes this vehicle flies: its Orbit (MAV_CMD_DO_ORBIT) is one."""

    ORBIT = 1


@dataclass(frozen=True)
class Mode:
    """One flight state on the wire: PX4's (main, sub), the name MAVSDK and pymavlink's PX4 table give it,
    the ArduCopter numbers MAVProxy sends for it, and whether a ground station may select it (takeoff and
    orbit are commands, and the ground states follow arming)."""

    state: FlightState
    name: str
    main: Main
    sub: Sub | PosctlSub
    copter: tuple[int, ...] = ()
    selectable: bool = False

    @property
    def custom_mode(self) -> int:
        return int(self.main) << 16 | int(self.sub) << 24


# ArduCopter's numbers (MAVProxy's `mode NAME`): GUIDED 4 and LOITER 5 hold; AUTO 3; LAND 9
TABLE: tuple[Mode, ...] = (
    Mode(FlightState.BOOT, "READY", Main.AUTO, Sub.READY),
    Mode(FlightState.DISARMED, "READY", Main.AUTO, Sub.READY),
    Mode(FlightState.ARMED, "READY", Main.AUTO, Sub.READY),
    Mode(FlightState.TAKEOFF, "TAKEOFF", Main.AUTO, Sub.TAKEOFF),
    Mode(FlightState.HOVER, "LOITER", Main.AUTO, Sub.LOITER, (4, 5), True),
    Mode(FlightState.LAND, "LAND", Main.AUTO, Sub.LAND, (9,), True),
    Mode(FlightState.MISSION, "MISSION", Main.AUTO, Sub.MISSION, (3,), True),
    Mode(FlightState.RTL, "RTL", Main.AUTO, Sub.RTL, (), True),
    Mode(FlightState.OFFBOARD, "OFFBOARD", Main.OFFBOARD, Sub.NONE, (), True),
    Mode(FlightState.ORBIT, "POSCTL", Main.POSCTL, PosctlSub.ORBIT),  # a command: DO_ORBIT
)
BY_STATE = {m.state: m for m in TABLE}
_PX4: dict[tuple[int, int], Mode] = {(m.main, m.sub): m for m in TABLE if m.selectable}
_COPTER = {n: m for m in TABLE for n in m.copter}
# what a person types in our shell, and the names the other clients use for the same state
NAMES: dict[str, FlightState] = {
    **{s.label: s for s in FlightState if BY_STATE[s].selectable},
    "hold": FlightState.HOVER, "loiter": FlightState.HOVER, "guided": FlightState.HOVER,
    "auto": FlightState.MISSION, "return": FlightState.RTL,
}


def custom_mode(state: FlightState) -> int:
    """HEARTBEAT's custom_mode for a flight state."""
    return BY_STATE[state].custom_mode


def state_of(custom: int, base_mode: int, system_status: int) -> FlightState | None:
    """The flight state a HEARTBEAT reports (None: not this table's). The three ground states share PX4's
    READY: the armed flag and MAV_STATE_BOOT tell them apart."""
    if not base_mode & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    key = ((custom >> 16) & 0xFF, (custom >> 24) & 0xFF)
    if custom & 0xFFFF or key not in {(m.main, m.sub) for m in TABLE}:
        return None
    if key == (Main.AUTO, Sub.READY):
        if system_status == ml.MAV_STATE_BOOT:
            return FlightState.BOOT
        return FlightState.ARMED if base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED else FlightState.DISARMED
    return next(m.state for m in TABLE if (m.main, m.sub) == key)


def state_label(hb: Any) -> str:
    """A HEARTBEAT as the flight state's label ("hover", "mission", ...), or its custom mode as a number
    when it is none of this table's."""
    s = state_of(hb.custom_mode, hb.base_mode, hb.system_status)
    return s.label if s is not None else str(hb.custom_mode)


def selected(param2: float, param3: float) -> FlightState | None:
    """The state DO_SET_MODE's custom mode (param2) and sub mode (param3) select, in PX4's layout or as
    ArduCopter's number with sub mode 0; None if neither names a selectable mode."""
    if not (whole(param2) and whole(param3)):
        return None
    key = (int(param2), int(param3))
    if key in _PX4:
        return _PX4[key].state
    if key[1] == 0 and key[0] in _COPTER:
        return _COPTER[key[0]].state
    return None


def selected_by_set_mode(custom: int) -> FlightState | None:
    """The state SET_MODE's 32-bit custom mode selects: PX4's layout, or ArduCopter's number."""
    if custom >= 1 << 16:
        m = _PX4.get(((custom >> 16) & 0xFF, (custom >> 24) & 0xFF)) if not custom & 0xFFFF else None
    else:
        m = _COPTER.get(custom)
    return m.state if m is not None else None


def help_text() -> str:
    """The modes a ground station may select, as a refusal lists them."""
    px4 = ", ".join(f"{m.name} {m.main:d}/{m.sub:d}" for m in TABLE if m.selectable)
    copter = ", ".join(f"{n} {m.state.label}" for m in TABLE for n in m.copter)
    return f"PX4's main/sub mode {px4}; ArduCopter's number {copter}"
