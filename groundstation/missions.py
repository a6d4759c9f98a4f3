"""Missions at the ground station: the plan files a person brings (QGroundControl's `.plan` JSON and the
QGC WPL text MAVProxy reads and writes), and the mission protocol's ground-station end over a Link
(upload, download, clear), with the spec's timeouts and retries on wall time.

A `.plan` gives all three lists (mission, geofence, rally points); a WPL file gives the mission. Items
are kept as MISSION_ITEM_INT carries them (mavdialect.mission_items.Item): latitude and longitude in
degE7, a local position in metres * 1e4, so what is uploaded is what a download gives back. A file is
read within groundstation.files' bounds, no deeper than MAX_DEPTH in JSON and to at most MAX_ITEMS
items; every value is checked against its MISSION_ITEM_INT field, so a file that cannot be flown is a
PlanError naming the file, the item or line, and the field.
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.files import FileError, read_text
from groundstation.link import Link
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.mission_items import FENCE, GLOBAL_FRAMES, MISSION, RALLY, TYPES, Item, xy_scale

TIMEOUT_S = 1.5  # the mission protocol's recommended timeout before a message is sent again
RETRIES = 5
WPL_HEADER = "QGC WPL 110"
QGC_FIRMWARE_GENERIC = ml.MAV_AUTOPILOT_GENERIC
FENCE_FRAME = ml.MAV_FRAME_GLOBAL  # what QGC writes fence and rally items in
RALLY_FRAME = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT
FLOAT32_MAX = 3.4028234663852886e38
# A plan's items in all: the ground station's own bound, far above what this vehicle's EEPROM keeps for
# the three lists together (the firmware's mission store says; a test holds the two apart) and below
# MISSION_COUNT's uint16, so no file makes a list the protocol cannot carry.
MAX_ITEMS = 1000
MAX_DEPTH = 32  # JSON nesting: a QGroundControl plan nests 6 deep
_JSON_TOKEN = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"|[\[\]{}]')  # a string (skipped) or a bracket
FRAMES = ml.enums["MAV_FRAME"]
COMMANDS = ml.enums["MAV_CMD"]


class PlanError(ValueError):
    """A plan file that cannot be read: where, and why."""


@dataclass
class Plan:
    """The lists a plan file gives, by MAV_MISSION_TYPE (a WPL file: the mission only)."""

    lists: dict[int, list[Item]] = field(default_factory=dict)


def _xy(frame: int, a: float, b: float, where: str) -> tuple[int, int]:
    """Params 5 and 6 as MISSION_ITEM_INT's x and y (mission_items.xy_scale)."""
    lat_ok, lon_ok = geo.is_latitude(a) or math.isnan(a), geo.is_longitude(b) or math.isnan(b)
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
    """A parameter: a float32 number, or null (NaN: unused). (An int is compared before it is converted:
    a JSON integer of 400 digits does not fit a float.)"""
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise PlanError(f"{where}: {v!r} is not a number")
    if not (isinstance(v, float) and math.isnan(v)) and not abs(v) <= FLOAT32_MAX:
        raise PlanError(f"{where}: {v!r} does not fit a float32")
    return float(v)


def _int(v: Any, lo: int, hi: int, what: str, where: str) -> int:
    """A whole number in its field's range (NaN and the infinities are not)."""
    whole = isinstance(v, int) or (isinstance(v, float) and math.isfinite(v) and v.is_integer())
    if isinstance(v, bool) or not whole or not lo <= v <= hi:
        raise PlanError(f"{where}: {what} {v!r} is not a whole number {lo} .. {hi}")
    return int(v)


