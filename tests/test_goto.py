"""Position setpoints in the flight state machine: a yaw turns the aircraft, the setpoint moves to a far
position at WPNAV_SPEED (never a step of metres), and yaw errors go the short way across +-pi. In process:
the firmware with its vehicle link, flown by MAVLink bytes at fixed sim times."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from autopilot.params import preset
from firmware_model.app.firmware import FirmwareConfig
from firmware_model.app.params import Params
from firmware_model.host.process import FirmwareHost
from harness import InMemoryTransport, Lockstep
from mavdialect import mavlink as ml
from mavdialect import ned
from mavdialect.wire import VEHICLE, FlightState
from sim.disturbance import Disturbance
from sim.plant import lost
from sim.runner import SimRunner
from sim.scenario import Scenario
from tests.helpers import command, decode, encoder

G = encoder()


def _goto(n: float, e: float, d: float, yaw: float | None = None) -> bytes:
    mask = 0x09F8 if yaw is not None else 0x0DF8
    return bytes(ml.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, ml.MAV_FRAME_LOCAL_NED, mask, n, e, d, 0, 0, 0, 0, 0, 0, yaw or 0.0, 0).pack(G))


def _fly(script: dict[float, bytes], seconds: float,
         wind: bool = False) -> tuple[Any, FirmwareHost, list[Any]]:
    """Arm and take off to 1 m, then the script; the vehicle, the firmware host and what it sent."""
    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False), out.append,
                        None)
    dist = Disturbance("paper", 1.0, 0.5, 2 * math.pi) if wind else Disturbance("none", 0.0, 0.0, 0.0)
    scen = Scenario(sensors="real", seed=3, start="ground", disturbance=dist)
    vehicle = scen.build()
    runner = SimRunner(vehicle, Lockstep(InMemoryTransport(host)), scen.hold_s)
    full = {3.0: command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=G),
            3.5: command(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0, mav=G), **script}
    msgs: list[Any] = []
    for k in range(round(seconds * 1e6 / runner.frame_us)):
        t = k * runner.frame_us / 1e6
        for when, data in full.items():
            if abs(t - when) < 1e-9:
                host.gcs_in(data)
        assert runner.step() is not None
        assert not (runner.flying and lost(vehicle.state)), f"lost at {t:.2f} s: {vehicle.state[:9]}"
        if k % 200 == 0:
            msgs += [m for m in decode(out) if m.get_type() in ("POSITION_TARGET_LOCAL_NED", "STATUSTEXT")]
    return vehicle, host, msgs


def _texts(msgs: list[Any]) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def test_goto_with_a_yaw_turns_the_aircraft_and_says_so() -> None:
    """The paper's ORIENT turns it (roll and pitch level, height held), then it hovers in the frame
    re-zeroed there, at that yaw, and flies to the position; what the vehicle reports
    (POSITION_TARGET_LOCAL_NED's yaw, STATUSTEXT) is what it does."""
    yaw = math.radians(45)
    vehicle, host, msgs = _fly({9.0: _goto(0.5, 0.5, -1.0, yaw)}, 25.0)
    texts = _texts(msgs)
    assert "turning to yaw 45 deg" in texts and any(t.startswith("turned: holding yaw 4") for t in texts)
    s = vehicle.state
    assert abs(ned.yaw_to_ned(s[8]) - yaw) < math.radians(3)  # it turned
    assert math.dist(ned.to_ned(s[0], s[1], s[2]), (0.5, 0.5, -1.0)) < 0.10  # and flew to the position
    held = [m.yaw for m in msgs if m.get_type() == "POSITION_TARGET_LOCAL_NED"][-1]
    assert abs(held - yaw) < math.radians(3) and host.fw.flight.state == FlightState.HOVER


def test_a_turn_across_180_deg_goes_the_short_way_and_holds() -> None:
    """170 deg, then -170 deg: 20 degrees through south, not 340 back round; hovering at +-180 deg, where
    the estimator's yaw wraps, the aircraft must not spin a full turn."""
    vehicle, _host, msgs = _fly({9.0: _goto(0.0, 0.0, -1.0, math.radians(170)),
                                20.0: _goto(0.0, 0.0, -1.0, math.radians(-170))}, 40.0)
    psi = vehicle.state[8]
    assert abs(ned.wrap_pi(ned.yaw_to_ned(psi) - math.radians(-170))) < math.radians(3)
    assert abs(psi) < math.radians(200)  # the plant's yaw is not wrapped: no extra turn was flown
    turned = [t for t in _texts(msgs) if t.startswith("turned: holding yaw")]
    assert len(turned) == 2 and turned[1] in {f"turned: holding yaw {d} deg" for d in (-169, -170, -171)}


def test_a_far_position_with_a_turn_waits_for_the_turn() -> None:
    """ORIENT has no lateral control: the setpoint waits where it is while the aircraft turns, then moves
    at WPNAV_SPEED (it used to run on during the turn and be metres ahead when the turn ended)."""
    vehicle, _, _ = _fly({12.0: _goto(4.0, -4.5, -1.5, math.radians(120))}, 30.0, wind=True)
    s = vehicle.state
    assert math.dist(ned.to_ned(s[0], s[1], s[2]), (4.0, -4.5, -1.5)) < 0.15
    assert abs(ned.yaw_to_ned(s[8]) - math.radians(120)) < math.radians(3)


def test_a_far_position_is_flown_to_not_jumped_to() -> None:
    """5.6 m away in the paper's disturbance: as a step, the outer loop rolled the aircraft past 1.2 rad
    and it was lost within a second (found by the soak benchmark); the setpoint now moves at WPNAV_SPEED."""
    vehicle, host, _msgs = _fly({12.0: _goto(-2.4, -2.8, -1.8)}, 30.0, wind=True)
    s = vehicle.state
    assert math.dist(ned.to_ned(s[0], s[1], s[2]), (-2.4, -2.8, -1.8)) < 0.15
    assert host.fw.flight.goal is None and np.allclose(ned.to_ned(*host.fw.flight.sp[:3]), (-2.4, -2.8, -1.8))
