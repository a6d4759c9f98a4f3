"""The files a person hands the ground station, at their worst: plans with NaN and infinite frames and
commands, JSON nested 100,000 deep, a 100,000-line WPL, /dev/zero, a pipe with no writer, a file of
200 MB, bytes that are not UTF-8. Each is refused in words naming the file and the line, item or field,
and why, through the shell's own dispatch, and the shell goes on; none is read whole into memory. And a
plan whose mission the firmware's vehicle link refuses leaves the vehicle's fence and rally as they were.
"""

from __future__ import annotations

import collections
import json
import os
import select
import socket
import threading
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_model.app.mission import MissionStore
from firmware_model.app.params import MISSION_BASE, MISSION_LEN, Params
from groundstation import missions
from groundstation.commands import FAILED, OK, USAGE, Commands
from groundstation.missions import PlanError, load_plan
from groundstation.shell import script_lines, wait_for_vehicle
from groundstation.station import Station
from mavdialect import mavlink as ml
from mavdialect.mission_items import FENCE, RALLY, Item
from tests import ROOT
from tests.helpers import vehicle_link
from tests.processes import free_udp_port

SQUARE = ROOT / "examples/square.plan"


@pytest.fixture
def cmds() -> Iterator[Commands]:
    """The shell's command layer on a station with no vehicle: a file is refused before anything is sent."""
    said: list[str] = []
    st = Station(f"udpin:127.0.0.1:{free_udp_port()}", None, said.append)
    c = Commands(st, said.append)
    c.said = said  # type: ignore[attr-defined]
    yield c
    st.close()


def _refused(cmds: Commands, line: str, code: int = FAILED) -> str:
    """What the shell said of a line it refused; then it goes on taking commands."""
    said: list[str] = cmds.said  # type: ignore[attr-defined]
    n0 = len(said)
    assert cmds.execute(line) == code, [s[:300] for s in said[n0:]]
    out = "\n".join(said[n0:])
    assert "failed inside the ground station" not in out, out[:300]
    assert cmds.execute("help wp") == OK  # the shell is still there
    return out


def _plan(items: str) -> str:
    return '{"fileType": "Plan", "mission": {"items": [' + items + "]}}"


@pytest.mark.parametrize(("frame", "command", "field", "value"), [
    ("NaN", "16", "frame", "nan"),
    ("Infinity", "16", "frame", "inf"),
    ("3", "NaN", "command", "nan"),
    ("3", "-Infinity", "command", "-inf"),
    ("1e400", "16", "frame", "inf"),
])
def test_nan_and_infinite_frames_and_commands_are_refused_naming_the_item_and_field(
        cmds: Commands, tmp_path: Path, frame: str, command: str, field: str, value: str) -> None:
    f = tmp_path / "nan.plan"
    ok = '{"type": "SimpleItem", "frame": 3, "command": 16, "params": [0, 0, 0, 0, 0, 0, 1]}'
    f.write_text(_plan(ok + ', {"type": "SimpleItem", "frame": ' + frame + ', "command": ' + command
                       + ', "params": [0, 0, 0, 0, 0, 0, 1]}'))
    out = _refused(cmds, f"wp load {f}")
    assert f"{f}: mission item 1: {field} {value} is not a whole number" in out, out


@pytest.mark.parametrize(("param", "why"), [
    ("1" + "0" * 400, "does not fit a float32"),  # an integer no float holds
    ("1" + "0" * 5000, "not JSON that can be read"),  # more digits than Python converts
], ids=["400-digits", "5001-digits"])
def test_a_parameter_too_big_for_any_number_is_refused_naming_it(cmds: Commands, tmp_path: Path, param: str,
                                                                 why: str) -> None:
    f = tmp_path / "big.plan"
    f.write_text(_plan('{"type": "SimpleItem", "frame": 3, "command": 16, "params": [' + param
                       + ", 0, 0, 0, 0, 0, 1]}"))
    out = _refused(cmds, f"wp load {f}")
    assert str(f) in out and why in out, out


def test_json_nested_100000_deep_is_refused_by_its_depth(cmds: Commands, tmp_path: Path) -> None:
    f = tmp_path / "deep.plan"
    f.write_text('{"fileType": "Plan",\n"mission": ' + "[" * 100_000 + "]" * 100_000 + "}")
    out = _refused(cmds, f"wp load {f}")
    assert f"{f}: line 2: JSON nested more than 32 deep" in out, out
    f.write_text('{"fileType": "Plan", "a": "' + "[" * 100 + '", "mission": {"items": []}}')  # in a string
    load_plan(f)


def _wpl(n: int) -> str:
    return "QGC WPL 110\n" + "".join(f"{k}\t0\t3\t16\t0\t0\t0\t0\t0\t0\t1\t1\n" for k in range(n))


