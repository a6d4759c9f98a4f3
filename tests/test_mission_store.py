"""The EEPROM's mission, fence and rally store read at boot: an image whose CRCs pass but whose items an
upload would refuse (a command no list takes, an item in the wrong list, NaN, a polygon of no vertices or
cut short) boots, names what it drops (the log, a STATUSTEXT) and keeps the rest, a list the firmware
flies. The images are built with struct, as the firmware's EEPROM holds them (docs/missions.md), and
booted by a FirmwareHost, which is what quadsitl-fw runs."""

from __future__ import annotations

import math
import signal
import struct
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from types import FrameType
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot.params import preset
from firmware_model.app.firmware import FirmwareConfig, warm_up
from firmware_model.app.link import VehicleLink
from firmware_model.app.mission import check_item, check_list, zones
from firmware_model.app.mission.store import ENTRY, HEADER, MAGIC, RECORD, VERSION
from firmware_model.app.params import MISSION_BASE, MISSION_LEN, Params
from firmware_model.chip.eeprom import crc16_ccitt_false
from firmware_model.host.process import BOOT_TEXTS, FirmwareHost
from harness.frames import SensorFrame
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.mission_items import FENCE, INT32_MAX, MISSION, RALLY, TYPES, Item
from mavdialect.wire import VEHICLE, Result
from tests.helpers import decode, encoder

C = ml
REL, LOCAL = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ml.MAV_FRAME_LOCAL_NED
WP, TAKEOFF, LAND = C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_LAND
CIRCLE_IN = C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
POLY_IN, POLY_OUT = C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
RALLY_POINT = C.MAV_CMD_NAV_RALLY_POINT
ORIGIN = Params(None).origin()  # the home a fresh EEPROM holds
CONFIG = FirmwareConfig(controller=preset("mcu"), autostart=False)
VOLTS = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)
BOOT_S = 10.0  # a boot (its kernels compiled: `_warm`) longer than this has hung (a zero-vertex polygon)


# ---- the image
def _at(n: float, e: float, alt: float, cmd: int = WP, p1: float = 0.0, p2: float = 0.0,
        p4: float = math.nan) -> Item:
    """An item at n, e metres from home, alt above it (GLOBAL_RELATIVE_ALT_INT)."""
    lat, lon, _ = geo.to_global(ORIGIN, n, e, 0.0)
    return Item(REL, cmd, 1, p1, p2, 0.0, p4, geo.to_e7(lat), geo.to_e7(lon), alt)


def _polygon(cmd: int, corners: Sequence[tuple[float, float]], count: float | None = None) -> list[Item]:
    n = float(len(corners)) if count is None else count
    return [_at(a, b, 0.0, cmd, p1=n) for a, b in corners]


def _region(lists: dict[int, list[Item]]) -> bytes:
    """The mission store's region, every CRC valid: the header, a count and a CRC-16 per list, the
    records big-endian (command u16, frame u8, autocontinue u8, param1-4 float32, x, y int32, z
    float32)."""
    body = {t: b"".join(struct.pack(">HBBffffiif", it.command, it.frame, it.autocontinue, it.param1,
                                    it.param2, it.param3, it.param4, it.x, it.y, it.z)
                        for it in lists.get(t, [])) for t in TYPES}
    head = MAGIC + struct.pack(">H", VERSION)
    out = head + struct.pack(">H", crc16_ccitt_false(head))
    assert len(out) == HEADER.size
    for t in TYPES:
        out += struct.pack(">HH", len(lists.get(t, [])), crc16_ccitt_false(body[t]))
    out += b"".join(body.values())
    assert len(out) <= MISSION_LEN and ENTRY.size == 4 and RECORD.size == 32
    return out + bytes([0xFF]) * (MISSION_LEN - len(out))


@contextmanager
def _within(seconds: float) -> Iterator[None]:
    """A hang is a failure, not a stuck suite."""
    def hung(signum: int, frame: FrameType | None) -> None:
        raise TimeoutError(f"the boot did not end within {seconds:g} s")

    old = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@cache
def _warm() -> None:
    """The firmware's compiled kernels loaded (the first boot of a process compiles them), outside the
    time a boot is given."""
    warm_up(CONFIG)


