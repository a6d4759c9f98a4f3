"""The lockstep harness against a hostile sender on the same machine: raw sockets that forge
frames, spoof the firmware's hello and answer in its place. Real processes on 127.0.0.1: each attack is
thrown at a hover (the paper's start, from ATTACK_S, when it holds within 10 cm of the origin), which must
fly bit for bit as the unattacked one, with both processes alive and the firmware never rebooted."""

from __future__ import annotations

import json
import math
import re
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.codec import Framer, SensorMessage, parse
from harness.frames import ActuatorFrame, SensorFrame
from mavdialect import mavlink as ml
from mavdialect.wire import SIM, VEHICLE
from tests.helpers import read_trace
from tests.processes import Proc, Stack, running

VOLTS = tuple([2.5] * 16)
FLIGHT_S, SPEED, BOOT_S = 16.0, 4.0, 2.0  # a 16 s hover in the air (the paper's start) at 4x, after the
# sim's 2 s boot hold (the trace's clock starts at the release)
ATTACK_S = 9.0  # the attackers begin at this trace time or later, once the hover holds within 10 cm
Addr = tuple[str, int]
Attack = Callable[[socket.socket, Addr, Addr, threading.Event], None]


def _forged_sensors(s: socket.socket, sim: Addr, fw: Addr, stop: threading.Event) -> None:
    """Frames of "another run" with a fix of 3e38 m, to the firmware's harness socket."""
    f = Framer(*SIM)
    k = 0
    while not stop.is_set():
        k += 1
        s.sendto(f.sensors(SensorFrame(k, 5000 * k, VOLTS, k, (3e38, 3e38, 3e38, 0.0)), 4242, 99), fw)
        time.sleep(0.002)


def _other_sim_boot(s: socket.socket, sim: Addr, fw: Addr, stop: threading.Event) -> None:
    """A plausible frame with a new run number: before, one such datagram rebooted the firmware in flight."""
    f = Framer(*SIM)
    k = 0
    while not stop.is_set():
        k += 1
        s.sendto(f.sensors(SensorFrame(k, 5000 * k, VOLTS, 1, (0.0, 0.0, 0.0, 0.0)), k & 0xFFFF, k), fw)
        time.sleep(0.002)


def _hijack(answer: Callable[[SensorFrame], ActuatorFrame]) -> Attack:
    """Say hello as the firmware (HEARTBEAT from 1:1) to the sim's port, and answer whatever frames come,
    echoing their nonce; also answer blind, for the frame numbers the flight is likely at."""

    def attack(s: socket.socket, sim: Addr, fw: Addr, stop: threading.Event) -> None:
        mav = ml.MAVLink(None, srcSystem=VEHICLE.sysid, srcComponent=VEHICLE.compid)
        hb = ml.MAVLink_heartbeat_message(ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC, 0, 0,
                                          ml.MAV_STATE_BOOT, 3).pack(mav)
        f = Framer(*VEHICLE)
        s.settimeout(0.002)
        k = 0
        while not stop.is_set():
            k += 1
            s.sendto(hb, sim)
            for seq in range(k * 8, k * 8 + 8):  # blind: the sim's frame numbers, guessed
                s.sendto(f.actuators(answer(SensorFrame(seq, seq * 5000, VOLTS, 0, (0.0,) * 4)), 0, 0), sim)
            try:
                data, _ = s.recvfrom(2048)
            except OSError:
                continue
            m = parse(data)
            if isinstance(m, SensorMessage):  # the sim talked to us: answer as the firmware would not
                s.sendto(f.actuators(answer(m.frame), 0, m.nonce), sim)

    return attack


def _zero_throttle(fr: SensorFrame) -> ActuatorFrame:
    return ActuatorFrame(fr.seq, fr.time_us, (5000,) * 4, (12500,) * 4, (5e6,) * 4, fr.time_us, fr.time_us)


def _run_ahead(fr: SensorFrame) -> ActuatorFrame:
    return _zero_throttle(fr)._replace(hold_us=2 ** 64 - 1)


def _fly_away(fr: SensorFrame) -> ActuatorFrame:
    return ActuatorFrame(fr.seq, fr.time_us, (65535,) * 4, (1,) * 4, (1e-45,) * 4, fr.time_us, fr.time_us)


