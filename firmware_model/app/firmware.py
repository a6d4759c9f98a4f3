"""The flight computer: peripherals, the interrupt-driven tasks, the estimator and the controller.

`Firmware.on_frame` is one ATD sampling instant of the lockstep: the clock advances to the frame time, the
ATD converts, and on every fourth sample the PIT's tick (50 Hz; the inner loop's rate, `check_inner_hz`)
runs the tasks in order: estimator, the outer loop when due (every tenth tick), inner loop, mixer and PWM.
The frame's answer is the PWM outputs and when they reach the pins: the tick's CPU time at 40 MHz, then
the PWM's double buffering. The ATD samples four times a tick at any rate, so the sim's frames come every
quarter tick (`frame_us`). A tick whose tasks need more cycles than its period is refused
(`TickOverrunError`): the rate does not fit the chip.

Boot: for `calib_s` the aircraft is held still and the firmware calibrates the gyros (motors at minimum);
then it arms and the controller runs. `arith` picks the control task (firmware_model.app.control_task): the
fixed-point port or the float reference from `autopilot`, with the same peripherals, estimator and PWM.
The firmware and its vehicle link reach the controller only through its `ControlLaw`, `law`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from autopilot import Mode, Setpoint
from autopilot.law import ControlLaw, check_mode, to_flying_frame
from autopilot.params import ControllerParams
from firmware_model.app.control_task import check_arith, control_task
from firmware_model.app.controller_fx import check_weight_bits
from firmware_model.app.cycles import ATD_SEQUENCE, TASKS, TaskStats, atd_isr_cycles
from firmware_model.app.esc import EscDriver
from firmware_model.app.estimator import FAILED_ACCEL, FAILED_FIX, FAILED_GYRO, Estimator, EstimatorParams
from firmware_model.app.failsafe import AXES, FailsafeParams, Monitor
from firmware_model.app.flight import Flight, FlightParams
from firmware_model.app.fxmath import const
from firmware_model.app.resources import ram_budget
from firmware_model.chip.atd import Atd, check_bits
from firmware_model.chip.cpu import N_COUNTERS, OPS
from firmware_model.chip.mcu import BUS_HZ, RAM_BYTES
from firmware_model.chip.pit import Pit
from firmware_model.chip.pwm import Pwm
from harness.frames import (
    AN_ACCEL,
    AN_BATTERY,
    AN_GYRO,
    AN_TEMP,
    MAX_TICK_US,
    ActuatorFrame,
    SensorFrame,
)
from mavdialect.ned import wrap_pi
from mavdialect.wire import FlightState

_DTY = ("PWMDTY01", "PWMDTY23", "PWMDTY45", "PWMDTY67")


SAMPLES_PER_TICK = 4  # ATD sampling instants a tick (200 Hz frames at 50 Hz): the estimator's sums
MIN_INNER_HZ = 1e6 / MAX_TICK_US  # 25 Hz: the longest tick the lockstep's answers may hold the sim for


class TickOverrunError(ValueError):
    """A tick needed more cycles than its period: the inner loop's rate does not fit the CPU."""


def check_inner_hz(f_inner: float, samples: int = SAMPLES_PER_TICK) -> int:
    """The PIT period (us) for an inner-loop rate; refused, naming the limit, where the firmware cannot run
    it: below MIN_INNER_HZ, or a period that is not a whole number of us in which the ATD's `samples`
    sampling instants fall on whole us (the sim's frames). The CPU's limit shows in flight
    (`TickOverrunError`)."""
    if not (math.isfinite(f_inner) and f_inner >= MIN_INNER_HZ):
        raise ValueError(f"the firmware runs its inner loop at {MIN_INNER_HZ:g} Hz or faster (a tick of at "
                         f"most {MAX_TICK_US} us), not {f_inner:g} Hz")
    period = 1e6 / f_inner
    if abs(period - round(period)) > 1e-6 or round(period) % samples:
        raise ValueError(f"at {f_inner:g} Hz the PIT's period is {period:g} us: the firmware needs a whole "
                         f"number of us that its {samples} ATD samples a tick divide (e.g. 25, 40, 50, 100, "
                         f"125, 200, 250, 500 Hz)")
    return round(period)


