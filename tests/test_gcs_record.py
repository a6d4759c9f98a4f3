"""The ground station without processes: tlogs written and read back, the flight record's phases, wind
periods, RMS and packet loss against a log whose numbers are known, the CSV and the plot, the command
layer's usage errors and its tab completion."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from groundstation import record, tlog
from groundstation.commands import BY_NAME, OK, USAGE, Commands, split_commands
from groundstation.files import FileError
from groundstation.plot import plot
from groundstation.station import Station
from mavdialect import mavlink as ml
from mavdialect.modes import custom_mode
from mavdialect.wire import GCS as GCS_ID
from mavdialect.wire import SIM, VEHICLE, FlightState
from tests.helpers import encoder
from tests.processes import free_udp_port

VEH, BENCH, GCS = encoder(VEHICLE), encoder(SIM), encoder(GCS_ID)


def _write(w: tlog.TlogWriter, mav: ml.MAVLink, m: object) -> None:
    w.write(bytes(m.pack(mav)))  # type: ignore[attr-defined]
    mav.seq = (mav.seq + 1) % 256  # as MAVLink.send counts them


def _flight(path: Path) -> None:
    """10 s of hover at 10 Hz: phase A (0-5 s) with errors (3, 4, 5) cm in X0, Y0, Z0, phase B (5-10 s,
    settle 1 s) with 6 cm in X0 and the paper's disturbance from 5 to 8 s; 3 packets lost in B."""
    w = tlog.TlogWriter(path)
    _write(w, VEH, ml.MAVLink_heartbeat_message(2, 0, 129, custom_mode(FlightState.HOVER), 4, 3))
    _write(w, VEH, ml.MAVLink_position_target_local_ned_message(0, 1, 0x0DF8, 0, 0, -1, 0, 0, 0, 0, 0, 0,
                                                                  0, 0))
    w.mark(record.phase_mark("A", 0.0))
    for k in range(100):
        t_ms = k * 100
        if k == 50:
            w.mark(record.phase_mark("B", 1.0))
            _write(w, GCS, ml.MAVLink_command_long_message(*SIM, ml.MAV_CMD_QS_SIM_DISTURBANCE, 0, 1, 1,
                                                           0.5, 6.283, 0, 0, 0))
            _write(w, BENCH, ml.MAVLink_command_ack_message(ml.MAV_CMD_QS_SIM_DISTURBANCE, 0, 0, 0, 0, 0))
        if k == 80:
            _write(w, GCS, ml.MAVLink_command_long_message(*SIM, ml.MAV_CMD_QS_SIM_DISTURBANCE, 0, 0, 1,
                                                           0.5, 6.283, 0, 0, 0))
            _write(w, BENCH, ml.MAVLink_command_ack_message(ml.MAV_CMD_QS_SIM_DISTURBANCE, 0, 0, 0, 0, 0))
        if k == 70:
            VEH.seq = (VEH.seq + 3) % 256  # three sent, never received
        sign = 1 if k % 2 else -1
        x = sign * (0.03 if k < 50 else 0.06)
        _write(w, VEH, ml.MAVLink_local_position_ned_message(t_ms, x, 0.04, -1 + 0.05, 0, 0, 0))
        if k % 2 == 0:
            _write(w, VEH, ml.MAVLink_qs_cmac_status_message(t_ms, [0.0] * 4, [0.0] * 4, [0.0] * 4,
                                                               [0.1 * k / 100, 0.01, 0.02, 0.03], [1] * 4,
                                                               0 if k < 50 else 1, 1, [0.2, 0, 0, 0]))
            _write(w, VEH, ml.MAVLink_servo_output_raw_message(t_ms * 1000, 0, 1500, 1510, 1520, 1530, 0, 0,
                                                                 0, 0))
    w.close()


def test_a_tlog_reads_back_with_its_marks_and_a_torn_tail_is_ignored(tmp_path: Path) -> None:
    p = tmp_path / "a.tlog"
    w = tlog.TlogWriter(p)
    _write(w, VEH, ml.MAVLink_heartbeat_message(2, 0, 0, 1, 3, 3))
    w.mark("phase calm")
    w.close()
    p.write_bytes(p.read_bytes() + b"\x00" * 8 + b"\xfd\x10")  # a record cut short by a crash
    msgs = [m for _, m in tlog.read(p)]
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "STATUSTEXT"]
    assert msgs[1].text == "gcs: phase calm" and msgs[1].get_srcSystem() == GCS_ID.sysid


