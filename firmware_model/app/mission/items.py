"""The mission, fence and rally items at the vehicle: which commands each list takes and the checks each
item must pass, answered with a MAV_MISSION_RESULT.

The items are kept as they came (mavdialect.mission_items.Item: the fields of MISSION_ITEM_INT, 32 bytes
each), so a download returns what was uploaded; they are converted to the local frame through the home
origin when they are checked and when they are flown. docs/missions.md has the commands and frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from firmware_model.app.mission.fence import POLYGON_COMMANDS, Zone, outside, vertex_count, zone_runs
from mavdialect import geo, ned
from mavdialect import mavlink as ml
from mavdialect.mission_items import (
    ANY_FRAME,
    FENCE,
    MISSION,
    POSITION_FRAMES,
    RALLY,
    TYPES,
    Item,
    here,
    local_position,
    position_refused,
    whole,
)

C = ml  # the command numbers, by their MAVLink names
NAV_POSITION = frozenset((C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TIME,
                          C.MAV_CMD_NAV_LAND))
MISSION_COMMANDS = frozenset((*NAV_POSITION, C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                              C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_CMD_QS_SET_ADAPT, C.MAV_CMD_QS_SET_LEARNING,
                              C.MAV_CMD_DO_GRIPPER))
FENCE_COMMANDS = frozenset((C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION))
RALLY_COMMANDS = frozenset((C.MAV_CMD_NAV_RALLY_POINT,))
COMMANDS = {MISSION: MISSION_COMMANDS, FENCE: FENCE_COMMANDS, RALLY: RALLY_COMMANDS}
# the commands that take a position (the others are flown where the aircraft is, or take none)
HAS_POSITION = NAV_POSITION | FENCE_COMMANDS | RALLY_COMMANDS
TURN_DEG = math.degrees(ned.TURN_RAD)  # a mission item's yaw (param4) is in degrees


@dataclass(frozen=True)
class Limits:
    """What an item is checked against: the home origin, the takeoff point (paper frame), FENCE_RADIUS,
    FENCE_ALT_MAX, whether they are kept to (FENCE_ENABLE), the fence's zones (none with the fence off),
    and the ranges of the project's own commands."""

    origin: geo.Origin
    home: tuple[float, float]
    max_dist_m: float
    max_alt_m: float
    fence: bool = True
    zones: tuple[Zone, ...] = ()
    reach_m: float = math.inf  # fence or none, no further from home (the flight's REACH_M)
    ceiling_m: float = math.inf  # nor higher above it (CEILING_M)
    nu_range: tuple[float, float] = (0.0, 1000.0)
    laws: tuple[float, ...] = (0.0, 1.0)


class Refused(NamedTuple):
    result: int  # MAV_MISSION_RESULT
    text: str


def check_item(mtype: int, seq: int, it: Item, lim: Limits) -> Refused | None:
    """Why item `seq` of list `mtype` cannot be kept (its MAV_MISSION_RESULT and the reason), or None."""
    name = ml.enums["MAV_CMD"].get(it.command)
    what = f"{TYPES[mtype]} item {seq} ({name.name.removeprefix('MAV_CMD_') if name else it.command})"
    if it.command not in COMMANDS[mtype]:
        return Refused(ml.MAV_MISSION_UNSUPPORTED, f"{what}: not a {TYPES[mtype]} command this vehicle flies")
    positioned = it.command in HAS_POSITION or it.command == C.MAV_CMD_NAV_TAKEOFF
    if it.frame not in (POSITION_FRAMES if positioned else ANY_FRAME):
        return Refused(ml.MAV_MISSION_UNSUPPORTED_FRAME, f"{what}: frame {it.frame} is not taken")
    bad = _bad_param(it, lim)
    if bad is not None:
        k, why = bad
        return Refused(ml.MAV_MISSION_INVALID_PARAM1 + k - 1, f"{what}: {why}")
    if it.command in HAS_POSITION:
        n, e, d = local_position(it, lim.origin)
        x, y, z = ned.from_ned(n, e, d)
        # "here" (latitude and longitude 0) is where the aircraft will be: its height is checked, not where
        if mtype != FENCE and not (here(it) and it.command != C.MAV_CMD_NAV_RALLY_POINT):
            far = math.hypot(x - lim.home[0], y - lim.home[1])
            if far > lim.reach_m:
                return Refused(ml.MAV_MISSION_INVALID_PARAM5_X,
                               f"{what}: {far:.1f} m from home, past the aircraft's reach {lim.reach_m:g} m")
            if lim.fence and far > lim.max_dist_m:
                return Refused(ml.MAV_MISSION_INVALID_PARAM5_X,
                               f"{what}: {far:.1f} m from home, past FENCE_RADIUS {lim.max_dist_m:g} m")
            why = outside(lim.zones, x, y)
            if why:
                return Refused(ml.MAV_MISSION_INVALID_PARAM5_X, f"{what}: {why}")
        if it.command in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TIME) \
                and (why := _altitude(z, lim)):
            return Refused(ml.MAV_MISSION_INVALID_PARAM7, f"{what}: {why}")
    if it.command == C.MAV_CMD_NAV_TAKEOFF and (why := _altitude(-local_position(it, lim.origin)[2], lim)):
        return Refused(ml.MAV_MISSION_INVALID_PARAM7, f"{what}: {why}")
    return None


