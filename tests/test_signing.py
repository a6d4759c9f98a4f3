"""MAVLink 2 signing on the vehicle link: set up by SETUP_SIGNING or a passphrase; with a key, telemetry is
signed and unsigned or wrongly signed commands are refused and counted."""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from firmware_model.host.process import build_parser
from mavdialect import mavlink as ml
from mavdialect.wire import VEHICLE, FlightState, Peer
from tests.helpers import Gcs, command, decode, encoder, vehicle_link
from tests.processes import Stack

KEY = hashlib.sha256(b"quadsitl").digest()


def _arm(mav: ml.MAVLink) -> bytes:
    return command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=mav)


def test_setup_signing_turns_it_on_and_unsigned_commands_are_refused(tmp_path: Path) -> None:
    link, out = vehicle_link(tmp_path / "ee.bin")
    assert not link.signing.on
    link.receive(ml.MAVLink_setup_signing_message(*VEHICLE, KEY, 0).pack(encoder()))
    assert link.signing.on
    link.tick(20_000)
    msgs = decode(out, KEY)
    assert any(m.get_type() == "STATUSTEXT" and "signing on" in m.text for m in msgs)
    assert all(m.get_signed() for m in msgs)  # telemetry is signed now
    for g in (encoder(), encoder(key=hashlib.sha256(b"wrong").digest())):
        link.receive(_arm(g))
    assert link.signing.refused_unsigned == 2
    link.tick(1_020_000)
    msgs = decode(out, KEY)
    assert not [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert any("refused 2 unsigned/badly signed/replayed" in m.text for m in msgs
               if m.get_type() == "STATUSTEXT")
    link.receive(_arm(encoder(key=KEY)))  # signed with the key: taken (refused only for the boot calibration)
    acks = [m for m in decode(out, KEY) if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].result == ml.MAV_RESULT_TEMPORARILY_REJECTED
    # the key is in the EEPROM: a restarted firmware still signs; all zeros (signed) turn it off
    link2, out2 = vehicle_link(tmp_path / "ee.bin")
    assert link2.signing.on
    # the GCS hears the rebooted vehicle first: pymavlink raises its timestamp to the newest it verified,
    # which is past every one the vehicle accepted before the reboot
    gcs = encoder(key=KEY)
    link2.tick(20_000)
    gcs.parse_buffer(b"".join(out2))
    link2.receive(ml.MAVLink_setup_signing_message(*VEHICLE, bytes(32), 0).pack(gcs))
    assert not link2.signing.on and not vehicle_link(tmp_path / "ee.bin")[0].signing.on


@pytest.mark.system
def test_a_passphrase_signs_the_process_link(vehicle_stack: Callable[..., Stack]) -> None:
    stack = vehicle_stack(speed="5", fw_args=("--radio", "ideal", "--signing-passphrase", "quadsitl"),
                          start=False)
    with Gcs(stack.gcs_url) as gcs:
        stack.start()
        gcs.c.setup_signing(KEY, sign_outgoing=False)  # read-only: checks what comes, signs nothing
        hb = gcs.wait_heartbeat(30)
        assert hb is not None and hb.get_signed()
        assert gcs.wait_state(FlightState.DISARMED, 30)
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=3)[0] is None  # unsigned: refused
        gcs.c.setup_signing(KEY, sign_outgoing=True)
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED


def test_an_old_signed_message_is_refused_as_a_replay(tmp_path: Path) -> None:
    link, _ = vehicle_link(tmp_path / "ee.bin", setup_signing=False)  # the radio (a cable takes it unsigned)
    link.signing.set_key(KEY)
    old = encoder(key=KEY)
    old.signing.timestamp = int((time.time() - 30 * 86400 - 1420070400) * 1e5)  # signed a month ago
    link.receive(ml.MAVLink_setup_signing_message(*VEHICLE, bytes(32), 0).pack(old))
    assert link.signing.on and link.signing.refused_unsigned == 1


def _acks(out: list[bytes]) -> list[int]:
    return [m.result for m in decode(out, KEY) if m.get_type() == "COMMAND_ACK"]


