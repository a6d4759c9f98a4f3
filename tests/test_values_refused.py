"""Values the vehicle refuses as they come rather than take: a latitude or longitude off the Earth, a local
coordinate or an altitude past COORD_LIMIT_M, a yaw past one turn, an index or a message id with a fraction.
Each is answered as its protocol refuses (MISSION_ACK with the field's MAV_MISSION_RESULT, COMMAND_ACK
DENIED, QS_SETPOINT_ACK and one STATUSTEXT) and changes nothing; NaN still keeps what it keeps, and the
values at the edge are still taken. In process, on the bytes an attacker would send."""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest

from firmware_model.app.link import VehicleLink
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.mission_items import (
    COORD_LIMIT_M,
    FENCE,
    GLOBAL_FRAMES,
    INT32_MAX,
    LOCAL_SCALE,
    MISSION,
    RALLY,
    TYPES,
)
from mavdialect.wire import MASK_POSITION, MASK_POSITION_YAW, VEHICLE, FlightState, Result
from tests.helpers import ack_results, decode, encoder, vehicle_link

G = encoder()
NAN = math.nan
REL = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
WP, TAKEOFF, LAND = ml.MAV_CMD_NAV_WAYPOINT, ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_NAV_LAND
SET_CURRENT = ml.MAV_CMD_DO_SET_MISSION_CURRENT
FLT_MAX = 3.4e38  # about float32's largest: the yaw of the finding
TURN_F32 = struct.unpack("<f", struct.pack("<f", 2 * math.pi))[0]  # one turn as a float32 field has it


# ---- the vehicle and its bytes
def _link() -> tuple[VehicleLink, list[bytes]]:
    link, out = vehicle_link()
    link.fw.flight.booted(0.0, 0.0, 0.0, 0.0)
    decode(out)
    return link, out


def _hovering() -> tuple[VehicleLink, list[bytes]]:
    """The link's flight state machine hovering 1.5 m up at the takeoff point, facing north."""
    link, out = _link()
    fl = link.fw.flight
    assert fl.arm(True).result == Result.ACCEPTED
    fl.takeoff(1.5, 0.0)
    fl.state, fl.sp[2] = FlightState.HOVER, 1.5
    decode(out)
    return link, out


def _send(link: VehicleLink, out: list[bytes], m: Any) -> list[Any]:
    link.receive(bytes(m.pack(G)))
    return decode(out)


def _said(got: list[Any]) -> str:
    return "".join(m.text for m in got if m.get_type() == "STATUSTEXT")


def _texts(got: list[Any]) -> int:
    """How many STATUSTEXT were said (a long one's chunks count once)."""
    return sum(1 for m in got if m.get_type() == "STATUSTEXT" and m.chunk_seq == 0)


def _long(cmd: int, *p: float) -> Any:
    return ml.MAVLink_command_long_message(*VEHICLE, cmd, 0, *(list(p) + [0.0] * (7 - len(p))))


def _int(cmd: int, p: tuple[float, float, float, float], x: int = 0, y: int = 0, z: float = 0.0,
         frame: int = ml.MAV_FRAME_GLOBAL_INT) -> Any:
    return ml.MAVLink_command_int_message(*VEHICLE, frame, cmd, 0, 0, *p, x, y, z)


def _local(mask: int, north: float, yaw: float) -> Any:
    """SET_POSITION_TARGET_LOCAL_NED: `north` m north of the origin, 1.5 m up, at `yaw`."""
    return ml.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, mask, north,
                                                            0.0, -1.5, 0, 0, 0, 0, 0, 0, yaw, 0)


def _global(mask: int, lat_e7: int, lon_e7: int, yaw: float = 0.0) -> Any:
    """SET_POSITION_TARGET_GLOBAL_INT: 1.5 m above home at `lat_e7`, `lon_e7`."""
    return ml.MAVLink_set_position_target_global_int_message(0, *VEHICLE, REL, mask, lat_e7, lon_e7, 1.5, 0,
                                                             0, 0, 0, 0, 0, yaw, 0)


