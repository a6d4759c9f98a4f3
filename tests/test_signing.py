"""MAVLink 2 signing on the vehicle link: set up by SETUP_SIGNING or a passphrase; with a key, telemetry is
signed and unsigned or wrongly signed commands are refused and counted."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

from autopilot.params import preset
from firmware_model.firmware import Firmware, FirmwareConfig
from firmware_model.params import Params
from firmware_model.vehicle_link import VehicleLink
from gcs import Gcs
from mavdialect import mavlink as ml
from procs import free_udp_port, running, start

KEY = hashlib.sha256(b"quadsitl").digest()


def _link(tmp: Path | None = None) -> tuple[VehicleLink, list[bytes]]:
    out: list[bytes] = []
    fw = Firmware(FirmwareConfig(controller=preset("mcu"), autostart=False))
    return VehicleLink(fw, Params(None if tmp is None else tmp / "ee.bin"), out.append), out


def _decode(out: list[bytes], key: bytes | None = None) -> list[Any]:
    rx = ml.MAVLink(None)
    rx.robust_parsing = True
    if key is not None:
        rx.signing.secret_key = key
    msgs = [m for m in rx.parse_buffer(b"".join(out)) or [] if m.get_type() != "BAD_DATA"]
    out.clear()
    return msgs


_TS = [1000]


def _gcs(key: bytes | None) -> ml.MAVLink:
    g = ml.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        g.signing.secret_key = key
        g.signing.sign_outgoing = True
        # signing timestamps only go forward, and a GCS takes them from its clock
        _TS[0] = max(_TS[0] + 1000, int((time.time() - 1420070400) * 1e5))
        g.signing.timestamp = _TS[0]
    return g


def _arm(g: ml.MAVLink) -> bytes:
    return bytes(ml.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(g))


def test_setup_signing_turns_it_on_and_unsigned_commands_are_refused(tmp_path: Path) -> None:
    link, out = _link(tmp_path)
    assert not link.signing
    link.receive(ml.MAVLink_setup_signing_message(1, 1, KEY, 0).pack(_gcs(None)))
    assert link.signing
    link.tick(20_000)
    msgs = _decode(out, KEY)
    assert any(m.get_type() == "STATUSTEXT" and "signing on" in m.text for m in msgs)
    assert all(m.get_signed() for m in msgs)  # telemetry is signed now
    for g in (_gcs(None), _gcs(hashlib.sha256(b"wrong").digest())):
        link.receive(_arm(g))
    assert link.refused_unsigned == 2
    link.tick(1_020_000)
    msgs = _decode(out, KEY)
    assert not [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert any("refused 2 unsigned/badly signed" in m.text for m in msgs
               if m.get_type() == "STATUSTEXT")
    link.receive(_arm(_gcs(KEY)))  # signed with the key: taken (refused only for the boot calibration)
    acks = [m for m in _decode(out, KEY) if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].result == ml.MAV_RESULT_TEMPORARILY_REJECTED
    # the key is in the EEPROM: a restarted firmware still signs; all zeros (signed) turn it off
    link2, _ = _link(tmp_path)
    assert link2.signing
    link2.receive(ml.MAVLink_setup_signing_message(1, 1, bytes(32), 0).pack(_gcs(KEY)))
    assert not link2.signing and not _link(tmp_path)[0].signing


def test_a_passphrase_signs_the_process_link(tmp_path: Path) -> None:
    hport, vport = free_udp_port(), free_udp_port()
    with running(tmp_path) as procs:
        gcs = Gcs(f"udpin:127.0.0.1:{vport}")
        try:
            start(procs, tmp_path, "sim", "sim.process", "--harness-port", str(hport), "--bench", "none",
                  "--speed", "5")
            start(procs, tmp_path, "fw", "firmware_model.process", "--sim-port", str(hport), "--link",
                  f"udpout:127.0.0.1:{vport}", "--eeprom", str(tmp_path / "ee.bin"), "--radio", "ideal",
                  "--signing-passphrase", "quadsitl")
            gcs.c.setup_signing(KEY, sign_outgoing=False)  # read-only: checks what comes, signs nothing
            hb = gcs.wait_heartbeat(30)
            assert hb is not None and hb.get_signed()
            assert gcs.wait_mode(1, 30)
            assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=3)[0] is None  # unsigned: refused
            gcs.c.setup_signing(KEY, sign_outgoing=True)
            assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
        finally:
            gcs.close()


def test_an_old_signed_message_is_refused_as_a_replay(tmp_path: Path) -> None:
    link, _ = _link(tmp_path)
    link.set_key(KEY)
    old = ml.MAVLink(None, srcSystem=255, srcComponent=190)
    old.signing.secret_key = KEY
    old.signing.sign_outgoing = True
    old.signing.timestamp = int((time.time() - 30 * 86400 - 1420070400) * 1e5)  # signed a month ago
    link.receive(ml.MAVLink_setup_signing_message(1, 1, bytes(32), 0).pack(old))
    assert link.signing and link.refused_unsigned == 1
