"""The vehicle link on a serial device (pyserial through mavutil): a pseudo-terminal stands in for the
USB-serial adapter, the test holds its other end as a ground station would."""

from __future__ import annotations

import os
import select
import time
import tty
from collections.abc import Callable

import pytest

from mavdialect import mavlink as ml
from tests.helpers import command, encoder
from tests.processes import Stack, run

pytestmark = pytest.mark.system


def _read_until(fd: int, rx: ml.MAVLink, want: str, timeout: float) -> object | None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        r, _, _ = select.select([fd], [], [], 0.2)
        if not r:
            continue
        for m in rx.parse_buffer(os.read(fd, 4096)) or []:
            if m.get_type() == want:
                return m
    return None


def test_the_vehicle_link_works_over_a_serial_device(vehicle_stack: Callable[..., Stack]) -> None:
    master, slave = os.openpty()
    tty.setraw(master)
    device = os.ttyname(slave)
    rx = ml.MAVLink(None)
    rx.robust_parsing = True
    gcs = encoder()
    try:
        with vehicle_stack(speed="2", link=device, fw_args=("--baud", "57600")) as stack:
            hb = _read_until(master, rx, "HEARTBEAT", 30)
            assert hb is not None, stack.fw.text()
            end = time.monotonic() + 20
            while time.monotonic() < end:  # arm once the calibration is over
                os.write(master, command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=gcs))
                ack = _read_until(master, rx, "COMMAND_ACK", 2)
                if ack is not None and ack.result == ml.MAV_RESULT_ACCEPTED:  # type: ignore[attr-defined]
                    break
            else:
                raise AssertionError("no accepted arm over the serial link")
    finally:
        os.close(master)
        os.close(slave)


def test_the_ground_station_flies_over_a_serial_device(vehicle_stack: Callable[..., Stack]) -> None:
    """quadsitl-gcs on a serial device: the firmware's UDP link is bridged to a pseudo-terminal, whose
    device the ground station opens as it would a USB radio."""
    import socket
    import sys
    import threading

    from tests import ROOT

    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    device = os.ttyname(slave)
    stack = vehicle_stack(speed="2", fw_args=("--radio", "ideal"), start=False)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", stack.vehicle))
    sock.settimeout(0.1)
    stop = threading.Event()
    peer: list[tuple[str, int]] = []

    def bridge() -> None:
        while not stop.is_set():
            try:
                data, addr = sock.recvfrom(65536)
                peer[:] = [addr]
                os.write(master, data)
            except (TimeoutError, BlockingIOError):
                pass
            r, _, _ = select.select([master], [], [], 0)
            if r and peer:
                sock.sendto(os.read(master, 4096), peer[0])

    t = threading.Thread(target=bridge, daemon=True)
    t.start()
    try:
        with stack.start():
            res = run([sys.executable, "-m", "groundstation.shell", "--vehicle", device, "--baud", "57600",
                       "--bench", "none", "--cmd", "wait until disarmed timeout 30; arm; status; disarm"],
                      cwd=ROOT, capture_output=True, text=True, timeout=90)
            assert res.returncode == 0, res.stdout + res.stderr
            assert "arm: ACCEPTED" in res.stdout and "vehicle  armed" in res.stdout
            assert "disarm: ACCEPTED" in res.stdout
    finally:
        stop.set()
        t.join(timeout=5)
        sock.close()
        os.close(master)
        os.close(slave)
