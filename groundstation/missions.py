"""Missions at the ground station: the plan files a person brings (QGroundControl's `.plan` JSON and the
QGC WPL text MAVProxy reads and writes), and the mission protocol's ground-station end over a Link
(upload, download, clear), with the spec's timeouts and retries on wall time.

A `.plan` gives all three lists (mission, geofence, rally points); a WPL file gives the mission. Items
are kept as MISSION_ITEM_INT carries them (mavdialect.mission_items.Item): latitude and longitude in
degE7, a local position in metres * 1e4, so what is uploaded is what a download gives back.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.link import Link
from mavdialect import mavlink as ml
from mavdialect.mission_items import FENCE, GLOBAL_FRAMES, MISSION, RALLY, TYPES, Item, xy_scale

TIMEOUT_S = 1.5  # the mission protocol's recommended timeout before a message is sent again
RETRIES = 5
WPL_HEADER = "QGC WPL 110"
QGC_FIRMWARE_GENERIC = ml.MAV_AUTOPILOT_GENERIC
FENCE_FRAME = ml.MAV_FRAME_GLOBAL  # what QGC writes fence and rally items in
RALLY_FRAME = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT
FLOAT32_MAX = 3.4028234663852886e38


class PlanError(ValueError):
    """A plan file that cannot be read: where, and why."""


@dataclass
class Plan:
    """The lists a plan file gives, by MAV_MISSION_TYPE (a WPL file: the mission only)."""

    lists: dict[int, list[Item]] = field(default_factory=dict)


def _xy(frame: int, a: float, b: float, where: str) -> tuple[int, int]:
    """Params 5 and 6 as MISSION_ITEM_INT's x and y (mission_items.xy_scale)."""
    lat_ok, lon_ok = abs(a) <= 90.0 or math.isnan(a), abs(b) <= 180.0 or math.isnan(b)
    if frame in GLOBAL_FRAMES and not (lat_ok and lon_ok):
        raise PlanError(f"{where}: {a}, {b} is not a latitude and longitude")
    k = xy_scale(frame)
    vals = []
    for v in (a, b):
        if not math.isfinite(v):
            v = 0.0  # QGC writes null (NaN) for an unused latitude and longitude: "where it is"
        if abs(v * k) >= 2**31:
            raise PlanError(f"{where}: param5/6 {v} does not fit MISSION_ITEM_INT")
        vals.append(round(v * k))
    return vals[0], vals[1]


def _f(v: Any, where: str) -> float:
    """A parameter: a float32 number, or null (NaN: unused)."""
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise PlanError(f"{where}: {v!r} is not a number")
    if math.isinf(v) or (math.isfinite(v) and abs(v) > FLOAT32_MAX):
        raise PlanError(f"{where}: {v!r} does not fit a float32")
    return float(v)


