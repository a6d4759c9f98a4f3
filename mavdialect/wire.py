"""What every end of quadsitl's MAVLink agrees on besides the message definitions: who is who, the flight
states, command results, the telemetry set, the update laws' codes, the setpoint type masks and MAVLink's
magic numbers.

The vehicle (quadsitl-fw), the sim (quadsitl-sim: its bench and its lockstep end), the ground station and
the tests import these; no package writes the numbers again (a few tests spell out the protocol's own
values, as a check). docs/architecture.md has the table.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable
from enum import IntEnum
from importlib import metadata
from pathlib import Path
from typing import NamedTuple

from mavdialect import mavlink as ml


def _release() -> str:
    """pyproject.toml's version: read from the source tree when this module runs from one (so a version
    bumped there holds before any reinstall), else from the installed distribution's metadata."""
    source = Path(__file__).resolve().parents[1] / "pyproject.toml"
    try:
        project = tomllib.loads(source.read_text())["project"]
        if project.get("name") == "quadsitl":
            return str(project["version"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        pass
    try:
        return metadata.version("quadsitl")
    except metadata.PackageNotFoundError:
        return "0+unknown"


# the release, written once (pyproject.toml): every command's --version, AUTOPILOT_VERSION's
# flight_sw_version
VERSION = _release()


def version_word(version: str = VERSION) -> int:
    """A version as AUTOPILOT_VERSION's flight_sw_version packs it: major, minor, patch and the type
    (FIRMWARE_VERSION_TYPE_OFFICIAL, 255) a byte each."""
    parts = [int(p) for p in re.findall(r"\d+", version.split("+")[0])[:3]] + [0, 0, 0]
    return (min(parts[0], 255) << 24 | min(parts[1], 255) << 16 | min(parts[2], 255) << 8
            | int(ml.FIRMWARE_VERSION_TYPE_OFFICIAL))


class Peer(NamedTuple):
    """A MAVLink identity: system and component id."""

    sysid: int
    compid: int


VEHICLE = Peer(1, ml.MAV_COMP_ID_AUTOPILOT1)  # the firmware's vehicle link and its lockstep end
SIM = Peer(1, ml.MAV_COMP_ID_USER1)  # the sim: its bench link and its lockstep end
GCS = Peer(255, ml.MAV_COMP_ID_MISSIONPLANNER)  # the ground station, as MAVProxy and QGC identify
RADIO = Peer(51, ml.MAV_COMP_ID_TELEMETRY_RADIO)  # the AC4490 model's RADIO_STATUS, as SiK radios send it


class FlightState(IntEnum):
    """The vehicle's flight state (the dialect's QS_FLIGHT_STATE). HEARTBEAT reports it through the flight
    mode table, mavdialect.modes."""

    BOOT = ml.QS_FLIGHT_STATE_BOOT
    DISARMED = ml.QS_FLIGHT_STATE_DISARMED
    ARMED = ml.QS_FLIGHT_STATE_ARMED
    TAKEOFF = ml.QS_FLIGHT_STATE_TAKEOFF
    HOVER = ml.QS_FLIGHT_STATE_HOVER
    LAND = ml.QS_FLIGHT_STATE_LAND
    MISSION = ml.QS_FLIGHT_STATE_MISSION
    RTL = ml.QS_FLIGHT_STATE_RTL
    OFFBOARD = ml.QS_FLIGHT_STATE_OFFBOARD
    ORBIT = ml.QS_FLIGHT_STATE_ORBIT

    @property
    def label(self) -> str:
        """The name a person reads and types: "boot", "hover", ..."""
        return self.name.lower()


STATE_LABELS = tuple(s.label for s in FlightState)


class Result(IntEnum):
    """MAV_RESULT, as COMMAND_ACK and QS_SETPOINT_ACK carry it."""

    ACCEPTED = ml.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = ml.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = ml.MAV_RESULT_DENIED
    UNSUPPORTED = ml.MAV_RESULT_UNSUPPORTED
    FAILED = ml.MAV_RESULT_FAILED


def result_name(result: int) -> str:
    """A MAV_RESULT by its name without the prefix ("ACCEPTED", "DENIED", ...), or the number if unknown."""
    e = ml.enums["MAV_RESULT"].get(result)
    return e.name.removeprefix("MAV_RESULT_") if e is not None else str(result)


# the vehicle's telemetry and its default rates, Hz (SET_MESSAGE_INTERVAL changes them)
TELEMETRY_HZ: dict[int, float] = {
    ml.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    ml.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    ml.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    ml.MAVLINK_MSG_ID_RAW_IMU: 10.0,
    ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    ml.MAVLINK_MSG_ID_QS_CMAC_STATUS: 5.0,
    ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 5.0,  # the setpoint held: a GCS's position error
    ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2.0,  # the estimate on a map (the home origin's, mavdialect.geo)
    ml.MAVLINK_MSG_ID_HOME_POSITION: 0.5,  # where a map puts home, and MAVSDK's Telemetry.home()
    ml.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,  # the mission's progress (also sent when it changes)
    # the position fix as a GPS receiver reports it (FIX_TYPE 1; fix type 0, no GPS, with the vision kind)
    ml.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    ml.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,  # the landed state: MAVSDK's in_air (also on change)
}
TELEMETRY = tuple(ml.mavlink_map[mid].msgname for mid in TELEMETRY_HZ)  # by name


# the update laws on the wire, by autopilot's names (QS_ADAPT_LAW: QS_CMAC_STATUS's law,
# MAV_CMD_QS_SET_ADAPT's param1, the CMAC_ADAPT parameter)
ADAPT_CODES = {"alt": ml.QS_ADAPT_LAW_ALTERNATE, "emod": ml.QS_ADAPT_LAW_EMOD}
ADAPT_NAMES = {code: name for name, code in ADAPT_CODES.items()}


# SET_POSITION_TARGET_LOCAL_NED / POSITION_TARGET_LOCAL_NED type_mask: the fields to ignore
POS_IGNORED = (ml.POSITION_TARGET_TYPEMASK_X_IGNORE | ml.POSITION_TARGET_TYPEMASK_Y_IGNORE
               | ml.POSITION_TARGET_TYPEMASK_Z_IGNORE)
VEL_IGNORED = (ml.POSITION_TARGET_TYPEMASK_VX_IGNORE | ml.POSITION_TARGET_TYPEMASK_VY_IGNORE
               | ml.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
ACC_IGNORED = (ml.POSITION_TARGET_TYPEMASK_AX_IGNORE | ml.POSITION_TARGET_TYPEMASK_AY_IGNORE
               | ml.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
YAW_IGNORED = ml.POSITION_TARGET_TYPEMASK_YAW_IGNORE
YAW_RATE_IGNORED = ml.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
MASK_POSITION = VEL_IGNORED | ACC_IGNORED | YAW_IGNORED | YAW_RATE_IGNORED  # 0x0DF8
MASK_POSITION_YAW = MASK_POSITION & ~YAW_IGNORED  # 0x09F8
MASK_VELOCITY = POS_IGNORED | ACC_IGNORED | YAW_IGNORED | YAW_RATE_IGNORED  # 0x0DC7
MASK_POSITION_VELOCITY = ACC_IGNORED | YAW_IGNORED | YAW_RATE_IGNORED  # 0x0DC0

FORCE_DISARM = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM's param2 that disarms in flight


class SendTo:
    """The file-like object a pymavlink encoder writes packed messages to: bytes go to `send`, so the
    protocol code knows nothing of what carries them."""

    def __init__(self, send: Callable[[bytes], None]) -> None:
        self.send = send

    def write(self, buf: bytes) -> None:
        self.send(bytes(buf))


def param_name(pid: str | bytes) -> str:
    """A PARAM_* message's param_id as text, whether pymavlink gave it as str or bytes, without its NUL
    padding."""
    return (pid if isinstance(pid, str) else pid.decode(errors="replace")).rstrip("\0")