def _altitude(z: float, lim: Limits) -> str:
    """Why an item's height above home is not flown to ("" if it is): not above home, above the
    aircraft's ceiling, or with the fence on above FENCE_ALT_MAX."""
    if lim.fence and not 0.0 < z <= lim.max_alt_m:
        return f"altitude {z:.2f} m above home is outside (0, {lim.max_alt_m:g}] m"
    if not z > 0.0:
        return f"altitude {z:.2f} m above home is not above the ground"
    if z > lim.ceiling_m:
        return f"altitude {z:.2f} m above home is above the aircraft's ceiling, {lim.ceiling_m:g} m"
    return ""


def _bad_param(it: Item, lim: Limits) -> tuple[int, str] | None:
    """The first parameter (1-7) an item's command cannot take, and why."""
    p = (it.param1, it.param2, it.param3, it.param4)
    c = it.command
    fin = math.isfinite
    if c in HAS_POSITION | {C.MAV_CMD_NAV_TAKEOFF} and (bad := position_refused(it)):
        return bad  # a takeoff's too: flown where the aircraft is, it is still kept and downloaded
    if c in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME) and not (fin(p[0]) and 0 <= p[0] <= 3600):
        return 1, f"hold time {p[0]} s is outside 0 .. 3600 s"
    if c == C.MAV_CMD_NAV_WAYPOINT and not (fin(p[1]) and 0 <= p[1] <= lim.max_dist_m):
        return 2, f"acceptance radius {p[1]} m is outside 0 .. {lim.max_dist_m:g} m"
    if c in NAV_POSITION | {C.MAV_CMD_NAV_TAKEOFF} and c != C.MAV_CMD_NAV_LOITER_TIME and \
            not (math.isnan(p[3]) or ned.is_yaw(p[3], TURN_DEG)):
        return 4, f"yaw {p[3]} is neither a heading within +-{TURN_DEG:g} deg nor NaN (keep the heading)"
    speed_ok = p[1] in (-1, -2) or (fin(p[1]) and 0 < p[1])
    if c == C.MAV_CMD_DO_CHANGE_SPEED and not speed_ok:  # (above the airframe's top it is flown at the top)
        return 2, f"speed {p[1]} m/s is not a positive number of m/s (or -1: unchanged, -2: WPNAV_SPEED)"
    if c == C.MAV_CMD_QS_SET_ADAPT:
        if p[0] not in lim.laws:
            return 1, f"update law {p[0]} is not 0 (alternate weights) or 1 (e-modification)"
        if not (math.isnan(p[1]) or lim.nu_range[0] <= p[1] <= lim.nu_range[1]):
            return 2, f"nu {p[1]} is outside {lim.nu_range[0]:g} .. {lim.nu_range[1]:g} (NaN: unchanged)"
    if c == C.MAV_CMD_QS_SET_LEARNING and p[0] not in (0.0, 1.0):
        return 1, f"learning {p[0]} is not 0 (frozen) or 1 (learning)"
    if c == C.MAV_CMD_DO_GRIPPER:
        if p[0] not in (0.0, 1.0):
            return 1, f"gripper {p[0]}: this aircraft has one payload release (1)"
        if p[1] not in (C.GRIPPER_ACTION_RELEASE, C.GRIPPER_ACTION_GRAB):
            return 2, f"gripper action {p[1]} is not 0 (release) or 1 (grab)"
    if c in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION) and \
            not (fin(p[0]) and p[0] >= 0):  # 0: no circle (kept as sent, no zone: `fence.zones`)
        return 1, f"circle radius {p[0]} m must be a number of metres, 0 or more (0: no circle)"
    if c in POLYGON_COMMANDS and not (whole(p[0]) and 3 <= p[0] <= 255):
        return 1, f"polygon vertex count {p[0]} must be a whole number 3 .. 255"
    return None