def test_a_tlog_past_its_limit_is_refused_by_its_size_and_junk_is_skipped_to_the_next_frame(
        tmp_path: Path) -> None:
    """A sparse file past MAX_TLOG_BYTES: refused by its size, nothing read (before, it was read whole and
    stepped through byte by byte: minutes). A megabyte that is no frame before one that is: found."""
    big = tmp_path / "big.tlog"
    with big.open("wb") as f:
        f.truncate(tlog.MAX_TLOG_BYTES + 1)
    with pytest.raises(FileError, match=r"big\.tlog: .* bytes .*more than a tlog may have"):
        list(tlog.read(big))
    p = tmp_path / "junk.tlog"  # (the record's stamp set: a wall clock's bytes could read as a frame start)
    hb = ml.MAVLink_heartbeat_message(2, 0, 0, 1, 3, 3).pack(VEH)
    p.write_bytes(b"\x00" * (1 << 20) + (1_000_000).to_bytes(8, "big") + hb)
    assert [m.get_type() for _, m in tlog.read(p)] == ["HEARTBEAT"]


def test_the_record_knows_its_phases_wind_rms_and_losses(tmp_path: Path) -> None:
    p = tmp_path / "f.tlog"
    _flight(p)
    rec = record.load(p)
    assert len(rec.pos) == 100 and rec.t_end == pytest.approx(9.9)
    assert [(ph.name, ph.t0, ph.t1, ph.settle) for ph in rec.phases] == [("A", 0.0, 4.9, 0.0),
                                                                         ("B", 4.9, 9.9, 1.0)]
    assert rec.wind == [(4.9, 7.9, "paper D1 1 D2 0.5 w 6.28")]
    a, b = rec.summary()
    assert a.rms_m == pytest.approx((0.03, 0.04, 0.05)) and a.laws == "alt" and a.wind == "calm"
    assert b.rms_m == pytest.approx((0.06, 0.04, 0.05)) and b.laws == "emod" and b.wind.startswith("paper")
    assert a.lost == 0 and b.lost == 3 and a.received + b.received == 202
    assert b.max_w == pytest.approx(0.098)  # the largest of the four over B after its settling time
    table = record.format_table([a, b])
    assert "| A | 0-5 | alt | calm | 3.00 | 4.00 | 5.00 |" in table and "| 3 (" in table


def test_a_record_of_a_vehicle_that_never_came_up_has_its_table(tmp_path: Path) -> None:
    """`quadsitl fly` writes its table even when the vehicle did not come up: the log then holds the
    bench's messages and the GCS's marks, and no vehicle HEARTBEAT (no flight state)."""
    p = tmp_path / "none.tlog"
    w = tlog.TlogWriter(p)
    w.mark(record.phase_mark("A", 0.0))
    _write(w, BENCH, ml.MAVLink_command_ack_message(ml.MAV_CMD_QS_SIM_DISTURBANCE, 0, 0, 0, 0, 0))
    w.close()
    rec = record.load(p)
    assert rec.states == []
    rows = rec.summary()
    assert [r.name for r in rows] == ["A"] and all(math.isnan(v) for v in rows[0].rms_m)
    assert "| A |" in record.format_table(rows)
    rec.write_csv(tmp_path / "none.csv")