def _cmd(link: VehicleLink, out: list[bytes], m: Any) -> tuple[int, str]:
    """A command's one COMMAND_ACK result and what it said."""
    got = _send(link, out, m)
    acks = ack_results(got)
    assert len(acks) == 1, got
    return acks[0], _said(got)


# ---- mission items
def _alt(link: VehicleLink, frame: int, up: float) -> float:
    """`up` m above home as the frame's altitude: above mean sea level in GLOBAL and GLOBAL_INT."""
    return link.origin.alt + up if GLOBAL_FRAMES.get(frame) else up


def _item(link: VehicleLink, seq: int, n: float, e: float, up: float, cmd: int = WP, frame: int = REL,
          yaw: float = NAN, mtype: int = MISSION, p1: float = 0.0) -> Any:
    lat, lon, _ = geo.to_global(link.origin, n, e, 0.0)
    return ml.MAVLink_mission_item_int_message(*VEHICLE, seq, frame, cmd, 0, 1, p1, 0, 0, yaw, geo.to_e7(lat),
                                               geo.to_e7(lon), _alt(link, frame, up), mtype)


def _float_item(m: Any) -> Any:
    """MISSION_ITEM_INT `m` as the float MISSION_ITEM: degrees, or metres in the local frame."""
    k = 1e7 if m.frame in GLOBAL_FRAMES else LOCAL_SCALE
    return ml.MAVLink_mission_item_message(*VEHICLE, m.seq, m.frame, m.command, 0, 1, m.param1, m.param2,
                                           m.param3, m.param4, m.x / k, m.y / k, m.z, m.mission_type)


def _mission(link: VehicleLink, frame: int = REL) -> list[Any]:
    return [_item(link, 0, 0, 0, 1.5, TAKEOFF, frame), _item(link, 1, 3, 0, 1.5, frame=frame),
            _item(link, 2, 3, 3, 2.0, frame=frame), _item(link, 3, 0, 3, 1.5, frame=frame),
            _item(link, 4, 0, 0, 0, LAND, frame)]


def _upload(link: VehicleLink, out: list[bytes], items: list[Any], mtype: int = MISSION) -> list[Any]:
    """The ground station's side of an upload, answering each request; what the vehicle said last."""
    got = _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, len(items), mtype))
    while got and got[0].get_type() == "MISSION_REQUEST_INT":
        got = _send(link, out, items[got[0].seq])
    return got


def _refused(got: list[Any], result: int, why: str) -> None:
    assert got[0].get_type() == "MISSION_ACK" and got[0].type == result, (got[0].type, _said(got))
    assert why in _said(got), _said(got)


def _current(got: list[Any]) -> int:
    return int([m for m in got if m.get_type() == "MISSION_CURRENT"][-1].seq)


# ---- the findings
def test_a_takeoff_item_at_latitude_int32_max_is_refused() -> None:
    """MISSION_ITEM_INT's x = INT32_MAX is latitude 214.7 degrees. A takeoff is flown where the aircraft
    is, but its item is kept and downloaded as sent: it is refused as a waypoint's is, the x field named
    (MAV_MISSION_INVALID_PARAM5_X), and the list before stands."""
    link, out = _link()
    items = _mission(link)
    assert _upload(link, out, items)[0].type == ml.MAV_MISSION_ACCEPTED
    items[0].x = INT32_MAX
    _refused(_upload(link, out, items), ml.MAV_MISSION_INVALID_PARAM5_X,
             "mission item 0 (NAV_TAKEOFF): latitude 214.7483647 is outside +-90 deg")
    assert link.missions.store.lists[MISSION][0].x == _mission(link)[0].x  # the list before