def test_a_100000_line_wpl_is_refused_by_its_size(cmds: Commands, tmp_path: Path) -> None:
    f = tmp_path / "long.waypoints"
    f.write_text(_wpl(100_000))
    out = _refused(cmds, f"wp load {f}")
    from groundstation.files import MAX_BYTES, size_text

    assert f"{f}: {size_text(f.stat().st_size)}, more than a plan may have ({size_text(MAX_BYTES)}); " \
           "not read" in out, out


def test_a_plan_of_more_items_than_any_vehicle_holds_is_refused_at_the_first_too_many(
        cmds: Commands, tmp_path: Path) -> None:
    store = MissionStore(Params(None).eeprom, MISSION_BASE, MISSION_LEN)
    n = missions.MAX_ITEMS
    f = tmp_path / "many.waypoints"
    f.write_text(_wpl(n + 1))
    out = _refused(cmds, f"wp load {f}")
    assert f"{f}: line {n + 2}: more than {n} items in the plan" in out, out
    assert store.capacity < n < 1 << 16  # above what the vehicle holds, within MISSION_COUNT's uint16
    doc = {"fileType": "Plan", "mission": {"items": []}, "rallyPoints": {"points": [[0, 0, 1]] * (n + 1)}}
    f.write_text(json.dumps(doc))
    with pytest.raises(PlanError, match=rf"{f}: rallyPoints: more than {n} items in the plan"):
        load_plan(f)


@pytest.mark.parametrize(("line", "what"), [("wp load /dev/zero", "a plan"),
                                          ("param load /dev/zero", "a parameter file")])
def test_dev_zero_is_read_no_further_than_the_limit(cmds: Commands, line: str, what: str) -> None:
    tracemalloc.start()
    try:
        out = _refused(cmds, line)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    from groundstation.files import MAX_BYTES, size_text

    assert f"/dev/zero: more than {what} may have ({size_text(MAX_BYTES)}); read no further" in out, out
    assert peak < 4 * MAX_BYTES, peak


@pytest.mark.parametrize("kind", ["wp", "param", "script"])
def test_a_file_over_the_limit_is_refused_by_its_size_without_reading_it(cmds: Commands, tmp_path: Path,
                                                                         kind: str) -> None:
    f = tmp_path / "huge"
    with f.open("wb") as h:  # 200 MB, sparse: nothing is written
        h.truncate(200 << 20)
    tracemalloc.start()
    try:
        if kind == "script":
            with pytest.raises(ValueError) as e:
                script_lines(f)
            out = str(e.value)
        else:
            out = _refused(cmds, f"{kind} load {f}")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20, peak  # not a byte of it read
    from groundstation.files import MAX_BYTES, size_text

    assert f"{f}: {200 << 20} bytes (200.0 MiB), more than a" in out, out
    assert f"({size_text(MAX_BYTES)}); not read" in out, out


def test_a_pipe_with_no_writer_does_not_hang_the_shell(cmds: Commands, tmp_path: Path) -> None:
    fifo = tmp_path / "plan.fifo"
    os.mkfifo(fifo)
    done: list[int] = []
    t = threading.Thread(target=lambda: done.append(cmds.execute(f"wp load {fifo}")), daemon=True)
    t.start()
    t.join(5.0)
    blocked = t.is_alive()
    if blocked:  # in its open: a writer lets it go
        with fifo.open("wb"):
            pass
        t.join(5.0)
    assert not blocked and done == [FAILED]
    said: list[str] = cmds.said  # type: ignore[attr-defined]
    assert f"{fifo}: neither a QGroundControl plan" in said[-1], said


@pytest.mark.parametrize(("kind", "text"), [
    ("wp", b"QGC WPL 110\n0\t1\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t3\t16\t0\t0\t0\t0\t1\t2\xff\t3\t1\n"),
    ("param", b"# params\nCMAC_NU 0.1\nCMAC\xc3\x28 0.2\n"),
])
def test_bytes_that_are_not_utf8_are_refused_naming_their_line(cmds: Commands, tmp_path: Path, kind: str,
                                                              text: bytes) -> None:
    f = tmp_path / "bad.txt"
    f.write_bytes(text)
    out = _refused(cmds, f"{kind} load {f}")
    assert f"{f} is not a text file: line 3, byte " in out and "is not UTF-8" in out, out


def test_a_wpl_value_is_refused_naming_its_column(tmp_path: Path) -> None:
    f = tmp_path / "m.waypoints"
    f.write_text("QGC WPL 110\n0\t1\tnan\t16\t0\t0\t0\t0\t1\t2\t3\t1\n")
    with pytest.raises(PlanError, match=r"line 2: not numbers: FRAME 'nan' is not a whole number"):
        load_plan(f)
    f.write_text("QGC WPL 110\n0\t7\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n")
    with pytest.raises(PlanError, match=r"line 2: CURRENT 7 is not a whole number 0 \.\. 1"):
        load_plan(f)
    f.write_text("QGC WPL 110\n0\t1\t3\t60000\t0\t0\t0\t0\t1\t2\t3\t1\n")
    with pytest.raises(PlanError, match=r"line 2: command 60000 is not a MAV_CMD"):
        load_plan(f)


