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


def test_a_refusal_s_reason_is_waited_for_on_the_vehicle_s_clock_too() -> None:
    """The reason follows the ACK on the vehicle's clock (its radio's bytes): a vehicle slowed by a loaded
    machine brings it late in wall time but not in its own, and it is still waited for; a vehicle whose
    clock has run on without one has none, and the wait ends without the wall-time cap."""
    import threading
    import time

    port = free_udp_port()
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", port))
    vehicle.settimeout(2.0)
    link = Link(f"udpout:127.0.0.1:{port}", VEHICLE)
    threads: list[threading.Thread] = []
    try:
        link.ping()
        _, gcs_addr = vehicle.recvfrom(2048)
        mav = ml.MAVLink(None, srcSystem=VEHICLE.sysid, srcComponent=VEHICLE.compid)

        def say(t_ms: int, text: str | None, delay: float) -> None:
            time.sleep(delay)
            vehicle.sendto(ml.MAVLink_attitude_message(t_ms, 0, 0, 0, 0, 0, 0).pack(mav), gcs_addr)
            if text is not None:
                vehicle.sendto(ml.MAVLink_statustext_message(ml.MAV_SEVERITY_WARNING, text.encode(), 0, 0)
                               .pack(mav), gcs_addr)

        vehicle.sendto(ml.MAVLink_attitude_message(10_000, 0, 0, 0, 0, 0, 0).pack(mav), gcs_addr)
        link.pump(0.5, "ATTITUDE")
        slow = threading.Thread(target=say, args=(10_100, "takeoff refused: disarmed; arm first", 0.8))
        threads.append(slow)
        slow.start()
        t0 = time.monotonic()
        assert link.reason() == ["takeoff refused: disarmed; arm first"]  # 0.8 s of wall, 0.1 s of its own
        assert time.monotonic() - t0 >= 0.7
        slow.join()
        ran_on = threading.Thread(target=say, args=(10_500, None, 0.1))  # 0.4 s on, no reason
        threads.append(ran_on)
        ran_on.start()
        t0 = time.monotonic()
        assert link.reason() == []
        assert time.monotonic() - t0 < 1.0  # not the three seconds' cap
    finally:
        for th in threads:
            th.join()
        link.close()
        vehicle.close()
