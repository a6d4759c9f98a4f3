"""The lockstep over UDP: the sim's end is a server (default 127.0.0.1:9002), the firmware's a client.

Frames are the dialect's QS_HARNESS_SENSORS and QS_HARNESS_ACTUATORS, MAVLink 2, one per datagram; the fix
crosses in NED. What the protocol guarantees, on a lossy, duplicating, reordering link:

- The sim resends a frame that got no answer within `timeout_s` (counted as `resent`). It waits as long as
  it takes, saying every few seconds that it waits; it never gives up on its own.
- The firmware answers a repeated frame with its cached answer and does not run it twice, so a resend
  cannot advance the firmware. A frame older than the last one is ignored (`stale`).
- Answers to a frame already answered are `duplicates`; answers to an older frame are `stale`.
- The sim's run number (`sim_boot`) and time travel on every frame: when the number changes or time goes
  backwards, the sim restarted and the firmware reboots (`on_restart`).
- The firmware says hello (a HEARTBEAT) until frames come, so a sim started later, or restarted, learns
  where it is; a firmware restarted on a new port is found by its next datagram.

`loss` drops that fraction of each end's outgoing datagrams (seeded), to test all of the above.
"""

from __future__ import annotations

import logging
import random
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from harness.frames import ActuatorFrame, SensorFrame
from mavdialect import mavlink, ned

log = logging.getLogger(__name__)

SIM_SYSID, SIM_COMPID = 1, 25
FW_SYSID, FW_COMPID = 1, 1
DEFAULT_PORT = 9002


@dataclass
class LinkStats:
    frames: int = 0  # frames answered
    resent: int = 0
    duplicates: int = 0
    stale: int = 0
    dropped: int = 0  # datagrams this end's loss injection dropped
    bad: int = 0  # datagrams that were not a frame of ours
    waits: int = 0  # times the sim said it was waiting for the firmware
    restarts: int = 0  # firmware end: sim restarts seen

    def as_dict(self) -> dict[str, int]:
        return {"frames": self.frames, "resent": self.resent, "duplicates": self.duplicates,
                "stale": self.stale, "dropped": self.dropped, "bad": self.bad, "waits": self.waits,
                "restarts": self.restarts}