def test_set_mission_current_with_a_fraction_is_refused_not_truncated_to_the_takeoff() -> None:
    """DO_SET_MISSION_CURRENT 0.5 is no item: truncated it was item 0, the mission's takeoff. Refused
    (DENIED, and why), the current item kept, as MISSION_CURRENT says."""
    link, out = _link()
    assert _upload(link, out, _mission(link))[0].type == ml.MAV_MISSION_ACCEPTED
    got = _send(link, out, _long(SET_CURRENT, 3))
    assert ack_results(got) == [ml.MAV_RESULT_ACCEPTED] and _current(got) == 3
    got = _send(link, out, _long(SET_CURRENT, 0.5))
    assert ack_results(got) == [ml.MAV_RESULT_DENIED], (ack_results(got), _current(got), _said(got))
    assert "mission item 0.5 is not a whole number" in _said(got)
    assert _current(got) == 3 and link.fw.flight.mission_progress.current == 3


@pytest.mark.parametrize("where", ["waypoint", "float waypoint", "local setpoint", "global setpoint"])
def test_a_yaw_of_float32_max_is_refused_not_wrapped_to_a_heading(where: str) -> None:
    """A yaw of 3.4e38 (degrees in a mission item, radians in a setpoint) is no heading: wrapped, it was an
    arbitrary one, flown. A waypoint's is refused with MAV_MISSION_INVALID_PARAM4; a stream of setpoints
    is refused each (QS_SETPOINT_ACK DENIED), said once, the setpoint and the heading held."""
    if "waypoint" in where:
        link, out = _link()
        items = _mission(link)
        items[2].param4 = FLT_MAX
        if where == "float waypoint":
            items = [_float_item(m) for m in items]
        _refused(_upload(link, out, items), ml.MAV_MISSION_INVALID_PARAM4,
                 "mission item 2 (NAV_WAYPOINT): yaw")
        assert link.missions.store.lists[MISSION] == []
        return
    link, out = _hovering()
    fl = link.fw.flight
    held = list(fl.sp)
    lat, lon, _ = geo.to_global(link.origin, 1.0, 0.0, 0.0)
    got: list[Any] = []
    for _ in range(5):
        got += _send(link, out, _local(MASK_POSITION_YAW, 1.0, FLT_MAX) if where == "local setpoint" else
                     _global(MASK_POSITION_YAW, geo.to_e7(lat), geo.to_e7(lon), FLT_MAX))
    acks = [a.result for a in got if a.get_type() == "QS_SETPOINT_ACK"]
    assert acks == [ml.MAV_RESULT_DENIED] * 5, (acks, fl.orienting, _said(got))
    assert _texts(got) == 1 and "setpoint refused: yaw 3.4e+38 rad, past a turn" in _said(got)
    assert fl.sp == held and fl.goal is None and not fl.orienting


# ---- the wider rule: coordinates
GLOBAL = sorted(GLOBAL_FRAMES)


@pytest.mark.parametrize("as_float", [False, True], ids=["MISSION_ITEM_INT", "MISSION_ITEM"])
@pytest.mark.parametrize("frame", GLOBAL, ids=[ml.enums["MAV_FRAME"][f].name for f in GLOBAL])
def test_a_latitude_or_longitude_off_the_earth_is_refused_in_every_global_frame(frame: int,
                                                                              as_float: bool) -> None:
    """Past +-90 deg of latitude, MAV_MISSION_INVALID_PARAM5_X; past +-180 of longitude, _PARAM6_Y (which
    `to_local` would have wrapped 360 degrees round); at the poles and the antimeridian an item is taken,
    and the mission is uploaded in this frame."""
    link, out = _link()
    off = 1 if not as_float else 10_000  # degE7 past the edge: a float32 of degrees rounds to ~8e-6 deg
    for field, edge, result, why in (
            ("x", 900_000_000, ml.MAV_MISSION_INVALID_PARAM5_X, "latitude 90.0"),
            ("x", -900_000_000, ml.MAV_MISSION_INVALID_PARAM5_X, "latitude -90.0"),
            ("y", 1_800_000_000, ml.MAV_MISSION_INVALID_PARAM6_Y, "longitude 180.0"),
            ("y", -1_800_000_000, ml.MAV_MISSION_INVALID_PARAM6_Y, "longitude -180.0")):
        for value, taken in ((edge, True), (edge + off if edge > 0 else edge - off, False)):
            items = _mission(link, frame)
            setattr(items[0], field, value)  # the takeoff's: no distance is checked for it
            if as_float:
                items = [_float_item(m) for m in items]
            got = _upload(link, out, items)
            if taken:
                assert got[0].type == ml.MAV_MISSION_ACCEPTED, _said(got)
            else:
                _refused(got, result, f"mission item 0 (NAV_TAKEOFF): {why}")
    items = _mission(link, frame)
    items[1].y = -1_800_000_001  # a waypoint's longitude: its field named, not the latitude's
    _refused(_upload(link, out, items), ml.MAV_MISSION_INVALID_PARAM6_Y, "not a latitude and longitude")
    assert _upload(link, out, _mission(link, frame))[0].type == ml.MAV_MISSION_ACCEPTED


