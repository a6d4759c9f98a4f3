"""`quadsitl-fw`: the MC9S12XDP512 as a process: the firmware end of the lockstep, and a MAVLink vehicle.

It finds the sim at 127.0.0.1:9002 (+10 per instance), answers its frames, and reboots when the sim
restarts (time going backwards, or a new run number). Its vehicle link speaks MAVLink 2 on any mavutil
connection string (default udpout:127.0.0.1:14550), so any ground station can fly it. Parameters live in
the EEPROM image file. An error inside the firmware is logged and reboots it; the process keeps serving.
SIGINT or SIGTERM stop it cleanly.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import math
import select
import socket
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from autopilot.params import ADAPT_LAWS, DEFAULT_PRESET, PRESETS, preset
from firmware_model.app.control_task import ARITHS
from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.firmware import SAMPLES_PER_TICK, Firmware, FirmwareConfig, check_inner_hz, warm_up
from firmware_model.app.link import VehicleLink
from firmware_model.app.link.out import QUEUE_BYTES
from firmware_model.app.params import Params
from firmware_model.app.resources import SCI_RX_BYTES, SCI_TX_BYTES
from firmware_model.chip.sci import Sci
from firmware_model.devices.ac4490 import Ac4490, RadioParams
from firmware_model.host.lockstep import sample_window
from harness.frames import FRAME_US, ActuatorFrame, SensorFrame
from harness.options import (
    HARNESS_PORT,
    VEHICLE_PORT,
    add_version,
    bind_towards,
    exclusive,
    fraction,
    home,
    instance,
    nonneg,
    port,
    positive,
    settle_heap,
    setup_logging,
    stop_on_signals,
)
from harness.pairing import ENV as PAIR_ENV
from harness.pairing import PairingError
from harness.pairing import load_said as load_pairing
from harness.udp import UdpFirmwareEnd
from mavdialect import mavlink, use
from mavdialect.receiver import DatagramFilter
from mavdialect.wire import ADAPT_CODES, VEHICLE

log = logging.getLogger("quadsitl-fw")
BOOT_TEXTS = 8  # STATUSTEXTs of EEPROM problems at boot, at most: the log keeps every one
use()  # mavutil on the project's dialect

# The firmware's TX side: the SCI's ring, and the vehicle link's queue of asked-for messages in front of it
SCI_TX_RING = SCI_TX_BYTES - QUEUE_BYTES
# Faster than real time, a ground station descheduled for a tenth of a wall second is silent for seconds
# of the vehicle's: near FS_GCS_TIMEOUT of the vehicle's silence, a GCS that keeps the vehicle's time and
# was heard within GCS_GRACE_S of wall time holds the lockstep (`FirmwareHost.gcs_hold_s`) until its next
# HEARTBEAT comes in
GCS_GRACE_S = 1.5
GCS_MARGIN_US = 500_000  # of vehicle time before the timeout: its HEARTBEAT's way in (radio, a tick)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadsitl-fw", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version(ap)
    ap.add_argument("--instance", type=instance, default=0, help="shifts every port by 10 per instance")
    ap.add_argument("--sim-port", type=int, default=None,
                    help=f"the sim's lockstep port (default {HARNESS_PORT})")
    ap.add_argument("--link", default=None, metavar="URL",
                    help=f"vehicle link, a mavutil connection string (default "
                         f"udpout:127.0.0.1:{VEHICLE_PORT}; "
                         "a serial device such as /dev/ttyUSB0 works too); 'none' for no link")
    ap.add_argument("--baud", type=int, default=57600, help="serial vehicle link baud rate")
    ap.add_argument("--radio", choices=("ac4490", "ideal"), default="ac4490",
                    help="the vehicle link through the AC4490 radio model, or straight")
    ap.add_argument("--radio-loss", type=fraction, default=0.0, help="RF packet loss per attempt")
    ap.add_argument("--radio-ber", type=fraction, default=0.0, help="bit errors the RF CRC misses")
    ap.add_argument("--radio-retries", type=int, default=4, help="addressed-mode retries")
    ap.add_argument("--radio-range", type=positive, default=math.inf,
                    help="m from the takeoff point: the link fades beyond 80%% of it and is gone beyond it")
    ap.add_argument("--signing-passphrase", default=None,
                    help="MAVLink 2 signing with key sha256(passphrase), as MAVProxy's `signing setup`; "
                         "stored in the EEPROM")
    ap.add_argument("--signing-setup", choices=("refuse", "allow"), default="refuse",
                    help="allow: this link is trusted (a cable on the bench), an unsigned SETUP_SIGNING may "
                         "set the key; refuse (default): only one signed with the current key may")
    ap.add_argument("--eeprom", type=Path, default=None,
                    help="EEPROM image file (default eeprom.bin, eeprom-N.bin for instance N)")
    ap.add_argument("--home", type=home, default=None, metavar="LAT,LON,ALT",
                    help="the home origin, stored in the EEPROM's HOME_LAT/LON/ALT (default: what the EEPROM "
                         "holds; a fresh one ArduPilot SITL's); a negative first value takes =: "
                         "--home=-35.363261,149.165230,584")
    ap.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    ap.add_argument("--adapt", choices=ADAPT_LAWS, default=None, help="overrides CMAC_ADAPT this run")
    ap.add_argument("--nu", type=nonneg, default=None, help="overrides CMAC_NU this run")
    ap.add_argument("--arith", choices=ARITHS, default="fixed")
    ap.add_argument("--boot", type=nonneg, default=None, help="overrides EST_CAL_TIME this run, s")
    ap.add_argument("--fix-latency-ms", type=nonneg, default=None, help="overrides EST_FIX_LAT this run")
    ap.add_argument("--autostart", action="store_true",
                    help="fly from the end of the boot calibration (the paper's runs), no arming")
    ap.add_argument("--harness-loss", type=fraction, default=0.0, help="drop this fraction of answers sent")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pair-file", type=Path, default=None, metavar="FILE",
                    help=f"the lockstep's pairing token (its first line; default ${PAIR_ENV}, else open)")
    ap.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return ap


def _overrides(a: argparse.Namespace) -> dict[str, float]:
    o: dict[str, float] = {}
    if a.adapt is not None:
        o["CMAC_ADAPT"] = float(ADAPT_CODES[a.adapt])
    if a.nu is not None:
        o["CMAC_NU"] = a.nu
    if a.boot is not None:
        o["EST_CAL_TIME"] = a.boot
    if a.fix_latency_ms is not None:
        o["EST_FIX_LAT"] = a.fix_latency_ms / 1e3
    return o


class FirmwareHost:
    """The running firmware with its vehicle link; reboots it on a sim restart or after a fault.

    Bytes from the GCS wait in the SCI's receive buffer (`rx`) and are handled at the next control tick,
    on sim time, as the firmware's main loop would."""

    def __init__(self, params: Params, base: FirmwareConfig, send: Callable[[bytes], None] | None,
                 radio: RadioParams | None = None, datagrams: bool = True,
                 setup_signing: bool = False) -> None:
        self.params = params
        self.base = base
        self.gcs_send = send
        # a UDP link: each datagram on its own, only its whole frames go on (junk never enters the stream)
        self.ingress = DatagramFilter() if datagrams else None
        self.setup_signing = setup_signing
        self.boots = 0
        self.rx: list[bytes] = []
        # with the radio: telemetry through the SCI's TX ring into the AC4490 and over the air
        self.radio_params = radio if send is not None else None
        self.radio: Ac4490 | None = None
        self.sci = Sci(tx_ring=SCI_TX_RING, rx_ring=SCI_RX_BYTES)
        self.gcs_heard_wall: float | None = None  # wall time a GCS HEARTBEAT last came in (datagrams only)
        self._gcs_taken_wall = -math.inf  # wall time the firmware last took one
        self.t_us = 0  # the latest frame's time: the SCI and radio run on it
        self.send = self._sci_send if self.radio_params is not None else send
        self.fw: Firmware
        self.link: VehicleLink | None = None
        self._frame: SensorFrame | None = None  # the frame `answer` ran last
        self._window: Sequence[SensorFrame] = ()  # the frames `answer_window` ran last
        self._start("boot")

    def _config(self) -> FirmwareConfig:
        p = self.params
        return replace(self.base, controller=p.controller(self.base.controller),
                       estimator=p.estimator(self.base.estimator), flight=p.flight(), failsafe=p.failsafe())

    def _start(self, why: str) -> None:
        if self.boots == 0:
            warm_up(self._config())
        # a power cycle: the SCI and the radios start again, with the sim's clock
        self.radio = Ac4490(self.radio_params) if self.radio_params is not None else None
        radio = self.radio
        self.sci = Sci(tx_ring=SCI_TX_RING, rx_ring=SCI_RX_BYTES,
                       cts=(lambda t_us: radio.vehicle_room(t_us / 1e6)) if radio is not None else None)
        self.t_us = 0
        self.fw = Firmware(self._config())
        self.fw.law.set_learning(self.params.values["CMAC_LEARN"] == 1.0)
        self.boots += 1
        if self.send is not None:
            room = (lambda: self.sci.tx_free(self.t_us)) if self.radio is not None else None
            self.link = VehicleLink(self.fw, self.params, self.send, setup_signing=self.setup_signing,
                                    room=room)
            self.link.tx_dropped = lambda: self.sci.messages_dropped
            ingress = self.ingress
            if ingress is not None:
                self.link.rx_dropped = lambda: ingress.dropped
            if self.boots > 1:
                self.link.statustext(mavlink.MAV_SEVERITY_WARNING, f"rebooted: {why}")
            problems = [*self.params.problems, *self.link.missions.store.problems]
            shown = problems if len(problems) <= BOOT_TEXTS else problems[:BOOT_TEXTS - 1]
            for text in shown:
                self.link.statustext(mavlink.MAV_SEVERITY_ERROR, text)
            if len(shown) < len(problems):
                self.link.statustext(mavlink.MAV_SEVERITY_ERROR, f"and {len(problems) - len(shown)} more "
                                     f"EEPROM problems at boot: the firmware's log has them all")
        self.fw.on_tick = self._tick_later
        self._tick_us: int | None = None  # a tick whose link work `after_answer` has still to do

    def _sci_send(self, msg: bytes) -> None:
        self.sci.send(msg, self.t_us)  # dropped whole (and counted) if the ring is full (the link paces by
        # its room, so only what the radio's CTS holds back between the room asked and the send could be)

    def gcs_in(self, data: bytes) -> None:
        """Bytes from the GCS: over the air with the radio, else straight into the SCI's receive buffer."""
        if self.ingress is not None:
            data = self.ingress.frames(data)
            if not data:
                return
            if gcs_heartbeat_in(data):
                self.gcs_heard_wall = time.monotonic()
        if self.radio is not None:
            self.radio.from_gcs(data, self.t_us / 1e6)
        else:
            self.rx.append(data)

    def pump(self) -> None:
        """After every frame: the SCI's line into the vehicle radio, the air, what the radios deliver."""
        if self.radio is None or self.gcs_send is None:
            return
        t_us = self.t_us
        out = self.sci.drain(t_us)
        if out:
            self.radio.from_vehicle(out, t_us / 1e6)
        to_gcs, to_vehicle = self.radio.advance(t_us / 1e6)
        if to_gcs:
            self.gcs_send(to_gcs)
        if to_vehicle:
            self.sci.receive(to_vehicle, t_us)

    def reboot(self, why: str) -> None:
        log.warning("%s: rebooting the firmware", why)
        try:
            self._start(why)
        except Exception as e:  # a configuration it cannot boot with: the build's defaults, said so
            log.exception("the firmware cannot boot with its parameters")
            self.params.use_defaults()
            self._start(f"{why}; its parameters failed ({type(e).__name__}: {e}): booted on the defaults")

    def _on_tick(self, t_us: int) -> None:
        if self.link is None:
            return
        if self.radio is not None and math.isfinite(self.radio.p.range_m):
            e, home = self.fw.est.state_float(), self.fw.flight.home
            self.radio.set_distance(math.dist((e["x"], e["y"], e["z"]), (home[0], home[1], 0.0)))
        heartbeats = self.link.gcs_heartbeats
        if self.radio is not None:
            data = self.sci.read()
            if data:
                self.link.receive(data)
        elif self.rx:
            data, self.rx = b"".join(self.rx), []
            self.link.receive(data)
        if self.link.gcs_heartbeats != heartbeats:
            self._gcs_taken_wall = time.monotonic()
        self.link.tick(t_us)

    def gcs_hold_s(self, now: float) -> float:
        """Wall seconds the lockstep should wait for the ground station before the next frame (0: none).

        At --speed 0 the vehicle's clock runs some 50 times the wall's, so a GCS process that the machine
        deschedules for 0.1 s misses FS_GCS_TIMEOUT of vehicle time while it is there. When the vehicle's
        silence nears the timeout (within GCS_MARGIN_US), no HEARTBEAT is on its way in, and the GCS's last
        came in less than GCS_GRACE_S of wall time ago, the host holds its answers (the sim waits, as on any
        lockstep frame) until one comes or the grace ends: a GCS that is there is never lost for its
        scheduling, and one that is gone is lost after the grace, at its timeout of vehicle time. Only a
        GCS that keeps the vehicle's time is waited for: its last two HEARTBEATs came within half the
        timeout of the vehicle's (quadsitl-gcs sends one a vehicle second); one that sends a HEARTBEAT a
        wall second (MAVProxy, MAVSDK) is as silent as the sim's speed makes it, and is not slowed down
        to its pace. The flight does not depend on wall timing, so the hold changes no flight. At real time
        the GCS's last HEARTBEAT is seconds of wall time old by then, and nothing is held."""
        link, heard = self.link, self.gcs_heard_wall
        if link is None or link.gcs_seen_us is None or heard is None or heard > self._gcs_taken_wall:
            return 0.0  # no GCS yet, or its HEARTBEAT is on its way to the firmware
        timeout_us = self.fw.flight.params.gcs_timeout_s * 1e6
        gap = link.gcs_gap_us
        if gap is None or gap > timeout_us / 2 or self.t_us - link.gcs_seen_us < timeout_us - GCS_MARGIN_US:
            return 0.0
        return max(0.0, heard + GCS_GRACE_S - now)

    def on_frame(self, frame: SensorFrame) -> ActuatorFrame:
        """A frame, then what the firmware does around its tick (`after_answer`)."""
        ans = self.answer(frame)
        again = self.after_answer()
        return ans if again is None else again

    def _tick_later(self, t_us: int) -> None:
        self._tick_us = t_us

    def after_answer(self) -> ActuatorFrame | None:
        """The last frame's vehicle link tick (commands in, telemetry out) and the SCI and radio: after its
        answer has gone, before the next frame, so the sim need not wait for them. A fault in them reboots
        the firmware and runs the frame again on it, as a fault in the frame does, so it boots at that
        frame's time. Returns that firmware's answer (None without a fault): over UDP the sim already has
        the faulted firmware's, so it is not sent; in one process `on_frame` answers with it."""
        frame = self._frame
        if self._link_work() or frame is None:
            return None
        ans = self.answer(frame)
        self._link_work()  # a second fault reboots again, and the next frame runs on that firmware
        return ans

    def answer_window(self, frames: Sequence[SensorFrame]) -> list[ActuatorFrame]:
        """A window's frames, an answer each: sampled in one call
        (`firmware_model.host.lockstep.sample_window`), then the last frame's PIT; their SCI and radio work
        and the tick's link work wait for `after_window`. A fault at the PIT is a fault at the last frame
        (`answer`'s rule: the fresh firmware runs it again). Frames that cannot run as a window (a tick before
        the last: a rebooted firmware's grid) go one by one, each with its work after it (`on_frame`)."""
        fw, last = self.fw, frames[-1]
        times = [f.time_us for f in frames]
        self._window = ()
        if not fw.takes_window(times):
            return [self.on_frame(f) for f in frames]
        self.t_us = max(self.t_us, last.time_us)
        try:
            held = sample_window(fw, frames, times)
        except Exception as e:  # (frames within the harness's bounds do not fault the sampling)
            log.exception("firmware fault sampling the window to %d us", last.time_us)
            self.reboot(f"fault ({type(e).__name__}: {e})")
            return [self.on_frame(f) for f in frames]
        self._window, self._frame = frames, last
        try:
            ans = fw.on_pit(last.time_us, last.seq)
        except Exception as e:
            ans = self._faulted(last, e)
        return [held] * (len(frames) - 1) + [ans]

    def after_window(self) -> None:
        """`after_answer` for each of a window's frames in turn, as if they had come one by one: the SCI
        and the radio at each frame's time, the tick's link work at the last. The sim already has the
        answers to all the window's frames, so a fault at one before the last reboots the firmware as a
        fault at the last would (`after_answer`): the fresh firmware runs the last frame, and boots at it."""
        frames, t_last = self._window, self.t_us
        self._window = ()
        for i in range(len(frames) - 1):
            self.t_us = frames[i].time_us
            if not self._link_work(tick=False):
                self.answer(frames[-1])
                self._link_work()  # a second fault reboots again, and the next frame runs on that firmware
                return
        if frames:
            self.t_us = t_last
            self.after_answer()

    def _link_work(self, tick: bool = True) -> bool:
        """The deferred work (the tick's only with `tick`); False if it faulted (the firmware is then
        rebooted)."""
        t = None
        if tick:
            t, self._tick_us = self._tick_us, None
        try:
            if t is not None:
                self._on_tick(t)
            self.pump()
        except Exception as e:
            log.exception("vehicle link fault at %d us", self.t_us)
            self.reboot(f"fault ({type(e).__name__}: {e})")
            return False
        return True

    def answer(self, frame: SensorFrame) -> ActuatorFrame:
        """The firmware's answer to a frame; its tick's link work waits for `after_answer`."""
        self._frame = frame
        self.t_us = max(self.t_us, frame.time_us)
        try:
            return self.fw.on_frame(frame)
        except Exception as e:  # a firmware fault must not take the process down: reboot, as a watchdog would
            return self._faulted(frame, e)

    def _faulted(self, frame: SensorFrame, e: Exception) -> ActuatorFrame:
        """The firmware faulted on a frame: reboot, and the fresh firmware runs the frame (so it boots at its
        time); if that faults too, the pins as a reset leaves them."""
        log.exception("firmware fault at %d us", frame.time_us, exc_info=e)
        self.reboot(f"fault ({type(e).__name__}: {e})")
        self.t_us = frame.time_us
        try:
            return self.fw.on_frame(frame)
        except Exception as e2:
            log.error("the frame at %d us faults the rebooted firmware as well (%s: %s): answered with "
                      "the outputs off", frame.time_us, type(e2).__name__, e2)
            self.reboot(f"fault ({type(e2).__name__})")
            return ActuatorFrame(frame.seq, frame.time_us, (0,) * 4, (0,) * 4, (1.0,) * 4, frame.time_us)