# ---- all or nothing, against the firmware's vehicle link
class _Vehicle:
    """The firmware's vehicle link in this process on a loopback UDP socket: the ground station's upload
    goes over real MAVLink bytes, and the vehicle's store can be looked at directly."""

    def __init__(self, gcs_port: int) -> None:
        self.link, self._out = vehicle_link()
        self.lock = threading.Lock()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.connect(("127.0.0.1", gcs_port))
        self.heard: collections.Counter[str] = collections.Counter()  # the messages that came, by type
        self._rx = ml.MAVLink(None)
        self._rx.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def lists(self) -> dict[int, list[Item]]:
        with self.lock:
            return {t: list(v) for t, v in self.link.missions.store.lists.items()}

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                self.link.tick(int((time.monotonic() - t0) * 1e6))
                out = list(self._out)
                self._out.clear()
            for b in out:
                try:
                    self._sock.send(b)
                except OSError:  # nobody listening yet
                    pass
            while select.select([self._sock], [], [], 0.005)[0]:
                try:
                    data = self._sock.recv(65536)
                except OSError:
                    break
                with self.lock:
                    self.link.receive(data)
                    self.heard.update(m.get_type() for m in self._rx.parse_buffer(data) or [])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._sock.close()


@pytest.fixture
def flown() -> Iterator[tuple[Commands, _Vehicle, list[str]]]:
    """The ground station's commands against the firmware's vehicle link on loopback UDP, and what the
    ground station said."""
    port = free_udp_port()
    said: list[str] = []
    st = Station(f"udpin:127.0.0.1:{port}", None, said.append)
    vehicle = _Vehicle(port)
    try:
        assert wait_for_vehicle(st, 10.0), said
        yield Commands(st, said.append), vehicle, said
    finally:
        vehicle.close()
        st.close()


def test_a_plan_whose_mission_the_vehicle_refuses_leaves_its_fence_and_rally_as_they_were(
        flown: tuple[Commands, _Vehicle, list[str]], tmp_path: Path) -> None:
    cmds, vehicle, said = flown
    assert cmds.execute(f"wp load {SQUARE}") == OK, said
    before = vehicle.lists()
    doc = json.loads(SQUARE.read_text())
    doc["geoFence"]["circles"][0]["circle"]["radius"] = 30  # another fence, two rally points
    first = doc["rallyPoints"]["points"][0]
    doc["rallyPoints"]["points"] = [[first[0] + 1e-4, first[1], 2.0], first]
    doc["mission"]["items"][3]["params"][4] += 0.2  # a waypoint 22 km north: past the aircraft's reach
    f = tmp_path / "far.plan"
    f.write_text(json.dumps(doc))
    assert load_plan(f).lists[FENCE] != before[FENCE] and load_plan(f).lists[RALLY] != before[RALLY]
    n0 = len(said)
    assert cmds.execute(f"wp load {f}") == FAILED
    out = "\n".join(said[n0:])
    assert "mission upload: INVALID_PARAM5_X (mission item 3 (NAV_WAYPOINT): " in out, out
    assert "past the aircraft's reach" in out, out
    assert "the plan is not loaded: rally and fence put back as the vehicle held them" in out, out
    assert vehicle.lists() == before  # the fence and rally too, not only the mission
    assert cmds.execute("wp list") == OK and said[-1].startswith("mission: 7 items")


def test_a_parameter_file_of_unknown_names_is_refused_without_asking_for_each(
        flown: tuple[Commands, _Vehicle, list[str]], tmp_path: Path) -> None:
    cmds, vehicle, said = flown
    f = tmp_path / "ardupilot.param"
    f.write_text("CMAC_NU 0.1\n" + "".join(f"NOT_HERE_{k} 1\n" for k in range(100)))
    assert cmds.execute(f"param load {f}") == FAILED
    assert "1 set, 0 unchanged, 100 refused: no parameter NOT_HERE_0; " in said[-1], said[-1]
    with vehicle.lock:
        assert vehicle.link.params.values["CMAC_NU"] == pytest.approx(0.1)
        assert vehicle.heard["PARAM_REQUEST_LIST"] < 5, vehicle.heard  # the list once, not per name


def test_a_parameter_name_of_100000_letters_is_refused_in_a_line(cmds: Commands, tmp_path: Path) -> None:
    f = tmp_path / "p.param"
    f.write_text("CMAC_NU 0.1\n" + "X" * 100_000 + " 1\n")
    out = _refused(cmds, f"param load {f}", USAGE)
    assert f"{f}:2: '{'X' * 40}' is not a parameter name" in out and "X" * 41 not in out, out[:300]
