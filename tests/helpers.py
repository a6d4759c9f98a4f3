"""What the tests share besides their processes (tests/processes.py): MAVLink peers, over a real link
(`Gcs`) or as the encoders and decoders of an end that a test drives in process (`encoder`, `decode`,
`command`, `vehicle_link`), and an in-process flight that the firmware's flight state machine flies
(`state_machine_flight`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.params import preset
from firmware_model.app.firmware import Firmware, FirmwareConfig
from firmware_model.app.link import VehicleLink
from firmware_model.app.params import Params
from firmware_model.host.lockstep import LockstepEnd
from groundstation.link import Link
from harness import InMemoryTransport, Lockstep
from harness.frames import FRAME_US
from harness.udp import UdpFirmwareEnd, UdpSimEnd
from mavdialect import mavlink as ml
from mavdialect.modes import state_of
from mavdialect.wire import GCS, VEHICLE, FlightState, Peer
from quadsitl.engines.config import RunConfig
from quadsitl.engines.firmware import firmware_config, scenario
from sim.runner import SimRunner
from sim.vehicle import Vehicle


# ---- telemetry and traces
def heartbeat_state(hb: Any) -> FlightState | None:
    """The flight state a HEARTBEAT reports, through the mode table."""
    return state_of(hb.custom_mode, hb.base_mode, hb.system_status)


def read_trace(path: Path) -> np.ndarray:
    """A trace CSV that `quadsitl-sim --trace` wrote (repr floats: every bit of each double)."""
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


# ---- a ground station over a real link
class Gcs(Link):
    """The project's `groundstation.Link` with the waits the tests need; a context manager that closes."""

    def __init__(self, url: str, target: Peer = VEHICLE) -> None:
        super().__init__(url, target)

    def __enter__(self) -> Gcs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def recv(self, types: list[str] | str | None = None, timeout: float = 10.0) -> Any:
        """The next message of these types (everything seen on the way is noted)."""
        if types is None:
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                m = self.c.recv_match(blocking=True, timeout=min(0.5, max(0.01, end - time.monotonic())))
                if m is not None and m.get_type() != "BAD_DATA":
                    self._note(m)
                    return m
            return None
        return self.pump(timeout, types)

    def wait_heartbeat(self, timeout: float = 30.0) -> Any:
        return self.recv("HEARTBEAT", timeout)

    def follow_another(self, timeout: float = 30.0) -> bool:
        """Follow the next sender heard speaking as the target (a firmware restarted as a new process has
        a new address, which the link hears only on purpose, as `vehicle switch` does)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.pump(0.1)
            heard = [o.address for o in self.others.values() if o.as_target and o.address is not None]
            if heard:
                self.follow(heard[-1])
                return True
        return False

    def command(self, cmd: int, *params: float, timeout: float = 10.0,  # type: ignore[override]
                retries: int = 0) -> tuple[int | None, list[str]]:
        r = super().command(cmd, *params, timeout=timeout, retries=retries)
        return r.result, r.texts

    def wait_state(self, state: FlightState, timeout: float = 60.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv("HEARTBEAT", end - time.monotonic())
            if m is not None and m.get_srcComponent() == self.target[1] and heartbeat_state(m) == state:
                return True
        return False

    def wait_time(self, t_s: float, timeout: float = 120.0) -> list[Any]:
        """LOCAL_POSITION_NED messages until the vehicle's clock reaches t_s."""
        out = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv("LOCAL_POSITION_NED", end - time.monotonic())
            if m is None:
                continue
            out.append(m)
            if m.time_boot_ms >= t_s * 1000:
                break
        return out

    def goto_ned(self, n: float, e: float, d: float) -> None:
        from mavdialect.wire import MASK_POSITION

        self.c.mav.set_position_target_local_ned_send(0, self.target[0], self.target[1],
                                                      ml.MAV_FRAME_LOCAL_NED, MASK_POSITION, n, e, d, 0, 0, 0,
                                                      0, 0, 0, 0, 0)


# ---- MAVLink peers of an end driven in process
_SIGNING_TS = [0]


