"""The mission protocol at the vehicle, on the bytes: upload, download, clear, set current and every
MISSION_ACK refusal; QGroundControl's connect sequence; the timeouts and retries; the EEPROM region and
what fits in it; the geofence's zones and the rally points as the flight state machine uses them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from firmware_model.app.flight import Flight, FlightParams, Refusal
from firmware_model.app.link import VehicleLink
from firmware_model.app.link.mission_protocol import RETRIES, TIMEOUT_US
from firmware_model.app.mission import MissionStore, Step, StepKind, check_item
from firmware_model.app.params import MISSION_BASE, MISSION_LEN, TS_BASE, Params
from firmware_model.chip.eeprom import Eeprom, ParamStore
from groundstation.missions import load_plan
from mavdialect import geo
from mavdialect import mavlink as ml
from mavdialect.mission_items import FENCE, MISSION, RALLY, Item
from mavdialect.wire import GCS, VEHICLE, FlightState, Peer
from quadsitl.engines.config import RunConfig
from tests import ROOT
from tests.helpers import (
    ack_results,
    command,
    decode,
    encoder,
    fence_on,
    fly_link,
    linked_flight,
    vehicle_link,
)

G = encoder()
REL = ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
WP, TAKEOFF, LAND = ml.MAV_CMD_NAV_WAYPOINT, ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_NAV_LAND


def _item(link: VehicleLink, seq: int, n: float, e: float, alt: float, cmd: int = WP, frame: int = REL,
          p1: float = 0.0, p2: float = 0.0, mtype: int = MISSION) -> Any:
    lat, lon, _ = geo.to_global(link.origin, n, e, 0.0)
    return ml.MAVLink_mission_item_int_message(*VEHICLE, seq, frame, cmd, 0, 1, p1, p2, 0, math.nan,
                                               geo.to_e7(lat), geo.to_e7(lon), alt, mtype)


def _flying(link: VehicleLink) -> None:
    fl = link.fw.flight
    fl.booted(0.0, 0.0, 0.0, 0.0)
    fl.arm(True)
    fl.takeoff(1.0, 0.0)
    fl.state, fl.sp[2] = FlightState.HOVER, 1.0


def _send(link: VehicleLink, out: list[bytes], m: Any) -> list[Any]:
    link.receive(m.pack(G))
    return decode(out)


def _said(got: list[Any]) -> str:
    """What the STATUSTEXTs among `got` say, their chunks joined."""
    return "".join(m.text for m in got if m.get_type() == "STATUSTEXT")


def _upload(link: VehicleLink, out: list[bytes], items: list[Any], mtype: int = MISSION) -> list[Any]:
    """The ground station's side of an upload, answering each request; what the vehicle said last."""
    got = _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, len(items), mtype))
    while got and got[0].get_type() == "MISSION_REQUEST_INT":
        got = _send(link, out, items[got[0].seq])
    return got


def _three(link: VehicleLink) -> list[Any]:
    return [_item(link, 0, 0, 0, 1.5, TAKEOFF), _item(link, 1, 3, 0, 1.5, p1=1.0),
            _item(link, 2, 3, 3, 2.0), _item(link, 3, 0, 3, 1.5), _item(link, 4, 0, 0, 0, LAND)]


def test_a_mission_uploads_downloads_back_identical_and_survives_a_reboot(tmp_path: Path) -> None:
    link, out = vehicle_link(tmp_path / "ee.bin")
    items = _three(link)
    got = _upload(link, out, items)
    assert [m.get_type() for m in got] == ["MISSION_ACK"] and got[0].type == ml.MAV_MISSION_ACCEPTED
    assert (got[0].target_system, got[0].target_component) == GCS  # answered to who uploaded
    assert link.fw.flight.mission_progress.total == 5
    # a reboot: the EEPROM holds it; the download gives back what was uploaded, field for field
    link2, out2 = vehicle_link(tmp_path / "ee.bin")
    got = _send(link2, out2, ml.MAVLink_mission_request_list_message(*VEHICLE, MISSION))
    assert got[0].get_type() == "MISSION_COUNT" and got[0].count == 5
    for k, sent in enumerate(items):
        back = _send(link2, out2, ml.MAVLink_mission_request_int_message(*VEHICLE, k, MISSION))[0]
        fields = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "x", "y", "z",
                  "mission_type")
        assert [getattr(back, f) for f in fields] == [getattr(sent, f) for f in fields]
        assert math.isnan(back.param4) and back.current == 0
    # the float MISSION_REQUEST gets MISSION_ITEM, degrees as floats
    back = _send(link2, out2, ml.MAVLink_mission_request_message(*VEHICLE, 1, MISSION))[0]
    assert back.get_type() == "MISSION_ITEM" and back.x == pytest.approx(items[1].x / 1e7)
    assert link2.fw.flight.mission_progress.total == 5