@pytest.mark.parametrize("mtype", [MISSION, FENCE, RALLY], ids=["mission", "fence", "rally"])
def test_a_coordinate_past_the_coord_limit_is_refused_in_every_list(mtype: int) -> None:
    """A local x or y past COORD_LIMIT_M (MAV_MISSION_INVALID_PARAM5_X, _PARAM6_Y) and an altitude past it
    in any frame (_PARAM7) are refused, also where nothing flies to them: a takeoff's place, a landing's
    altitude, a fence circle, a rally point. At the limit a takeoff's place and a fence circle are taken
    (a rally point, as a waypoint, is held to the aircraft's reach besides)."""
    link, out = _link()
    cmd = {MISSION: TAKEOFF, FENCE: ml.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
           RALLY: ml.MAV_CMD_NAV_RALLY_POINT}[mtype]
    seq = 4 if mtype == MISSION else 0  # a mission's altitude: its landing's, which is not flown to

    def upload(m: Any) -> list[Any]:
        """`m` alone (a fence, a rally list) or in a mission at its seq."""
        items = [m] if mtype != MISSION else [m if k == m.seq else it for k, it in enumerate(_mission(link))]
        return _upload(link, out, items, mtype)

    for field, result in (("x", ml.MAV_MISSION_INVALID_PARAM5_X), ("y", ml.MAV_MISSION_INVALID_PARAM6_Y)):
        for metres, taken in ((COORD_LIMIT_M + 1.0, False), (-COORD_LIMIT_M - 1.0, False),
                              (-COORD_LIMIT_M, mtype != RALLY)):
            m = _item(link, 0, 0, 0, 0, cmd, ml.MAV_FRAME_LOCAL_NED, mtype=mtype, p1=5.0)
            m.x = m.y = 0
            m.z = -1.5  # down: 1.5 m up
            setattr(m, field, round(metres * LOCAL_SCALE))
            got = upload(m)
            if taken:
                assert got[0].type == ml.MAV_MISSION_ACCEPTED, _said(got)
            elif abs(metres) > COORD_LIMIT_M:
                _refused(got, result, f"{TYPES[mtype]} item 0 ({ml.enums['MAV_CMD'][cmd].name[8:]}): "
                                      f"{field} {metres:g} m is past +-50000 m: not a place")
            else:  # a rally point at the limit: past the aircraft's reach, as a waypoint would be
                _refused(got, ml.MAV_MISSION_INVALID_PARAM5_X, "past the aircraft's reach")
    for z, taken in ((1e30, False), (-1e30, False), (COORD_LIMIT_M + 1.0, False), (COORD_LIMIT_M, True)):
        m = _item(link, seq, 2, 0, 0.0, LAND if mtype == MISSION else cmd, ml.MAV_FRAME_GLOBAL, mtype=mtype,
                  p1=5.0)
        m.z = z  # above mean sea level
        got = upload(m)
        if taken:
            assert got[0].type == ml.MAV_MISSION_ACCEPTED, _said(got)
        else:
            _refused(got, ml.MAV_MISSION_INVALID_PARAM7, f"{TYPES[mtype]} item {seq} (")
            assert f"altitude {z:g} m is past +-50000 m: not a place" in _said(got)