def encoder(peer: Peer = GCS, key: bytes | None = None) -> ml.MAVLink:
    """Packs messages as `peer`; with a key, signed, its timestamps going forward from the host's clock as a
    GCS's do (each encoder later than the one before)."""
    mav = ml.MAVLink(None, srcSystem=peer.sysid, srcComponent=peer.compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        _SIGNING_TS[0] = max(_SIGNING_TS[0] + 1000, int((time.time() - 1420070400) * 1e5))
        mav.signing.timestamp = _SIGNING_TS[0]
    return mav


def decode(out: list[bytes], key: bytes | None = None) -> list[Any]:
    """The messages an end wrote into `out` (which is emptied), unparseable bytes left out; with a key,
    their signatures are checked."""
    rx = ml.MAVLink(None)
    rx.robust_parsing = True
    if key is not None:
        rx.signing.secret_key = key
    msgs = [m for m in rx.parse_buffer(b"".join(out)) or [] if m.get_type() != "BAD_DATA"]
    out.clear()
    return msgs


def command(cmd: int, *params: float, target: Peer = VEHICLE, mav: ml.MAVLink | None = None,
            confirmation: int = 0) -> bytes:
    """A COMMAND_LONG's bytes, from `mav` (default: an unsigned GCS); confirmation > 0 is a retransmission."""
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    return bytes(ml.MAVLink_command_long_message(target.sysid, target.compid, cmd, confirmation, *p)
                 .pack(mav or encoder()))


def ack_results(msgs: list[Any]) -> list[int]:
    return [m.result for m in msgs if m.get_type() == "COMMAND_ACK"]


def vehicle_link(eeprom: Path | None = None, setup_signing: bool = True) -> tuple[VehicleLink, list[bytes]]:
    """The firmware's vehicle link in process (the flight state machine, not autostart), and the list its
    bytes go to; parameters in an EEPROM image file, or in memory. `setup_signing`: the link is trusted
    with an unsigned SETUP_SIGNING (a cable)."""
    out: list[bytes] = []
    fw = Firmware(FirmwareConfig(controller=preset("mcu"), autostart=False))
    return VehicleLink(fw, Params(eeprom), out.append, setup_signing=setup_signing), out


def set_param(link: VehicleLink, name: str, value: float) -> None:
    """A PARAM_SET through an in-process vehicle link, as a ground station sends it (what it answers is
    left in the link's output)."""
    link.receive(bytes(ml.MAVLink_param_set_message(*VEHICLE, name.encode(), value, ml.MAV_PARAM_TYPE_REAL32)
                       .pack(encoder())))
    assert link.params.values[name] == value, f"{name} {value} was refused"


def fence_on(link: VehicleLink) -> None:
    """FENCE_ENABLE 1 (the fence is off by default, as on ArduPilot and PX4): the tests of the fence."""
    set_param(link, "FENCE_ENABLE", 1)


# ---- an in-process flight
def state_machine_flight(cfg: RunConfig, start: str = "air",
                         heading_deg: float = 0.0) -> tuple[Firmware, Vehicle, SimRunner, int]:
    """The firmware of `cfg` without autostart (its flight state machine flies: arm, take off, land), the
    sim's vehicle at `start` (facing `heading_deg`), their lockstep in memory, and the frames
    `cfg.duration` takes."""
    scen = replace(scenario(cfg), start=start, heading_deg=heading_deg)
    fw = Firmware(replace(firmware_config(cfg, scen.sensor_params()), autostart=False))
    vehicle = scen.build()
    runner = SimRunner(vehicle, Lockstep(InMemoryTransport(LockstepEnd(fw))), scen.hold_s, FRAME_US)
    return fw, vehicle, runner, runner.boot_frames + round(cfg.duration * 1e6 / FRAME_US)


def fly_link(link: VehicleLink, runner: SimRunner, seconds: float,
             each_tick: Callable[[], None] | None = None) -> None:
    """An in-process flight's lockstep for `seconds`, the vehicle link ticked after each 50 Hz control tick
    (as quadsitl-fw ticks it), `each_tick` before it."""
    frames_per_tick = round(0.02e6 / FRAME_US)
    for _ in range(round(seconds / 0.02)):
        for _ in range(frames_per_tick):
            runner.step()
        if each_tick is not None:
            each_tick()
        link.tick(round(runner.t * 1e6))


def linked_flight(cfg: RunConfig,
                  heading_deg: float = 0.0) -> tuple[VehicleLink, Vehicle, SimRunner, list[bytes]]:
    """`state_machine_flight` on the ground with the firmware's vehicle link (its bytes into the list
    returned), flown to the end of the boot calibration."""
    fw, veh, runner, _ = state_machine_flight(cfg, start="ground", heading_deg=heading_deg)
    out: list[bytes] = []
    link = VehicleLink(fw, Params(None), out.append)
    while fw.flight.state == FlightState.BOOT:
        fly_link(link, runner, 0.1)
    return link, veh, runner, out


def run_ok(cmds: Any, *lines: str) -> str:
    """Run ground-station command lines that must succeed (`cmds.said`: what was said); what they said."""
    from groundstation.commands import OK

    said: list[str] = cmds.said
    n0 = len(said)
    for line in lines:
        assert cmds.execute(line) == OK, (line, said[n0:])
    return "\n".join(said[n0:])


@contextmanager
def serving(fw: UdpFirmwareEnd, sim: UdpSimEnd | None = None) -> Iterator[None]:
    """The lockstep's firmware end answering in a thread for the duration of the block; it (and `sim`)
    closed after."""
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            fw.poll(0.01)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join(timeout=5)
        fw.close()
        if sim is not None:
            sim.close()