def _item(frame: Any, command: Any, auto: Any, params: Any, where: str) -> Item:
    """An item from a file's values, each held to its MISSION_ITEM_INT field; the frame and the command
    must be the dialect's (whether this vehicle flies them is the vehicle's to say)."""
    f = _int(frame, 0, 255, "frame", where)
    if f not in FRAMES:
        raise PlanError(f"{where}: frame {f} is not a MAV_FRAME")
    c = _int(command, 0, 65535, "command", where)
    if c not in COMMANDS:
        raise PlanError(f"{where}: command {c} is not a MAV_CMD")
    a = _int(auto, 0, 1, "autocontinue", where)
    if not isinstance(params, list) or len(params) != 7:
        raise PlanError(f"{where}: params must be 7 numbers (or null), got {params!r}")
    p = [_f(v, f"{where}: param{k}") for k, v in enumerate(params, 1)]
    x, y = _xy(f, p[4], p[5], where)
    return Item(f, c, a, p[0], p[1], p[2], p[3], x, y, p[6])


def _room(n: int, had: int, where: str) -> None:
    """Refuse a list that would take the plan past MAX_ITEMS, before its items are made."""
    if had + n > MAX_ITEMS:
        raise PlanError(f"{where}: more than {MAX_ITEMS} items in the plan (no vehicle this ground station "
                        f"flies holds that many)")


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


def _too_deep(text: str, limit: int) -> int | None:
    """The line where JSON text nests deeper than `limit` (None if it does not): scanned before json.loads,
    whose recursion a file nested 100,000 deep would exhaust."""
    depth = 0
    for m in _JSON_TOKEN.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > limit:
                return text.count("\n", 0, m.start()) + 1
        elif c in "]}":
            depth -= 1
    return None


def load_plan(path: Path) -> Plan:
    """A QGroundControl `.plan` or a QGC WPL file, by its content."""
    try:
        text = read_text(path, "a plan")
    except FileError as e:
        raise PlanError(str(e)) from None
    if text.lstrip().startswith("{"):
        line = _too_deep(text, MAX_DEPTH)
        if line is not None:
            raise PlanError(f"{path}: line {line}: JSON nested more than {MAX_DEPTH} deep (a plan nests 6)")
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise PlanError(f"{path}: not JSON ({e.msg} at line {e.lineno})") from None
        except ValueError as e:  # an integer of more digits than Python converts
            raise PlanError(f"{path}: not JSON that can be read: {e}") from None
        return _qgc_plan(doc, path)
    if text.startswith(WPL_HEADER):
        return Plan({MISSION: _wpl(text, path)})
    raise PlanError(f"{path}: neither a QGroundControl plan (JSON) nor a '{WPL_HEADER}' waypoint file")


def _qgc_plan(doc: Any, path: Path) -> Plan:
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise PlanError(f"{path}: not a QGroundControl plan (fileType is not 'Plan')")
    items: list[Item] = []
    raw_items = _list(_dict(doc, "mission", str(path)), "items", f"{path}: mission")
    _room(len(raw_items), 0, f"{path}: mission")
    for k, it in enumerate(raw_items):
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
        _room(len(vertices), len(items) + len(fence), where)
        for v in vertices:
            lat, lon = _latlon(v, where)
            fence.append(_item(FENCE_FRAME, cmd, 1, [len(vertices), 0, 0, 0, lat, lon, 0], where))
    for k, c in enumerate(_list(geo_fence, "circles", f"{path}: geoFence")):
        where = f"{path}: fence circle {k}"
        _room(1, len(items) + len(fence), where)
        circle = _dict(c, "circle", where)
        cmd = ml.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if c.get("inclusion", True) else \
            ml.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        lat, lon = _latlon(circle.get("center"), where)
        fence.append(_item(FENCE_FRAME, cmd, 1, [circle.get("radius"), 0, 0, 0, lat, lon, 0], where))
    rally: list[Item] = []
    points = _list(_dict(doc, "rallyPoints", str(path)), "points", f"{path}: rallyPoints")
    _room(len(points), len(items) + len(fence), f"{path}: rallyPoints")
    for k, p in enumerate(points):
        where = f"{path}: rally point {k}"
        if not isinstance(p, list) or len(p) != 3:
            raise PlanError(f"{where}: must be [latitude, longitude, altitude], got {p!r}")
        rally.append(_item(RALLY_FRAME, ml.MAV_CMD_NAV_RALLY_POINT, 1, [0, 0, 0, 0, *p], where))
    # uploaded in this order: the fence and rally points first, so the mission is checked against them
    return Plan({FENCE: fence, RALLY: rally, MISSION: items})