@dataclass(frozen=True)
class FirmwareConfig:
    """What the firmware is built and configured with (the parameters of firmware_model.app.params, kept in
    the EEPROM, come into it at boot)."""

    controller: ControllerParams
    arith: str = "fixed"  # "fixed": the integer port; "float": autopilot's float code
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    mode: str = Mode.HOVER
    heading: float = 0.0
    vx: float = 0.0
    km: float = 30.0  # rad/s per V: the motor constant the mixer assumes (eq. 4)
    pulse_min_us: float = 1000.0
    pulse_max_us: float = 2000.0
    pwm_hz: float = 400.0
    pwm_prescaler_exp: int = 3
    samples_per_tick: int = SAMPLES_PER_TICK
    adc_bits: int = 10  # the ATD's resolution (ATDCTL4 SRES8): 10 or 8
    weight_bits: int = 32  # the storage word of the CMAC weights w and p: 32 or 16 (the high word only)
    autostart: bool = True  # the paper's runs: fly from the end of the boot calibration; False: the
    # flight state machine (disarmed on the ground until armed and told to take off)
    flight: FlightParams = field(default_factory=FlightParams)
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)  # the monitor (not with autostart)

    def __post_init__(self) -> None:
        check_arith(self.arith)
        check_mode(self.mode)
        if self.samples_per_tick != SAMPLES_PER_TICK:
            raise ValueError("the estimator sums four ATD samples per tick (200 Hz frames at 50 Hz)")
        check_bits(self.adc_bits)
        check_weight_bits(self.weight_bits)
        if self.weight_bits != 32 and self.arith != "fixed":
            raise ValueError("the weights' storage word is the fixed-point port's: the float reference keeps "
                             "its weights in floating point")
        if not (self.km > 0 and math.isfinite(self.km)):
            raise ValueError(f"motor constant must be positive, got {self.km}")
        if not (0 < self.pulse_min_us < self.pulse_max_us):
            raise ValueError("need 0 < pulse_min_us < pulse_max_us")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["controller"] = self.controller.to_dict()
        return d


def warm_up(cfg: FirmwareConfig) -> None:
    """Run throwaway firmwares through their boot and a second of ticks, so that every compiled kernel is
    loaded before the first real frame (a process would otherwise stall its first frames on it): the
    autostart build, which flies at once, and the build with the monitor, whose estimator reads the
    battery and the parts apart."""
    volts = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)
    for autostart in (True, False):  # flying at once; and with the monitor, whose estimator reads apart
        fw = Firmware(replace(cfg, estimator=replace(cfg.estimator, calib_s=0.1), autostart=autostart))
        for k in range(220):
            fw.on_frame(SensorFrame(k + 1, k * fw.frame_us, volts, 1, (0.0, 0.0, 0.0, 0.0)))
        fw.est.thrust_code(fw.w_cmd)  # the monitor's thrust model, which only a hover asks