def test_qgroundcontrol_s_connect_sequence_gets_a_count_for_each_list() -> None:
    link, out = vehicle_link()
    for t in (MISSION, FENCE, RALLY):  # what QGC asks on connecting, in this order
        got = _send(link, out, ml.MAVLink_mission_request_list_message(*VEHICLE, t))
        assert [(m.get_type(), m.count, m.mission_type) for m in got] == [("MISSION_COUNT", 0, t)]
        assert _send(link, out, ml.MAVLink_mission_ack_message(*VEHICLE, ml.MAV_MISSION_ACCEPTED, t)) == []


@pytest.mark.parametrize(("change", "result", "why"), [
    ({"command": ml.MAV_CMD_DO_DIGICAM_CONTROL}, ml.MAV_MISSION_UNSUPPORTED, "not a mission command"),
    ({"frame": ml.MAV_FRAME_BODY_FRD}, ml.MAV_MISSION_UNSUPPORTED_FRAME, "frame 12 is not taken"),
    ({"z": math.nan}, ml.MAV_MISSION_INVALID_PARAM7, "altitude nan is not a finite number"),
    ({"param1": math.nan}, ml.MAV_MISSION_INVALID_PARAM1, "hold time nan s"),
    ({"param2": -1.0}, ml.MAV_MISSION_INVALID_PARAM2, "acceptance radius -1.0 m"),
    ({"param4": math.inf}, ml.MAV_MISSION_INVALID_PARAM4, "yaw inf"),
    ({"x": 95 * 10**7}, ml.MAV_MISSION_INVALID_PARAM5_X, "not a latitude and longitude"),
    ({"n": 30.0}, ml.MAV_MISSION_INVALID_PARAM5_X, "30.0 m from home, past FENCE_RADIUS 20 m"),
    ({"z": 12.0}, ml.MAV_MISSION_INVALID_PARAM7, "altitude 12.00 m above home is outside (0, 10] m"),
    ({"z": -1.0}, ml.MAV_MISSION_INVALID_PARAM7, "altitude -1.00 m above home"),
])
def test_every_item_refusal_gets_its_mission_result_and_keeps_the_list_before(
        change: dict[str, float], result: int, why: str) -> None:
    link, out = vehicle_link()
    fence_on(link)
    decode(out)
    items = _three(link)
    assert _upload(link, out, items)[0].type == ml.MAV_MISSION_ACCEPTED
    n = change.pop("n", None)
    bad = _item(link, 2, n, 0, 2.0) if n is not None else items[2]
    for k, v in change.items():
        setattr(bad, k, v)
    got = _upload(link, out, [*items[:2], bad, *items[3:]])
    assert got[0].get_type() == "MISSION_ACK" and got[0].type == result
    assert why in _said(got) and "mission item 2" in _said(got)
    assert len(link.missions.store.lists[MISSION]) == 5  # the list before stands


