"""Missions, geofences and rally points at the vehicle: the checks each item must pass (answered with a
MAV_MISSION_RESULT), the EEPROM region that keeps the three lists, the fence's zones and what the flight
state machine flies.

The items are kept as they came (mavdialect.mission_items.Item: the fields of MISSION_ITEM_INT, 32 bytes
each), so a download returns what was uploaded; they are converted to the local frame through the home
origin when they are checked and when they are flown. docs/missions.md has the commands, frames and the
EEPROM layout.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from firmware_model.chip.eeprom import Eeprom, crc16_ccitt_false
from mavdialect import geo, ned
from mavdialect import mavlink as ml
from mavdialect.mission_items import (
    ANY_FRAME,
    FENCE,
    GLOBAL_FRAMES,
    MISSION,
    POSITION_FRAMES,
    RALLY,
    TYPES,
    Item,
    here,
    local_position,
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
ACCEPT_RADIUS_M = 0.2  # a waypoint with acceptance radius 0: reached within this of the estimate


# ---- zones of the geofence (the paper frame: x north, y west; the geometry does not mind the mirror)
@dataclass(frozen=True)
class Zone:
    """An inclusion or exclusion circle (centre, radius) or polygon (vertices), local frame, m."""

    inclusion: bool
    vertices: tuple[tuple[float, float], ...]
    radius: float = 0.0  # a circle: vertices holds its centre

    def contains(self, x: float, y: float) -> bool:
        if self.radius > 0.0:
            cx, cy = self.vertices[0]
            return math.hypot(x - cx, y - cy) <= self.radius
        inside, v = False, self.vertices
        for i in range(len(v)):  # even-odd rule
            (x1, y1), (x2, y2) = v[i], v[i - 1]
            if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
                inside = not inside
        return inside


def outside(zones: Sequence[Zone], x: float, y: float) -> str:
    """Why (x, y) is outside the fence's zones ("" when it is not): not in any inclusion zone (when there
    is one), or in an exclusion zone."""
    inc = [z for z in zones if z.inclusion]
    if inc and not any(z.contains(x, y) for z in inc):
        return "outside the fence's inclusion zones"
    if any(z.contains(x, y) for z in zones if not z.inclusion):
        return "inside a fence exclusion zone"
    return ""


def zones(items: Sequence[Item], origin: geo.Origin) -> list[Zone]:
    """The fence items as zones, in the paper frame (checked whole by `check_list` before they are kept)."""
    out: list[Zone] = []
    k = 0
    while k < len(items):
        it = items[k]
        xy = _paper_xy(it, origin)
        if it.command in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            out.append(Zone(it.command == C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, (xy,), float(it.param1)))
            k += 1
        else:
            n = int(it.param1)
            out.append(Zone(it.command == C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            tuple(_paper_xy(v, origin) for v in items[k:k + n])))
            k += n
    return out


def rally_points(items: Sequence[Item], origin: geo.Origin) -> list[tuple[float, float]]:
    return [_paper_xy(it, origin) for it in items]


def _paper_xy(item: Item, origin: geo.Origin) -> tuple[float, float]:
    n, e, _ = local_position(item, origin)
    x, y, _ = ned.from_ned(n, e, 0.0)
    return x, y


# ---- the checks
@dataclass(frozen=True)
class Limits:
    """What an item is checked against: the home origin, the takeoff point (paper frame), FENCE_RADIUS,
    FENCE_ALT_MAX, WPNAV_SPEED, the fence's zones, and the ranges of the project's own commands."""

    origin: geo.Origin
    home: tuple[float, float]
    max_dist_m: float
    max_alt_m: float
    max_speed_mps: float
    zones: tuple[Zone, ...] = ()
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
        if it.frame in GLOBAL_FRAMES and not (abs(it.x) <= 90e7 and abs(it.y) <= 180e7):
            return Refused(ml.MAV_MISSION_INVALID_PARAM5_X, f"{what}: not a latitude and longitude")
        n, e, d = local_position(it, lim.origin)
        x, y, z = ned.from_ned(n, e, d)
        # "here" (latitude and longitude 0) is where the aircraft will be: its height is checked, not where
        if mtype != FENCE and not (here(it) and it.command != C.MAV_CMD_NAV_RALLY_POINT):
            far = math.hypot(x - lim.home[0], y - lim.home[1])
            if far > lim.max_dist_m:
                return Refused(ml.MAV_MISSION_INVALID_PARAM5_X,
                               f"{what}: {far:.1f} m from home, past FENCE_RADIUS {lim.max_dist_m:g} m")
            why = outside(lim.zones, x, y)
            if why:
                return Refused(ml.MAV_MISSION_INVALID_PARAM5_X, f"{what}: {why}")
        if it.command in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TIME) \
                and not 0.0 < z <= lim.max_alt_m:
            return Refused(ml.MAV_MISSION_INVALID_PARAM7,
                           f"{what}: altitude {z:.2f} m above home is outside (0, {lim.max_alt_m:g}] m")
    if it.command == C.MAV_CMD_NAV_TAKEOFF:
        z = -local_position(it, lim.origin)[2]
        if not 0.0 < z <= lim.max_alt_m:
            return Refused(ml.MAV_MISSION_INVALID_PARAM7,
                           f"{what}: altitude {z:.2f} m above home is outside (0, {lim.max_alt_m:g}] m")
    return None


def _bad_param(it: Item, lim: Limits) -> tuple[int, str] | None:
    """The first parameter (1-7) an item's command cannot take, and why."""
    p = (it.param1, it.param2, it.param3, it.param4)
    c = it.command
    fin = math.isfinite
    if not fin(it.z) and c in HAS_POSITION | {C.MAV_CMD_NAV_TAKEOFF}:
        return 7, f"altitude {it.z} is not a finite number"
    if c in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME) and not (fin(p[0]) and 0 <= p[0] <= 3600):
        return 1, f"hold time {p[0]} s is outside 0 .. 3600 s"
    if c == C.MAV_CMD_NAV_WAYPOINT and not (fin(p[1]) and 0 <= p[1] <= lim.max_dist_m):
        return 2, f"acceptance radius {p[1]} m is outside 0 .. {lim.max_dist_m:g} m"
    if c in NAV_POSITION | {C.MAV_CMD_NAV_TAKEOFF} and c != C.MAV_CMD_NAV_LOITER_TIME and \
            not (math.isnan(p[3]) or fin(p[3])):
        return 4, f"yaw {p[3]} is neither a number of degrees nor NaN (keep the heading)"
    speed_ok = p[1] in (-1, -2) or (fin(p[1]) and 0 < p[1] <= lim.max_speed_mps)
    if c == C.MAV_CMD_DO_CHANGE_SPEED and not speed_ok:
        return 2, (f"speed {p[1]} m/s is outside (0, WPNAV_SPEED {lim.max_speed_mps:g}] (or -1: unchanged, "
                   "-2: WPNAV_SPEED)")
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
            not (fin(p[0]) and p[0] > 0):
        return 1, f"circle radius {p[0]} m must be a positive number"
    if c in (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION) and \
            not (fin(p[0]) and p[0] == int(p[0]) and 3 <= p[0] <= 255):
        return 1, f"polygon vertex count {p[0]} must be a whole number 3 .. 255"
    return None


