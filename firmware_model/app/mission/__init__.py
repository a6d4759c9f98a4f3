"""Missions, geofences and rally points at the vehicle: the items and the checks each must pass
(`items`), the fence's zones and the rally points (`fence`), the EEPROM region that keeps the three lists
(`store`), a mission item as the flight state machine flies it (`steps`) and the mission flown item by
item (`execution`). The MAVLink mission protocol is `firmware_model.app.link.mission_protocol`;
docs/missions.md has the commands, frames and the EEPROM layout."""

from firmware_model.app.mission.execution import STILL_MPS, MissionRun, Outcome, Pilot, Progress
from firmware_model.app.mission.fence import (
    POLYGON_COMMANDS,
    ZONE_STEP_M,
    Zone,
    crossing,
    outside,
    rally_points,
    zone_runs,
    zones,
)
from firmware_model.app.mission.items import (
    COMMANDS,
    FENCE_COMMANDS,
    FIELDS,
    HAS_POSITION,
    MISSION_COMMANDS,
    NAV_POSITION,
    RALLY_COMMANDS,
    Dropped,
    Limits,
    Refused,
    check_item,
    check_list,
    usable,
)
from firmware_model.app.mission.steps import ACCEPT_RADIUS_M, Step, StepKind, to_step
from firmware_model.app.mission.store import MissionStore, NoSpaceError

__all__ = [
    "ACCEPT_RADIUS_M",
    "COMMANDS",
    "FENCE_COMMANDS",
    "FIELDS",
    "HAS_POSITION",
    "MISSION_COMMANDS",
    "NAV_POSITION",
    "POLYGON_COMMANDS",
    "RALLY_COMMANDS",
    "STILL_MPS",
    "ZONE_STEP_M",
    "Dropped",
    "Limits",
    "MissionRun",
    "MissionStore",
    "NoSpaceError",
    "Outcome",
    "Pilot",
    "Progress",
    "Refused",
    "Step",
    "StepKind",
    "Zone",
    "check_item",
    "check_list",
    "crossing",
    "outside",
    "rally_points",
    "to_step",
    "usable",
    "zone_runs",
    "zones",
]