class Firmware:
    """The MC9S12XDP512 running the paper's controller; the firmware end of the lockstep."""

    def __init__(self, cfg: FirmwareConfig) -> None:
        self.cfg = cfg
        cp = cfg.controller
        self.ram = ram_budget(cp, cfg.weight_bits)
        if self.ram["total"] > RAM_BYTES:
            raise ValueError(
                f"this configuration needs {self.ram['total']} bytes of RAM and the MC9S12XDP512 has "
                f"{RAM_BYTES}: the weight tables take {self.ram['cmac']} bytes; lower hash_size "
                f"(each slot costs {self.ram['per_slot_bits']} bits in each of the four channels)")
        self.tick_us = check_inner_hz(cp.f_inner, cfg.samples_per_tick)
        self.frame_us = self.tick_us // cfg.samples_per_tick  # the ATD's sampling period: the sim's frames
        self.ctr = np.zeros(N_COUNTERS, dtype=np.int64)
        self.atd = Atd(bits=cfg.adc_bits)
        self.atd_cycles = atd_isr_cycles(cfg.adc_bits)
        self.pwm = Pwm(BUS_HZ)
        self.esc = EscDriver(self.pwm)
        self.pit = Pit(BUS_HZ)
        self.pit.configure(self.tick_us)
        self.tick_cycles = BUS_HZ / cp.f_inner  # the CPU budget of one tick
        self.est = Estimator(cfg.estimator, cp.f_inner, self.ctr)
        sp = Setpoint(heading=cfg.heading, vx=cfg.vx if cfg.mode == Mode.FLY else None)
        self.task = control_task(cfg.arith, cp, Mode(cfg.mode), sp, self.ctr, cfg.weight_bits)
        self.law: ControlLaw[Any, Any] = self.task.law
        self.stats = TaskStats(self.atd_cycles)
        self.booted_us: int | None = None
        self.calibrated = False
        self.flight = Flight(1.0 / cp.f_inner, cfg.flight, autostart=cfg.autostart)
        # the sensor and battery monitor runs with the flight state machine (the paper's runs have none)
        self.monitor = None if cfg.autostart else Monitor(cfg.failsafe, 1.0 / cp.f_inner)
        if self.monitor is not None:
            self.flight.use_faults(self.monitor.faults)
        self.on_tick: Callable[[int], None] | None = None  # after every 50 Hz tick: the vehicle link
        self.now_us = -1
        self._next_tick_us = 0  # the PIT's next time-out (us): before it, a frame only samples
        self._acc = np.zeros(ATD_SEQUENCE, dtype=np.int64)  # AN0..AN9 sums of the tick's samples
        self.n_acc = 0
        # what the answer frames carry: the PWM outputs as they will be on the pins from apply_us
        self._pins: tuple[int, int, int, int] = (0, 0, 0, 0)
        self._period: tuple[int, int, int, int] = (0, 0, 0, 0)
        self._clock: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
        self.last_fix_seq = 0
        self._new_fix = False  # a position fix came since the last tick
        self.fix_g = np.zeros(4, dtype=np.int64)
        self.duty = np.zeros(4, dtype=np.int64)
        self.wr_q6 = 0
        self.w_cmd = np.zeros(4, dtype=np.int64)  # rotor speeds commanded (Q9.6): the airframe model's input
        self.apply_us = 0
        self.porta = 0  # PORTA's data register, the digital outputs: bit 0 the payload release (RELEASE)
        self.meas = self.est.out  # the estimator's output (controller formats), as the last tick left it
        self._km = const(cfg.km)
        self._outer_ratio = cp.outer_ratio
        self._counts_of: object = False  # the ESC configuration `_counts` were worked out for
        self._counts = (0, 0)

    # ---- the lockstep
    def on_frame(self, frame: SensorFrame) -> ActuatorFrame:
        t = frame.time_us
        if t < self.now_us:
            raise ValueError(f"sim time went backwards ({frame.time_us} us after {self.now_us} us)")
        if self.booted_us is None:
            self._boot(t)
        self.now_us = t
        self.atd.convert(frame.volts, ATD_SEQUENCE, self._acc)  # into the result registers and the sums
        # the ATD sequence-complete ISR: ten result loads, adds with carry, stores
        self.ctr[0] += self.atd_cycles
        self.n_acc += 1
        if frame.fix_seq != self.last_fix_seq:
            self._take_fix(frame.fix_seq, frame.fix)
        return self.on_pit(t, frame.seq)

    def takes_window(self, times: Sequence[int]) -> bool:
        """Whether frames at these times (two or more) can run as one window: the firmware booted, the
        times in order from now, and none before the last at or past the PIT's next time-out (nothing
        writes the PWM registers before it)."""
        return self.booted_us is not None and self.now_us <= times[0] and times[-2] < self._next_tick_us \
            and list(times) == sorted(times)

    def sample(self, times: Sequence[int], volts: np.ndarray, fix_seq: Sequence[int],
                fixes: Sequence[Sequence[float]] | np.ndarray, prev_seq: int) -> ActuatorFrame:
        """The ATD sequences and the fixes of a window's frames (`takes_window`: at `times`, with these rows
        of volts, fix_seq and fixes) in one call, as `on_frame` samples each; returns the answer of every
        frame before the last, numbered prev_seq: the outputs as they are. The last frame's PIT (`on_pit`)
        comes after."""
        n = len(times)
        self.now_us = times[-1]
        self.atd.convert_rows(volts, ATD_SEQUENCE, self._acc)
        self.ctr[0] += n * self.atd_cycles  # the sequence-complete ISR of each
        self.n_acc += n
        for i, seq in enumerate(fix_seq):
            if seq != self.last_fix_seq:
                self._take_fix(seq, fixes[i])
        return ActuatorFrame(prev_seq, times[-2], self._pins, self._period, self._clock, self.apply_us,
                             self._next_tick_us, self.porta)

    def _take_fix(self, seq: int, fix: Sequence[float] | np.ndarray) -> None:
        """A new position fix (x, y, z, yaw) into the firmware's G format."""
        self._new_fix = True
        self.last_fix_seq = seq
        g = 1 << 16
        self.fix_g[:] = [round(fix[0] * g), round(fix[1] * g), round(fix[2] * g), round(fix[3] * g)]

    def on_pit(self, t: int, seq: int) -> ActuatorFrame:
        """The PIT at a frame's time: the control tick when its time-out has come; the frame's answer."""
        if t >= self._next_tick_us:  # the PIT's next time-out has come (it interrupts no sooner)
            if self.pit.expired(t):
                if self.n_acc == self.cfg.samples_per_tick:
                    self._tick(t)
                    if self.on_tick is not None:
                        self.on_tick(t)
                else:  # the tick at boot has one sample: discard it, so every sum has four
                    self._acc[:] = 0
                    self.n_acc = 0
            self._next_tick_us = self.pit.next_timeout_us(t)
        # nothing writes the PWM registers before the next tick: the sim need not wait for frames before it
        return ActuatorFrame(seq, t, self._pins, self._period, self._clock, self.apply_us, self._next_tick_us,
                             self.porta)

    def _boot(self, t: int) -> None:
        self.booted_us = t
        esc = self.esc.configure_esc(self.cfg.pwm_hz, self.cfg.pwm_prescaler_exp, self.cfg.pulse_min_us,
                                     self.cfg.pulse_max_us, t_us=t)
        self._pins_from_registers(t)
        self._period = (esc.period_counts,) * 4
        self._clock = (esc.clock_hz,) * 4
        self.pit.enable(t, phase_us=-self.tick_us)  # tick 0 at boot: the tick grid starts at the boot time

    def _tick(self, t: int) -> None:
        c_start = int(self.ctr[0])
        if not self.calibrated and self._calibrating(t, c_start):
            return
        c0 = int(self.ctr[0])
        if self.monitor is None:  # the paper's runs: no monitor, every part read
            vq10, failed = self.est.tick(self._acc, self.fix_g, self._new_fix, self.w_cmd), 0
            acc_z4 = 0
        else:
            a = self._acc
            gyro4, temp4, acc4 = a[AN_GYRO:AN_GYRO + 3], a[AN_TEMP:AN_TEMP + 3], a[AN_ACCEL:AN_ACCEL + 3]
            vq10 = self.est.battery(int(a[AN_BATTERY]))
            failed = self._watch(gyro4, acc4, vq10)
            self.est.update(gyro4, temp4, acc4, self.fix_g, self._new_fix, failed, self.w_cmd)
            acc_z4 = int(acc4[2])
        self._acc[:] = 0
        self.n_acc = 0
        self._new_fix = False
        m = self.meas  # the estimator's output
        c1 = int(self.ctr[0])
        cfg = self.cfg
        lo, span = self._pulse_counts()
        fl = self.flight
        if not cfg.autostart:
            e = self.est.state_float()
            read = fl.state == FlightState.LAND and not failed & FAILED_ACCEL  # only a landing asks
            excess = self.est.excess_accel(acc_z4, self.w_cmd) if read else math.nan
            fl.tick(e["x"], e["y"], e["z"], e["vz"], excess, math.hypot(e["vx"], e["vy"]))
        if not fl.controller_on:
            # on the ground: the controller does not run (nor learn); the ESCs get zero or idle throttle
            idle = round(fl.params.idle_throttle * span) if fl.state == FlightState.ARMED else 0
            self.duty[:] = lo + idle
            self.wr_q6 = 0
            self.w_cmd[:] = 0
            self._write_duties(t, (c_start, c0, c1, int(self.ctr[0])), None)
            return
        law = self.law
        if not cfg.autostart:
            self._flight_setpoint(fl)
        outer_due = law.tick % self._outer_ratio == 0
        self.wr_q6, c2 = self.task.step_mix(m, self.wr_q6, vq10, self._km, span, lo, self.duty, self.w_cmd)
        # a tick that runs the outer loop runs the inner loop after it: booked together as "outer+inner"
        self._write_duties(t, (c_start, c0, c1, c2), "outer+inner" if outer_due else "inner")

    def _calibrating(self, t: int, c_start: int) -> bool:
        """The boot calibration's ticks: True while it lasts (the tick's sums go to it); on the tick it
        ends, the estimator's start and the flight state machine's boot, then False."""
        assert self.booted_us is not None
        if t - self.booted_us < round(self.cfg.estimator.calib_s * 1e6):
            a = self._acc.copy()
            self._acc[:] = 0
            self.n_acc = 0
            self.est.calibrate(a[AN_GYRO:AN_GYRO + 3], a[AN_TEMP:AN_TEMP + 3], a[AN_ACCEL:AN_ACCEL + 3])
            self.stats.add("atd", self.atd_cycles)  # the same fixed cost every sample: booked once a tick
            self.stats.add("estimator", int(self.ctr[0]) - c_start)
            return True
        self.est.finish_calibration(self.fix_g.copy() if self.last_fix_seq else None)
        self.calibrated = True
        e = self.est.state_float()
        self.flight.booted(e["x"], e["y"], e["z"], e["psi"])
        return False

    def _pulse_counts(self) -> tuple[int, int]:
        """The shortest pulse and the span to the longest, in counts of the PWM clock the ESC runs on."""
        cfg = self.esc.config
        if cfg is not self._counts_of:  # configured at boot: worked out once
            clock = cfg.clock_hz if cfg else 1.0
            c = self.cfg
            self._counts = (round(c.pulse_min_us * clock / 1e6),
                            round((c.pulse_max_us - c.pulse_min_us) * clock / 1e6))
            self._counts_of = cfg
        return self._counts

    def _watch(self, gyro4: np.ndarray, acc4: np.ndarray, vq10: int) -> int:
        """The monitor's tick: new faults to the flight state machine; the failed parts as the estimator's
        FAILED_* bits. It does not read them: a stuck or railed output never drives it (the airframe model
        stands in)."""
        mon, fl = self.monitor, self.flight
        assert mon is not None
        # the thrust model holds in the air, not against the ground (takeoff and touchdown)
        thrust = self.est.thrust_code(self.w_cmd) if fl.airborne else math.nan
        new, cleared = mon.check(gyro4, acc4, self._new_fix, vq10 / 1024.0, fl.armed, thrust)
        for k in new:
            fl.failsafe(k, mon.faults[k])
        if "fix" in cleared:
            fl.fix_back()
        if not mon.faults:
            return 0
        failed = sum(bit for bit, ax in zip(FAILED_GYRO, AXES, strict=True) if f"gyro {ax}" in mon.faults)
        return failed | (0 if mon.accels_ok else FAILED_ACCEL) | (FAILED_FIX if "fix" in mon.faults else 0)

    def _flight_setpoint(self, fl: Flight) -> None:
        """The flight state machine's setpoint (estimator frame) into the controller's flying frame. A new
        heading is the paper's ORIENT: yaw to it with roll and pitch level and the height held, then
        HOVER in the frame re-zeroed there, which holds that yaw."""
        law = self.law
        sp = law.setpoint
        heading = fl.take_turn()
        if heading is not None:  # the controller's yaw errors wrap: it turns the short way round
            sp.heading = wrap_pi(heading)
            law.set_mode(Mode.ORIENT)
        elif fl.turning and law.mode != Mode.ORIENT:
            fl.turned(law.frame_origin()[3])
        sp.x, sp.y, sp.z = to_flying_frame(law.frame_origin(), *fl.setpoint)
        sp.attitude = fl.attitude_target  # an attitude setpoint's roll and pitch, instead of (5)-(6)'s

    def held_heading(self) -> float:
        """The yaw the controller holds (estimator frame): its flying frame's, or ORIENT's target."""
        law = self.law
        return law.setpoint.heading if law.mode == Mode.ORIENT else law.frame_origin()[3]

    def _write_duties(self, t: int, marks: tuple[int, int, int, int], law: str | None) -> None:
        """The mixer's last step: the tick booked (`marks`: the cycle counter at the tick's start, before
        and after the estimator, after the law; `law` its task, None if it did not run), the duty
        registers written, and when they reach the pins: the next period start after the tick's CPU
        time."""
        c3 = int(self.ctr[0])
        self.stats.tick(*marks, law, c3)
        used = c3 - marks[0] + self.cfg.samples_per_tick * self.atd_cycles
        if used > self.tick_cycles:
            raise TickOverrunError(
                f"a tick took {used} cycles and the {self.tick_us} us period at "
                f"{self.cfg.controller.f_inner:g} Hz has {self.tick_cycles:.0f}: the MC9S12XDP512 at "
                f"{BUS_HZ / 1e6:g} MHz cannot run this rate (the tick's tasks and its "
                f"{self.cfg.samples_per_tick} ATD interrupts)")
        write_us = t + math.ceil((c3 - marks[0]) * 1e6 / BUS_HZ)
        self.apply_us = self.pwm.write_words_latch("DTY", self.duty, t, write_us)  # PWMDTY01, 23, 45, 67
        d = self.duty.tolist()
        self._pins = (d[0], d[1], d[2], d[3])  # what read_reg returns: the buffer, on the pins next period

    def _pins_from_registers(self, t: int) -> None:
        """The duty registers just written: on the pins from the next period start (double buffering)."""
        d = [self.pwm.read_reg(_DTY[k], t) for k in range(4)]
        self._pins = (d[0], d[1], d[2], d[3])

    # ---- views
    def cpu_load(self) -> tuple[float, float]:
        """The worst and the mean share of a tick so far: its tasks and its ATD conversions' interrupts."""
        s = self.stats
        if not s.ticks:
            return 0.0, 0.0
        n = self.cfg.samples_per_tick
        atd_mean = s.total["atd"] / s.runs["atd"] if s.runs["atd"] else 0.0
        return ((s.tick_worst + n * s.worst["atd"]) / self.tick_cycles,
                (s.tick_total / s.ticks + n * atd_mean) / self.tick_cycles)

    def report(self) -> dict[str, Any]:
        """RAM and CPU use, overflow counts: the figures `fw-report` prints and summary.json carries."""
        s = self.stats
        tick_cycles = self.tick_cycles
        per_task = {}
        for task in TASKS:
            n = s.runs[task]
            per_task[task] = {
                "runs": n, "cycles_worst": s.worst[task],
                "cycles_mean": (s.total[task] / n) if n else 0.0,
            }
        load_max, load_mean = self.cpu_load()
        return {
            "arith": self.cfg.arith,
            "bus_hz": BUS_HZ,
            "ram_bytes": self.ram["total"],
            "ram_limit_bytes": RAM_BYTES,
            "ram_free_bytes": RAM_BYTES - self.ram["total"],
            "ram": self.ram,
            "cpu_load_max": load_max,
            "cpu_load_mean": load_mean,
            "tick_cycles_worst": s.tick_worst + self.cfg.samples_per_tick * s.worst["atd"],
            "tick_cycles_budget": tick_cycles,
            "tasks": per_task,
            "cycles_by_op": {k: int(v) for k, v in zip(OPS, self.ctr[2:], strict=True)},
            "overflows": int(self.ctr[1]),
            "atd_clipped": self.atd.clipped,
            "ticks": s.ticks,
            "cycles_note": "the float reference is charged nothing: its load is that of the fixed port"
            if self.cfg.arith == "float" else "",
        }