def test_the_list_level_refusals() -> None:
    link, out = vehicle_link()
    too_many = link.missions.store.capacity + 1
    got = _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, too_many, MISSION))
    assert got[0].type == ml.MAV_MISSION_NO_SPACE and "holds 75 items" in _said(got)
    got = _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, 2, 7))  # no such mission type
    assert got[0].type == ml.MAV_MISSION_UNSUPPORTED
    for msg in (ml.MAVLink_mission_write_partial_list_message(*VEHICLE, 0, 1, MISSION),
                ml.MAVLink_mission_request_partial_list_message(*VEHICLE, 0, 1, MISSION)):
        assert _send(link, out, msg)[0].type == ml.MAV_MISSION_UNSUPPORTED
    got = _send(link, out, ml.MAVLink_mission_request_int_message(*VEHICLE, 0, MISSION))
    assert got[0].type == ml.MAV_MISSION_INVALID_SEQUENCE  # nothing stored
    items = _three(link)
    got = _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, 5, MISSION))
    assert got[0].seq == 0
    other = encoder(Peer(GCS.sysid - 1, GCS.compid))  # a second ground station meanwhile
    link.receive(ml.MAVLink_mission_count_message(*VEHICLE, 1, MISSION).pack(other))
    got = decode(out)
    assert got[0].type == ml.MAV_MISSION_DENIED and "system 255 is uploading" in _said(got)
    assert _send(link, out, items[0])[0].seq == 1
    assert _send(link, out, items[0]) == []  # a duplicate (its request crossed it): ignored
    got = _send(link, out, items[3])  # one skipped
    assert got[0].type == ml.MAV_MISSION_INVALID_SEQUENCE and link.missions.store.lists[MISSION] == []