def gcs_heartbeat_in(frames: bytes) -> bool:
    """Whether whole MAVLink frames (a datagram the ingress filter passed) hold a GCS's HEARTBEAT: read
    from the frames' headers, before the firmware parses them at its tick."""
    i, n = 0, len(frames)
    while i + 8 <= n:
        if frames[i] == 0xFD and i + 10 <= n:  # MAVLink 2: len, incompat flags, ..., 24-bit id at 7..9
            size, msgid, at = 12 + frames[i + 1] + (13 if frames[i + 2] & 1 else 0), \
                frames[i + 7] | frames[i + 8] << 8 | frames[i + 9] << 16, i + 10
        elif frames[i] == 0xFE:  # MAVLink 1: len, seq, sys, comp, id
            size, msgid, at = 8 + frames[i + 1], frames[i + 5], i + 6
        else:
            return False
        # HEARTBEAT's payload: custom_mode (4 bytes), then type; a GCS's is never cut short (version 3 last)
        if (msgid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and frames[i + 1] > 4 and at + 4 < n
                and frames[at + 4] == mavlink.MAV_TYPE_GCS):
            return True
        i += size
    return False


def _frames_fit(name: str) -> None:
    """The preset's inner loop is the one whose four ATD samples a tick are the sim process's frames."""
    f = preset(name).f_inner
    if check_inner_hz(f) != FRAME_US * SAMPLES_PER_TICK:
        raise ValueError(f"the firmware process's ATD samples the sim process's frames, one every {FRAME_US} "
                         f"us: its inner loop runs at {1e6 / (FRAME_US * SAMPLES_PER_TICK):g} Hz, and preset "
                         f"{name} asks {f:g} Hz (other rates fly in one process: quadsitl run --engine "
                         "firmware --inner-hz)")


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    setup_logging("quadsitl-fw", a.log_level)
    try:
        _frames_fit(a.preset)
    except ValueError as e:
        log.error("%s", e)
        return 2
    eeprom = a.eeprom or Path("eeprom.bin" if a.instance == 0 else f"eeprom-{a.instance}.bin")
    try:
        params = Params(eeprom, _overrides(a))
    except (ValueError, OSError) as e:
        log.error("parameters: %s", e)
        return 2
    if a.home is not None:  # kept, as the parameters are: the next run without --home has it too
        try:
            for name, v in zip(("HOME_LAT", "HOME_LON", "HOME_ALT"), (a.home.lat, a.home.lon, a.home.alt),
                               strict=True):
                params.set(name, v)
        except ValueError as e:
            log.error("--home: %s", e)
            return 2
    if a.signing_passphrase:
        params.set_signing_key(hashlib.sha256(a.signing_passphrase.encode()).digest())
    url = a.link or f"udpout:127.0.0.1:{port(VEHICLE_PORT, a.instance)}"
    conn = None
    if url != "none":
        try:
            conn = mavutil.mavlink_connection(url, baud=a.baud, source_system=VEHICLE.sysid,
                                              source_component=VEHICLE.compid,
                                              input=not url.startswith("udpout:"))
            if isinstance(conn, mavutil.mavudp) and not conn.udp_server:
                # bound to the interface of its peer and connected to it: no other sender is heard
                host, dport = conn.destination_addr
                bind_towards(conn.port, host)
                conn.port.connect((socket.gethostbyname(host), dport))
            elif isinstance(conn, mavutil.mavudp):
                exclusive(conn.port)
        except Exception as e:  # a bad connection string or device: say so, do not fly blind
            log.error("vehicle link %s: %s", url, e)
            return 2
    setup = a.signing_setup == "allow"  # the operator's word: no kind of link is trusted by default
    datagrams = isinstance(conn, mavutil.mavudp | mavutil.mavmcast)  # each datagram on its own
    base = FirmwareConfig(controller=preset(a.preset), arith=a.arith, estimator=EstimatorParams(),
                          autostart=a.autostart)
    try:
        radio = None if a.radio == "ideal" else RadioParams(loss=a.radio_loss, ber=a.radio_ber,
                                                               retries=a.radio_retries, range_m=a.radio_range,
                                                               seed=a.seed + 404)
        host = FirmwareHost(params, base, conn.write if conn is not None else None, radio, datagrams, setup)
    except ValueError as e:
        log.error("%s", e)
        return 2
    sport = a.sim_port if a.sim_port is not None else port(HARNESS_PORT, a.instance)
    try:
        pairing = load_pairing(a.pair_file, log)
    except PairingError:
        return 2
    end = UdpFirmwareEnd(host.answer, "127.0.0.1", sport, loss=a.harness_loss, seed=a.seed + 202,
                         pairing=pairing)
    end.on_restart = host.reboot
    end.after_answer = host.after_answer
    end.on_window, end.after_window = host.answer_window, host.after_window
    stopping = stop_on_signals()
    me = end.sock.getsockname()
    print(f"quadsitl-fw: lockstep client of udp 127.0.0.1:{sport} from {me[0]}:{me[1]}, {end.pairing_said}; "
          f"vehicle link {url} "
          f"({'AC4490 radio model' if host.radio else 'no radio model'}); EEPROM {eeprom}", flush=True)
    settle_heap()
    fds: list[Any] = [end.sock] + ([conn.fd] if conn is not None and conn.fd is not None else [])
    holds, held_s, was = 0, 0.0, 0.0  # the waits for the GCS: how many, how long (wall)
    while not stopping.is_set():
        hold = host.gcs_hold_s(now := time.monotonic())  # waiting for the GCS: its socket alone, a while
        if hold and not was:
            holds, was = holds + 1, now
        elif was and not hold:
            held_s, was = held_s + now - was, 0.0
        r, _, _ = select.select(fds[1:] if hold else fds, [], [], min(hold, 0.2) if hold else 0.2)
        if conn is not None and conn.fd in r:
            try:
                data = conn.recv(4096)
            except OSError:
                data = b""
            if data:
                host.gcs_in(bytes(data) if not isinstance(data, str) else data.encode("latin-1"))
        if not hold and (end.sock in r or not r):
            while end.poll(0.0) and not host.gcs_hold_s(time.monotonic()):
                pass
    end.close()
    if conn is not None:
        conn.close()
    st = end.stats
    log.info("stopped: %d frames answered, %d repeats answered from the cache, %d sim restarts", st.frames,
             st.duplicates, st.restarts)
    if holds:
        log.info("the lockstep waited %d times for the GCS's HEARTBEAT near FS_GCS_TIMEOUT, %.2f s in all",
                 holds, held_s)
    if host.radio is not None:
        log.info("radio: %s; SCI: %d messages sent, %d dropped at the full TX ring", host.radio.stats(),
                 host.sci.messages_sent, host.sci.messages_dropped)
    return 0


if __name__ == "__main__":
    sys.exit(main())