def _int(v: Any, lo: int, hi: int, what: str, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or v != int(v) or not lo <= v <= hi:
        raise PlanError(f"{where}: {what} {v!r} is not a whole number {lo} .. {hi}")
    return int(v)


def _item(frame: Any, command: Any, auto: Any, params: Any, where: str) -> Item:
    f = _int(frame, 0, 255, "frame", where)
    c = _int(command, 0, 65535, "command", where)
    a = _int(auto, 0, 1, "autocontinue", where)
    if not isinstance(params, list) or len(params) != 7:
        raise PlanError(f"{where}: params must be 7 numbers (or null), got {params!r}")
    p = [_f(v, where) for v in params]
    x, y = _xy(f, p[4], p[5], where)
    return Item(f, c, a, p[0], p[1], p[2], p[3], x, y, p[6])


def _dict(doc: Any, key: str, where: str) -> dict[str, Any]:
    v = doc.get(key, {}) if isinstance(doc, dict) else None
    if not isinstance(v, dict):
        raise PlanError(f"{where}: {key!r} must be an object, got {v!r}")
    return v


def _list(doc: dict[str, Any], key: str, where: str) -> list[Any]:
    v = doc.get(key, [])
    if not isinstance(v, list):
        raise PlanError(f"{where}: {key!r} must be a list, got {v!r}")
    return v


def _latlon(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) < 2:
        raise PlanError(f"{where}: a position must be [latitude, longitude, ...], got {v!r}")
    return _f(v[0], where), _f(v[1], where)


def load_plan(path: Path) -> Plan:
    """A QGroundControl `.plan` or a QGC WPL file, by its content."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # (a byte-order mark is no part of it)
    except OSError as e:
        raise PlanError(f"cannot read {path}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise PlanError(f"{path}: not a text file") from None
    if text.lstrip().startswith("{"):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise PlanError(f"{path}: not JSON ({e.msg} at line {e.lineno})") from None
        return _qgc_plan(doc, path)
    if text.startswith(WPL_HEADER):
        return Plan({MISSION: _wpl(text, path)})
    raise PlanError(f"{path}: neither a QGroundControl plan (JSON) nor a '{WPL_HEADER}' waypoint file")


def _qgc_plan(doc: Any, path: Path) -> Plan:
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise PlanError(f"{path}: not a QGroundControl plan (fileType is not 'Plan')")
    items: list[Item] = []
    for k, it in enumerate(_list(_dict(doc, "mission", str(path)), "items", f"{path}: mission")):
        where = f"{path}: mission item {k}"
        if not isinstance(it, dict) or it.get("type") != "SimpleItem":
            kind = it.get("complexItemType", it.get("type")) if isinstance(it, dict) else it
            raise PlanError(f"{where}: a {kind!r} item is not supported; save it as simple items")
        if "command" not in it or "frame" not in it or "params" not in it:
            raise PlanError(f"{where}: needs command, frame and params")
        auto = it.get("autoContinue", True)
        items.append(_item(it["frame"], it["command"], int(auto) if isinstance(auto, bool) else auto,
                           it["params"], where))
    fence: list[Item] = []
    geo_fence = _dict(doc, "geoFence", str(path))
    for k, poly in enumerate(_list(geo_fence, "polygons", f"{path}: geoFence")):
        where = f"{path}: fence polygon {k}"
        vertices = _list(poly, "polygon", where) if isinstance(poly, dict) else None
        if vertices is None:
            raise PlanError(f"{where}: must be an object with a 'polygon', got {poly!r}")
        cmd = ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.get("inclusion", True) else \
            ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        for v in vertices:
            lat, lon = _latlon(v, where)
            fence.append(_item(FENCE_FRAME, cmd, 1, [len(vertices), 0, 0, 0, lat, lon, 0], where))
    for k, c in enumerate(_list(geo_fence, "circles", f"{path}: geoFence")):
        where = f"{path}: fence circle {k}"
        circle = _dict(c, "circle", where)
        cmd = ml.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if c.get("inclusion", True) else \
            ml.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        lat, lon = _latlon(circle.get("center"), where)
        fence.append(_item(FENCE_FRAME, cmd, 1, [circle.get("radius"), 0, 0, 0, lat, lon, 0], where))
    rally: list[Item] = []
    for k, p in enumerate(_list(_dict(doc, "rallyPoints", str(path)), "points", f"{path}: rallyPoints")):
        where = f"{path}: rally point {k}"
        if not isinstance(p, list) or len(p) != 3:
            raise PlanError(f"{where}: must be [latitude, longitude, altitude], got {p!r}")
        rally.append(_item(RALLY_FRAME, ml.MAV_CMD_NAV_RALLY_POINT, 1, [0, 0, 0, 0, *p], where))
    # uploaded in this order: the fence and rally points first, so the mission is checked against them
    return Plan({FENCE: fence, RALLY: rally, MISSION: items})


def _wpl(text: str, path: Path) -> list[Item]:
    items: list[Item] = []
    for n, line in enumerate(text.splitlines()[1:], start=2):
        if not line.strip():
            continue
        cols = line.split()
        where = f"{path}: line {n}"
        if len(cols) != 12:
            raise PlanError(f"{where}: expected 12 columns (INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 X Y Z "
                            f"AUTOCONTINUE), got {len(cols)}")
        try:
            seq, frame, command, auto = int(cols[0]), int(cols[2]), int(cols[3]), int(cols[11])
            params = [float(v) for v in cols[4:11]]
        except ValueError:
            raise PlanError(f"{where}: not numbers") from None
        if seq != len(items):
            raise PlanError(f"{where}: item {seq} where {len(items)} was next")
        items.append(_item(frame, command, auto, params, where))
    return items


def wpl_text(items: list[Item]) -> str:
    """The mission as QGC WPL 110, MAVProxy's `wp save` format (latitude and longitude in degrees)."""
    rows = [WPL_HEADER]
    for k, it in enumerate(items):
        k_xy = xy_scale(it.frame)
        vals = [k, int(k == 0), it.frame, it.command, *(f"{p:.9g}" for p in (it.param1, it.param2, it.param3,
                                                                                it.param4)),
                f"{it.x / k_xy:.8f}", f"{it.y / k_xy:.8f}", f"{it.z:.9g}", it.autocontinue]
        rows.append("\t".join(str(v) for v in vals))
    return "\n".join(rows) + "\n"


# ---- the protocol, the ground station's end
@dataclass
class Transfer:
    """An upload's or a download's outcome: MAV_MISSION_RESULT (None: no answer), the items (a download),
    what the vehicle said."""

    result: int | None
    items: list[Item] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.result is not None and int(self.result) == ml.MAV_MISSION_ACCEPTED


def result_name(result: int | None) -> str:
    if result is None:
        return "no answer"
    e = ml.enums["MAV_MISSION_RESULT"].get(result)
    return e.name.removeprefix("MAV_MISSION_") if e is not None else str(result)


class MissionClient:
    """The mission protocol over one Link, to its target."""

    def __init__(self, link: Link, timeout_s: float = TIMEOUT_S, retries: int = RETRIES) -> None:
        self.link, self.timeout_s, self.retries = link, timeout_s, retries

    def _wait(self, want: tuple[str, ...], mtype: int) -> Any:
        end = time.monotonic() + self.timeout_s
        while time.monotonic() < end:
            m = self.link.pump(end - time.monotonic(), list(want))
            if m is not None and getattr(m, "mission_type", mtype) == mtype:
                return m
        return None

    def upload(self, mtype: int, items: list[Item]) -> Transfer:
        """MISSION_COUNT, then each item the vehicle asks for, until its MISSION_ACK; a message not answered
        in the timeout is sent again, `retries` times."""
        t = self.link.target
        n0 = len(self.link.texts)
        last: Any = ml.MAVLink_mission_count_message(t[0], t[1], len(items), mtype)
        tries = 0
        while True:
            self.link.c.mav.send(last)
            m = self._wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), mtype)
            if m is None:
                tries += 1
                if tries > self.retries:
                    return Transfer(None, texts=self.link.carried(n0))
                continue
            if m.get_type() == "MISSION_ACK":
                return Transfer(m.type, texts=self.link.reason() if m.type != ml.MAV_MISSION_ACCEPTED else [])
            if not 0 <= m.seq < len(items):
                continue
            tries = 0
            it = items[m.seq]
            make = it.int_message if m.get_type() == "MISSION_REQUEST_INT" else it.float_message
            last = make(m.seq, mtype, t, current=m.seq == 0)

    def download(self, mtype: int) -> Transfer:
        """MISSION_REQUEST_LIST, MISSION_REQUEST_INT for each item, then our MISSION_ACK."""
        t = self.link.target
        n0 = len(self.link.texts)
        count = None
        for _ in range(self.retries + 1):
            self.link.c.mav.mission_request_list_send(t[0], t[1], mtype)
            m = self._wait(("MISSION_COUNT", "MISSION_ACK"), mtype)
            if m is not None and m.get_type() == "MISSION_ACK":
                return Transfer(m.type, texts=self.link.reason())
            if m is not None:
                count = m.count
                break
        if count is None:
            return Transfer(None, texts=self.link.carried(n0))
        items: list[Item] = []
        while len(items) < count:
            for _ in range(self.retries + 1):
                self.link.c.mav.mission_request_int_send(t[0], t[1], len(items), mtype)
                m = self._wait(("MISSION_ITEM_INT", "MISSION_ACK"), mtype)
                if m is not None and m.get_type() == "MISSION_ACK":
                    return Transfer(m.type, items, self.link.reason())
                if m is not None and m.seq == len(items):
                    items.append(Item.from_message(m))
                    break
            else:
                return Transfer(None, items, self.link.carried(n0))
        self.link.c.mav.mission_ack_send(t[0], t[1], ml.MAV_MISSION_ACCEPTED, mtype)
        return Transfer(ml.MAV_MISSION_ACCEPTED, items)

    def clear(self, mtype: int) -> Transfer:
        t = self.link.target
        for _ in range(self.retries + 1):
            self.link.c.mav.mission_clear_all_send(t[0], t[1], mtype)
            m = self._wait(("MISSION_ACK",), mtype)
            if m is not None:
                return Transfer(m.type, texts=self.link.reason() if m.type != ml.MAV_MISSION_ACCEPTED else [])
        return Transfer(None)


__all__ = ["FENCE", "MISSION", "RALLY", "TYPES", "MissionClient", "Plan", "PlanError", "Transfer",
           "load_plan", "result_name", "wpl_text"]