def test_a_command_or_setpoint_off_the_earth_is_refused_not_wrapped_onto_home() -> None:
    """A longitude 360 degrees west of home's is not home: a global setpoint there (or at latitude 90.0001)
    is refused, said (QS_SETPOINT_ACK, STATUSTEXT), not flown; a takeoff's place off the Earth is refused
    as a reposition's is (COMMAND_LONG's degrees, COMMAND_INT's degE7); both on the Earth are taken."""
    link, out = _hovering()
    fl = link.fw.flight
    o = link.origin
    lat, lon = geo.to_e7(o.lat), geo.to_e7(o.lon)
    for bad_lat, bad_lon in ((lat, lon - 3_600_000_000), (900_001_000, lon)):
        got = _send(link, out, _global(MASK_POSITION, bad_lat, bad_lon))
        acks = [a.result for a in got if a.get_type() == "QS_SETPOINT_ACK"]
        assert acks == [ml.MAV_RESULT_DENIED] and "are not on Earth" in _said(got), (acks, _said(got))
        assert fl.goal is None
    north = geo.to_e7(geo.to_global(o, 2.0, 0.0, 0.0)[0])
    got = _send(link, out, _global(MASK_POSITION, north, lon))
    assert [m for m in got if m.get_type() == "QS_SETPOINT_ACK"] == [] and fl.goal is not None
    assert math.dist(fl.goal, (2.0, 0.0, 1.5)) < 0.02
    link, out = _link()
    assert link.fw.flight.arm(True).result == Result.ACCEPTED
    for m in (_long(TAKEOFF, 0, 0, 0, NAN, 95.0, 149.0, 2.0),
              _long(TAKEOFF, 0, 0, 0, NAN, -35.0, 181.0, 2.0),
              _int(TAKEOFF, (0, 0, 0, NAN), 950_000_000, lon, 2.0, REL),
              _int(ml.MAV_CMD_DO_REPOSITION, (-1, 1, 0, NAN), lat, lon - 3_600_000_000, 2.0, REL)):
        result, said = _cmd(link, out, m)
        assert result == ml.MAV_RESULT_DENIED and "are not on Earth" in said, said
    assert link.fw.flight.state == FlightState.ARMED
    assert _cmd(link, out, _long(TAKEOFF, 0, 0, 0, NAN, o.lat, o.lon, 2.0))[0] == ml.MAV_RESULT_ACCEPTED


# ---- the wider rule: yaws
def test_a_yaw_within_a_turn_or_nan_is_taken_and_one_past_it_refused() -> None:
    """A mission item's yaw (degrees): 360 and NaN (keep the heading) taken, 360.5 refused
    (MAV_MISSION_INVALID_PARAM4). A takeoff's (degrees too): 360.5 refused, 90 taken. A reposition's
    (radians, as PX4 reads it): 7 rad refused, NaN keeps the heading held; a setpoint's one turn
    (float32's 2 pi) is north, no turn; an ignored yaw (type_mask) is ignored, whatever it says."""
    link, out = _link()
    for yaw, result in ((360.0, ml.MAV_MISSION_ACCEPTED), (-360.0, ml.MAV_MISSION_ACCEPTED),
                        (NAN, ml.MAV_MISSION_ACCEPTED), (360.5, ml.MAV_MISSION_INVALID_PARAM4),
                        (math.inf, ml.MAV_MISSION_INVALID_PARAM4)):
        items = _mission(link)
        items[1].param4 = items[0].param4 = yaw
        got = _upload(link, out, items)
        assert got[0].type == result, (yaw, _said(got))
    assert link.fw.flight.mission.steps[1].heading is None  # the NaN upload stands: the heading kept
    result, said = _cmd(link, out, _long(TAKEOFF, 0, 0, 0, 360.5, NAN, NAN, 2.0))  # (degrees, as common.xml)
    assert result == ml.MAV_RESULT_DENIED and "takeoff refused: yaw 360.5 deg" in said  # disarmed: yaw first
    result, said = _cmd(link, out, _long(TAKEOFF, 0, 0, 0, 90.0, NAN, NAN, 2.0))
    assert "yaw" not in said, said  # 90 degrees is a heading (refused as disarmed, not for its yaw)
    link, out = _hovering()
    fl = link.fw.flight
    for m in (_long(ml.MAV_CMD_DO_REPOSITION, -1, 1, 0, 7.0, NAN, NAN, NAN),
              _long(ml.MAV_CMD_DO_REPOSITION, -1, 1, 0, -FLT_MAX, NAN, NAN, NAN),
              _int(ml.MAV_CMD_DO_REPOSITION, (-1, 1, 0, 7.0), INT32_MAX, INT32_MAX, NAN)):
        result, said = _cmd(link, out, m)
        assert result == ml.MAV_RESULT_DENIED and "is not a heading within one turn" in said, said
        assert fl.goal is None and fl.sp[3] == 0.0
    north = geo.to_global(link.origin, 2.0, 0.0, 0.0)[0]
    go = _long(ml.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, north, link.origin.lon, NAN)
    assert _cmd(link, out, go)[0] == ml.MAV_RESULT_ACCEPTED
    assert fl.sp[3] == 0.0 and not fl.orienting and fl.goal is not None  # NaN: the heading kept
    for mask, yaw in ((MASK_POSITION_YAW, TURN_F32), (MASK_POSITION_YAW, -TURN_F32),
                      (MASK_POSITION, FLT_MAX)):
        got = _send(link, out, _local(mask, 1.0, yaw))
        assert [m for m in got if m.get_type() == "QS_SETPOINT_ACK"] == [], _said(got)
        assert not fl.orienting  # one turn is north: no turn