ATTACKS: dict[str, Attack] = {
    "forged-sensors-3e38-fix": _forged_sensors,
    "forged-sensors-other-sim-boot": _other_sim_boot,
    "spoofed-hello-zero-throttle": _hijack(_zero_throttle),
    "spoofed-hello-hold-forever": _hijack(_run_ahead),
    "spoofed-hello-tiny-clock-full-duty": _hijack(_fly_away),
}


def _hover(tmp: Path, procs: dict[str, Proc], attack: Attack | None) -> tuple[dict[str, object], np.ndarray]:
    out, trace = tmp / "summary.json", tmp / "trace.csv"
    stack = Stack(procs, tmp, speed=str(SPEED), link="none", sim_first=True, fw_args=("--autostart",),
                  sim_args=("--duration", str(FLIGHT_S), "--start", "air", "--sensors", "ideal",
                            "--summary", str(out), "--trace", str(trace)))
    sim, fw, hport = stack.sim, stack.fw, stack.harness
    assert fw.wait_for("lockstep client of", 60), fw.text()
    me = re.search(r"from 127\.0\.0\.1:(\d+)", fw.text())
    assert me, fw.text()
    fw_addr, sim_addr = ("127.0.0.1", int(me.group(1))), ("127.0.0.1", hport)
    assert sim.wait_for("firmware at", 60), sim.text()  # the firmware has the stream
    time.sleep((BOOT_S + ATTACK_S) / SPEED)  # the hover settles (the paper's start sags while the CMAC
    # learns); a loaded machine only makes the sim slower than the pace, so the attack later
    stop = threading.Event()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    th = threading.Thread(target=attack, args=(s, sim_addr, fw_addr, stop), daemon=True) if attack else None
    if th is not None:
        th.start()
    try:
        assert sim.wait(120) == 0, sim.text()
    finally:
        stop.set()
        if th is not None:
            th.join(5)
        s.close()
    assert fw.p.poll() is None, fw.text()  # still serving
    assert "rebooting" not in fw.text() and "Traceback" not in fw.text(), fw.text()
    summary: dict[str, object] = json.loads(out.read_text())
    return summary, read_trace(trace)