def _boot(params: Params, ticks: int = 5) -> tuple[FirmwareHost, VehicleLink, list[bytes]]:
    """quadsitl-fw's firmware booted on `params`' EEPROM, then `ticks` control ticks of frames; no fault
    (a fault reboots the firmware, counted in `boots`) and the stored parameters kept."""
    out: list[bytes] = []
    _warm()
    with _within(BOOT_S):
        host = FirmwareHost(params, CONFIG, out.append)
        for k in range(ticks * 4):  # 4 frames of 5 ms to a 50 Hz control tick
            host.on_frame(SensorFrame(k + 1, k * 5000, VOLTS, 1, (0.0, 0.0, 0.0, 0.0)))
    assert host.boots == 1 and "booted on the default parameters" not in params.problems
    assert host.link is not None
    return host, host.link, out


def _image_boot(tmp_path: Path, lists: dict[int, list[Item]],
                fence: bool = False) -> tuple[VehicleLink, list[bytes]]:
    """The lists written into an EEPROM image file (a file the user keeps), booted from it; `fence`:
    with FENCE_ENABLE 1 stored."""
    path = tmp_path / "eeprom.bin"
    Params(path).set("FENCE_ENABLE", float(fence))  # a fresh image: the parameter store formatted
    raw = bytearray(path.read_bytes())
    raw[MISSION_BASE:MISSION_BASE + MISSION_LEN] = _region(lists)
    path.write_bytes(bytes(raw))
    _, link, out = _boot(Params(path))
    return link, out


def _texts(msgs: list[Any]) -> list[tuple[int, str]]:
    """The STATUSTEXTs among `msgs` (severity, text), their chunks joined."""
    whole: dict[int, tuple[int, str]] = {}
    out: list[tuple[int, str]] = []
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            out.append((m.severity, m.text))
        else:
            sev, text = whole.get(m.id, (m.severity, ""))
            whole[m.id] = (sev, text + m.text)
    return out + list(whole.values())


def _said_at_boot(link: VehicleLink, out: list[bytes], caplog: pytest.LogCaptureFixture) -> list[str]:
    """What the store dropped, as the log and the boot's STATUSTEXTs (severity ERROR) say it."""
    problems = link.missions.store.problems
    errors = [t for sev, t in _texts(decode(out)) if sev == ml.MAV_SEVERITY_ERROR]
    for k, p in enumerate(problems):
        assert p in caplog.text, p
        shown = len(problems) <= BOOT_TEXTS or k < BOOT_TEXTS - 1
        assert (p in errors) == shown, (p, errors)
    if len(problems) > BOOT_TEXTS:  # the rest in the log only, and the last STATUSTEXT says how many
        more = len(problems) - BOOT_TEXTS + 1
        assert len(errors) == BOOT_TEXTS and errors[-1].startswith(f"and {more} more"), errors
    return problems


def _dropped(link: VehicleLink) -> list[tuple[int, tuple[int, ...], str, int]]:
    return [(d.mtype, d.indices, d.field, d.refused.result) for d in link.missions.store.dropped]


def _download(link: VehicleLink, out: list[bytes], mtype: int) -> list[Item]:
    """The list as a ground station downloads it, on the bytes."""
    g = encoder()
    link.receive(ml.MAVLink_mission_request_list_message(*VEHICLE, mtype).pack(g))
    count = next(m for m in decode(out) if m.get_type() == "MISSION_COUNT").count
    got = []
    for k in range(count):
        link.receive(ml.MAVLink_mission_request_int_message(*VEHICLE, k, mtype).pack(g))
        m = next(m for m in decode(out) if m.get_type() == "MISSION_ITEM_INT")
        assert m.seq == k
        got.append(Item.from_message(m))
    return got


def _same(a: Sequence[Item], b: Sequence[Item]) -> bool:
    """Field for field, NaN equal to NaN (a yaw of NaN: keep the heading)."""
    return len(a) == len(b) and all(
        all(x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
            for x, y in zip(p, q, strict=True)) for p, q in zip(a, b, strict=True))


