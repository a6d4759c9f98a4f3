"""A mission item as MISSION_ITEM_INT carries it, and where it is: what the vehicle keeps and flies, and
what the ground station loads from a plan file, uploads, downloads and reports on.

Positions go through the home origin (mavdialect.geo). The altitude is above mean sea level in the GLOBAL
frames, above home in the relative ones and in the terrain ones (the sim's ground is flat at home's
height), and down in LOCAL_NED, whose x and y MISSION_ITEM_INT carries as metres * 1e4.
"""

from __future__ import annotations

import math
import struct
from typing import Any, NamedTuple

from mavdialect import geo
from mavdialect import mavlink as ml

MISSION, FENCE, RALLY = ml.MAV_MISSION_TYPE_MISSION, ml.MAV_MISSION_TYPE_FENCE, ml.MAV_MISSION_TYPE_RALLY
TYPES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

# frames an item's position may be in: True where its altitude is above mean sea level; the terrain frames'
# altitude is above the sim's flat ground, which is at home's height
GLOBAL_FRAMES = {ml.MAV_FRAME_GLOBAL: True, ml.MAV_FRAME_GLOBAL_INT: True,
                 ml.MAV_FRAME_GLOBAL_RELATIVE_ALT: False, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: False,
                 ml.MAV_FRAME_GLOBAL_TERRAIN_ALT: False, ml.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: False}
POSITION_FRAMES = frozenset((*GLOBAL_FRAMES, ml.MAV_FRAME_LOCAL_NED))
ANY_FRAME = frozenset((*POSITION_FRAMES, ml.MAV_FRAME_MISSION))
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT's x and y in a local frame: metres * 1e4
INT32_MAX = (1 << 31) - 1
# how far from its zero a coordinate in metres (a local frame's x, y and down, an altitude in any frame)
# may be and still be a place: where the sim calls an aircraft lost (docs/envelope.md), kilometres past the
# aircraft's reach and ceiling and the highest home origin. Past it an item is refused as it comes; what
# is flown to is held to the envelope's own limits after that
COORD_LIMIT_M = 50_000.0


class Item(NamedTuple):
    """A mission item as MISSION_ITEM_INT carries it, without its sequence number and type."""

    frame: int
    command: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_message(cls, m: Any) -> Item:
        """From MISSION_ITEM_INT, or from MISSION_ITEM (its float latitude and longitude in degE7, a local
        position in metres * 1e4, as MISSION_ITEM_INT has them)."""
        if m.get_type() == "MISSION_ITEM_INT":
            x, y = int(m.x), int(m.y)
        else:
            k = xy_scale(m.frame)
            x, y = (_int32(v * k) for v in (m.x, m.y))
        return cls(int(m.frame), int(m.command), int(m.autocontinue), _f32(m.param1), _f32(m.param2),
                   _f32(m.param3), _f32(m.param4), x, y, _f32(m.z))

    def int_message(self, seq: int, mtype: int, target: tuple[int, int], current: bool) -> Any:
        return ml.MAVLink_mission_item_int_message(*target, seq, self.frame, self.command, int(current),
                                                   self.autocontinue, self.param1, self.param2, self.param3,
                                                   self.param4, self.x, self.y, self.z, mtype)

    def float_message(self, seq: int, mtype: int, target: tuple[int, int], current: bool) -> Any:
        k = xy_scale(self.frame)
        return ml.MAVLink_mission_item_message(*target, seq, self.frame, self.command, int(current),
                                               self.autocontinue, self.param1, self.param2, self.param3,
                                               self.param4, self.x / k, self.y / k, self.z, mtype)


def whole(v: float) -> bool:
    """A float parameter that carries a whole number (an item index, a count, a message id, a mode):
    finite, without a fraction. One with a fraction is refused, not truncated (DO_SET_MISSION_CURRENT's
    0.5 is no item; truncated, it would be item 0, the takeoff)."""
    return math.isfinite(v) and v == int(v)


def position_refused(item: Item) -> tuple[int, str] | None:
    """The first coordinate of an item's position that is no place (5: x, 6: y, 7: z, as
    MAV_MISSION_INVALID_PARAM5_X .. PARAM7 number them) and why, or None: in a global frame a latitude
    or longitude off the Earth (x = INT32_MAX is 214.7 degrees), in the local one an x or y past
    COORD_LIMIT_M, and in any an altitude not finite or past it."""
    k = xy_scale(item.frame)
    x, y = item.x / k, item.y / k
    if item.frame in GLOBAL_FRAMES:
        if not geo.is_latitude(x):
            return 5, f"latitude {x:.10g} is outside +-{geo.LAT_DEG:g} deg: not a latitude and longitude"
        if not geo.is_longitude(y):
            return 6, f"longitude {y:.10g} is outside +-{geo.LON_DEG:g} deg: not a latitude and longitude"
    else:
        for n, (name, v) in enumerate((("x", x), ("y", y)), start=5):
            if not abs(v) <= COORD_LIMIT_M:
                return n, f"{name} {v:.7g} m is past +-{COORD_LIMIT_M:g} m: not a place"
    if not math.isfinite(item.z):
        return 7, f"altitude {item.z} is not a finite number"
    if abs(item.z) > COORD_LIMIT_M:
        return 7, f"altitude {item.z:g} m is past +-{COORD_LIMIT_M:g} m: not a place"
    return None


def _f32(v: float) -> float:
    return float(struct.unpack(">f", struct.pack(">f", float(v)))[0]) if math.isfinite(v) else float(v)


def xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT's x and y per unit of MISSION_ITEM's: degE7 in a global frame, metres * 1e4 in
    a local one, the number itself in MISSION (a command's own param5 and param6)."""
    return 1e7 if frame in GLOBAL_FRAMES else LOCAL_SCALE if frame == ml.MAV_FRAME_LOCAL_NED else 1.0


def _int32(v: float) -> int:
    """A float x or y as MISSION_ITEM_INT's int32: clipped to its range, INT32_MAX (no value) if not a
    number (a position item is then refused: not a latitude and longitude)."""
    return max(-(1 << 31), min(INT32_MAX, round(v))) if math.isfinite(v) else INT32_MAX


# ---- where an item is
def local_position(item: Item, origin: geo.Origin) -> tuple[float, float, float]:
    """An item's position in local NED (m). Its altitude is above mean sea level (GLOBAL), above home (the
    relative and terrain frames: the sim's ground is flat at home's height) or down (LOCAL_NED)."""
    if item.frame == ml.MAV_FRAME_LOCAL_NED:
        return item.x / LOCAL_SCALE, item.y / LOCAL_SCALE, item.z
    return global_to_ned(origin, item.frame, item.x, item.y, item.z)


def global_to_ned(origin: geo.Origin, frame: int, lat_e7: int, lon_e7: int,
                  alt: float) -> tuple[float, float, float]:
    """A position in one of GLOBAL_FRAMES (degE7, degE7, m) as local NED about the home origin: the
    altitude above mean sea level, or above home (the relative and terrain frames)."""
    n, e, d = geo.to_local(origin, lat_e7 / 1e7, lon_e7 / 1e7, alt)
    return n, e, (d if GLOBAL_FRAMES[frame] else -alt)


def here(item: Item) -> bool:
    """A global item at latitude and longitude 0, 0: "where the aircraft is", as autopilots read it for a
    takeoff, a land or a loiter."""
    return item.frame in GLOBAL_FRAMES and item.x == 0 and item.y == 0
