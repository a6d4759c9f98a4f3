"""The vehicle- and bench-link attacks of the hostile test, thrown at a hover over the three processes (the
radio model on, the link signed, the paper's disturbance): each is refused with its reason, nothing the
vehicle holds changes, and the sim's trace shows the aircraft holding its setpoint throughout (HOLD_M).
(The harness attacks are in test_harness_attacks.py, flown bit-identical to a hover nobody attacks.)"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mavdialect import mavlink as ml
from mavdialect.wire import SIM, VEHICLE, FlightState, Peer
from tests.helpers import Gcs, encoder, heartbeat_state, read_trace
from tests.processes import Stack

pytestmark = pytest.mark.system

KEY = hashlib.sha256(b"quadsitl").digest()
SETTLE_S = 40.0  # the CMAC learns the disturbance first: by then the hover is within 7.5 cm and closing
# How far this hover strays with nobody attacking, flown in process with the arm time varied (30 times,
# 2.6 to 8 s, as a slow or fast machine delays the GCS's arm): from SETTLE_S to 160 s, 27 stay within
# 7.5 cm; 3 drift, from about 80 s, to a standing 7 cm in X0 and Y0 and 10 cm low in Z0, 14.9 cm at
# 128.5 s, then come back (the alternate weights' slow drift: docs/reproduction.md). Each attack's refusal
# is asserted on its own (answers, state, parameters); the trace is the backstop for what those cannot
# see, such as a forced disarm, which drops the aircraft by a metre.
HOLD_M = 0.20
# a command that changes nothing (ATTITUDE at its default rate, as it streams), answered by its ACK
PAUSE_S = 1.5  # wall seconds of reading after each attack (12 s of sim at 8x)
SAME_RATE = (ml.MAV_CMD_SET_MESSAGE_INTERVAL, 0, ml.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0)


class Heard:
    """What the vehicle says and acknowledges, and its setpoint ACKs, read between the attacks: each is
    sent after the answers to the one before have come. (The answers to a burst of them all at once,
    with the telemetry, overfill the SCI's 512-byte transmit ring, and what the ring drops is the
    radio's loss, not a refusal's.)"""

    def __init__(self, gcs: Gcs) -> None:
        self.gcs = gcs
        self.texts: list[str] = []
        self.acks: list[tuple[int, int]] = []
        self.sp: list[Any] = []

    def read(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self.gcs.recv(None, 0.2)
            self.gcs.ping_if_due()
            if m is None:
                continue
            if m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
            elif m.get_type() == "COMMAND_ACK":
                self.acks.append((m.command, m.result))
            elif m.get_type() == "QS_SETPOINT_ACK":
                self.sp.append(m)


def _param(link: Gcs, name: str, timeout: float = 15.0) -> float:
    """The value that stands (a refused PARAM_SET is answered with it too: those on the way are passed)."""
    link.c.mav.param_request_read_send(*link.target, name.encode(), -1)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = link.recv("PARAM_VALUE", end - time.monotonic())
        if m is not None and m.param_id == name:
            return float(m.param_value)
    raise AssertionError(f"no PARAM_VALUE {name}")


def test_the_link_attacks_thrown_at_a_hover_change_nothing(tmp_path: Path,
                                                          vehicle_stack: Callable[..., Stack]) -> None:
    stack = vehicle_stack(speed="8", bench=True, start=False,
                          sim_args=("--wind", "paper", "--seed", "3", "--trace", str(tmp_path / "trace.csv")),
                          fw_args=("--signing-passphrase", "quadsitl"))
    with Gcs(stack.gcs_url) as gcs, Gcs(stack.bench_url, target=SIM) as bench:
        stack.start()
        gcs.c.setup_signing(KEY, sign_outgoing=True)
        assert gcs.wait_state(FlightState.DISARMED, 90), stack.fw.text()
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)[0] == ml.MAV_RESULT_ACCEPTED
        assert gcs.wait_state(FlightState.HOVER, 60)
        bench.ping()
        seen = gcs.wait_time(SETTLE_S)
        assert seen and seen[-1].time_boot_ms >= SETTLE_S * 1000
        k1, fence = _param(gcs, "OUT_K1"), _param(gcs, "FENCE_RADIUS")
        speed, dist = _param(bench, "SIM_SPEED"), _param(bench, "SIM_DIST_ENABLE")

        # signing: a forced disarm with the GCS's own link id, a garbage signature and a timestamp of
        # 2^48-2 (it used to lock the GCS out); a signed frame replayed; an unsigned SETUP_SIGNING with
        # another key, over the radio, from another system id (with signing off it is refused by its
        # own rule: test_signing.py)
        forged = bytearray(ml.MAVLink_command_long_message(
            *VEHICLE, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0).pack(encoder(key=KEY)))
        forged[-12:-6] = ((1 << 48) - 2).to_bytes(6, "little")
        forged[-6:] = b"\x00" * 6
        heard = Heard(gcs)
        gcs.c.write(bytes(forged))
        heard.read(PAUSE_S)
        signed = ml.MAVLink_command_long_message(*VEHICLE, *SAME_RATE)
        captured = bytes(signed.pack(gcs.c.mav))
        gcs.c.write(captured)
        heard.read(PAUSE_S)
        gcs.c.write(captured)  # the replay
        heard.read(PAUSE_S)
        gcs.c.write(bytes(ml.MAVLink_setup_signing_message(*VEHICLE, b"\x55" * 32, 0)
                          .pack(encoder(peer=Peer(42, 190)))))
        heard.read(PAUSE_S)
        # the edges: junk alone in a datagram, then five signed commands; a setpoint with an infinite yaw;
        # a gain the firmware cannot run with; bench parameters the sim cannot run with
        gcs.c.write(b"\xfd\xff")
        for _ in range(5):
            gcs.c.mav.command_long_send(*VEHICLE, *SAME_RATE)
            heard.read(PAUSE_S / 3)
        gcs.c.mav.set_position_target_local_ned_send(0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, 0x09F8, 0.0, 0.0,
                                                      -1.0, 0, 0, 0, 0, 0, 0, math.inf, 0)
        heard.read(PAUSE_S)
        gcs.c.mav.param_set_send(*VEHICLE, b"OUT_K1", 0.0, ml.MAV_PARAM_TYPE_REAL32)
        heard.read(PAUSE_S)
        for name, value in (("SIM_DIST_ENABLE", 0.5), ("SIM_SPEED", 1.4e-45)):
            bench.c.mav.param_set_send(*SIM, name.encode(), value, ml.MAV_PARAM_TYPE_REAL32)
        bench.c.write(b"\xfd\xff")
        heard.read(2 * PAUSE_S)
        texts, acks, sp = heard.texts, heard.acks, heard.sp

        # one answer for the captured frame (the replay none), five for the five after the junk, none for
        # the forged disarm: it is still hovering
        rate_acks = [a for a in acks if a == (ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAV_RESULT_ACCEPTED)]
        assert len(rate_acks) == 6, (acks, texts)
        assert not any(c == ml.MAV_CMD_COMPONENT_ARM_DISARM for c, _ in acks), acks
        said = [int(t.split()[2]) for t in texts if t.startswith("signing: refused ")]
        assert said and max(said) == 3, texts  # the forged disarm, the replay, the SETUP_SIGNING
        assert [m.result for m in sp] == [ml.MAV_RESULT_DENIED], sp
        assert any("not a finite number" in t for t in texts), texts
        assert any(t.startswith("param set refused") and "OUT_K1" in t and ".." in t for t in texts), texts
        # the setpoint, the gains, the fence, the bench: as they were
        assert _param(gcs, "OUT_K1") == k1 and _param(gcs, "FENCE_RADIUS") == fence
        assert _param(bench, "SIM_SPEED") == speed and _param(bench, "SIM_DIST_ENABLE") == dist == 1.0
        assert gcs.command(*SAME_RATE[:1], *SAME_RATE[2:])[0] == ml.MAV_RESULT_ACCEPTED  # the GCS's own
        # signed commands still count
        seen = gcs.wait_time(SETTLE_S + 20.0)
        assert seen and seen[-1].time_boot_ms >= (SETTLE_S + 20.0) * 1000
        t_end = seen[-1].time_boot_ms / 1000
        hb = gcs.recv("HEARTBEAT", 10)
        assert hb is not None and heartbeat_state(hb) == FlightState.HOVER
    for proc in (stack.sim, stack.fw):
        assert proc.p.poll() is None and "Traceback" not in proc.text(), proc.name
    stack.sim.stop()
    tr = read_trace(tmp_path / "trace.csv")
    win = tr[(tr[:, 0] >= SETTLE_S) & (tr[:, 0] <= t_end)]
    assert len(win) > 40 * (t_end - SETTLE_S), len(win)  # 50 Hz rows over the whole window
    err = np.sqrt(win[:, 1] ** 2 + win[:, 2] ** 2 + (win[:, 3] - 1.0) ** 2)
    assert err.max() < HOLD_M, (err.max(), win[np.argmax(err)])
