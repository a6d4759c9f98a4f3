"""The firmware engine end to end: the emulated MCU flies the paper's scenario, fixed against float."""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from typing import Any

import numpy as np
import pytest

from autopilot.params import preset
from firmware_model.app.controller_fx import FxController
from firmware_model.app.estimator import EstimatorParams
from firmware_model.app.firmware import Firmware, FirmwareConfig, TickOverrunError
from firmware_model.host.lockstep import LockstepEnd
from harness import InMemoryTransport, SensorFrame
from quadsitl.engines import run
from quadsitl.engines.config import FW_TRACE_COLUMNS, RunConfig
from quadsitl.engines.firmware import fly

C = {n: i for i, n in enumerate(FW_TRACE_COLUMNS)}


@cache
def _run(**kw: Any) -> tuple[dict[str, Any], np.ndarray]:
    return run(RunConfig(**kw))


def _fw(arith: str, sensors: str = "ideal", theta0: float = 0.1) -> tuple[dict[str, Any], np.ndarray]:
    return _run(engine="firmware", arith=arith, sensors=sensors, duration=120.0, theta0=theta0)


def _rms_diff(a: np.ndarray, b: np.ndarray, col: str) -> float:
    n = min(len(a), len(b))
    d = a[:n, C[col]] - b[:n, C[col]]
    return float(np.sqrt(np.mean(d * d)))


def test_fixed_and_float_firmware_fly_the_same_trajectory() -> None:
    """The bar: 5 mm RMS on X0, Y0, Z0. For scale, the loop's own sensitivity: the float firmware against
    itself with theta0 moved by one microradian differs by ~3 mm in X0, Y0 (docs/firmware.md)."""
    fx, fl = _fw("fixed")[1], _fw("float")[1]
    for col in ("x", "y", "z"):
        assert _rms_diff(fx, fl, col) <= 0.005, (col, _rms_diff(fx, fl, col))
    assert _rms_diff(fx, fl, "z") <= 0.001


def test_both_meet_the_ideal_engine_accuracy_within_a_centimetre() -> None:
    ideal = _run(duration=120.0)[0]["rms_m"]
    for arith in ("fixed", "float"):
        s = _fw(arith)[0]
        assert not s["unstable"]
        for ax in "xyz":
            assert s["rms_m"][ax] <= ideal[ax] + 0.01, (arith, ax, s["rms_m"][ax], ideal[ax])


def test_summary_and_trace_carry_the_firmware_figures() -> None:
    s, tr = _fw("fixed")
    fw = s["fw"]
    assert fw["ram_bytes"] <= fw["ram_limit_bytes"] == 32768
    assert 0.0 < fw["cpu_load_mean"] <= fw["cpu_load_max"] <= 0.25
    assert fw["overflows"] == 0 and fw["ticks"] == 6000
    pwm = tr[:, [C[f"pwm{i}"] for i in range(1, 5)]]
    assert np.all((pwm >= 5000) & (pwm <= 10000))  # 1000..2000 us at 5 MHz
    adc = tr[:, [C[f"adc{i}"] for i in range(10)]]
    assert np.all((adc >= 0) & (adc <= 1023))
    assert abs(np.median(adc[:, 0]) - 512) <= 3  # gyro null at mid-scale in hover
    assert s["lockstep"] == {"frames": 24400, "unanswered": 0, "mismatched": 0}


def test_real_sensors_hover_within_3_cm_and_fixed_still_agrees_with_float() -> None:
    """Noise, gyro nulls drifting with temperature, accelerometer offsets, fix latency: both arithmetics
    hover within 3 cm RMS, and within 5 mm of each other."""
    a, b = _fw("fixed", "real")[0], _fw("float", "real")[0]
    for s in (a, b):
        assert not s["unstable"]
        for ax in "xyz":
            assert s["rms_m"][ax] <= 0.03, (s["config"]["firmware"]["arith"], ax, s["rms_m"][ax])
    for ax in "xyz":
        assert abs(a["rms_m"][ax] - b["rms_m"][ax]) < 0.005