def check_list(mtype: int, items: Sequence[Item]) -> Refused | None:
    """What only the whole list shows: a fence polygon's vertices must come as many as each one says."""
    if mtype != FENCE:
        return None
    k = 0
    while k < len(items):
        it = items[k]
        if it.command in (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                          C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = int(it.param1)
            run = items[k:k + n]
            if len(run) != n or any((v.command, v.param1) != (it.command, it.param1) for v in run):
                return Refused(ml.MAV_MISSION_INVALID_PARAM1,
                               f"fence item {k}: a polygon of {n} vertices needs {n} such items in a row")
            k += n
        else:
            k += 1
    return None


# ---- the EEPROM region
MAGIC = b"QSMS"
VERSION = 1
HEADER = struct.Struct(">4sHH")  # magic, version, CRC-16 of both
ENTRY = struct.Struct(">HH")  # a list's count and the CRC-16 of its records
RECORD = struct.Struct(">HBBffffiif")  # command, frame, autocontinue, param1-4, x, y, z: big-endian


class NoSpaceError(ValueError):
    """The three lists would not fit the region together."""


class MissionStore:
    """The mission, fence and rally lists in an EEPROM region: a header, a count and a CRC per list, then
    the lists' 32-byte records one after the other. A change rewrites the region in one EEPROM write (the
    file image is replaced whole, so a crash leaves the old lists or the new ones). A list whose CRC fails
    is dropped and said (`problems`); a region that holds something else is reformatted."""

    def __init__(self, eeprom: Eeprom, base: int, length: int) -> None:
        self.eeprom, self.base, self.length = eeprom, base, length
        self.capacity = (length - HEADER.size - len(TYPES) * ENTRY.size) // RECORD.size
        self.problems: list[str] = []
        self.lists: dict[int, list[Item]] = {t: [] for t in TYPES}
        raw = eeprom.read(base, length)
        head = raw[:HEADER.size]
        if head == _header():
            self._load(raw)
        elif head != bytes([0xFF]) * HEADER.size:
            self.problems.append("EEPROM held no mission store: reformatted, no mission, fence or rally")
            self._write()
        else:
            self._write()  # a fresh EEPROM: formatted

    def _load(self, raw: bytes) -> None:
        off = HEADER.size + len(TYPES) * ENTRY.size
        for k, t in enumerate(TYPES):
            count, crc = ENTRY.unpack_from(raw, HEADER.size + k * ENTRY.size)
            body = raw[off:off + count * RECORD.size]
            if count > self.capacity or len(body) != count * RECORD.size or crc16_ccitt_false(body) != crc:
                self.problems.append(f"EEPROM {TYPES[t]} list fails its check: dropped")
                if count <= self.capacity:
                    off += count * RECORD.size  # the lists after it are where its count says
                continue
            items = []
            for i in range(count):
                cmd, frame, auto, p1, p2, p3, p4, x, y, z = RECORD.unpack_from(body, i * RECORD.size)
                items.append(Item(frame, cmd, auto, p1, p2, p3, p4, x, y, z))
            self.lists[t] = items
            off += count * RECORD.size

    def used(self, besides: int | None = None) -> int:
        return sum(len(v) for t, v in self.lists.items() if t != besides)

    def replace(self, mtype: int, items: Iterable[Item]) -> None:
        new = list(items)
        if len(new) + self.used(besides=mtype) > self.capacity:
            raise NoSpaceError(f"{TYPES[mtype]}: {len(new)} items do not fit: the EEPROM holds "
                               f"{self.capacity} items in all and the other lists use {self.used(mtype)}")
        lists = {**self.lists, mtype: new}
        self._write(lists)  # (an item that cannot be packed leaves the lists as they were)
        self.lists = lists

    def _write(self, lists: dict[int, list[Item]] | None = None) -> None:
        lists = self.lists if lists is None else lists
        entries, bodies = b"", b""
        for t in TYPES:
            body = b"".join(RECORD.pack(it.command, it.frame, it.autocontinue, it.param1, it.param2,
                                        it.param3, it.param4, it.x, it.y, it.z) for it in lists[t])
            entries += ENTRY.pack(len(lists[t]), crc16_ccitt_false(body))
            bodies += body
        data = _header() + entries + bodies
        self.eeprom.write(self.base, data + bytes([0xFF]) * (self.length - len(data)))


def _header() -> bytes:
    body = MAGIC + struct.pack(">H", VERSION)
    return body + struct.pack(">H", crc16_ccitt_false(body))


# ---- what the flight state machine flies
class StepKind(IntEnum):
    WAYPOINT = 1
    LOITER_TIME = 2
    LOITER_UNLIM = 3
    TAKEOFF = 4
    LAND = 5
    RTL = 6
    SPEED = 7
    ACTION = 8  # the update law, learning or the payload release: the vehicle link carries it out


@dataclass(frozen=True)
class Step:
    """A mission item as the flight state machine flies it: paper frame (x north, y west, z up), None where
    the item says "where it is"; the hold time, the acceptance radius, the heading (None: kept), a speed,
    or a command for the vehicle link."""

    kind: StepKind
    x: float | None = None
    y: float | None = None
    z: float | None = None
    hold_s: float = 0.0
    radius_m: float = ACCEPT_RADIUS_M
    heading: float | None = None
    speed: float = 0.0
    action: tuple[int, float, float] = (0, 0.0, 0.0)


_KIND = {C.MAV_CMD_NAV_WAYPOINT: StepKind.WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME: StepKind.LOITER_TIME,
         C.MAV_CMD_NAV_LOITER_UNLIM: StepKind.LOITER_UNLIM, C.MAV_CMD_NAV_TAKEOFF: StepKind.TAKEOFF,
         C.MAV_CMD_NAV_LAND: StepKind.LAND, C.MAV_CMD_NAV_RETURN_TO_LAUNCH: StepKind.RTL,
         C.MAV_CMD_DO_CHANGE_SPEED: StepKind.SPEED, C.MAV_CMD_QS_SET_ADAPT: StepKind.ACTION,
         C.MAV_CMD_QS_SET_LEARNING: StepKind.ACTION, C.MAV_CMD_DO_GRIPPER: StepKind.ACTION}


def to_step(it: Item, origin: geo.Origin) -> Step:
    """A checked mission item (check_item passed) as the flight state machine flies it."""
    kind = _KIND[it.command]
    if kind == StepKind.SPEED:  # -1 keeps the speed (a negative step speed), -2 is WPNAV_SPEED (0)
        return Step(kind, speed=0.0 if it.param2 == -2 else it.param2)
    if kind == StepKind.ACTION:
        return Step(kind, action=(it.command, it.param1, it.param2))
    if kind == StepKind.RTL:
        return Step(kind)
    n, e, d = local_position(it, origin)
    x, y, z = ned.from_ned(n, e, d)
    yaw = it.param4 if kind != StepKind.LOITER_TIME else math.nan
    heading = None if not math.isfinite(yaw) else ned.yaw_from_ned(math.radians(yaw))
    if kind == StepKind.TAKEOFF:
        return Step(kind, z=z, heading=heading)
    at_here = here(it)
    return Step(kind, None if at_here else x, None if at_here else y, None if kind == StepKind.LAND else z,
                hold_s=it.param1 if kind in (StepKind.WAYPOINT, StepKind.LOITER_TIME) else 0.0,
                radius_m=it.param2 if kind == StepKind.WAYPOINT and it.param2 > 0 else ACCEPT_RADIUS_M,
                heading=heading)