def check_list(mtype: int, items: Sequence[Item]) -> Refused | None:
    """What only the whole list shows: a fence polygon's vertices must come as many as each one says."""
    if mtype != FENCE:
        return None
    for k, m in zone_runs(items):
        bad = _zone_refused(k, items[k], m)
        if bad is not None:
            return bad
    return None


def _zone_refused(seq: int, first: Item, m: int) -> Refused | None:
    """Why the fence zone of `m` items from item `seq` cannot stand (`fence.zone_runs` cut it), or None."""
    if first.command in POLYGON_COMMANDS and m != vertex_count(first):
        n = f"{first.param1:g}"
        return Refused(ml.MAV_MISSION_INVALID_PARAM1,
                       f"fence item {seq}: a polygon of {n} vertices needs {n} such items in a row")
    return None


# the item's field a MAV_MISSION_RESULT refuses
FIELDS = {ml.MAV_MISSION_UNSUPPORTED: "command", ml.MAV_MISSION_UNSUPPORTED_FRAME: "frame",
          ml.MAV_MISSION_INVALID_PARAM1: "param1", ml.MAV_MISSION_INVALID_PARAM2: "param2",
          ml.MAV_MISSION_INVALID_PARAM3: "param3", ml.MAV_MISSION_INVALID_PARAM4: "param4",
          ml.MAV_MISSION_INVALID_PARAM5_X: "x", ml.MAV_MISSION_INVALID_PARAM6_Y: "y",
          ml.MAV_MISSION_INVALID_PARAM7: "z"}


@dataclass(frozen=True)
class Dropped:
    """Items a stored list could not keep: the list, their indices as stored, the refusal an upload of
    them would have had (its MAV_MISSION_RESULT names the field)."""

    mtype: int
    indices: tuple[int, ...]
    refused: Refused

    @property
    def field(self) -> str:
        return FIELDS.get(self.refused.result, "item")

    def said(self) -> str:
        which = "" if len(self.indices) == 1 else f"items {', '.join(map(str, self.indices))} "
        return f"EEPROM {self.refused.text} ({self.field}): {which}dropped"


def usable(mtype: int, items: Sequence[Item], lim: Limits) -> tuple[list[Item], list[Dropped]]:
    """What of a list read back can be flown: each item checked as an upload checks it (`check_item`),
    and each fence zone as a whole (`check_list`'s cut and rule): a polygon with any vertex refused, or
    cut short, goes whole, the other zones stay. What passes is kept in its order, numbered again from 0;
    what does not is returned, named by its index as stored."""
    runs = zone_runs(items) if mtype == FENCE else [(k, 1) for k in range(len(items))]
    kept: list[Item] = []
    dropped: list[Dropped] = []
    for k, m in runs:
        run = items[k:k + m]
        bad = next((r for seq, it in enumerate(run, k) if (r := check_item(mtype, seq, it, lim)) is not None),
                   None) or _zone_refused(k, items[k], m)
        if bad is None:
            kept += run
        else:
            dropped.append(Dropped(mtype, tuple(range(k, k + m)), bad))
    return kept, dropped