def test_csv_and_plot_from_a_record(tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    p = tmp_path / "f.tlog"
    _flight(p)
    rec = record.load(p)
    rec.write_csv(tmp_path / "f.csv")
    lines = (tmp_path / "f.csv").read_text().splitlines()
    head = lines[0].split(",")
    assert len(lines) == 101 and head[:4] == ["t_s", "n_m", "e_m", "d_m"] and "wmax_Z0" in head
    row = dict(zip(head, lines[60].split(","), strict=True))
    assert row["phase"] == "B" and row["wind"].startswith("paper") and row["law"] == "emod"
    assert float(row["err_y0_m"]) == pytest.approx(-0.04) and row["pwm1_us"] == "1500"
    png = plot(rec, tmp_path / "f.png")
    img = mpimg.imread(png)
    assert img.shape[0] > 500 and float(np.std(img[..., :3])) > 0.05  # drawn, not blank


@pytest.fixture
def cmds() -> Commands:
    said: list[str] = []
    st = Station(f"udpin:127.0.0.1:{free_udp_port()}", f"udpout:127.0.0.1:{free_udp_port()}", said.append)
    c = Commands(st, said.append)
    c.said = said  # type: ignore[attr-defined]
    yield c
    st.close()


BAD = [
    ("takof 1", "unknown command 'takof'; did you mean takeoff?"),
    ("takeoff", "takeoff: takes 1 argument, got 0"),
    ("takeoff high", "ALT must be a number, got 'high'"),
    ("takeoff nan", "ALT must be a finite number, got 'nan'"),
    ("goto 1 2", "goto: takes 3 to 4 arguments, got 2"),
    ("goto 1 2 x", "Z must be a number, got 'x'"),
    ("vel 1 2 3 4", "vel: takes 3 arguments, got 4"),
    ("adapt fast", "the law is alt or emod, got 'fast'"),
    ("adapt alt 3", "NU is the e-modification gain"),
    ("adapt emod -1", "NU must be at least 0"),
    ("learn maybe", "on or off, got 'maybe'"),
    ("wind", "what: paper, set, off or show"),
    ("wind blow", "unknown wind command 'blow'"),
    ("wind paper 1 2", "`wind paper` alone, or with all of D1 D2 W"),
    ("wind set 3", "SPEED and DIR are needed"),
    ("wind set 3 90 gust 1", "gust needs AMP and FREQ"),
    ("wind set 3 90 turb", "turb needs a value"),
    ("wind set 3 90 storm 2", "unknown option 'storm'"),
    ("payload heavy", "KG must be a number"),
    ("param", "what: list, get, set, save or load"),
    ("param set CMAC_NU abc", "VALUE must be a number, got 'abc'"),
    ("param get A_NAME_FAR_TOO_LONG", "is not a parameter name"),
    ("stream FOO 1", "no message FOO"),
    ("stream ATTITUDE -1", "RATE is 0 (off) or 0.0167 to 500 Hz"),
    ("log", "start FILE or stop"),
    ("plot", "a LOG, and optionally --out PNG"),
    ("phase a b", "expected 'settle S'"),
    ("wait", "SECONDS, or until CONDITION"),
    ("wait -1", "SECONDS must be at least 0"),
    ("wait until banana", "'banana' is not a state"),
    ("wait until alt ~ 1", "'~' is not a comparison"),
    ("wait until height > 1", "'height' is not a variable"),
    ("wait until alt > 1 timeout x", "timeout must be a number"),
    ("disarm now", "the only option is 'force'"),
    ("help nothing", "no command 'nothing'"),
    ("speed fast", "X must be a number"),
    ("status 'unclosed", "No closing quotation"),
    ("goto 1e39 0 -1", "X 1e39 is out of range"),
    ("stream \u00b2 1", "no message \u00b2"),
    ("stream ATTITUDE 1e-9", "RATE is 0 (off) or 0.0167 to 500 Hz"),
    ("phase 'a settle x'", "NAME is one word"),
    ("phase calm settle -2", "settle S must be at least 0"),
    ("plot f.tlog --out f.jpg", "the plot is a PNG"),
]


@pytest.mark.parametrize(("line", "says"), BAD)
def test_bad_commands_and_numbers_get_their_usage(cmds: Commands, line: str, says: str) -> None:
    assert cmds.execute(line) == USAGE
    out = "\n".join(cmds.said)  # type: ignore[attr-defined]
    assert says in out
    if not line.startswith(("takof", "status")):
        assert "usage: " + line.split()[0] in out  # the usage of the command follows the error


def test_a_bad_parameter_file_is_refused_with_its_line(cmds: Commands, tmp_path: Path) -> None:
    f = tmp_path / "p.param"
    f.write_text("# a comment\nCMAC_NU 0.1\nCMAC_ADAPT one\n")
    assert cmds.execute(f"param load {f}") == USAGE
    assert f"{f}:3: the value must be a number, got 'one'" in "\n".join(cmds.said)  # type: ignore[attr-defined]


def test_help_lists_every_command_and_each_has_usage(cmds: Commands) -> None:
    from groundstation.commands import COMMANDS, FAMILIES

    assert cmds.execute("help") == OK
    listing = cmds.said[-1]  # type: ignore[attr-defined]
    for title, _ in FAMILIES:  # under a heading a family
        assert f"\n {title}:\n" in listing
    for c in COMMANDS:
        assert f"  {c.name}" in listing
        assert cmds.execute(f"help {c.name}") == OK
        assert cmds.said[-1].startswith(f"usage: {c.usage}")  # type: ignore[attr-defined]


def test_tab_completion(cmds: Commands, tmp_path: Path) -> None:
    assert cmds.complete("wi", "wi") == ["wind "]
    assert cmds.complete("wind ", "") == ["paper ", "set ", "off ", "show "]
    assert cmds.complete("adapt e", "e") == ["emod "]
    assert cmds.complete("help ta", "ta") == ["takeoff "]
    assert cmds.complete("wait until ho", "ho") == ["hover "]
    assert cmds.complete("stream ATT", "ATT") == ["ATTITUDE "]
    assert cmds.complete("wind set 3 90 g", "g") == ["gust "]
    cmds.st.vparams.update({"CMAC_NU": 0.05, "CMAC_ADAPT": 0.0})
    assert cmds.complete("param set CMAC_N", "CMAC_N") == ["CMAC_NU "]
    (tmp_path / "flight.tlog").write_bytes(b"")
    assert cmds.complete(f"plot {tmp_path}/fl", f"{tmp_path}/fl") == [f"{tmp_path}/flight.tlog "]
    assert cmds.complete("nonsense ", "") == []


def test_commands_split_on_semicolons_outside_quotes() -> None:
    assert split_commands("arm; takeoff 1;; wait 'a;b'") == ["arm", " takeoff 1", " wait 'a;b'"]


def test_a_wait_counts_wall_time_while_the_vehicle_is_silent(cmds: Commands) -> None:
    import time

    t0 = time.monotonic()
    assert cmds.execute("wait 1.5") == OK
    assert 1.4 < time.monotonic() - t0 < 3.0
    assert cmds.execute("wait until hover timeout 1") == 1
    assert "timed out after 1 s waiting for hover (state is unknown, vehicle link down)" in cmds.said[-1]  # type: ignore[attr-defined]
    assert math.isnan(cmds.st.vtime)


def test_files_that_cannot_be_read_or_written_fail_in_words(cmds: Commands, tmp_path: Path) -> None:
    said: list[str] = cmds.said  # type: ignore[attr-defined]
    binary = tmp_path / "junk.param"
    binary.write_bytes(bytes(range(256)))
    assert cmds.execute(f"param load {binary}") == 1 and "is not a text file" in said[-1]
    assert cmds.execute(f"plot {tmp_path}") == 1 and "is not a file" in said[-1]  # a directory
    assert cmds.execute(f"plot {tmp_path}/none.tlog") == 1 and "no file" in said[-1]
    assert cmds.execute("log start /") == 1 and "is not a file name" in said[-1]
    assert cmds.execute(f"plot {binary}") == 1 and "no position telemetry" in said[-1]  # not a tlog
    log = tmp_path / "f.tlog"
    _flight(log)
    (tmp_path / "taken.png").mkdir()
    assert cmds.execute(f"plot {log} --out {tmp_path}/taken.png") == 1 and "cannot write" in said[-1]
    assert cmds.execute(f"log start {log}") == 1 and "exists: logs are not overwritten" in said[-1]
    assert log.stat().st_size > 1000  # the earlier flight is still there
    fresh = tmp_path / "g.tlog"
    (tmp_path / "g.csv").mkdir()  # where the CSV would go
    assert cmds.execute(f"log start {fresh}") == 0
    assert cmds.execute("log stop") == 1 and f"the log {fresh} is kept" in said[-1]
    assert fresh.exists()
    assert cmds.execute(f"log start {tmp_path}/h.csv") == 0 and cmds.execute("log stop") == 0
    assert not (tmp_path / "h.csv").read_bytes().startswith(b"t_s")  # the log, not replaced by its CSV
    assert (tmp_path / "h.csv.csv").read_text().startswith("t_s")


def test_a_fault_inside_a_command_is_reported_and_the_shell_goes_on(cmds: Commands,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(self: Commands, a: list[str]) -> str:
        raise RuntimeError("a bug")

    monkeypatch.setitem(BY_NAME, "status", dataclasses.replace(BY_NAME["status"], run=broken))
    assert cmds.execute("status") == 1
    assert cmds.said[-1] == "status: failed inside the ground station: RuntimeError: a bug"  # type: ignore[attr-defined]
    assert cmds.execute("help arm") == 0


def test_a_second_ground_station_on_the_same_port_is_refused(cmds: Commands) -> None:
    with pytest.raises(OSError, match="the port is in use"):
        Station(cmds.st.vehicle.url, None, print)


def test_losses_longer_than_the_sequence_counts_on_the_vehicles_clock() -> None:
    from groundstation.seq import LossCounter

    c = LossCounter()
    seq, t = 0, 0.0
    for lost_run in (0, 3, 600, 1000, 40):  # 50 packets a second, every fifth timed; then a gap
        seq += lost_run
        t += lost_run * 0.02
        for k in range(500):
            c.feed(seq % 256, t if k % 5 == 0 else None)
            seq += 1
            t += 0.02
    assert c.lost == 3 + 600 + 1000 + 40 and c.received == 2500


def test_a_wait_does_not_count_an_outage_twice(cmds: Commands, monkeypatch: pytest.MonkeyPatch) -> None:
    from groundstation import station

    wall = [100.0]
    monkeypatch.setattr(station.time, "monotonic", lambda: wall[0])
    st = cmds.st
    st.vehicle.vtime = 10.0
    clock = station._WaitClock(st)
    for _ in range(24):  # 12 s of silence, counted in wall time
        wall[0] += 0.5
        clock.elapsed()
    assert clock.elapsed() == pytest.approx(12.0)
    wall[0] += 0.5
    st.vehicle.vtime = 22.5  # back: the vehicle's clock moved 12.5 s across the outage
    assert clock.elapsed() == pytest.approx(12.5)
    wall[0] += 1.0
    st.vehicle.vtime = 23.5
    assert clock.elapsed() == pytest.approx(13.5)


def test_heartbeats_go_once_a_second_before_the_vehicle_has_a_clock() -> None:
    import socket
    import time

    port = free_udp_port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))
    rx.settimeout(0.05)
    from groundstation.link import Link

    link = Link(f"udpout:127.0.0.1:{port}", SIM)
    try:
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            link.pump(0.05)
        mav, beats = ml.MAVLink(None), 0
        try:
            while True:
                beats += sum(m.get_type() == "HEARTBEAT" for m in mav.parse_buffer(rx.recv(4096)) or [])
        except TimeoutError:
            pass
        assert 2 <= beats <= 4
    finally:
        link.close()
        rx.close()