# ---- the wider rule: whole numbers
@pytest.mark.parametrize("as_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
@pytest.mark.parametrize("case", ["mission current", "message interval", "request message", "set mode"])
def test_an_index_or_id_with_a_fraction_is_refused_in_command_long_and_command_int(case: str,
                                                                                  as_int: bool) -> None:
    """COMMAND_INT's params 1-4 are floats as COMMAND_LONG's are: an item index, a message id, a base mode
    with a fraction is refused (DENIED, and why), nothing done; the whole number is taken."""
    link, out = _hovering()
    assert _upload(link, out, _mission(link))[0].type == ml.MAV_MISSION_ACCEPTED

    def msg(cmd: int, *p: float) -> Any:
        q = (tuple(p) + (0.0,) * 4)[:4]
        return _int(cmd, (q[0], q[1], q[2], q[3])) if as_int else _long(cmd, *p)

    attitude = ml.MAVLINK_MSG_ID_ATTITUDE
    version = ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    bad, good, why = {
        "mission current": ((SET_CURRENT, 2.5), (SET_CURRENT, 2), "mission item 2.5 is not a whole number"),
        "message interval": ((ml.MAV_CMD_SET_MESSAGE_INTERVAL, attitude + 0.5, 50_000),
                             (ml.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 50_000), "30.5 is not a message id"),
        "request message": ((ml.MAV_CMD_REQUEST_MESSAGE, version + 0.5),
                            (ml.MAV_CMD_REQUEST_MESSAGE, version), "148.5 is not a message id"),
        "set mode": ((ml.MAV_CMD_DO_SET_MODE, 1.5, 4, 3), (ml.MAV_CMD_DO_SET_MODE, 1, 4, 3),
                     "base mode 1.5 is not a MAV_MODE_FLAG bitmask"),
    }[case]
    before = dict(link.telemetry.interval_us)
    got = _send(link, out, msg(*bad))
    assert ack_results(got) == [ml.MAV_RESULT_DENIED] and why in _said(got), (ack_results(got), _said(got))
    assert not any(m.get_type() == "AUTOPILOT_VERSION" for m in got)
    assert link.telemetry.interval_us == before and link.fw.flight.mission_progress.current == 0
    got = _send(link, out, msg(*good))
    assert ack_results(got) == [ml.MAV_RESULT_ACCEPTED], _said(got)
    if case == "mission current":
        assert _current(got) == 2
    if case == "message interval":
        assert link.telemetry.interval_us[attitude] == 50_000