def test_an_unanswered_request_is_sent_again_then_the_upload_is_cancelled() -> None:
    link, out = vehicle_link()
    items = _three(link)
    link.tick(0)
    decode(out)
    _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, 5, MISSION))
    _send(link, out, items[0])
    requests = []
    t = 0
    for _ in range(RETRIES + 1):
        t += TIMEOUT_US
        link.tick(t)
        requests += [m for m in decode(out) if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK")]
    assert [(m.get_type(), m.seq) for m in requests[:RETRIES]] == [("MISSION_REQUEST_INT", 1)] * RETRIES
    ack = requests[RETRIES]
    assert ack.get_type() == "MISSION_ACK" and ack.type == ml.MAV_MISSION_OPERATION_CANCELLED
    assert link.missions.store.lists[MISSION] == []
    late = _send(link, out, items[1])  # too late: no upload is open, and it is said so
    assert late[0].type == ml.MAV_MISSION_ERROR and "no upload is open" in _said(late)


def test_clear_and_set_current_and_no_upload_while_the_mission_flies() -> None:
    link, out = vehicle_link()
    _flying(link)
    assert _upload(link, out, _three(link))[0].type == ml.MAV_MISSION_ACCEPTED
    got = _send(link, out, ml.MAVLink_mission_set_current_message(*VEHICLE, 3))
    assert got[0].get_type() == "MISSION_CURRENT" and got[0].seq == 3 and got[0].total == 5
    link.receive(ml.MAVLink_command_long_message(*VEHICLE, ml.MAV_CMD_DO_SET_MODE, 0, 1, 4, 4, 0, 0, 0,
                                                 0).pack(G))
    assert link.fw.flight.state == FlightState.MISSION
    decode(out)
    got = _upload(link, out, _three(link))
    assert got[0].type == ml.MAV_MISSION_DENIED and "being flown" in _said(got)
    got = _send(link, out, ml.MAVLink_mission_clear_all_message(*VEHICLE, ml.MAV_MISSION_TYPE_ALL))
    assert got[0].type == ml.MAV_MISSION_DENIED
    link.receive(ml.MAVLink_command_long_message(*VEHICLE, ml.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 0, 0, 0,
                                                 0).pack(G))
    decode(out)
    got = _send(link, out, ml.MAVLink_mission_clear_all_message(*VEHICLE, ml.MAV_MISSION_TYPE_ALL))
    assert got[0].type == ml.MAV_MISSION_ACCEPTED and link.fw.flight.mission_progress.total == 0


def test_a_fence_polygon_refuses_setpoints_and_items_outside_it() -> None:
    link, out = vehicle_link()
    fence_on(link)
    decode(out)
    _flying(link)
    square = [_item(link, k, n, e, 0.0, ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, p1=4.0, mtype=FENCE)
              for k, (n, e) in enumerate(((-5, -5), (-5, 5), (5, 5), (5, -5)))]
    bad = [*square[:3], _item(link, 3, 5, -5, 0.0, ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, p1=5.0,
                              mtype=FENCE)]
    got = _upload(link, out, bad, FENCE)
    assert got[0].type == ml.MAV_MISSION_INVALID_PARAM1 and "4 vertices" in _said(got)
    assert _upload(link, out, square, FENCE)[0].type == ml.MAV_MISSION_ACCEPTED
    fl = link.fw.flight
    assert fl.goto(4.0, -4.0, 1.0, None).result == ml.MAV_RESULT_ACCEPTED
    assert fl.goto(6.0, 0.0, 1.0, None).cause == Refusal.ZONE
    got = _upload(link, out, [_item(link, 0, 8, 0, 1.5)])
    assert got[0].type == ml.MAV_MISSION_INVALID_PARAM5_X and "outside the fence's inclusion" in _said(got)
    assert link.missions.store.used() == 4  # the fence's four


def test_a_return_goes_to_the_nearest_rally_point() -> None:
    link, out = vehicle_link()
    _flying(link)
    rally = [_item(link, 0, 6, 0, 0, ml.MAV_CMD_NAV_RALLY_POINT, mtype=RALLY)]
    assert _upload(link, out, rally, RALLY)[0].type == ml.MAV_MISSION_ACCEPTED
    fl = link.fw.flight
    fl.sp[:2] = [5.0, 0.0]
    fl.rtl()
    assert fl.rtl_to == pytest.approx((6.0, 0.0), abs=0.01) and "rally point" in fl.events[-1]  # degE7
    fl.hold(-1.0, 0.0, 1.0)
    fl.rtl()
    assert fl.rtl_to == fl.home


def test_the_store_s_region_and_an_old_image(tmp_path: Path) -> None:
    """The parameter store ends where the mission store begins; an image written before the mission
    store existed (its parameter region ran to the timestamp ring, all but its first slots erased) keeps
    its parameters and gains an empty mission store; a list whose CRC fails is dropped and said."""
    path = tmp_path / "ee.bin"
    old = ParamStore(Eeprom(path), 0, TS_BASE)
    old.set("FENCE_RADIUS", 12.0)
    p = Params(path)
    assert p.values["FENCE_RADIUS"] == 12.0 and p.problems == []
    store = MissionStore(p.eeprom, MISSION_BASE, MISSION_LEN)
    assert store.capacity == 75 and store.problems == [] and store.lists[MISSION] == []
    store.replace(RALLY, [Item(ml.MAV_FRAME_LOCAL_NED, ml.MAV_CMD_NAV_RALLY_POINT, 1, 0, 0, 0, 0,
                               10000, 0, 0.0)])
    raw = bytearray(path.read_bytes())
    raw[MISSION_BASE + 20 + 5] ^= 0x40  # a bit of the rally point's record
    path.write_bytes(bytes(raw))
    again = MissionStore(Params(path).eeprom, MISSION_BASE, MISSION_LEN)
    assert again.lists[RALLY] == [] and again.problems == ["EEPROM rally list fails its check: dropped"]


def test_a_mission_flown_by_the_firmware_from_the_ground_to_its_landing() -> None:
    """The fixed-point firmware with real sensors in the paper's disturbance: a takeoff, three global
    waypoints (the first holds 1 s), a land; uploaded on the bytes, started armed on the ground with
    DO_SET_MODE AUTO/MISSION. Every item is reached in order (MISSION_ITEM_REACHED), MISSION_CURRENT
    follows, the aircraft passes within each waypoint's acceptance radius, lands and disarms."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="paper", duration=60.0, seed=4)
    link, veh, runner, out = linked_flight(cfg)
    fw = link.fw
    decode(out)
    items = _three(link)
    assert _upload(link, out, items)[0].type == ml.MAV_MISSION_ACCEPTED
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, 129, 4, 4))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED] * 2 and fw.flight.state == FlightState.MISSION
    closest = [math.inf] * 5
    wps = {1: (3.0, 0.0, 1.5), 2: (3.0, -3.0, 2.0), 3: (0.0, -3.0, 1.5)}  # paper frame: y west
    reached: list[int] = []
    current: list[int] = []

    def watch() -> None:
        s = veh.state
        for k, p in wps.items():
            closest[k] = min(closest[k], math.dist((s[0], s[1], s[2]), p))

    for _ in range(60 * 5):
        fly_link(link, runner, 0.2, watch)
        for m in decode(out):
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif m.get_type() == "MISSION_CURRENT" and (not current or current[-1] != m.seq):
                current.append(m.seq)
        if fw.flight.state == FlightState.DISARMED:
            break
    assert reached == [0, 1, 2, 3, 4] and current == [0, 1, 2, 3, 4], (reached, current)
    assert fw.flight.state == FlightState.DISARMED and veh.state[2] < 0.01
    for k in wps:
        assert closest[k] < 0.2, (k, closest)  # WAYPOINT's acceptance radius 0 is 0.2 m


def test_autopilot_version_says_exactly_what_the_vehicle_does() -> None:
    """Each capability bit claimed is answered on the bytes; the others (FTP, terrain, attitude targets,
    flight termination, ...) are not claimed."""
    link, out = vehicle_link()
    _flying(link)
    link.receive(command(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    (av,) = [m for m in decode(out) if m.get_type() == "AUTOPILOT_VERSION"]
    caps = ml.enums["MAV_PROTOCOL_CAPABILITY"].items()
    claimed = {e.name.removeprefix("MAV_PROTOCOL_CAPABILITY_") for bit, e in caps
               if bit & av.capabilities and "ENUM_END" not in e.name}
    assert claimed == {"MAVLINK2", "PARAM_FLOAT", "COMMAND_INT", "MISSION_INT", "MISSION_FLOAT",
                       "MISSION_FENCE", "MISSION_RALLY", "SET_POSITION_TARGET_LOCAL_NED",
                       "SET_POSITION_TARGET_GLOBAL_INT"}
    for t in (FENCE, RALLY):  # the fence and rally lists
        assert _send(link, out, ml.MAVLink_mission_request_list_message(*VEHICLE, t))[0].count == 0
    items = _three(link)
    assert _upload(link, out, items)[0].type == ml.MAV_MISSION_ACCEPTED  # MISSION_INT
    assert _send(link, out, ml.MAVLink_mission_request_message(*VEHICLE, 0, MISSION))[0].get_type() == \
        "MISSION_ITEM"  # MISSION_FLOAT
    lat, lon, _ = geo.to_global(link.origin, 1.0, 0.0, 0.0)
    link.receive(ml.MAVLink_set_position_target_global_int_message(
        0, *VEHICLE, REL, 0x0DF8, geo.to_e7(lat), geo.to_e7(lon), 1.0, 0, 0, 0, 0, 0, 0, 0, 0).pack(G))
    assert decode(out) == [] and link.fw.flight.goal is not None  # SET_POSITION_TARGET_GLOBAL_INT
    link.receive(ml.MAVLink_command_int_message(*VEHICLE, ml.MAV_FRAME_GLOBAL, ml.MAV_CMD_NAV_LAND, 0, 0, 0,
                                                0, 0, 0, 0, 0, 0).pack(G))
    assert [m.result for m in decode(out) if m.get_type() == "COMMAND_ACK"] == [ml.MAV_RESULT_ACCEPTED]


def test_a_mission_releases_its_payload_over_a_waypoint() -> None:
    """The sim hangs 0.2 kg on the release; the mission's DO_GRIPPER (release) item opens PORTA0 after the
    first waypoint, the harness frame carries the pin to the sim, the payload falls there (the airframe's
    mass is m again) and the aircraft, lighter, flies on to its landing."""
    cfg = RunConfig(engine="firmware", sensors="real", wind="none", duration=60.0, seed=5)
    link, veh, runner, out = linked_flight(cfg)
    fw = link.fw
    veh.set_payload(0.2)
    release = ml.MAVLink_mission_item_int_message(*VEHICLE, 2, ml.MAV_FRAME_MISSION, ml.MAV_CMD_DO_GRIPPER,
                                                  0, 1, 1, ml.GRIPPER_ACTION_RELEASE, 0, 0, 0, 0, 0, MISSION)
    items = [_item(link, 0, 0, 0, 1.0, TAKEOFF), _item(link, 1, 2, 0, 1.0, p1=1.0), release,
             _item(link, 3, 0, 0, 1.0), _item(link, 4, 0, 0, 0, LAND)]
    for k, it in enumerate(items):
        it.seq = k
    decode(out)
    assert _upload(link, out, items)[0].type == ml.MAV_MISSION_ACCEPTED
    link.receive(command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, 129, 4, 4))
    where = None
    for _ in range(300):
        fly_link(link, runner, 0.2)
        if runner.released_kg and where is None:
            where = (veh.state[0], veh.state[1])
        if fw.flight.state == FlightState.DISARMED:
            break
    texts = [m.text for m in decode(out) if m.get_type() == "STATUSTEXT"]
    assert "mission: payload release open" in texts, texts
    assert runner.released_kg == [pytest.approx(0.2)] and veh.payload_kg == pytest.approx(0.0)
    assert where is not None and math.dist(where, (2.0, 0.0)) < 0.3  # over the waypoint held
    assert fw.flight.state == FlightState.DISARMED and fw.porta == 1


# ---- the review's cases, one each
def _flight_with(steps: list[Step], **params: Any) -> Flight:
    f = Flight(0.02, FlightParams(**params))
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.takeoff(1.0, 0.0)
    f.state, f.sp = FlightState.HOVER, [0.0, 0.0, 1.0, 0.0]
    f.set_mission(steps)
    return f


def _tick(f: Flight, seconds: float, vxy: float = 0.0) -> None:
    for _ in range(round(seconds / f.dt)):
        f.tick(f.sp[0], f.sp[1], f.sp[2], 0.0, math.nan, vxy)
        if f.turn is not None:  # the firmware's ORIENT: over at once here
            f.turn, f.turning = None, False


def test_a_waypoint_where_the_aircraft_is_still_has_its_height_checked() -> None:
    link, out = vehicle_link()
    fence_on(link)
    decode(out)
    here = _item(link, 1, 0, 0, 30.0)
    here.x = here.y = 0  # latitude and longitude 0: "where it is", 30 m up
    got = _upload(link, out, [_item(link, 0, 0, 0, 1.0, TAKEOFF), here])
    assert got[0].type == ml.MAV_MISSION_INVALID_PARAM7 and "altitude 30.00 m" in _said(got)


def test_without_a_fix_no_mission_return_or_offboard_starts() -> None:
    f = _flight_with([Step(StepKind.LOITER_UNLIM, 2.0, 0.0, 1.0)])
    f.faults["fix"] = "position fix lost"
    f.failsafe("fix", "position fix lost")
    for a in (f.start_mission(1.0), f.rtl(), f.offboard()):
        assert a.result == ml.MAV_RESULT_DENIED and "position fix is lost" in a.text
    _tick(f, f.params.fix_hold_s + 0.1)
    assert f.state == FlightState.LAND  # the failsafe's landing comes


def test_a_mission_turns_only_when_still_and_a_return_waits_for_a_turn() -> None:
    f = _flight_with([Step(StepKind.WAYPOINT, 2.0, 0.0, 1.0, heading=math.pi)])
    f.start_mission(1.0)
    _tick(f, 1.0, vxy=0.5)  # still moving from what came before: no turn yet
    assert f.turn is None and not f.turning and f.goal is None
    f.tick(f.sp[0], f.sp[1], f.sp[2], 0.0, math.nan, 0.05)
    assert f.turn == math.pi  # still: the turn, before the way there
    g = _flight_with([])
    g.sp[:2] = [3.0, 0.0]
    g.turning = True  # the paper's ORIENT under way
    g.rtl()
    for _ in range(50):
        g.tick(*g.sp[:3], 0.0)
    assert g.sp[:2] == [3.0, 0.0]  # the return waits for the turn: no setpoint left behind by metres


def test_offboard_takes_over_a_mission_from_its_stream() -> None:
    f = _flight_with([Step(StepKind.LOITER_UNLIM, 2.0, 0.0, 1.0)])
    f.start_mission(1.0)
    assert f.goto(1.0, 0.0, 1.0, None).cause == Refusal.NOT_HOVERING  # refused, but the stream is there
    assert f.offboard().result == ml.MAV_RESULT_ACCEPTED and f.state == FlightState.OFFBOARD


def test_an_upload_begun_before_the_mission_started_is_refused_at_its_end() -> None:
    link, out = vehicle_link()
    _flying(link)
    items = _three(link)
    assert _upload(link, out, items)[0].type == ml.MAV_MISSION_ACCEPTED
    assert _send(link, out, ml.MAVLink_mission_count_message(*VEHICLE, 2, MISSION))[0].seq == 0
    _send(link, out, items[0])
    link.receive(command(ml.MAV_CMD_DO_SET_MODE, 1, 4, 4))
    decode(out)
    got = _send(link, out, items[1])
    assert got[0].type == ml.MAV_MISSION_DENIED and "being flown" in _said(got)
    assert link.fw.flight.mission_progress.total == 5 and link.fw.flight.state == FlightState.MISSION


def test_a_float_item_without_a_position_and_a_lost_final_ack() -> None:
    link, out = vehicle_link()
    nan = math.nan
    speed = ml.MAVLink_mission_item_message(*VEHICLE, 0, ml.MAV_FRAME_MISSION, ml.MAV_CMD_DO_CHANGE_SPEED, 0,
                                            1, 1.0, 1.0, -1.0, 0.0, nan, nan, 0.0, MISSION)
    wp = ml.MAVLink_mission_item_message(*VEHICLE, 1, REL, WP, 0, 1, 0, 0, 0, nan, nan, nan, 1.5, MISSION)
    got = _upload(link, out, [speed, wp])
    assert got[0].type == ml.MAV_MISSION_INVALID_PARAM5_X  # a waypoint's NaN position: no latitude
    got = _upload(link, out, [speed])
    assert got[0].type == ml.MAV_MISSION_ACCEPTED  # (its NaN param5/6 kept as INT32_MAX: no value)
    again = _send(link, out, speed)  # its ACK was lost: the item comes again, the ACK is said again
    assert [(m.get_type(), m.type) for m in again] == [("MISSION_ACK", ml.MAV_MISSION_ACCEPTED)]
    assert len(link.missions.store.lists[MISSION]) == 1


def test_a_corrupt_list_leaves_the_lists_after_it(tmp_path: Path) -> None:
    path = tmp_path / "ee.bin"
    store = MissionStore(Params(path).eeprom, MISSION_BASE, MISSION_LEN)
    point = Item(ml.MAV_FRAME_LOCAL_NED, ml.MAV_CMD_NAV_RALLY_POINT, 1, 0, 0, 0, 0, 10000, 0, 0.0)
    store.replace(MISSION, [point._replace(command=WP, z=-1.0)])
    store.replace(RALLY, [point])
    raw = bytearray(path.read_bytes())
    raw[MISSION_BASE + 20 + 5] ^= 0x40  # the mission's record
    path.write_bytes(bytes(raw))
    again = MissionStore(Params(path).eeprom, MISSION_BASE, MISSION_LEN)
    assert again.lists[MISSION] == [] and again.lists[RALLY] == [point]


def test_change_speed_keeps_or_resets_and_a_mission_from_its_start_resets_it() -> None:
    steps = [Step(StepKind.SPEED, speed=0.5), Step(StepKind.SPEED, speed=-1.0),
             Step(StepKind.WAYPOINT, 1.0, 0.0, 1.0)]
    f = _flight_with(steps)
    f.start_mission(1.0)
    _tick(f, 0.04)
    assert f.mission.speed == 0.5  # -1: unchanged
    _tick(f, 5.0)
    f.mission.speed = 0.3
    f.start_mission(1.0)  # complete: from its first item again, at WPNAV_SPEED until it says otherwise
    assert f.mission_progress.current == 0 and f.mission.speed == 0.0
    lim = vehicle_link()[0].missions.limits()
    for p2, ok in ((-2.0, True), (-3.0, False)):
        it = Item(ml.MAV_FRAME_MISSION, ml.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, p2, -1.0, 0.0, 0, 0, 0.0)
        assert (check_item(MISSION, 0, it, lim) is None) == ok


def test_mission_start_s_param1_is_the_first_item() -> None:
    link, out = vehicle_link()
    _flying(link)
    assert _upload(link, out, _three(link))[0].type == ml.MAV_MISSION_ACCEPTED
    link.fw.flight.mission.seq = 3  # the mission complete
    link.receive(command(ml.MAV_CMD_MISSION_START, 0, 4))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED] and link.fw.flight.mission.seq == 0
    link.receive(command(ml.MAV_CMD_MISSION_START, 9, 9))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_DENIED]


def test_the_fence_holds_along_the_way_and_at_its_edge_a_stream_is_said_once() -> None:
    link, out = vehicle_link()
    fence_on(link)
    decode(out)
    _flying(link)
    ring = _item(link, 0, 5, 0, 0, ml.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, p1=1.0, mtype=FENCE)
    assert _upload(link, out, [ring], FENCE)[0].type == ml.MAV_MISSION_ACCEPTED
    fl = link.fw.flight
    a = fl.goto(10.0, 0.0, 1.0, None)
    assert a.cause == Refusal.ZONE and "the way there is inside a fence exclusion zone" in a.text
    fl.sp[:2] = [3.99, 0.0]  # at the zone's edge, a velocity stream into it
    link.tick(0)
    decode(out)
    t = 0
    for _ in range(100):
        t += 20_000
        link.tick(t)
        link.receive(ml.MAVLink_set_position_target_local_ned_message(
            0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0).pack(G))
    texts = [m.text for m in decode(out) if m.get_type() == "STATUSTEXT"]
    assert len(texts) == 1 and "inside a fence exclusion zone" in texts[0], texts


def test_a_plan_s_fence_goes_up_before_its_mission() -> None:
    plan = load_plan(ROOT / "examples/square.plan")
    assert list(plan.lists) == [FENCE, RALLY, MISSION]


def test_the_gcs_failsafe_acts_when_a_mission_it_was_silent_through_ends() -> None:
    f = _flight_with([Step(StepKind.WAYPOINT, 5.0, 0.0, 1.0, hold_s=10.0)], gcs_failsafe=True)
    f.gcs_seen()
    f.start_mission(1.0)
    _tick(f, 8.0)
    assert f.state == FlightState.MISSION and not f.returning  # the mission flies on without its GCS
    _tick(f, 10.0)
    assert f.returning or f.sp[:2] == [0.0, 0.0]  # complete: then the failsafe brings it home
    assert any("GCS lost" in e for e in f.events)


def test_a_mission_without_a_takeoff_started_on_the_ground_climbs_to_mis_takeoff_alt_first() -> None:
    """MAVSDK's mission example: waypoints only, started armed on the ground. PX4 takes off to
    MIS_TAKEOFF_ALT first, then flies the first waypoint; so does this vehicle. With the fence on, a
    MIS_TAKEOFF_ALT above FENCE_ALT_MAX refuses the start and changes nothing."""
    f = Flight(0.02, FlightParams(takeoff_alt_m=3.0, climb_mps=1.0))
    f.booted(0.0, 0.0, 0.0, 0.0)
    f.arm(True)
    f.set_mission([Step(StepKind.SPEED, speed=4.0), Step(StepKind.WAYPOINT, 2.0, 0.0, 5.0)])
    ans = f.start_mission(0.0)
    assert ans.result == ml.MAV_RESULT_ACCEPTED and f.state == FlightState.MISSION
    assert "after a takeoff to 3.00 m (MIS_TAKEOFF_ALT)" in f.events[-1]
    assert f.mission.climbing and not f.airborne  # taking off: EXTENDED_SYS_STATE says so
    _tick(f, 1.5)
    assert f.sp[:3] == [0.0, 0.0, pytest.approx(1.5)] and f.goal is None  # straight up, the waypoint waits
    while "takeoff complete: 3.00 m" not in f.events:
        assert f.goal is None and f.sp[2] < 3.0
        _tick(f, 0.02)
    assert f.sp[2] == 3.0 and not f.mission.climbing and f.mission.progress.current == 0
    _tick(f, 0.1)
    assert f.goal == (2.0, 0.0, 5.0) and f.mission.speed == 4.0  # then the waypoint, at the item's speed
    _tick(f, 10.0)
    assert "mission item 1 reached" in f.events and f.mission.progress.current == 2

    g = Flight(0.02, FlightParams(takeoff_alt_m=12.0, fence=True, max_alt_m=10.0))
    g.booted(0.0, 0.0, 0.0, 0.0)
    g.arm(True)
    g.set_mission([Step(StepKind.WAYPOINT, 2.0, 0.0, 5.0)])
    ans = g.start_mission(0.0)
    assert ans.result == ml.MAV_RESULT_DENIED and g.state == FlightState.ARMED
    assert ans.text == "mission refused: its takeoff to MIS_TAKEOFF_ALT, 12 m, is above 10 m"