def test_a_forged_frame_with_a_far_future_timestamp_does_not_lock_the_gcs_out(tmp_path: Path) -> None:
    """The GCS's own (link_id, sysid, compid), a garbage signature and a timestamp of 2^48-2: pymavlink's
    check stores that timestamp before verifying; ours verifies first, so the GCS's next command counts."""
    link, out = vehicle_link(tmp_path / "ee.bin")
    link.signing.set_key(KEY)
    gcs = encoder(key=KEY)
    forged = bytearray(_arm(encoder(key=KEY)))
    forged[-12:-6] = ((1 << 48) - 2).to_bytes(6, "little")  # link id stays the GCS's (0)
    forged[-6:] = b"\x00" * 6  # the signature: garbage
    link.receive(bytes(forged))
    assert link.signing.refused_unsigned == 1
    link.receive(_arm(gcs))
    assert _acks(out) == [ml.MAV_RESULT_TEMPORARILY_REJECTED]  # answered (refused only while calibrating)


def test_a_command_captured_before_a_reboot_is_refused_after_it(tmp_path: Path) -> None:
    link, out = vehicle_link(tmp_path / "ee.bin")
    link.signing.set_key(KEY)
    link.params.set_signing_key(KEY)
    captured = _arm(encoder(key=KEY))
    link.receive(captured)
    assert len(_acks(out)) == 1
    link.receive(captured)  # the same frame again: a replay
    assert _acks(out) == [] and link.signing.refused_unsigned == 1
    rebooted, out2 = vehicle_link(tmp_path / "ee.bin")  # the same EEPROM: the newest timestamp kept
    assert rebooted.signing.on
    rebooted.receive(captured)
    assert _acks(out2) == [] and rebooted.signing.refused_unsigned == 1


def test_an_unsigned_setup_signing_is_refused_unless_the_link_is_trusted(tmp_path: Path) -> None:
    link, out = vehicle_link(tmp_path / "ee.bin", setup_signing=False)  # the radio: the default
    link.receive(ml.MAVLink_setup_signing_message(*VEHICLE, KEY, 0).pack(encoder(peer=Peer(42, 190))))
    assert not link.signing.on and link.params.key_state() == "off"
    assert any("SETUP_SIGNING refused" in m.text for m in decode(out) if m.get_type() == "STATUSTEXT")
    assert not vehicle_link(tmp_path / "ee.bin")[0].signing.on  # nothing was stored
    # no kind of link is trusted unless the operator says so on the command line
    assert build_parser().parse_args([]).signing_setup == "refuse"
    assert build_parser().parse_args(["--signing-setup", "allow"]).signing_setup == "allow"


def test_a_flipped_byte_in_the_key_record_fails_closed(tmp_path: Path) -> None:
    from firmware_model.app.params import KEY_BASE

    link, _ = vehicle_link(tmp_path / "ee.bin")
    link.params.set_signing_key(KEY)
    image = bytearray((tmp_path / "ee.bin").read_bytes())
    image[KEY_BASE + 5] ^= 0x10
    (tmp_path / "ee.bin").write_bytes(bytes(image))
    link2, out = vehicle_link(tmp_path / "ee.bin")
    assert link2.params.key_state() == "corrupt" and link2.signing.on and link2.signing.key_corrupt
    for g in (encoder(), encoder(key=KEY)):  # unsigned, and signed with the old key: neither verifies
        link2.receive(_arm(g))
    assert link2.signing.refused_unsigned == 2
    assert not [m for m in decode(out) if m.get_type() == "COMMAND_ACK"]
    assert any("signing key record" in p for p in link2.params.problems)
    # mended only where the operator trusts the link (a cable), by an unsigned SETUP_SIGNING
    radio, _ = vehicle_link(tmp_path / "ee.bin", setup_signing=False)
    radio.receive(ml.MAVLink_setup_signing_message(*VEHICLE, KEY, 0).pack(encoder()))
    assert radio.params.key_state() == "corrupt"
    link2.receive(ml.MAVLink_setup_signing_message(*VEHICLE, KEY, 0).pack(encoder()))
    assert link2.params.key_state() == "key" and link2.params.signing_key() == KEY
