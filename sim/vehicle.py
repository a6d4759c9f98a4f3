"""The vehicle a lockstep harness drives: plant + four ESCs/motors + battery + sensors, on one time grid.

The sim is the time master. The harness sets the ESC pulse widths (`set_pulses`, zero-order hold from a
given time), integrates (`advance`), then samples the ATD voltages (`adc_voltages`) and the position fix
(`position_fix`). All events (new pulses, the payload change, the fix sampling instants) fall on the
physics-step grid t = k dt, so a run is the same whatever the harness's frame length.

The physics between events, and a hold window's frames, are one compiled kernel (`sim.vehicle_kernel`) on
the vehicle's packed arrays; this class builds them, keeps the events and the failures, and enters the
kernel at events and frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from harness.frames import AN_ACCEL, AN_BATTERY, AN_GYRO
from sim.battery import BatteryParams
from sim.disturbance import AIR, D_DRAG, Disturbance, Payload
from sim.esc import EscParams
from sim.params import P_M, QuadParams
from sim.plant import PHI, PSI, THETA, VX, VY, VZ, Plant, X, Y, Z, lost
from sim.sensors.analog import N_ADC, Accel, Gyro, imu_sample, specific_force
from sim.sensors.fix import FS_N, Fix, PositionFix
from sim.sensors.params import SensorParams
from sim.vehicle_kernel import (
    BAT_AMP,
    BAT_CHARGE,
    BAT_SOC,
    BAT_VOLT,
    LEG_TAU_S,
    W_BAT,
    W_CRASH,
    W_END,
    W_LEG,
    W_THR,
    W_W,
    W_W2,
    W_X,
    W_XD,
    pack_constants,
    pack_imu,
    run_frames,
    run_packed,
)

__all__ = ["FAIL_NONE", "FAIL_RAILED", "FAIL_STUCK", "LEG_TAU_S", "RAIL_V", "Vehicle"]

FAIL_NONE, FAIL_STUCK, FAIL_RAILED = 0, 1, 2  # what a failed analog sensor's output does
RAIL_V = 5.0  # the sensors' supply, the ATD's VRH: a railed output reads full scale


def _check_failure(mode: int) -> None:
    if mode not in (FAIL_NONE, FAIL_STUCK, FAIL_RAILED):
        raise ValueError(f"sensor failure is 0 none, 1 stuck, 2 railed; got {mode}")


def _finite_floats(values: Sequence[float], n: int, what: str) -> list[float]:
    try:
        out = list(map(float, values))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be a sequence of {n} numbers, got {values!r}") from e
    if len(out) != n:
        raise ValueError(f"{what} needs {n} values, got {len(out)}")
    if not all(map(math.isfinite, out)):
        raise ValueError(f"{what} must be finite, got {out}")
    return out


class Vehicle:
    """Plant + ESCs/motors + battery + sensors on the physics-step grid; the sim's side of the lockstep.

    `ground`: flat ground at Z0 = 0 that the aircraft rests on, takes off from and lands on (the sim
    process starts there); the paper's runs, which start in the air, have none."""

    def __init__(
        self,
        params: QuadParams | None = None,
        disturbance: Disturbance | None = None,
        payload: Payload | None = None,
        sensors: SensorParams | None = None,
        esc: EscParams | None = None,
        battery: BatteryParams | None = None,
        dt: float = 1e-3,
        x0: Sequence[float] | np.ndarray | None = None,
        seed: int = 0,
        w0: float | Sequence[float] = 0.0,
        ground: bool = False,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"physics step must be positive, got {dt}")
        x_init = None if x0 is None else np.array(_finite_floats(list(x0), 12, "initial state x0"))
        if np.ndim(w0) == 0:
            w_init = [float(w0)] * 4  # type: ignore[arg-type]
        else:
            w_init = _finite_floats(w0, 4, "initial speeds w0")  # type: ignore[arg-type]
        if not all(math.isfinite(w) and w >= 0.0 for w in w_init):
            raise ValueError(f"initial rotor speeds must be finite and >= 0 rad/s, got {w_init}")
        # the Plant holds params, disturbance and payload and is there for inspection; the kernel integrates
        self.plant = Plant(params, disturbance, payload, dt, x_init)
        self.params = self.plant.params
        self.sensor_params = sensors or SensorParams()
        self.esc = esc or EscParams()
        self.battery_params = battery or BatteryParams()
        self.dt = dt
        ideal = self.sensor_params.is_ideal
        s_gyro, s_accel, s_fix = np.random.SeedSequence(seed).spawn(3)
        self.gyro = Gyro(self.sensor_params.gyro, ideal, s_gyro)
        self.accel = Accel(self.sensor_params.accel, ideal, s_accel)
        self.fix = PositionFix(self.sensor_params.fix, ideal, dt, s_fix)
        self._divider_ratio = self.sensor_params.divider.ratio
        self._g = self.params.g

        bp = self.battery_params
        self._cst = pack_constants(self.esc, self.params.w_max, bp, dt, ground)
        self._work = np.zeros(W_END)
        self._work[W_X:W_W] = self.plant.x
        self._work[W_W:W_W2] = w_init
        self._work[W_BAT + BAT_SOC] = bp.soc0
        # views into the work array: the kernel updates them in place, the Plant sees its state and W^2
        self._x = self.plant.x = self._work[W_X:W_W]
        self._w = self._work[W_W:W_W2]
        self._w2 = self.plant.w2 = self._work[W_W2:W_XD]
        self._xdot = self._work[W_XD:W_BAT]
        self._bat = self._work[W_BAT:W_THR]
        self._thr = self._work[W_THR:W_LEG]
        self._pulses = (self.esc.pulse_min_us,) * 4
        self._k = 0
        self._pending: list[tuple[int, tuple[float, float, float, float], list[float]]] = []
        pl = self.plant.payload
        self._k_payload: int | None = max(0, round(pl.t_s / dt)) if pl.mass_kg != 0.0 else None
        self._prm, self._dist = self.plant.prm, self.plant.dist  # a payload changes prm in place
        self._next_event = 0
        self._adc = np.zeros(N_ADC)
        self._adc_k: int | None = None  # step of the previous ATD sample
        self._held_h: float | None = None  # its frame length if it was a held sample
        self._t_held = 0.0  # time spent held still, s (the sensors' clock ran on)
        # failures the bench injects (SIM_GYR_FAIL, SIM_ACC_FAIL, SIM_GPS_DISABLE): none by default
        self._gyro_fail: tuple[int, int] = (FAIL_NONE, 0)  # mode, mask of the failed gyros (1 roll, 2, 4)
        self._accel_fail = FAIL_NONE
        self._stuck: dict[int, float] = {}  # ATD channel: the voltage it is stuck at
        self._fix_on = True
        self._fix_frozen: Fix | None = None
        # `frames`' arrays: the gyros' and accelerometers' state and constants in one, its events
        self._imu = pack_imu(self.gyro, self.accel)
        self._ev = np.zeros((4, 5))
        self._integrate(0)
        self._events()

    # ----------------------------------------------------------------------------------- the harness
    def set_pulses(self, pulse_us: Sequence[float], t_apply: float) -> None:
        """The four ESC pulse widths (us), in force from sim time t_apply (rounded to the step grid, not
        before now) until the next command. A command supersedes any pending one due at or after it."""
        vals = _finite_floats(pulse_us, 4, "ESC pulse widths")
        if not math.isfinite(t_apply):
            raise ValueError(f"t_apply must be finite, got {t_apply}")
        k = round(t_apply / self.dt)
        if k < self._k:
            raise ValueError(f"t_apply {t_apply} s is before now ({self.t} s): pulses cannot act in the past")
        thr = self.esc.throttles(vals)
        if self._pending:
            self._pending = [c for c in self._pending if c[0] < k]
        self._pending.append((k, (vals[0], vals[1], vals[2], vals[3]), thr))
        if k == self._k:
            self._apply_pulses()
        self._schedule()

    def advance(self, t_end: float) -> None:
        """Integrate plant, motors and battery to t_end (rounded to the step grid), stopping at events."""
        if not math.isfinite(t_end):
            raise ValueError(f"t_end must be finite, got {t_end}")
        k_end = round(t_end / self.dt)
        if k_end < self._k:
            raise ValueError(f"cannot advance backwards: t_end {t_end} s is before now ({self.t} s)")
        dt = self.dt
        while self._k < k_end:
            nxt = self._next_event if self._next_event < k_end else k_end
            run_packed(self._work, self._prm, self._dist, self._cst, self._k, nxt - self._k, dt)
            self._k = nxt
            if nxt == self._next_event:
                self._events()
        self.plant.t = self._k * dt

    def adc_voltages(self) -> list[float]:
        """The 16 ATD input voltages now, in `sim.sensors.ADC_CHANNELS` order. Each call at a new time is one
        sampling instant (noise drawn, filters stepped by the time since the last one); a second call at the
        same time returns the same sample."""
        k = self._k
        if k == self._adc_k:
            if self._held_h is None:
                return self._adc.tolist()
            h = self._held_h  # the first sample after a hold: one more frame of the same length
        elif self._adc_k is None:
            h = self.sensor_params.first_sample_dt_s
        else:
            h = (k - self._adc_k) * self.dt
        self._adc_k, self._held_h = k, None
        return self._sample(h, False)

    def frames(self, gap: int, n: int, out: np.ndarray, fixes: np.ndarray) -> int | None:
        """n sampling instants `gap` physics steps apart from now, in one compiled call (`run_frames`): each
        is `advance` to its step, then `adc_voltages` into its row of `out` and `position_fix` into its row
        of `fixes` (seq, x, y, z, yaw; 0 and zeros before the first fix), with the same numbers. Returns the
        frames made: it stops after a frame that loses the aircraft (`lost()` is then true; fewer than n
        if that frame is not the last). None, having done nothing, where the frames need the one-at-a-time
        path: the first sample or the first after a hold, a failed sensor, a payload pick-up due."""
        if n < 1 or gap < 1:
            raise ValueError(f"frames takes at least one frame at least one step apart, got {n} x {gap}")
        if out.ndim != 2 or out.shape[0] < n or out.shape[1] != N_ADC or fixes.shape[0] < n \
                or fixes.shape[1:] != (5,):
            raise ValueError(f"frames needs arrays of {n} x {N_ADC} and {n} x 5 at least, got {out.shape} "
                             f"and {fixes.shape}")
        k0 = self._k
        k_end = k0 + n * gap
        if (self._adc_k != k0 or self._held_h is not None or self._gyro_fail[0] or self._accel_fail
                or (self._k_payload is not None and self._k_payload <= k_end)):
            return None
        ev, n_pend = self._ev, 0
        if self._pending:  # the pulses due in the window, as events
            pend = [c for c in self._pending if c[0] <= k_end]
            if ev.shape[0] < len(pend):
                ev = self._ev = np.zeros((len(pend), 5))
            for n_pend, c in enumerate(pend, 1):
                ev[n_pend - 1, 0] = c[0]
                ev[n_pend - 1, 1:5] = c[2]
        g, a, f, dt = self.gyro, self.accel, self.fix, self.dt
        h = gap * dt  # as adc_voltages works it out
        gi, ai = g.prepare(h, n), a.prepare(h, n)
        taken = int(f.sched[FS_N])
        fi = 0 if f.ideal else f.noise.reserve(4 * n * gap)  # at most a sample a step
        out[0] = self._adc
        m = run_frames(self._work, self._prm, self._dist, self._cst, k0, gap, n, dt, ev, n_pend, f.sched,
                       f.prm, f.queue, f.latest_row, f.noise.buf, fi, self._imu, g.noise.buf, gi, a.noise.buf,
                       ai, g.ideal, g.temp_prm, self._t_held, self._g, self._divider_ratio, out, fixes)
        if not f.ideal:
            f.noise.skip(4 * (int(f.sched[FS_N]) - taken))
        if not self._fix_on:  # the fix system runs on while off (its noise stays the same); a frame
            ff = self._fix_frozen  # carries the frozen fix then
            fixes[:m] = 0.0 if ff is None else (ff.seq, ff.x, ff.y, ff.z, ff.yaw)
        self._k = k0 + m * gap
        if n_pend:
            self._apply_pulses()  # those due by now (the kernel set the same throttles at their steps)
        self._schedule()
        self.plant.t = self._k * dt
        self._adc_k = self._k
        self._adc[:] = out[m - 1]
        return m

    def held_adc_voltages(self, h: float) -> list[float]:
        """A sampling instant h seconds after the previous one while the aircraft is held still (on the
        stand before release, while the firmware calibrates its gyros): the plant's clock and state do not
        move, the gyros read zero rate, the accelerometers gravity alone (a_w = 0) at the present attitude.
        The parts' power-on clock (warm-up, bias drift) runs on through the hold."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"the time since the previous sample must be positive, got {h} s")
        self._t_held += h
        self._adc_k, self._held_h = self._k, h
        return self._sample(h, True)

    def _sample(self, h: float, held: bool) -> list[float]:
        out = self._adc
        t_on = self._k * self.dt + self._t_held  # the sensors' power-on clock
        g, a = self.gyro, self.accel
        gi, ai = g.prepare(h), a.prepare(h)
        imu_sample(out, g.st, g.cst, g.noise.buf, gi, a.st, a.cst, a.noise.buf, ai, g.ideal,
                   g.temperature_c(t_on), self._x, self._xdot, held, self._g)
        volts = out.tolist()
        volts[AN_BATTERY] = self._bat.item(BAT_VOLT) * self._divider_ratio
        out[AN_BATTERY] = volts[AN_BATTERY]
        if self._gyro_fail[0] or self._accel_fail:
            self._failed_outputs(volts)
            out[:] = volts
        return volts

    def _failed_outputs(self, out: list[float]) -> None:
        mode, mask = self._gyro_fail
        chans = [(AN_GYRO + i, mode) for i in range(3) if mask >> i & 1]
        chans += [(AN_ACCEL + i, self._accel_fail) for i in range(3)]
        for ch, m in chans:
            if m == FAIL_RAILED:
                out[ch] = RAIL_V
            elif m == FAIL_STUCK:
                out[ch] = self._stuck.setdefault(ch, out[ch])  # the reading when it failed, from then on

    # ------------------------------------------------------------------------------ failures
    def fail_gyros(self, mode: int, mask: int) -> None:
        """The gyros in `mask` (1 roll, 2 pitch, 4 yaw) stuck at their reading (FAIL_STUCK) or railed at the
        supply (FAIL_RAILED) from the next sample; FAIL_NONE mends them."""
        _check_failure(mode)
        if not 0 <= mask <= 7:
            raise ValueError(f"gyro mask is 1 roll, 2 pitch, 4 yaw (0..7), got {mask}")
        self._gyro_fail = (mode, mask)
        for i in range(3):
            self._stuck.pop(AN_GYRO + i, None)

    def fail_accels(self, mode: int) -> None:
        """All three accelerometer outputs stuck or railed (one part: the ADXL's three axes fail together)."""
        _check_failure(mode)
        self._accel_fail = mode
        for i in range(3):
            self._stuck.pop(AN_ACCEL + i, None)

    def enable_fix(self, on: bool) -> None:
        """The position fix system on or off (off: no new fix reaches the firmware; the last one stays)."""
        if not on and self._fix_on:
            self._fix_frozen = self.fix.latest(self._k)
        self._fix_on = on

    def set_soc(self, soc: float) -> None:
        """The pack's state of charge, now (a drained pack, or a fresh one); its voltage follows."""
        if not (math.isfinite(soc) and 0.0 <= soc <= 1.0):
            raise ValueError(f"state of charge must be 0 .. 1, got {soc}")
        self._bat[BAT_SOC] = soc
        self._integrate(0)

    # ------------------------------------------------------------------------------ the environment
    def set_disturbance(self, d: Disturbance) -> None:
        """The paper's disturbance from now on (the kernel reads it every step)."""
        self._dist[:AIR] = d.as_array()[:AIR]
        self.plant.disturbance = d

    def set_air(self, velocity: Sequence[float], drag: float) -> None:
        """The air's velocity (paper frame, m/s) and the drag coefficient (N per (m/s)^2) from now on."""
        v = _finite_floats(velocity, 3, "air velocity")
        if not (math.isfinite(drag) and drag >= 0.0):
            raise ValueError(f"drag coefficient must be >= 0, got {drag}")
        self._dist[AIR:AIR + 3] = v
        self._dist[D_DRAG] = drag

    def set_payload(self, kg: float) -> None:
        """The payload carried from now on (0 drops it): the airframe's mass is m + kg."""
        if not (math.isfinite(kg) and 0.0 <= kg <= 10.0 * self.params.m):
            raise ValueError(f"payload must be 0 .. {10 * self.params.m:g} kg, got {kg}")
        self._prm[P_M] = self.params.m + kg

    @property
    def payload_kg(self) -> float:
        """What the airframe carries now, kg."""
        return float(self._prm[P_M]) - self.params.m

    def release_payload(self) -> float:
        """The release opened: what hung from it falls (the mass it was, kg)."""
        kg = self.payload_kg
        if kg > 0.0:
            self._prm[P_M] = self.params.m
        return kg

    def position_fix(self) -> Fix | None:
        """The newest position fix available now (after its latency), None before the first arrives."""
        latest = self.fix.latest(self._k)  # the fix system runs on while off: its noise stays the same
        return latest if self._fix_on else self._fix_frozen

    # ------------------------------------------------------------------------------------- read-outs
    @property
    def t(self) -> float:
        return self._k * self.dt

    def lost(self) -> bool:
        """The aircraft is lost now: `sim.plant.lost`, or crashed on the ground (`sim.plant.crash`)."""
        return bool(lost(self._x) or self._work[W_CRASH] > 0.0)

    @property
    def step_index(self) -> int:
        return self._k

    @property
    def state(self) -> np.ndarray:
        """Plant state (12, paper frame), a copy."""
        return self._x.copy()

    @property
    def W(self) -> np.ndarray:
        """Rotor speeds, rad/s, a copy."""
        return self._w.copy()

    @property
    def pulses(self) -> tuple[float, float, float, float]:
        """The pulse widths in force now, us."""
        return self._pulses

    @property
    def throttles(self) -> tuple[float, float, float, float]:
        t = self._thr
        return (t.item(0), t.item(1), t.item(2), t.item(3))

    @property
    def battery_voltage(self) -> float:
        return float(self._bat[BAT_VOLT])

    @property
    def current(self) -> float:
        return float(self._bat[BAT_AMP])

    @property
    def soc(self) -> float:
        return float(self._bat[BAT_SOC])

    @property
    def charge_drawn_c(self) -> float:
        return float(self._bat[BAT_CHARGE])

    @property
    def battery_empty(self) -> bool:
        bp = self.battery_params
        return self.soc <= 0.0 or self.battery_voltage < bp.cells * bp.cutoff_v_per_cell

    @property
    def mass(self) -> float:
        return self.plant.mass

    def derivative(self) -> np.ndarray:
        """The plant's state derivative now (motors' W^2 now), with a touchdown's stop in the vertical
        acceleration as the accelerometers feel it (LEG_TAU_S); a copy."""
        return self._xdot.copy()

    def specific_force(self) -> tuple[float, float, float]:
        """True specific force in body axes now, m/s^2 (what ideal accelerometers measure)."""
        x, a = self._x, self._xdot
        return specific_force(a.item(VX), a.item(VY), a.item(VZ), x.item(PHI), x.item(THETA), x.item(PSI),
                              self._g)

    # -------------------------------------------------------------------------------------- internals
    def _integrate(self, n: int) -> None:
        run_packed(self._work, self._prm, self._dist, self._cst, self._k, n, self.dt)

    def _apply_pulses(self) -> None:
        while self._pending and self._pending[0][0] <= self._k:
            _, self._pulses, thr = self._pending.pop(0)
            self._thr[:] = thr

    def _events(self) -> None:
        """Whatever is due at the present step: new pulses, the payload, a fix sample."""
        k = self._k
        if self._pending and self._pending[0][0] <= k:
            self._apply_pulses()
        if self._k_payload is not None and k >= self._k_payload:
            self.plant.pick_up_payload()
            self._k_payload = None
            self._integrate(0)  # the accelerometers feel the new mass from now
        if k >= self.fix.next_step:
            x = self._x
            self.fix.take(k, float(x[X]), float(x[Y]), float(x[Z]), float(x[PSI]))
        self._schedule()

    def _schedule(self) -> None:
        """The next step at which something happens (pulses, payload, fix sample)."""
        nxt = self.fix.next_step
        if self._pending and self._pending[0][0] < nxt:
            nxt = self._pending[0][0]
        if self._k_payload is not None and self._k_payload < nxt:
            nxt = self._k_payload
        self._next_event = nxt