WPL_COLUMNS = ("INDEX", "CURRENT", "FRAME", "COMMAND", "P1", "P2", "P3", "P4", "X", "Y", "Z", "AUTOCONTINUE")
_WPL_INTS = frozenset((0, 1, 2, 3, 11))


def _wpl(text: str, path: Path) -> list[Item]:
    items: list[Item] = []
    for n, line in enumerate(text.splitlines()[1:], start=2):
        if not line.strip():
            continue
        cols = line.split()
        where = f"{path}: line {n}"
        if len(cols) != len(WPL_COLUMNS):
            raise PlanError(f"{where}: expected 12 columns ({' '.join(WPL_COLUMNS)}), got {len(cols)}")
        vals: list[float] = []
        for k, v in enumerate(cols):
            try:
                vals.append(int(v) if k in _WPL_INTS else float(v))
            except ValueError:
                kind = "a whole number" if k in _WPL_INTS else "a number"
                raise PlanError(f"{where}: not numbers: {WPL_COLUMNS[k]} {v[:20]!r} is not {kind}") from None
        seq = int(vals[0])
        if seq != len(items):
            raise PlanError(f"{where}: item {seq} where {len(items)} was next")
        _room(1, len(items), where)
        _int(vals[1], 0, 1, "CURRENT", where)
        items.append(_item(int(vals[2]), int(vals[3]), int(vals[11]), vals[4:11], where))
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


@dataclass
class PlanUpload:
    """A plan's upload, all or nothing: the lists the vehicle took, in order (type, items); the one it
    refused and its answer (or the download before the upload that failed: `before`); and, after a
    refusal, the lists taken that were put back as the vehicle held them, and those that could not be."""

    sent: list[tuple[int, int]] = field(default_factory=list)
    refused: int | None = None
    answer: Transfer | None = None
    before: bool = False  # the refusal is of a download before any upload: nothing went up
    restored: list[int] = field(default_factory=list)
    not_restored: list[tuple[int, Transfer]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.refused is None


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

    def upload_plan(self, plan: Plan) -> PlanUpload:
        """The plan's lists in their order, all or nothing. Each list but the last is downloaded first:
        if the vehicle refuses a later one, those that went up before it are uploaded back as the vehicle
        held them (a download that fails uploads nothing). They go back shrinking ones first, so the
        vehicle's store, which the three lists share, has room at every step."""
        order = list(plan.lists)
        before: dict[int, list[Item]] = {}
        for mtype in order[:-1]:
            r = self.download(mtype)
            if not r.ok:
                return PlanUpload(refused=mtype, answer=r, before=True)
            before[mtype] = r.items
        out = PlanUpload()
        for mtype in order:
            r = self.upload(mtype, plan.lists[mtype])
            if not r.ok:
                out.refused, out.answer = mtype, r
                break
            out.sent.append((mtype, len(plan.lists[mtype])))
        else:
            return out
        for mtype in sorted((t for t, _ in out.sent), key=lambda t: len(before[t]) - len(plan.lists[t])):
            back = self.upload(mtype, before[mtype])
            if back.ok:
                out.restored.append(mtype)
            else:
                out.not_restored.append((mtype, back))
        return out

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


__all__ = ["FENCE", "MAX_ITEMS", "MISSION", "RALLY", "TYPES", "MissionClient", "Plan", "PlanError",
           "PlanUpload", "Transfer", "load_plan", "result_name", "wpl_text"]