@pytest.fixture(scope="module")
def unattacked(tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    """The same hover with nobody attacking: what every attacked one must fly, bit for bit."""
    tmp = tmp_path_factory.mktemp("unattacked")
    with running(tmp) as procs:
        summary, tr = _hover(tmp, procs, None)
    assert summary["lost"] == "" and summary["lockstep"]["foreign"] == 0  # type: ignore[index]
    # t x y z (paper frame): from when the attacks begin, within 10 cm of the origin it holds
    held = tr[tr[:, 0] >= ATTACK_S]
    assert np.sqrt((held[:, 1:4] ** 2).sum(axis=1)).max() < 0.10, np.abs(held[:, 1:4]).max(axis=0)
    return tr


@pytest.mark.system
@pytest.mark.parametrize("name", list(ATTACKS))
def test_a_hostile_sender_cannot_touch_the_lockstep(name: str, tmp_path: Path, procs: dict[str, Proc],
                                                    unattacked: np.ndarray) -> None:
    summary, tr = _hover(tmp_path, procs, ATTACKS[name])
    assert summary["lost"] == "" and summary["fw_boot"] == 0, summary  # never rebooted
    # the attack changed nothing: the flight is the unattacked one, bit for bit (so as it, within 10 cm of
    # the origin from when the attack begins)
    assert tr.shape == unattacked.shape and np.array_equal(tr, unattacked)
    st = summary["lockstep"]
    assert isinstance(st, dict) and st["frames"] == round((FLIGHT_S + BOOT_S) * 200)
    if name.startswith("spoofed"):
        assert st["foreign"] > 0, st  # heard, counted, never acted on


def test_answers_outside_the_pwm_s_bounds_are_refused_in_the_sim_s_end() -> None:
    """Unit level, no processes: the bounds the sim applies to an answer (harness.frames)."""
    from harness.frames import actuator_fault

    fr = SensorFrame(7, 100_000, VOLTS, 0, (0.0,) * 4)
    good = ActuatorFrame(7, 100_000, (5000,) * 4, (12500,) * 4, (5e6,) * 4, 101_000, 120_000)
    assert actuator_fault(good, fr.time_us) is None
    assert "held" in (actuator_fault(_run_ahead(fr), fr.time_us) or "")
    assert "frame" in (actuator_fault(_fly_away(fr), fr.time_us) or "")
    assert "longer than its period" in (actuator_fault(good._replace(duty=(13000,) * 4), fr.time_us) or "")
    assert actuator_fault(good._replace(clock_hz=(float("nan"),) * 4), fr.time_us)
    assert actuator_fault(good._replace(time_us=5), fr.time_us)


_OUTPUT = st.tuples(st.sampled_from([0, 1, 5000, 12499, 12500, 12501, 65535, 65536, -1, 70000]),
                    st.sampled_from([0, 1, 5000, 12500, 65535, 65536, -1, 2500, 250000]),
                    st.sampled_from([5e6, 1e6, 0.0, -5e6, math.nan, math.inf, 2e9, 1.0]))


@settings(deadline=None, max_examples=400)
@given(st.lists(_OUTPUT, min_size=4, max_size=4), st.booleans())
def test_an_answer_is_refused_exactly_when_one_of_its_outputs_cannot_be(outputs: list[tuple[int, int, float]],
                                                                          twice: bool) -> None:
    """`actuator_fault` checks a tick's outputs at once and each PWM frame once (`_frames_ok`): it refuses
    exactly what the output-by-output rule refuses, with that rule's reason."""
    from harness.frames import actuator_fault, output_fault

    a = ActuatorFrame(7, 100_000, tuple(o[0] for o in outputs), tuple(o[1] for o in outputs),  # type: ignore[arg-type]
                      tuple(o[2] for o in outputs), 101_000, 120_000)  # type: ignore[arg-type]
    for _ in range(2 if twice else 1):  # the second from the frames' cache
        assert actuator_fault(a, 100_000) == output_fault(a)


def _sensor_reason(f: SensorFrame) -> str | None:
    """The sensor frame's rules one by one, as `sensor_fault` gives their reasons."""
    if len(f.volts) != 16:
        return f"{len(f.volts)} voltages, not 16"
    if f.time_us < 0:
        return f"time {f.time_us} us"
    if not all(map(math.isfinite, f.fix)):
        return "a position fix that is not finite"
    if max(map(abs, f.fix[:3])) > 200.0:
        return "a position fix outside the +-200 m the fix system covers"
    if abs(f.fix[3]) > math.pi + 1e-6:
        return f"a fix yaw of {f.fix[3]:g} rad, outside +-pi"
    return None


_FIX = st.sampled_from([0.0, -0.0, 1.5, 199.9, 200.0, 200.00001, -200.0, -200.1, 3e38, math.nan, math.inf,
                        -math.inf, math.pi, -math.pi, math.pi + 1e-6, math.pi + 2e-6, -math.pi - 2e-6, 7.0])


@settings(deadline=None, max_examples=400)
@given(st.lists(_FIX, min_size=4, max_size=4), st.sampled_from([15, 16, 17]), st.sampled_from([-1, 0, 5000]))
def test_a_sensor_frame_is_refused_exactly_by_its_rules_one_by_one(fix: list[float], n_volts: int,
                                                                   t_us: int) -> None:
    """`sensor_fault` passes the usual frame in one expression: it refuses exactly what the rules one by
    one refuse, with their reason."""
    from harness.frames import sensor_fault

    f = SensorFrame(1, t_us, VOLTS[:1] * n_volts, 1, (fix[0], fix[1], fix[2], fix[3]))
    assert sensor_fault(f) == _sensor_reason(f)


def test_sensor_frames_outside_what_the_sim_sends_are_refused() -> None:
    from harness.frames import sensor_fault

    ok = SensorFrame(1, 0, VOLTS, 1, (1.0, -2.0, 0.5, 3.0))
    assert sensor_fault(ok) is None
    assert sensor_fault(ok._replace(volts=(float("nan"),) * 16)) is None  # the ATD clips it, as the chip does
    for fix in ((3e38, 0.0, 0.0, 0.0), (float("inf"), 0.0, 0.0, 0.0), (0.0, 0.0, float("nan"), 0.0),
                (0.0, 0.0, 0.0, 7.0)):
        assert sensor_fault(ok._replace(fix=fix)), fix