def test_a_configuration_that_does_not_fit_is_refused() -> None:
    with pytest.raises(ValueError, match=r"needs \d+ bytes of RAM .* 32768"):
        Firmware(FirmwareConfig(controller=preset("mcu").with_(hash_size=2048)))
    with pytest.raises(ValueError, match="power of two"):
        Firmware(FirmwareConfig(controller=preset("mcu").with_(hash_size=500)))


def test_ticks_every_fourth_frame_and_the_outer_loop_every_tenth_tick() -> None:
    fw = Firmware(FirmwareConfig(controller=preset("mcu"), arith="fixed"))
    volts = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)
    for k in range(400 + 4 * 25):  # boot calibration (2 s), then 25 ticks
        fw.on_frame(SensorFrame(k + 1, k * 5000, volts, 0, (0.0, 0.0, 0.0, 0.0)))
    # the boot tick has one sample and is skipped: 99 calibration ticks, then 25 flying ticks
    assert fw.stats.runs["estimator"] == 124
    assert fw.stats.runs["outer+inner"] == 3 and fw.stats.runs["inner"] == 22  # ticks 0, 10, 20 of the flight
    with pytest.raises(ValueError, match="backwards"):
        fw.on_frame(SensorFrame(999, 0, volts, 0, (0.0, 0.0, 0.0, 0.0)))


def test_frames_in_one_call_run_the_firmware_as_frames_one_at_a_time() -> None:
    """`LockstepEnd.on_frames` and `on_window` (a hold window's frames in one call, their ATD sequences
    converted at once) leave the firmware as `on_frame` on each does: the same answers to the last frame
    (and with `on_window` the one before it) of every batch,
    the same ticks, registers, sums, fixes and cycle counts, over batches that end on a tick, before it
    and across it (those go frame by frame)."""
    rng = np.random.default_rng(4)
    cfg = FirmwareConfig(controller=preset("mcu"))
    a, fw_b = Firmware(cfg), Firmware(cfg)
    b = LockstepEnd(fw_b)
    batched = []
    convert_rows = fw_b.atd.convert_rows
    fw_b.atd.convert_rows = lambda v, n, s: batched.append(len(v)) or convert_rows(v, n, s)  # type: ignore[method-assign]
    k, fix_seq = 0, 0
    while k < 1200:
        n = int(rng.integers(1, 7))
        batch = []
        for _ in range(n):
            fix_seq += int(rng.random() < 0.3)
            volts = tuple(float(v) for v in rng.uniform(-0.2, 5.2, 16))  # some outside the rails
            fix = (float(rng.normal(0, 0.1)), float(rng.normal(0, 0.1)), float(rng.normal(0, 0.1)), 0.1)
            batch.append(SensorFrame(k + 1, k * 5000, volts, fix_seq, fix))
            k += 1
        answers = [a.on_frame(f) for f in batch]
        if n >= 2 and rng.random() < 0.5:  # the window and the frame at its end: the last two answers
            assert b.on_window(batch) == (answers[-2], answers[-1])
        else:
            assert b.on_frames(batch) == answers[-1]
        assert fw_b.atd.results.tolist() == a.atd.results.tolist() and fw_b.atd.clipped == a.atd.clipped
        assert fw_b._acc.tolist() == a._acc.tolist() and fw_b.n_acc == a.n_acc
        assert fw_b.ctr.tolist() == a.ctr.tolist() and fw_b.fix_g.tolist() == a.fix_g.tolist()
    assert a.stats.ticks == fw_b.stats.ticks > 150 and a.law.max_abs_w() == fw_b.law.max_abs_w()
    assert len(batched) > 50  # the one-call path ran, as well as the frame-by-frame one


@pytest.mark.parametrize(("boot_s", "theta0", "duration"), [(2.0, 0.1, 8.0), (0.03, 0.1, 8.0),
                                                         (0.03, 1.15, 1.0)])
