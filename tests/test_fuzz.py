"""Fuzzing every socket of a flying aircraft: the vehicle link, the bench link and both harness sockets.

A seeded generator (reproducible: the seed is in the test's id) sends junk, truncated and bit-flipped
frames, frames with a valid CRC and random payloads, and well-formed messages whose values are all bad
(NaN, infinities, out of range, unknown names, wrong frames). Real processes on 127.0.0.1, hovering at
1 m while it lasts. Nothing of it is a valid order, so afterwards every parameter and the setpoint must be
what they were, both processes alive, and the aircraft still hovering where it was told to.
"""

from __future__ import annotations

import math
import random
import re
import socket
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from harness.codec import Framer
from harness.frames import ActuatorFrame, SensorFrame
from mavdialect import mavlink as ml
from mavdialect import ned
from mavdialect.wire import GCS, SIM, VEHICLE, FlightState
from tests.helpers import Gcs, read_trace
from tests.processes import Stack

pytestmark = pytest.mark.system

FUZZ_S = 12.0  # wall seconds of fuzzing
SETTLE_S = 10.0  # sim seconds of hover before the fuzz
BAD = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4e38)


def _bad(rng: random.Random) -> float:
    return rng.choice(BAD)


def _well_formed_but_bad(rng: random.Random, mav: Any, target: tuple[int, int]) -> bytes:
    """A message pymavlink would accept, asking for something no vehicle may do."""
    kind = rng.randrange(5)
    if kind == 0:  # a command with bad numbers (or one nobody supports)
        cmd = rng.choice([ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_DO_SET_MODE, ml.MAV_CMD_SET_MESSAGE_INTERVAL,
                          ml.MAV_CMD_QS_SET_ADAPT, ml.MAV_CMD_QS_SIM_WIND, ml.MAV_CMD_QS_SIM_PAYLOAD,
                          ml.MAV_CMD_QS_SIM_DISTURBANCE, rng.randrange(60000, 65535)])
        msg = ml.MAVLink_command_long_message(*target, cmd, 0, *(_bad(rng) for _ in range(7)))
    elif kind == 1:  # a parameter: a real name with a bad value, or a name nobody has
        names = ["FENCE_RADIUS", "CMAC_NU", "OUT_K1", "SIM_SPEED", "SIM_WIND_SPD", "SIM_DIST_ENABLE",
                 "SYSID_THISMAV", "NO_SUCH_PARAM", ""]
        msg = ml.MAVLink_param_set_message(*target, rng.choice(names).encode(), _bad(rng),
                                           ml.MAV_PARAM_TYPE_REAL32)
    elif kind == 2:  # a setpoint with bad numbers, or in a frame the vehicle does not fly in
        vals = [_bad(rng) if rng.random() < 0.5 else rng.uniform(-1, 1) for _ in range(10)]
        frame = ml.MAV_FRAME_LOCAL_NED if rng.random() < 0.7 else rng.choice([0, 3, 6, 11])
        if frame == ml.MAV_FRAME_LOCAL_NED:
            vals[rng.randrange(3)] = _bad(rng)  # a bad position too (a yaw of 1e30 rad alone is refused)
        msg = ml.MAVLink_set_position_target_local_ned_message(0, *target, frame, 0x09F8, *vals[:9],
                                                               vals[9], 0)
    elif kind == 3:  # reads: harmless, answered
        msg = ml.MAVLink_param_request_read_message(*target, b"NO_SUCH", rng.randrange(-1, 3000))
    else:  # a command for someone else
        msg = ml.MAVLink_command_long_message(rng.randrange(2, 250), 1, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                              0, 21196, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def _mutant(rng: random.Random, good: bytes) -> bytes:
    b = bytearray(good)
    how = rng.randrange(4)
    if how == 0:
        return bytes(rng.randbytes(rng.randrange(1, 300)))  # junk
    if how == 1:
        return bytes(b[:rng.randrange(1, len(b))])  # truncated
    if how == 2:
        for _ in range(rng.randrange(1, 4)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)  # bit flips: the CRC no longer holds
        return bytes(b)
    # a random payload of a known id with its CRC made valid: a frame no sender of ours would write
    msgid = rng.choice(list(ml.mavlink_map))
    n = rng.randrange(1, 256)
    body = struct.pack("<BBBBBBBHB", 0xFD, n, 0, 0, rng.randrange(256), GCS.sysid, GCS.compid,
                       msgid & 0xFFFF, msgid >> 16)[1:] + rng.randbytes(n)
    from pymavlink.generator.mavcrc import x25crc

    crc = x25crc(body)
    crc.accumulate(bytes([ml.mavlink_map[msgid].crc_extra]))
    return b"\xfd" + body + struct.pack("<H", crc.crc)


def _harness_junk(rng: random.Random, f_sim: Framer, f_fw: Framer) -> bytes:
    seq = rng.randrange(1, 1 << 20)
    if rng.random() < 0.5:
        fix = tuple(_bad(rng) if rng.random() < 0.3 else rng.uniform(-1, 1) for _ in range(4))
        good = f_sim.sensors(SensorFrame(seq, seq * 5000, tuple(rng.uniform(-5, 10) for _ in range(16)),
                                         seq, fix), rng.randrange(65536), rng.randrange(1 << 32))
    else:
        good = f_fw.actuators(ActuatorFrame(seq, seq * 5000, tuple(rng.randrange(65536) for _ in range(4)),
                                            tuple(rng.randrange(65536) for _ in range(4)),
                                            tuple(_bad(rng) for _ in range(4)), rng.randrange(1 << 40),
                                            rng.randrange(1 << 63)), 0, rng.randrange(1 << 32))
    return good if rng.random() < 0.5 else _mutant(rng, good)


def _requested(gcs: Gcs, msgid: int) -> Any:
    name = ml.mavlink_map[msgid].msgname
    gcs.last.pop(name, None)
    assert gcs.command(ml.MAV_CMD_REQUEST_MESSAGE, msgid)[0] == ml.MAV_RESULT_ACCEPTED
    m = gcs.last.get(name) or gcs.recv(name, 10)  # it may come before the ACK
    assert m is not None
    return m


def test_fuzzing_every_socket_changes_nothing(tmp_path: Path, vehicle_stack: Callable[..., Stack]) -> None:
    rng = random.Random(20261215)
    stack = vehicle_stack(speed="4", bench=True, sim_args=("--sensors", "real", "--trace",
                                                           str(tmp_path / "trace.csv")), start=False)
    hport, bport = stack.harness, stack.bench
    sim = stack.start_sim()
    with Gcs(stack.gcs_url) as gcs, Gcs(stack.bench_url, target=SIM) as bench:
        fw = stack.start_fw()
        assert gcs.wait_state(FlightState.DISARMED, 90), fw.text()
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.HOVER, 60)
        params, sim_params = gcs.params(), (bench.ping(), bench.params())[1]
        target = gcs.recv("POSITION_TARGET_LOCAL_NED", 10)
        assert params and sim_params and target is not None
        # the hover settles first (the CMAC learns the weight after the takeoff: 12 cm low, then less)
        t_fuzz = gcs.wait_time(target.time_boot_ms / 1000 + SETTLE_S)[-1].time_boot_ms / 1000
        me = re.search(r"from 127\.0\.0\.1:(\d+)", fw.text())
        assert me, fw.text()
        vehicle_addr = next(iter(gcs.c.clients))  # the firmware's vehicle-link socket, as the GCS hears it
        sockets = {"vehicle": vehicle_addr, "bench": ("127.0.0.1", bport),
                   "sim harness": ("127.0.0.1", hport), "firmware harness": ("127.0.0.1", int(me.group(1)))}
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        # the vehicle hears only its GCS's address (its socket is connected to it): the fuzz for the vehicle
        # goes out of the GCS's own socket, as bad bytes from the ground station would
        out = {name: s for name in sockets} | {"vehicle": gcs.c.port}
        mav = ml.MAVLink(None, srcSystem=GCS.sysid, srcComponent=GCS.compid)
        f_sim, f_fw = Framer(*SIM), Framer(*VEHICLE)
        sent = dict.fromkeys(sockets, 0)
        end = time.monotonic() + FUZZ_S
        while time.monotonic() < end:
            name = rng.choice(list(sockets))
            if "harness" in name:
                data = _harness_junk(rng, f_sim, f_fw)
            else:
                tgt = (VEHICLE.sysid, VEHICLE.compid) if name == "vehicle" else (SIM.sysid, SIM.compid)
                good = _well_formed_but_bad(rng, mav, tgt)
                data = good if rng.random() < 0.4 else _mutant(rng, good)
            try:
                out[name].sendto(data, sockets[name])
            except OSError:
                pass
            sent[name] += 1
            if sum(sent.values()) % 50 == 0:
                gcs.pump(0.0)  # keep the GCS reading (and its heartbeat going) while fuzzing
                bench.pump(0.0)
                gcs.ping_if_due()
        s.close()
        assert min(sent.values()) > 500, sent
        end = time.monotonic() + 5.0  # the radio drains what the flood left in its buffers
        while time.monotonic() < end:
            gcs.pump(0.2)
            bench.pump(0.0)
            gcs.ping_if_due()
        assert sim.p.poll() is None and fw.p.poll() is None, sim.text() + fw.text()
        assert gcs.params() == params and bench.params() == sim_params  # nothing changed
        # a frame of random bytes with a valid CRC can be a well-formed REQUEST_DATA_STREAM that stops a
        # stream (what it asks is legitimate): the setpoint and position are asked for, one message each
        after = _requested(gcs, ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED)
        assert (after.x, after.y, after.z, after.yaw) == (target.x, target.y, target.z, target.yaw)
        assert gcs.wait_state(FlightState.HOVER, 10)
        pos = _requested(gcs, ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
        assert pos is not None and math.dist((pos.x, pos.y, pos.z), (target.x, target.y, target.z)) < 0.10
    assert "Traceback" not in sim.text() + fw.text()
    # what the aircraft did (the sim's trace, t x y z ..., paper frame; a ground start: its clock is the
    # vehicle's): from the fuzz's start to the end, within 10 cm of the setpoint
    sim.stop()
    tr = read_trace(tmp_path / "trace.csv")
    held = tr[tr[:, 0] >= t_fuzz]
    sp = ned.from_ned(target.x, target.y, target.z)
    assert len(held) > 50 * FUZZ_S, len(held)
    err = np.sqrt(((held[:, 1:4] - np.array(sp)) ** 2).sum(axis=1))
    assert err.max() < 0.10, (err.max(), held[np.argmax(err)])
