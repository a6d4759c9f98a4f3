"""The geofence's zones and the rally points at the vehicle, in the paper frame (x north, y west; the
geometry does not mind the mirror): the fence items as inclusion and exclusion zones, what is outside
them, and whether a straight way leaves them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from mavdialect import geo, ned
from mavdialect import mavlink as ml
from mavdialect.mission_items import Item, local_position, whole

C = ml  # the command numbers, by their MAVLink names
ZONE_STEP_M = 0.1  # a straight way is checked against the fence's zones every this far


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


def crossing(zones: Sequence[Zone], x0: float, y0: float, x: float, y: float) -> str:
    """Why the straight way from (x0, y0) to (x, y) leaves the fence's zones ("" if it does not), checked
    every ZONE_STEP_M between its ends."""
    if not zones:
        return ""
    n = max(1, math.ceil(math.hypot(x - x0, y - y0) / ZONE_STEP_M))
    for k in range(1, n):
        why = outside(zones, x0 + (x - x0) * k / n, y0 + (y - y0) * k / n)
        if why:
            return why
    return ""


POLYGON_COMMANDS = frozenset((C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                              C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION))


def vertex_count(it: Item) -> int:
    """The vertex count a polygon's vertex says (param1), 0 if it is not a whole number above 0."""
    p = it.param1
    return int(p) if whole(p) and p > 0 else 0


def zone_runs(items: Sequence[Item]) -> list[tuple[int, int]]:
    """The fence list cut into its zones, each as its first index and its number of items: a circle (or
    any other item) is one item, a polygon its vertices in a row that say the same (command and count),
    at most as many as the count says (all of them if it says no whole number). Each run is at least one
    item long, so no count (0, NaN) stalls the cut; a polygon whose run is not as long as its count
    cannot stand (`items.check_list`)."""
    out: list[tuple[int, int]] = []
    k = 0
    while k < len(items):
        it, m = items[k], 1
        if it.command in POLYGON_COMMANDS:
            n = vertex_count(it) or len(items)
            while m < n and k + m < len(items) and _same_polygon(it, items[k + m]):
                m += 1
        out.append((k, m))
        k += m
    return out


def _same_polygon(a: Item, b: Item) -> bool:
    both_nan = math.isnan(a.param1) and math.isnan(b.param1)
    return b.command == a.command and (b.param1 == a.param1 or both_nan)


def zones(items: Sequence[Item], origin: geo.Origin) -> list[Zone]:
    """The fence items as zones, in the paper frame (checked whole by `check_list` before they are kept);
    a circle of radius 0 is none (kept as sent, so a download gives it back), and so is a polygon cut
    short or of fewer than 3 vertices (which `check_list` never lets in)."""
    out: list[Zone] = []
    for k, m in zone_runs(items):
        it = items[k]
        if it.command in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            if it.param1 > 0.0:  # radius 0 is no circle: what MAVSDK's geofence example sends for none
                out.append(Zone(it.command == C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, (_paper_xy(it, origin),),
                                float(it.param1)))
        elif it.command in POLYGON_COMMANDS and m == vertex_count(it) >= 3:
            out.append(Zone(it.command == C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            tuple(_paper_xy(v, origin) for v in items[k:k + m])))
    return out


def rally_points(items: Sequence[Item], origin: geo.Origin) -> list[tuple[float, float]]:
    return [_paper_xy(it, origin) for it in items]


def _paper_xy(item: Item, origin: geo.Origin) -> tuple[float, float]:
    """An item's horizontal position in the paper frame, through the home origin."""
    n, e, _ = local_position(item, origin)
    x, y, _ = ned.from_ned(n, e, 0.0)
    return x, y
