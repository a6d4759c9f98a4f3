"""The physical wind, the sim's bench link that sets it, and a hover in it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from autopilot.params import preset
from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.firmware import Firmware, FirmwareConfig
from firmware_model.host.lockstep import LockstepEnd
from harness import InMemoryTransport, Lockstep
from mavdialect import mavlink as ml
from mavdialect.wire import SIM
from sim.bench import Bench
from sim.runner import SimRunner
from sim.scenario import Scenario
from sim.wind import Wind, WindSetting
from tests.helpers import ack_results, command, decode, encoder


def test_mean_direction_time_constant_gust_and_turbulence() -> None:
    w = Wind(0)
    w.set(WindSetting(speed=4.0, direction=270.0))  # from the west: the air moves east, -Y0
    assert w.velocity(0.0) == pytest.approx((0.0, -4.0, 0.0), abs=1e-12)
    w.set(WindSetting(speed=4.0, direction=0.0, tc=10.0))  # swing to a north wind over 10 s
    for k in range(1, 1001):
        v = w.velocity(k * 0.01)
    assert v[0] == pytest.approx(-4.0 * (1 - math.exp(-1.0)), rel=1e-3)  # one time constant: 63%
    w = Wind(0)
    w.set(WindSetting(speed=3.0, direction=0.0, gust=1.0, gust_hz=0.5))
    xs = [w.velocity(k * 0.01)[0] for k in range(400)]
    assert min(xs) == pytest.approx(-4.0, abs=1e-3) and max(xs) == pytest.approx(-2.0, abs=1e-3)
    w = Wind(1)
    w.set(WindSetting(speed=5.0, direction=0.0, turb=1.5))
    vs = np.array([w.velocity(k * 0.05) for k in range(20000)])
    assert np.std(vs[:, 1]) == pytest.approx(1.5, rel=0.15)
    assert np.mean(vs[:, 0]) == pytest.approx(-5.0, abs=0.3)
    for bad in (WindSetting(speed=float("nan")), WindSetting(speed=-1.0), WindSetting(direction=400.0)):
        with pytest.raises(ValueError):
            Wind().set(bad)


def _bench() -> tuple[Bench, list[bytes]]:
    out: list[bytes] = []
    v = Scenario(start="ground").build()
    return Bench(v, Wind(0), out.append), out


def test_a_new_wind_after_frames_made_in_a_window_steps_as_after_a_tick_a_frame() -> None:
    """quadsitl-sim makes a window's frames in still air with one bench tick (`frames_made` after it):
    a wind set then blows as it does after a tick at every frame."""
    a, _ = _bench()
    b, _ = _bench()
    for k in range(40):  # 0.2 s of frames: a ticked at each, b at each fourth and told of the rest
        a.tick(k * 0.005, 0.0)
        if k % 4 == 0:
            b.tick(k * 0.005, 0.0)
        elif k % 4 == 3:
            b.frames_made(k * 0.005)
    assert a.wind.still and b.wind.still
    for bench in (a, b):
        bench.wind.set(WindSetting(speed=5.0, direction=0.0, tc=1.0))
    va = [a.wind.velocity(k * 0.005) for k in range(40, 60)]
    vb = [b.wind.velocity(k * 0.005) for k in range(40, 60)]
    assert va == vb and va[0] != (0.0, 0.0, 0.0)


def _send(b: Bench, out: list[bytes], cmd: int, *p: float) -> list[Any]:
    b.receive(command(cmd, *p, target=SIM))
    return decode(out)


def test_bench_commands_are_acked_and_bad_values_denied_with_the_limit() -> None:
    b, out = _bench()
    got = _send(b, out, ml.MAV_CMD_QS_SIM_WIND, 5.0, 270.0, 1.0, 0.2, 0.5, 3.0)
    assert got[0].result == ml.MAV_RESULT_ACCEPTED and b.wind.setting.speed == 5.0
    got = _send(b, out, ml.MAV_CMD_QS_SIM_WIND, float("nan"), 0.0)
    assert got[0].result == ml.MAV_RESULT_DENIED and "finite" in got[1].text
    got = _send(b, out, ml.MAV_CMD_QS_SIM_WIND, 50.0, 0.0)
    assert got[0].result == ml.MAV_RESULT_DENIED and "0..30" in got[1].text
    assert b.wind.setting.speed == 5.0  # a refused command changes nothing
    got = _send(b, out, ml.MAV_CMD_QS_SIM_DISTURBANCE, 1, 1.0, 0.5, 2 * math.pi)
    assert got[0].result == ml.MAV_RESULT_ACCEPTED and b.vehicle.plant.disturbance.kind == "paper"
    got = _send(b, out, ml.MAV_CMD_QS_SIM_PAYLOAD, 0.2)
    assert got[0].result == ml.MAV_RESULT_ACCEPTED
    assert b.vehicle.mass == pytest.approx(b.vehicle.params.m + 0.2)
    assert _send(b, out, ml.MAV_CMD_QS_SIM_PAYLOAD, -1.0)[0].result == ml.MAV_RESULT_DENIED
    assert _send(b, out, 12345)[0].result == ml.MAV_RESULT_UNSUPPORTED
    g = encoder()
    b.receive(ml.MAVLink_command_int_message(*SIM, 0, ml.MAV_CMD_QS_SIM_PAYLOAD, 0, 0, 0.1, 0, 0, 0, 0, 0,
                                             0).pack(g))
    assert ack_results(decode(out)) == [ml.MAV_RESULT_ACCEPTED]  # COMMAND_INT too
    # the same through the parameters, ArduPilot's names
    b.receive(ml.MAVLink_param_set_message(*SIM, b"SIM_WIND_SPD", 2.5, ml.MAV_PARAM_TYPE_REAL32).pack(g))
    assert b.wind.setting.speed == 2.5
    b.receive(ml.MAVLink_param_set_message(*SIM, b"SIM_WIND_DIR", 720.0, ml.MAV_PARAM_TYPE_REAL32).pack(g))
    assert b.wind.setting.direction == 270.0
    assert [p for _, p in b.periods] and "wind 5 m/s from 270 deg" in [p for _, p in b.periods]


def test_a_hover_in_a_steady_wind_holds_its_position() -> None:
    """5 m/s from the west through drag: the aircraft leans 0.15 rad into it and stays put."""
    scen = Scenario(sensors="real")
    v = scen.build()
    fw = Firmware(FirmwareConfig(controller=preset("mcu"), estimator=EstimatorParams(fix_latency_s=0.02)))
    run = SimRunner(v, Lockstep(InMemoryTransport(LockstepEnd(fw))), scen.hold_s)
    wind = Wind(1)
    wind.set(WindSetting(speed=5.0, direction=270.0))
    rows = []
    for k in range(200 * 52):
        v.set_air(wind.velocity(run.time_us / 1e6), wind.drag)
        run.step()
        if run.flying and k % 20 == 0:
            rows.append((run.t, v.state[0], v.state[1], v.state[6]))
    a = np.array(rows)
    last = a[a[:, 0] > 30]
    assert np.sqrt(np.mean(last[:, 1] ** 2 + last[:, 2] ** 2)) < 0.03
    assert 0.1 < abs(np.mean(last[:, 3])) < 0.2  # leaning into the wind
