"""The ground station's link: a command is resent until its ACK, and its outcome is said in words."""

from __future__ import annotations

import socket

from groundstation.link import Link, Reply
from mavdialect import mavlink as ml
from mavdialect.wire import VEHICLE
from tests.processes import free_udp_port


def test_an_unanswered_command_is_resent_with_its_confirmation_counting_up() -> None:
    port = free_udp_port()
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", port))
    vehicle.settimeout(0.1)
    link = Link(f"udpout:127.0.0.1:{port}", VEHICLE)
    try:
        reply = link.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=0.9, retries=2)
        assert reply.result is None and not reply.ok
        assert reply.describe() == "MAV_CMD_COMPONENT_ARM_DISARM: no answer"
        rx = ml.MAVLink(None)
        seen = []
        try:
            while True:
                for m in rx.parse_buffer(vehicle.recv(2048)) or []:
                    if m.get_type() == "COMMAND_LONG":
                        seen.append(m.confirmation)
        except TimeoutError:
            pass
        assert seen == [0, 1, 2]
    finally:
        link.close()
        vehicle.close()


def test_replies_in_words() -> None:
    r = Reply(ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_RESULT_DENIED, ["takeoff refused: disarmed; arm first"])
    assert r.describe() == "MAV_CMD_NAV_TAKEOFF: DENIED (takeoff refused: disarmed; arm first)"
    assert Reply(ml.MAV_CMD_NAV_LAND, ml.MAV_RESULT_ACCEPTED, ["landing"]).describe() == \
        "MAV_CMD_NAV_LAND: ACCEPTED"