def test_the_window_path_flies_as_the_frame_path(boot_s: float, theta0: float, duration: float,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """The firmware engine through its hold windows (`SimRunner.run_to`, `Vehicle.frames`,
    `LockstepEnd.on_frames`) flies the flight that frames made one at a time give, bit for bit: a payload
    picked up mid-flight (a window that falls back), real sensors, a boot that is not a whole number of
    ticks (windows cut at the trace's frames), and an aircraft lost on a window's last frame (the run
    stops there, not a frame later: a review found it did)."""
    from sim.vehicle import Vehicle

    cfg = RunConfig(engine="firmware", sensors="real", duration=duration, boot_s=boot_s, payload_kg=0.05,
                    payload_t=3.0, theta0=theta0)
    s1, t1 = run(cfg)
    monkeypatch.setattr(Vehicle, "frames", lambda *a: None)  # every frame through step()
    s2, t2 = run(cfg)
    assert t1.tobytes() == t2.tobytes()
    for k in ("rms_m", "max_abs_m", "fw", "lockstep", "max_abs_w", "unstable", "t_unstable", "sim_s"):
        assert s1[k] == s2[k], k
    assert s1["unstable"] == (theta0 > 1.0)


@pytest.mark.parametrize("arith", ["fixed", "float"])
def test_the_task_s_step_and_mix_in_one_call_are_its_step_then_its_mix(
        arith: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """`step_mix` (the firmware's tick: one compiled call for the fixed port) leaves the law, the duties,
    the commanded speeds and the cycle counters as `step`, the motor constant's scale and `mix` one after
    another do, on the estimator outputs of a flight with real sensors: in HOVER, in FLY with a speed, and
    in ORIENT to a new heading and back to HOVER."""
    from autopilot import Mode, Setpoint
    from firmware_model.app import control_task as ct
    from firmware_model.app.fxmath import const
    from firmware_model.chip.cpu import N_COUNTERS

    seen: list[tuple[np.ndarray, int]] = []
    cls = ct.FixedPointTask if arith == "fixed" else ct.FloatTask
    original = cls.step_mix

    def record(self: Any, m: np.ndarray, wr_q6: int, vq10: int, *rest: Any) -> tuple[int, int]:
        seen.append((m.copy(), vq10))
        return original(self, m, wr_q6, vq10, *rest)

    monkeypatch.setattr(cls, "step_mix", record)
    run(RunConfig(engine="firmware", arith=arith, sensors="real", duration=3.0))
    monkeypatch.undo()
    assert len(seen) >= 150
    cp = RunConfig().controller_params()  # the flight's
    tasks = [ct.control_task(arith, cp, Mode.HOVER, Setpoint(), np.zeros(N_COUNTERS, dtype=np.int64))
             for _ in range(2)]
    km = const(30.0)
    duties = [np.zeros(4, dtype=np.int64) for _ in range(2)]
    w_cmds = [np.zeros(4, dtype=np.int64) for _ in range(2)]
    wr = [0, 0]
    lo, span = 5000, 5000
    in_range = 0
    for tick, (m, vq10) in enumerate(seen[-150:]):
        if tick == 40:
            for t in tasks:
                t.law.set_mode(Mode.FLY)
                t.law.setpoint.vx = 0.3
        elif tick == 80:
            for t in tasks:
                t.law.set_mode(Mode.ORIENT)
                t.law.setpoint.heading = float(m[8]) / 2**13 + 0.01  # (M_PSI, Q2.13): a small turn
        a, b = tasks
        ctr = a.ctr  # type: ignore[attr-defined]
        u = a.step(m.copy(), wr[0])
        c_law_a = int(ctr[0])
        kmv = ct.full_speed_q6(vq10, km[0], km[1], ctr)
        wr[0] = a.mix(u, kmv, span, lo, duties[0])
        np.minimum(a.w_q6, kmv, out=w_cmds[0])
        wr[1], c_law_b = b.step_mix(m.copy(), wr[1], vq10, km, span, lo, duties[1], w_cmds[1])
        assert (wr[0], c_law_a) == (wr[1], c_law_b), tick
        assert duties[0].tolist() == duties[1].tolist() and w_cmds[0].tolist() == w_cmds[1].tolist(), tick
        assert ctr.tolist() == b.ctr.tolist(), tick  # type: ignore[attr-defined]
        rows = [np.zeros(len(FW_TRACE_COLUMNS)) for _ in range(2)]
        a.law.trace_into(rows[0])
        b.law.trace_into(rows[1])  # the references, u, z, the weights' and c's read-outs
        assert rows[0].tolist() == rows[1].tolist(), tick
        assert a.law.mode == b.law.mode and a.law.frame_origin() == b.law.frame_origin(), tick
        in_range += lo < min(duties[0]) and max(duties[0]) < lo + span
    assert in_range >= 90  # most ticks off the rails: u reaches the duties
    assert tasks[0].law.mode == Mode.HOVER  # ORIENT ended (in both, on the same tick)


def test_warm_up_loads_every_kernel_the_firmware_process_runs() -> None:
    """A process's first frames must not stall on a compile: after `warm_up`, the build a process runs
    (no autostart: the monitor and the flight state machine on) loads no kernel it had not loaded."""
    import sys

    from numba.core.registry import CPUDispatcher

    from firmware_model.app.firmware import warm_up

    cfg = FirmwareConfig(controller=preset("mcu"), autostart=False)
    warm_up(cfg)

    def loaded() -> dict[str, int]:
        return {f"{m.__name__}.{k}": len(v.signatures) for m in list(sys.modules.values())
                if m is not None and m.__name__.split(".")[0] in ("firmware_model", "autopilot")
                for k, v in list(vars(m).items()) if isinstance(v, CPUDispatcher)}

    before = loaded()
    fw = Firmware(cfg)
    volts = (2.5,) * 6 + (2.5, 2.5, 3.5, 3.7) + (0.0,) * 6
    for k in range(600):  # the boot, the 2 s calibration, then ticks on the ground with the monitor
        fw.on_frame(SensorFrame(k + 1, k * 5000, volts, 1, (0.0, 0.0, 0.0, 0.0)))
    assert fw.monitor is not None and fw.calibrated
    fw.est.thrust_code(fw.w_cmd)  # what the monitor asks in a hover
    after = loaded()
    assert {k: n for k, n in after.items() if n > before.get(k, 0)} == {}


def _flown(cfg: RunConfig) -> tuple[dict[str, Any], Firmware]:
    """A firmware-engine flight and the firmware that flew it."""
    flown: list[Firmware] = []

    def transport(fw: Firmware) -> InMemoryTransport:
        flown.append(fw)
        return InMemoryTransport(LockstepEnd(fw))

    summary, _ = fly(cfg, transport=transport)
    return summary, flown[0]


def test_16_bit_weights_store_the_high_word_only_and_free_ram_for_more_slots() -> None:
    """--weight-bits 16: every stored w and p is a rounded high word (its low word zero), while the 32-bit
    build keeps low words; the hover still holds; a slot costs 49 bits, so a table twice the preset's,
    which does not fit the RAM in 32-bit words, fits and flies in 16-bit ones."""
    base = RunConfig(engine="firmware", sensors="real", duration=20.0, window_s=10.0)
    s32, fw32 = _flown(base)
    s16, fw16 = _flown(replace(base, weight_bits=16))
    law32, law16 = fw32.law, fw16.law
    assert isinstance(law32, FxController) and isinstance(law16, FxController)
    assert np.any(law32.w % 65536 != 0) and np.any(law32.pw % 65536 != 0)
    assert np.all(law16.w % 65536 == 0) and np.all(law16.pw % 65536 == 0)
    assert np.count_nonzero(law16.w) > 100  # it learnt: the high words moved
    assert not s16["unstable"] and max(s16["rms_m"].values()) < 1.5 * max(s32["rms_m"].values())
    assert s16["fw"]["ram"]["per_slot_bits"] == 49 and s32["fw"]["ram"]["per_slot_bits"] == 81
    assert s16["fw"]["ram_bytes"] < s32["fw"]["ram_bytes"]
    big = {"hash_size": 2 * preset("mcu").hash_size}
    with pytest.raises(ValueError, match="bytes of RAM and the MC9S12XDP512 has 32768"):
        _flown(replace(base, overrides=big, duration=1.0))
    s, _ = _flown(replace(base, overrides=big, weight_bits=16, duration=5.0, window_s=5.0))
    assert s["fw"]["ram_bytes"] <= 32768 and not s["unstable"]


def test_the_8_bit_atd_reads_a_quarter_of_the_codes_and_still_hovers() -> None:
    """--adc-bits 8: the raw codes are 8-bit (the gyro null near 128, not 512), the sums the estimator
    reads stay in the 10-bit scale (the flight is the 10-bit one's within half its error), and the ISR's
    two shifts a channel show in the ATD's cycles."""
    base = RunConfig(engine="firmware", sensors="real", duration=20.0, window_s=10.0)
    s10, fw10 = _flown(base)
    s8, fw8 = _flown(replace(base, adc_bits=8))
    assert fw8.atd.bits == 8 and int(fw8.atd.results[:10].max()) <= 255
    assert abs(int(fw8.atd.results[0]) - 128) <= 3 and abs(int(fw10.atd.results[0]) - 512) <= 12
    assert not s8["unstable"] and max(s8["rms_m"].values()) < 1.5 * max(s10["rms_m"].values())
    atd8, atd10 = (s["fw"]["tasks"]["atd"]["cycles_worst"] for s in (s8, s10))
    assert atd8 == atd10 + 10 * 2
    assert s8["fw"]["cpu_load_mean"] > s10["fw"]["cpu_load_mean"]


def test_the_inner_loop_runs_at_the_pit_rate_it_is_built_for() -> None:
    """--inner-hz on the chip: at 100 Hz the PIT ticks every 10 ms (PITLD0 for 400000 cycles), the sim's
    frames come every 2.5 ms (four ATD samples a tick), the outer loop keeps its tenth of the ticks, and the
    same tasks take twice the share of a tick half as long."""
    base = RunConfig(engine="firmware", sensors="real", duration=10.0, window_s=5.0, dt_physics=5e-4)
    s50, fw50 = _flown(base)
    s100, fw100 = _flown(replace(base, overrides={"f_inner": 100.0, "f_outer": 10.0}))
    assert (fw100.tick_us, fw100.frame_us, fw100.pit.period_cycles) == (10_000, 2500, 400_000)
    assert fw100.stats.ticks == 2 * fw50.stats.ticks
    assert fw100.stats.runs["outer+inner"] == 2 * fw50.stats.runs["outer+inner"]
    assert s100["lockstep"]["frames"] == 2 * s50["lockstep"]["frames"]
    assert not s100["unstable"] and s100["fw"]["tick_cycles_budget"] == 400_000
    assert 1.8 < s100["fw"]["cpu_load_mean"] / s50["fw"]["cpu_load_mean"] < 2.2


def test_a_rate_the_chip_cannot_run_is_refused_naming_its_limit() -> None:
    """Below 25 Hz, a period the ATD's four samples do not divide into whole us, a fix latency beyond the
    estimator's history: refused when the firmware is built. Past the CPU: the first tick that needs more
    cycles than its period stops the flight, with the cycles counted (1 kHz: 40000 a tick)."""
    def build(hz: float, latency: float = 0.0) -> Firmware:
        cp = preset("mcu").with_(f_inner=hz, f_outer=hz / 10)
        return Firmware(FirmwareConfig(controller=cp, estimator=EstimatorParams(fix_latency_s=latency)))

    with pytest.raises(ValueError, match="25 Hz or faster"):
        build(20.0)
    with pytest.raises(ValueError, match=r"period is 33333\.3 us"):
        build(30.0)
    with pytest.raises(ValueError, match="20 ticks at 1000 Hz, beyond the estimator's 16-tick position"):
        build(1000.0, latency=0.02)
    assert build(25.0).pit.period_cycles == 1_600_000 and build(500.0).frame_us == 500
    cfg = RunConfig(engine="firmware", duration=0.5, window_s=0.5, boot_s=0.01, dt_physics=2.5e-4,
                    overrides={"f_inner": 1000.0, "f_outer": 100.0})
    with pytest.raises(TickOverrunError, match=r"a tick took \d+ cycles and the 1000 us period at 1000 Hz "
                                               r"has 40000: the MC9S12XDP512 at 40 MHz cannot run this rate"):
        _flown(cfg)
    with pytest.raises(ValueError, match=r"every 2500 us: the physics step \(0.001 s\) must divide it "
                                         r"\(--dt 0.000625\)"):
        _flown(replace(cfg, dt_physics=1e-3, overrides={"f_inner": 100.0, "f_outer": 10.0}))
    with pytest.raises(ValueError, match="longer than one tick"):
        _flown(replace(cfg, boot_s=0.02, dt_physics=1e-3, overrides={}))