# ---- the findings
def test_a_mission_item_of_an_unknown_command_is_named_dropped_and_the_rest_renumbered(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    mission = [_at(0, 0, 1.5, TAKEOFF), _at(3, 0, 1.5), _at(3, 3, 1.5)._replace(command=31337),
               _at(3, 3, 2.0), _at(0, 0, 0, LAND)]
    with caplog.at_level("WARNING"):
        link, out = _image_boot(tmp_path, {MISSION: mission})
    said = _said_at_boot(link, out, caplog)
    assert _dropped(link) == [(MISSION, (2,), "command", ml.MAV_MISSION_UNSUPPORTED)]
    assert said[0].startswith("EEPROM mission item 2 (31337)") and "4 of its 5 items kept" in said[1]
    kept = mission[:2] + mission[3:]
    assert link.fw.flight.mission_progress.total == 4
    assert _same(_download(link, out, MISSION), kept)  # in their order, numbered from 0


def test_many_items_dropped_are_all_in_the_log_and_a_few_statustexts_say_so(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """Twenty bad items: a STATUSTEXT each would fill the radio's queue at boot; the log has them all."""
    mission = [_at(0, 0, 1.5, TAKEOFF)] + [_at(3, 0, 1.5)._replace(command=31337)] * 20 + [_at(0, 0, 0, LAND)]
    with caplog.at_level("WARNING"):
        link, out = _image_boot(tmp_path, {MISSION: mission})
    said = _said_at_boot(link, out, caplog)
    assert len(said) == 21 and len(_dropped(link)) == 20


def test_a_mission_past_the_reach_of_now_is_kept_and_its_start_refused(
        tmp_path: Path) -> None:
    """Where the aircraft may go is the start's check, not the boot's: a waypoint 15 km from home (a home
    moved since the upload, or a mission made for another field) stays in the EEPROM, and flying it is
    refused with the reach, as an upload of it would be."""
    mission = [_at(0, 0, 1.5, TAKEOFF), _at(15_000, 0, 1.5), _at(0, 0, 0, LAND)]
    link, _ = _image_boot(tmp_path, {MISSION: mission})
    assert not link.missions.store.problems and _same(link.missions.store.lists[MISSION], mission)
    ans = link.missions.fly(0)
    assert ans.result == Result.DENIED and "past the aircraft's reach" in ans.text, ans


def test_a_fence_circle_in_the_mission_list_is_dropped_and_the_fence_list_kept(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    mission = [_at(3, 0, 1.5), _at(0, 0, 0, CIRCLE_IN, p1=5.0), _at(0, 3, 1.5)]
    fence = [_at(0, 0, 0, CIRCLE_IN, p1=8.0)]
    with caplog.at_level("WARNING"):
        link, out = _image_boot(tmp_path, {MISSION: mission, FENCE: fence})
    _said_at_boot(link, out, caplog)
    assert _dropped(link) == [(MISSION, (1,), "command", ml.MAV_MISSION_UNSUPPORTED)]
    assert _same(link.missions.store.lists[MISSION], [mission[0], mission[2]])
    assert _same(link.missions.store.lists[FENCE], fence)


def test_a_polygon_with_nan_vertices_is_dropped_whole_and_the_other_zones_kept(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    square = [(10, 10), (10, -10), (-10, -10), (-10, 10)]
    nan_count = _polygon(POLY_IN, square[:3], count=math.nan)
    nan_alt = _polygon(POLY_OUT, [(1, 1), (1, 2), (2, 2)])
    nan_alt[1] = nan_alt[1]._replace(z=math.nan)
    fence = [_at(0, 0, 0, CIRCLE_IN, p1=30.0), *nan_count, *_polygon(POLY_IN, square), *nan_alt]
    with caplog.at_level("WARNING"):
        link, out = _image_boot(tmp_path, {FENCE: fence}, fence=True)
    _said_at_boot(link, out, caplog)
    assert _dropped(link) == [(FENCE, (1, 2, 3), "param1", ml.MAV_MISSION_INVALID_PARAM1),
                              (FENCE, (8, 9, 10), "z", ml.MAV_MISSION_INVALID_PARAM7)]
    assert _same(link.missions.store.lists[FENCE], fence[:1] + fence[4:8])
    assert check_list(FENCE, link.missions.store.lists[FENCE]) is None
    assert [(z.inclusion, len(z.vertices), z.radius) for z in link.fw.flight.zones] == \
        [(True, 1, 30.0), (True, 4, 0.0)]


def test_a_polygon_of_zero_vertices_boots_at_once_dropped_and_named(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    empty = _polygon(POLY_IN, [(5, 5), (5, -5), (-5, 0)], count=0.0)
    fence = [*empty, _at(0, 0, 0, CIRCLE_IN, p1=12.0)]
    with _within(BOOT_S):  # the geometry takes any list, and the upload's whole-list check too
        assert zones(empty, ORIGIN) == [] and check_list(FENCE, empty) is not None
    with caplog.at_level("WARNING"):
        link, out = _image_boot(tmp_path, {FENCE: fence, RALLY: [_at(2, 2, 0, RALLY_POINT)]})
    said = _said_at_boot(link, out, caplog)
    assert _dropped(link) == [(FENCE, (0, 1, 2), "param1", ml.MAV_MISSION_INVALID_PARAM1)]
    assert "fence item 0" in said[0] and "items 0, 1, 2 dropped" in said[0]
    assert _same(link.missions.store.lists[FENCE], fence[3:])
    assert len(link.missions.store.lists[RALLY]) == 1 and len(link.fw.flight.rally) == 1


def test_the_structure_an_upload_checks_a_short_polygon_and_items_in_the_wrong_list(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A polygon whose vertices are fewer than its count goes, the one after it stays; a rally list takes
    rally points only, a fence list fence items only."""
    short = _polygon(POLY_OUT, [(1, 1), (1, 2), (2, 2)], count=4.0)
    tri = _polygon(POLY_OUT, [(4, 4), (4, 5), (5, 5)])
    fence = [*short, *tri, _at(1, 1, 1.5)]
    rally = [_at(6, 0, 0, RALLY_POINT), _at(2, 0, 1.5), _at(0, 6, 0, RALLY_POINT)]
    with caplog.at_level("WARNING"):
        link, out = _image_boot(tmp_path, {FENCE: fence, RALLY: rally})
    assert _same(link.missions.store.lists[FENCE], tri)
    assert _same(link.missions.store.lists[RALLY], [rally[0], rally[2]])
    _said_at_boot(link, out, caplog)
    assert _dropped(link) == [(FENCE, (0, 1, 2), "param1", ml.MAV_MISSION_INVALID_PARAM1),
                              (FENCE, (6,), "command", ml.MAV_MISSION_UNSUPPORTED),
                              (RALLY, (1,), "command", ml.MAV_MISSION_UNSUPPORTED)]


# ---- any image with valid CRCs
COMMANDS = sorted({*(c for c in ml.enums["MAV_CMD"] if c < 65536), 0, 31337, 65535})
FRAMES = [REL, LOCAL, ml.MAV_FRAME_GLOBAL_INT, ml.MAV_FRAME_GLOBAL, ml.MAV_FRAME_MISSION,
          ml.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, ml.MAV_FRAME_BODY_FRD]
BAD = [struct.unpack(">f", struct.pack(">f", v))[0] for v in (  # as float32 holds them
    math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e30, 0.0, -0.0, 1.0, -1.0, -2.0, 0.5, 2.0, 3.0, 4.0,
    255.0, 256.0, 3600.0, 3601.0)]
FLOAT = st.one_of(st.sampled_from(BAD), st.floats(width=32))
LAT0, LON0 = geo.to_e7(ORIGIN.lat), geo.to_e7(ORIGIN.lon)
INT32 = st.integers(-(1 << 31), (1 << 31) - 1)
NEAR = st.tuples(st.integers(-3000, 3000), st.integers(-3000, 3000))  # degE7 off home (30 m); x300: LOCAL_NED
XY = st.one_of(st.tuples(INT32, INT32), st.sampled_from([(0, 0), (90 * 10**7, 0), (INT32_MAX, INT32_MAX)]),
               NEAR.map(lambda d: (LAT0 + d[0], LON0 + d[1])), NEAR.map(lambda d: (d[0] * 300, d[1] * 300)))
CMD = st.one_of(st.sampled_from([WP, TAKEOFF, LAND, CIRCLE_IN, POLY_IN, POLY_OUT, RALLY_POINT,
                                 C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_CMD_QS_SET_ADAPT, C.MAV_CMD_DO_GRIPPER,
                                 C.MAV_CMD_NAV_RETURN_TO_LAUNCH, C.MAV_CMD_NAV_LOITER_TIME]),
                st.sampled_from(COMMANDS))


def _record(frame: int, cmd: int, auto: int, p: tuple[float, float, float, float], xy: tuple[int, int],
            z: float) -> Item:
    return Item(frame, cmd, auto, p[0], p[1], p[2], p[3], xy[0], xy[1], z)


ANY_ITEM = st.builds(_record, st.one_of(st.sampled_from(FRAMES), st.integers(0, 255)), CMD,
                     st.integers(0, 255), st.tuples(FLOAT, FLOAT, FLOAT, FLOAT), XY, FLOAT)
KEPT = 7.0  # the vertex count of the valid polygons put among the rest (no other item says it)
VALID = {  # items (blocks of them: a polygon) an upload takes, to be found among the rest
    MISSION: [[_at(0, 0, 1.5, TAKEOFF)], [_at(3, 0, 1.5, p1=1.0)], [_at(0, 0, 0, LAND)],
              [Item(ml.MAV_FRAME_MISSION, C.MAV_CMD_DO_CHANGE_SPEED, 1, 0, 2.0, 0, 0, 0, 0, 0)]],
    FENCE: [[_at(0, 0, 0, CIRCLE_IN, p1=40.0)],
            _polygon(POLY_OUT, [(1, 1), (1, 2), (2, 3), (3, 2), (3, 1), (2, 0), (1.5, 0.5)])],
    RALLY: [[_at(5, 5, 0, RALLY_POINT)]],
}


@st.composite
def _lists(draw: st.DrawFn) -> tuple[dict[int, list[Item]], dict[int, list[list[Item]]]]:
    """Three lists of random items, any command in any list, with the valid blocks put in between; the
    valid blocks of each."""
    lists: dict[int, list[Item]] = {}
    valid: dict[int, list[list[Item]]] = {}
    for t, size in ((MISSION, 16), (FENCE, 20), (RALLY, 6)):
        rand = draw(st.lists(ANY_ITEM, max_size=size))
        rand = [it._replace(param1=math.nan) if (it.command, it.param1) == (POLY_OUT, KEPT) else it
                for it in rand]
        blocks = draw(st.lists(st.sampled_from(VALID[t]), max_size=2))
        cuts = sorted(draw(st.lists(st.integers(0, len(rand)), min_size=len(blocks), max_size=len(blocks))))
        out, last = [], 0
        for cut, block in zip(cuts, blocks, strict=True):
            out += rand[last:cut] + block
            last = cut
        lists[t], valid[t] = out + rand[last:], blocks
    return lists, valid


def _in_order(blocks: list[list[Item]], kept: list[Item]) -> bool:
    k = 0
    for block in blocks:
        while k < len(kept) and not _same(kept[k:k + len(block)], block):
            k += 1
        if k >= len(kept):
            return False
        k += len(block)
    return True


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(_lists())
def test_any_image_with_valid_crcs_boots_flies_its_ticks_and_keeps_what_is_valid(
        drawn: tuple[dict[int, list[Item]], dict[int, list[list[Item]]]]) -> None:
    lists, valid = drawn
    params = Params(None)
    params.eeprom.write(MISSION_BASE, _region(lists))
    _, link, out = _boot(params)
    store = link.missions.store
    lim = link.missions.stored_limits()
    for t in TYPES:
        kept = store.lists[t]
        gone = {k for d in store.dropped if d.mtype == t for k in d.indices}
        # what is kept is the list as stored less what was named, in its order; an upload would take it
        assert _same(kept, [it for k, it in enumerate(lists[t]) if k not in gone]), TYPES[t]
        assert all(check_item(t, k, it, lim) is None for k, it in enumerate(kept))
        assert check_list(t, kept) is None
        assert _in_order(valid[t], kept), TYPES[t]
    texts = [t for sev, t in _texts(decode(out)) if sev == ml.MAV_SEVERITY_ERROR]
    if len(store.problems) <= BOOT_TEXTS:  # (more: the first few, and how many more the log has)
        assert all(d.said() in texts for d in store.dropped)
    else:
        assert len(texts) == BOOT_TEXTS and texts[:-1] == store.problems[:BOOT_TEXTS - 1]
    assert link.fw.flight.mission_progress.total == len(store.lists[MISSION])
