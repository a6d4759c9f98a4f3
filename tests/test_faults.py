"""Faults with real processes: a restarted firmware keeps its parameters, a restarted sim reboots the
firmware and it says so, a lossy radio still carries the commands and shows the loss."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest

from harness import ActuatorFrame, SensorFrame
from mavdialect import mavlink as ml
from mavdialect.wire import RADIO, FlightState
from tests.helpers import Gcs
from tests.processes import Stack

DISARMED = FlightState.DISARMED


@contextmanager
def _system(vehicle_stack: Callable[..., Stack], *fw_args: str) -> Iterator[tuple[Stack, Gcs]]:
    stack = vehicle_stack(speed="5", fw_args=fw_args, start=False)
    with stack, Gcs(stack.gcs_url) as gcs:
        stack.start()
        assert gcs.wait_heartbeat(30) is not None, stack.fw.text()
        yield stack, gcs


@pytest.mark.system
def test_parameters_survive_a_firmware_restart(vehicle_stack: Callable[..., Stack]) -> None:
    with _system(vehicle_stack, "--radio", "ideal") as (stack, gcs):
        v, texts = gcs.set_param("CMAC_NU", 0.5)
        assert v == 0.5
        v, texts = gcs.set_param("FENCE_ALT_MAX", 1e9)  # out of range: refused with the reason
        assert v == 10.0 and any("outside" in t for t in texts)
        v, texts = gcs.set_param("NO_SUCH_PARAM", 1.0, timeout=3)
        assert v is None and any("no parameter named" in t for t in texts)
        stack.fw.stop()
        stack.start_fw("fw2")  # the same command line, the same EEPROM image
        assert gcs.follow_another(30)  # a new process: a new address, followed on purpose
        assert gcs.wait_heartbeat(30) is not None
        assert gcs.params()["CMAC_NU"] == 0.5


@pytest.mark.system
def test_a_restarted_sim_reboots_the_firmware_which_says_so(vehicle_stack: Callable[..., Stack]) -> None:
    """Through the radio model (its SCI and radios restart with the firmware, on the new sim clock)."""
    with _system(vehicle_stack) as (stack, gcs):
        assert gcs.wait_state(DISARMED, 30)
        stack.sim.stop()
        stack.start_sim("sim2")
        end = len(gcs.texts)
        for _ in range(40):
            gcs.recv("STATUSTEXT", 1.0)
            if any("rebooted" in t for t in gcs.texts[end:]):
                break
        assert any("rebooted" in t and "sim" in t for t in gcs.texts[end:]), gcs.texts
        assert gcs.wait_state(DISARMED, 30)  # calibrated again, and the link alive
        assert stack.fw.p.poll() is None


@pytest.mark.system
def test_commands_get_through_a_lossy_radio_and_the_loss_shows(vehicle_stack: Callable[..., Stack]) -> None:
    with _system(vehicle_stack, "--radio-loss", "0.2") as (_, gcs):
        assert gcs.wait_state(DISARMED, 30)
        for _ in range(5):  # each command and its ACK cross the air, retried when lost
            assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ml.MAV_RESULT_ACCEPTED
            assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0] == ml.MAV_RESULT_ACCEPTED
        rs = gcs.recv("RADIO_STATUS", 10)
        for _ in range(5):
            rs = gcs.recv("RADIO_STATUS", 10)
        assert rs is not None and rs.get_srcSystem() == RADIO.sysid
        assert rs.fixed > 0 and rs.rssi < 200  # retried packets, and the signal shows the loss


def test_a_fault_inside_the_fault_handling_does_not_end_the_process(monkeypatch: pytest.MonkeyPatch) -> None:
    """The watchdog reboots a faulting firmware and runs the frame again; if the fresh firmware faults on
    it too, the frame is answered with the outputs off (as a reset leaves the pins), and the host serves
    on. A boot that fails on the stored parameters boots on the defaults, and says so."""
    from autopilot.params import preset
    from firmware_model.app.firmware import Firmware, FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.host.process import FirmwareHost
    from harness import SensorFrame

    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=False), out.append)
    frame = SensorFrame(1, 0, tuple([2.5] * 16), 1, (0.0, 0.0, 0.0, 0.0))

    def poison(self: Firmware, f: SensorFrame) -> None:
        raise OverflowError("cannot convert float infinity to integer")

    monkeypatch.setattr(Firmware, "on_frame", poison)
    ans = host.on_frame(frame)  # two faults in a row: no exception escapes
    assert ans.seq == 1 and ans.period == (0, 0, 0, 0) and host.boots == 3
    monkeypatch.undo()
    assert host.on_frame(frame._replace(seq=2, time_us=5000)).seq == 2  # and it serves on

    calls = {"n": 0}
    real = Params.controller

    def fails_once(self: Params, base: object) -> object:
        calls["n"] += 1
        if calls["n"] == 1:
            raise ValueError("K1 must be a positive finite number, got 0.0")
        return real(self, base)  # type: ignore[arg-type]

    monkeypatch.setattr(Params, "controller", fails_once)
    host.reboot("a test")
    assert host.params.problems[-1] == "booted on the default parameters"


def test_a_vehicle_link_fault_after_the_answer_reboots_at_that_frame() -> None:
    """The link's tick runs after the frame's answer has gone; a fault in it reboots the firmware and runs
    the frame again on the fresh one, which so boots at that frame's time, as a fault inside the frame
    would have it, and says why."""
    from autopilot.params import preset
    from firmware_model.app.firmware import FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.host.process import FirmwareHost
    from harness import SensorFrame
    from tests.helpers import decode

    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=True), out.append)
    volts = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)
    link = host.link
    assert link is not None
    real = link.tick

    def fault(t_us: int) -> None:
        link.tick = real  # type: ignore[method-assign]
        raise RuntimeError("a link fault")

    for k in range(400):
        if k == 200:  # one fault, in the link's tick of the frame at 1 s
            link.tick = fault  # type: ignore[method-assign]
        ans = host.on_frame(SensorFrame(k + 1, k * 5000, volts, 1, (0.0, 0.0, 0.0, 0.0)))
        assert ans.seq == k + 1
    assert host.boots == 2 and host.fw.booted_us == 200 * 5000
    texts = [m.text for m in decode(out) if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("rebooted: fault (RuntimeError: a link fault)") for t in texts), texts


def _hosts_fly(windows: bool, radio_fault_us: int | None = None, gcs_at: int | None = None,
               tick_fault_us: int | None = None, every: int | None = None,
               ) -> tuple[list[ActuatorFrame], list[bytes], Any, int | None]:
    """400 frames through a FirmwareHost with the AC4490 model and its vehicle link: one by one
    (`on_frame`), or as quadsitl-fw takes a window's datagram (`answer_window`, `after_window`): the
    frames up to the last answer's hold, or with `every` that many at a time whatever the hold. A command
    comes in before frame `gcs_at` (with windows, before the first window from it on: returned); the
    radio faults once at `radio_fault_us`, the firmware's tick once at `tick_fault_us`."""
    from autopilot.params import preset
    from firmware_model.app.firmware import Firmware, FirmwareConfig
    from firmware_model.app.params import Params
    from firmware_model.devices.ac4490 import RadioParams
    from firmware_model.host.process import FirmwareHost
    from mavdialect.wire import VEHICLE
    from tests.helpers import encoder

    out: list[bytes] = []
    host = FirmwareHost(Params(None), FirmwareConfig(controller=preset("mcu"), autostart=True), out.append,
                        RadioParams())
    real_pump = host.pump

    def pump() -> None:
        if host.t_us == radio_fault_us:
            host.pump = real_pump  # type: ignore[method-assign]
            raise RuntimeError("a radio fault")
        real_pump()

    host.pump = pump  # type: ignore[method-assign]
    real_tick = Firmware._tick
    faulted = [False]

    def tick(fw: Firmware, t: int) -> None:
        if t == tick_fault_us and not faulted[0]:
            faulted[0] = True
            raise OverflowError("a firmware fault")
        real_tick(fw, t)

    g = encoder()
    cmd = bytes(ml.MAVLink_command_long_message(*VEHICLE, ml.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0,
                                                0).pack(g))
    volts = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)
    frames = [SensorFrame(k + 1, k * 5000, volts, 1 + k // 8, (0.001 * k, 0.0, 0.0, 0.0)) for k in range(400)]
    answers: list[ActuatorFrame] = []
    pending: list[SensorFrame] = []
    hold, gcs_done = -1, None
    Firmware._tick = tick  # type: ignore[method-assign]
    try:
        for k, f in enumerate(frames):
            if not windows:
                if k == gcs_at:
                    host.gcs_in(cmd)
                answers.append(host.on_frame(f))
                continue
            if gcs_at is not None and k >= gcs_at and not pending:
                host.gcs_in(cmd)
                gcs_at, gcs_done = None, k
            pending.append(f)
            if (f.time_us < hold) if every is None else (len(pending) < every):
                continue
            if len(pending) == 1:
                answers.append(host.on_frame(f))
            else:
                got = host.answer_window(pending)
                host.after_window()
                answers += [a._replace(seq=p.seq, time_us=p.time_us)
                            for a, p in zip(got, pending, strict=True)]
            hold, pending = answers[-1].hold_us, []
        answers += [host.on_frame(f) for f in pending]  # the frames after the last hold
    finally:
        Firmware._tick = real_tick  # type: ignore[method-assign]
    return answers, out, host, gcs_done


def test_a_window_through_the_host_is_its_frames_one_by_one() -> None:
    """quadsitl-fw runs a window's frames in one call and then their SCI, radio and link work in turn, at
    each frame's time: the same answers, the same bytes to the GCS (telemetry and the command's answer),
    the same firmware after. So too when the firmware faults at a window's tick (it reboots there and
    runs that frame again, booting at its time), and for windows that straddle a tick (they go one by
    one)."""
    win, win_out, win_host, at = _hosts_fly(True, gcs_at=100)
    one, one_out, one_host, _ = _hosts_fly(False, gcs_at=at)
    assert at is not None and win == one and win_out == one_out and len(one_out) > 10
    assert win_host.fw.report() == one_host.fw.report() and win_host.radio.stats() == one_host.radio.stats()
    tick = 204 * 5000  # frame 205 is a tick's: the last of its window
    win, win_out, win_host, _ = _hosts_fly(True, tick_fault_us=tick)
    one, one_out, one_host, _ = _hosts_fly(False, tick_fault_us=tick)
    assert win_host.boots == one_host.boots == 2 and win_host.fw.booted_us == one_host.fw.booted_us == tick
    assert win == one and win_out == one_out and win_host.fw.report() == one_host.fw.report()
    for every in (3, 5):  # windows across ticks, with the command in and the tick's fault
        win, win_out, win_host, at = _hosts_fly(True, gcs_at=100, tick_fault_us=tick, every=every)
        one, one_out, one_host, _ = _hosts_fly(False, gcs_at=at, tick_fault_us=tick)
        assert win == one and win_out == one_out and win_host.fw.report() == one_host.fw.report()
        assert win_host.radio.stats() == one_host.radio.stats()


def test_a_radio_fault_inside_a_window_reboots_the_firmware_at_the_window_s_last_frame() -> None:
    """The sim has the answers to all a window's frames before their radio work runs, so a radio fault at
    a frame before the last reboots the firmware as a fault at the last frame would: the fresh firmware
    runs that frame again, boots at its time, says why, and flies on."""
    from tests.helpers import decode

    fault = 201 * 5000  # frame 202: inside the window of frames 202 to 205 (205 is a tick's)
    win, win_out, win_host, _ = _hosts_fly(True, radio_fault_us=fault)
    assert win_host.boots == 2 and win_host.fw.booted_us == 204 * 5000  # frame 205, its window's last
    texts = [m.text for m in decode(win_out) if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("rebooted: fault (RuntimeError: a radio fault)") for t in texts), texts
    assert len(win) == 400 and win[-1].seq == 400 and win_host.fw.calibrated is False