class _Endpoint:
    def __init__(self, sock: socket.socket, sysid: int, compid: int, loss: float, seed: int) -> None:
        if not (0.0 <= loss < 1.0):
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        self.sock = sock
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.loss = loss
        self._rng = random.Random(seed)
        self.stats = LinkStats()

    def _send(self, msg: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        buf = msg.pack(self.mav)
        if self.loss and self._rng.random() < self.loss:
            self.stats.dropped += 1
            return
        try:
            self.sock.sendto(buf, addr)
        except OSError as e:  # e.g. the peer's port closed (ICMP unreachable on some systems)
            log.debug("send to %s failed: %s", addr, e)

    def _recv(self, timeout: float) -> tuple[mavlink.MAVLink_message | None, tuple[str, int] | None]:
        """One datagram within `timeout` seconds, decoded; (None, None) on timeout."""
        r, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        if not r:
            return None, None
        try:
            data, addr = self.sock.recvfrom(2048)
        except (ConnectionResetError, OSError):
            return None, None
        try:
            msgs = self.mav.parse_buffer(data)
        except mavlink.MAVError:
            msgs = None
        if not msgs:
            self.stats.bad += 1
            return None, addr
        return msgs[0], addr

    def close(self) -> None:
        self.sock.close()


class UdpSimEnd(_Endpoint):
    """The sim's end: a `Transport` for `Lockstep`, bound to host:port."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, timeout_s: float = 0.005,
                 loss: float = 0.0, seed: int = 1, sim_boot: int | None = None,
                 say_every_s: float = 5.0) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((host, port))
        super().__init__(sock, SIM_SYSID, SIM_COMPID, loss, seed)
        self.address = sock.getsockname()
        self.timeout_s = timeout_s
        self.say_every_s = say_every_s
        self.fw_addr: tuple[str, int] | None = None
        self.sim_boot = (sim_boot if sim_boot is not None else int(time.time() * 1000)) & 0xFFFF
        self.fw_boot: int | None = None
        self.connected = False
        self.stop: Callable[[], bool] = lambda: False  # the sim's shutdown flag: stop waiting when true
        self.on_fw_reboot: Callable[[int], None] = lambda boot: None

    def exchange(self, frame: SensorFrame) -> ActuatorFrame | None:
        n, e, d = ned.to_ned(frame.fix[0], frame.fix[1], frame.fix[2])
        yaw = ned.yaw_to_ned(frame.fix[3]) if frame.fix_seq else 0.0
        msg = mavlink.MAVLink_qs_harness_sensors_message(
            frame.time_us, frame.seq, frame.fix_seq, list(frame.volts), [n, e, d], yaw, self.sim_boot)
        waited = 0.0
        last_say = time.monotonic()
        sent = False
        while not self.stop():
            if self.fw_addr is not None:
                if sent:
                    self.stats.resent += 1
                self._send(msg, self.fw_addr)
                sent = True
            deadline = time.monotonic() + (self.timeout_s if self.fw_addr is not None else 0.2)
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                m, addr = self._recv(left)
                if m is None:
                    continue
                if addr is not None and addr != self.fw_addr:
                    log.info("firmware at %s:%d", addr[0], addr[1])
                    self.fw_addr = addr
                    if m.get_type() == "HEARTBEAT":
                        break  # send the frame there now
                if m.get_type() != "QS_HARNESS_ACTUATORS":
                    continue
                if self.fw_boot is not None and m.fw_boot != self.fw_boot:
                    log.warning("the firmware rebooted (boot %d -> %d)", self.fw_boot, m.fw_boot)
                    self.on_fw_reboot(m.fw_boot)
                self.fw_boot = m.fw_boot
                if m.seq == frame.seq:
                    self.stats.frames += 1
                    self.connected = True
                    return _actuators(m)
                if m.seq < frame.seq:
                    if m.seq == frame.seq - 1:
                        self.stats.duplicates += 1
                    else:
                        self.stats.stale += 1
                else:
                    self.stats.stale += 1  # from a frame numbering we no longer run
            now = time.monotonic()
            waited = now - last_say
            if waited >= self.say_every_s:
                self.connected = False
                self.stats.waits += 1
                log.warning("waiting for the firmware on udp %s:%d (frame %d at %.3f s unanswered)",
                            self.address[0], self.address[1], frame.seq, frame.time_us / 1e6)
                last_say = now
        return None


def _actuators(m: mavlink.MAVLink_qs_harness_actuators_message) -> ActuatorFrame:
    d, p, c = m.duty, m.period, m.clock_hz
    return ActuatorFrame(m.seq, int(m.time_usec), (d[0], d[1], d[2], d[3]), (p[0], p[1], p[2], p[3]),
                         (c[0], c[1], c[2], c[3]), int(m.apply_usec))


class UdpFirmwareEnd(_Endpoint):
    """The firmware's end: receives frames from the sim at host:port and answers them with `on_frame`."""

    def __init__(self, on_frame: Callable[[SensorFrame], ActuatorFrame], host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT, loss: float = 0.0, seed: int = 2,
                 hello_every_s: float = 0.5) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        super().__init__(sock, FW_SYSID, FW_COMPID, loss, seed)
        self.sim_addr = (host, port)
        self.on_frame = on_frame
        self.on_restart: Callable[[str], None] = lambda why: None
        self.fw_boot = 0
        self.hello_every_s = hello_every_s
        self._last_hello = -1e9
        self._last_rx = -1e9
        self._sim_boot: int | None = None
        self._last_seq = 0
        self._last_time = -1
        self._answer: mavlink.MAVLink_qs_harness_actuators_message | None = None

    def hello(self) -> None:
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                               0, 0, mavlink.MAV_STATE_BOOT, 3)
        self._send(hb, self.sim_addr)
        self._last_hello = time.monotonic()

    def poll(self, timeout: float) -> bool:
        """Serve at most one datagram within `timeout` seconds; True if a frame was answered."""
        now = time.monotonic()
        if now - self._last_rx > self.hello_every_s and now - self._last_hello > self.hello_every_s:
            self.hello()
        m, _ = self._recv(timeout)
        if m is None or m.get_type() != "QS_HARNESS_SENSORS":
            return False
        self._last_rx = time.monotonic()
        t = int(m.time_usec)
        restarted = ""
        if self._sim_boot is not None and m.sim_boot != self._sim_boot:
            restarted = f"the sim restarted (run {self._sim_boot} -> {m.sim_boot})"
        elif t < self._last_time:
            restarted = f"sim time went backwards ({self._last_time} -> {t} us)"
        if restarted:
            self.stats.restarts += 1
            self.fw_boot = (self.fw_boot + 1) & 0xFFFF
            self._last_seq, self._last_time, self._answer = 0, -1, None
            self.on_restart(restarted)
        self._sim_boot = m.sim_boot
        if m.seq == self._last_seq and self._answer is not None:
            self.stats.duplicates += 1
            self._send(self._answer, self.sim_addr)  # a resend: the same answer, the firmware not run twice
            return False
        if m.seq < self._last_seq:
            self.stats.stale += 1
            return False
        n, e, d = m.fix_pos
        x, y, z = ned.from_ned(n, e, d)
        frame = SensorFrame(m.seq, t, tuple(m.volts), m.fix_seq, (x, y, z, ned.yaw_from_ned(m.fix_yaw)))
        ans = self.on_frame(frame)
        self._answer = mavlink.MAVLink_qs_harness_actuators_message(
            ans.time_us, ans.apply_us, ans.seq, list(ans.clock_hz), list(ans.duty), list(ans.period),
            self.fw_boot)
        self._last_seq, self._last_time = m.seq, t
        self.stats.frames += 1
        self._send(self._answer, self.sim_addr)
        return True