def test_the_readme_lists_every_command_as_help_does() -> None:
    from groundstation.commands import COMMANDS
    from tests import ROOT

    readme = (ROOT / "README.md").read_text()
    at = []
    for c in COMMANDS:
        usage, text = c.usage.replace("|", "\\|"), c.help.replace("|", "\\|")
        assert f"| `{usage}` | {text} |" in readme, c.name
        at.append(readme.index(f"| `{usage}` | {text} |"))
    assert at == sorted(at)  # in help's order


def test_what_the_vehicle_says_is_said_once_with_the_reply_or_after_it(cmds: Commands) -> None:
    """A text a command's reply carried is not said again; one that came while the command ran, after its
    reply was made (the next HEARTBEAT's wait), is said after it, not lost."""
    v = cmds.st.vehicle
    v.texts.append("takeoff refused: disarmed; arm first")
    v.replied.add(len(v.texts) - 1)  # as Link.reason() carries it
    v.texts.append("takeoff complete: holding 1.00 m")
    n = len(cmds.said)  # type: ignore[attr-defined]
    cmds.st.flush_texts()
    assert cmds.said[n:] == ["vehicle: takeoff complete: holding 1.00 m"]  # type: ignore[attr-defined]
    cmds.st.flush_texts()
    assert len(cmds.said) == n + 1  # type: ignore[attr-defined]


def test_an_outage_read_late_is_still_said(tmp_path: Path) -> None:
    """A ground station that fell behind reads an outage and what came after it in one go: the link was
    never seen lost at a check, yet the vehicle's own clock jumped by more than lost_after_s. It is said,
    lost then back, with the outage's length on the vehicle's clock."""
    said: list[str] = []
    st = Station(f"udpin:127.0.0.1:{free_udp_port()}", None, said.append)
    v = st.vehicle
    try:
        g = encoder(VEHICLE)
        hb = ml.MAVLink_heartbeat_message(ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC, 1,
                                          custom_mode(FlightState.HOVER), 4, 3)
        for t_ms in (1000, 1100, 9100, 9200):  # 8 s of the vehicle's time with nothing from it
            for m in (hb, ml.MAVLink_attitude_message(t_ms, 0, 0, 0, 0, 0, 0)):
                v._note(ml.MAVLink(None).parse_buffer(m.pack(g))[0])
            st._housekeeping()
        assert v.outages == []
        assert said[-2:] == ["vehicle link lost: no HEARTBEAT for 3 s; listening",
                             "vehicle link back after 8.0 s: hover"], said
    finally:
        st.close()
