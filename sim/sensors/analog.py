"""The analog parts on the ATD pins: the rate gyros with their temperature outputs, the accelerometers, and
the one compiled call that samples the board at an instant (`imu_sample`).

Noise convention (both analog parts): white noise of density n is added to each sample with
sigma = n * sqrt(1 / (2 dt)), dt the time since the previous sample, i.e. the density integrated up to the
sampling's Nyquist frequency. It is added after the bandwidth filter and is not itself filtered: at the
200 Hz frame this gives 0.5 deg/s and 1.1 mg rms, a little more than the analog output's in-band noise
(n sqrt(pi/2 f_3dB)), which is the safe side for a controller.

Bandwidth filters are first-order and discretised exactly for an input linear between two samples
(first-order hold), stepped by the time since the previous sample; the first sample starts them settled.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from harness.frames import AN_ACCEL, AN_GYRO, AN_NAMES, AN_TEMP
from sim.sensors.noise import NormalStream, SeedLike, spawn_seeds
from sim.sensors.params import AccelParams, GyroParams

DEG = 180.0 / math.pi  # deg per rad

ADC_CHANNELS = AN_NAMES  # what the sensors put on each ATD input (harness.frames: the board's wiring)
N_ADC = len(ADC_CHANNELS)


@njit(cache=True)
def specific_force(
    ax: float, ay: float, az: float, phi: float, theta: float, psi: float, g: float
) -> tuple[float, float, float]:
    """f_b = R^T (a_w + g e3), R = Rz(psi) Ry(-theta) Rx(-phi) (the plant's thrust direction is R e3).

    What an accelerometer at the centre of mass reads, in m/s^2: level and at rest (0, 0, +g)."""
    wz = az + g
    c, s = math.cos(psi), math.sin(psi)
    x1 = c * ax + s * ay  # Rz(-psi)
    y1 = c * ay - s * ax
    c, s = math.cos(theta), math.sin(theta)
    x2 = c * x1 + s * wz  # Ry(theta)
    z2 = c * wz - s * x1
    c, s = math.cos(phi), math.sin(phi)
    return x2, c * y1 - s * z2, s * y1 + c * z2  # Rx(phi)


# a part's sample state, one float array: its bandwidth filter (y1 = a y0 + c1 u1 + c0 u0, exact for an
# input linear between samples; the first sample starts it settled at its input) and the noise sigma for
# the present step
ST_A, ST_C1, ST_C0, ST_PRIMED, ST_Y, ST_U, ST_SIGMA = 0, 1, 2, 3, 4, 7, 10
N_ST = 11


def _new_state() -> np.ndarray:
    return np.zeros(N_ST)


def _set_step(st: np.ndarray, h: float, tau: float) -> None:
    """The filter's constants for a step h: a = exp(-h/tau), c1 = 1 - (1 - a) tau/h, c0 = (1 - a) tau/h
    - a."""
    r = h / tau
    a = math.exp(-r)
    k = -math.expm1(-r) / r
    st[ST_A], st[ST_C1], st[ST_C0] = a, 1.0 - k, k - a


@njit(cache=True)
def _lowpass3(st: np.ndarray, u0: float, u1: float, u2: float) -> None:
    """One step of the three channels' filter, the outputs into st[ST_Y:ST_Y + 3]."""
    if st[ST_PRIMED] != 0.0:
        a, c1, c0 = st[ST_A], st[ST_C1], st[ST_C0]
        st[ST_Y] = a * st[ST_Y] + c1 * u0 + c0 * st[ST_U]
        st[ST_Y + 1] = a * st[ST_Y + 1] + c1 * u1 + c0 * st[ST_U + 1]
        st[ST_Y + 2] = a * st[ST_Y + 2] + c1 * u2 + c0 * st[ST_U + 2]
    else:
        st[ST_Y], st[ST_Y + 1], st[ST_Y + 2] = u0, u1, u2
        st[ST_PRIMED] = 1.0
    st[ST_U], st[ST_U + 1], st[ST_U + 2] = u0, u1, u2


@njit(cache=True)
def _clip(v: float, lo: float, hi: float) -> float:
    return hi if v > hi else lo if v < lo else v


@njit(cache=True)
def part_temperature(t: float, prm: np.ndarray) -> float:
    """A gyro's temperature t s after power-on, `Gyro.temp_prm` its figures: compiled, so that a window's
    frames (`sim.vehicle_kernel`) and a frame at a time share the one formula."""
    if prm[3] != 0.0:  # ideal sensors: ambient throughout
        return prm[0]  # type: ignore[no-any-return]
    return prm[0] - prm[1] * math.expm1(-t / prm[2])  # type: ignore[no-any-return]


class Gyro:
    """Three rate gyros on p, q, r (the plant's state[9:12], rad/s): volts on AN0-AN2, temperature AN3-AN5.

    v = clip(null + sens * LP(clip(rate + bias(T), +-range*overrange)) + sens * noise, swing)."""

    def __init__(self, params: GyroParams | None = None, ideal: bool = False, seed: SeedLike = 0) -> None:
        self.params = p = params or GyroParams()
        self.ideal = ideal
        s_bias, s_noise = spawn_seeds(seed, 2)
        if ideal:
            self.bias0_dps: tuple[float, float, float] = (0.0, 0.0, 0.0)
        else:
            b = np.random.default_rng(s_bias).normal(0.0, p.bias_sigma_dps, 3)
            self.bias0_dps = (float(b[0]), float(b[1]), float(b[2]))
        self.noise = NormalStream(s_noise)
        self._h = -1.0  # the step the filter's constants are for
        self._lim = p.range_dps * p.overrange
        self._tau = 1.0 / (2.0 * math.pi * p.bandwidth_hz)
        self.st = _new_state()
        # the transfer function's constants, as the compiled sample reads them
        self.cst = np.array([p.sens_v_per_dps, p.null_v, self._lim, p.swing_lo_v, p.swing_hi_v,
                             *self.bias0_dps, p.tempco_dps_per_k, p.temp_ref_c, p.temp_v_at_ref,
                             p.temp_v_per_k])
        # `part_temperature`'s figures: ambient, self-heating, its time constant, and 1 in ideal mode
        self.temp_prm = np.array([p.ambient_c, p.self_heat_k, p.thermal_tau_s, 1.0 if ideal else 0.0])

    def temperature_c(self, t: float) -> float:
        """T(t) = T_amb + dT_selfheat (1 - exp(-t / tau)), t s after power-on; ambient throughout in ideal
        mode."""
        t = float(t)
        if not (math.isfinite(t) and t >= 0.0):
            raise ValueError(f"a part's temperature is for a time since power-on (s, >= 0), got {t}")
        return float(part_temperature(t, self.temp_prm))

    def temperature_volts(self, t: float) -> float:
        """The part's temperature output: 2.50 V at 25 C, 8.4 mV/K."""
        return self._temp_volts(self.temperature_c(t))

    def _temp_volts(self, temp_c: float) -> float:
        p = self.params
        return p.temp_v_at_ref + p.temp_v_per_k * (temp_c - p.temp_ref_c)

    def bias_dps(self, t: float) -> tuple[float, float, float]:
        """The true bias of each axis now: bias0 + tempco (T - 25 C); zero in ideal mode."""
        return self._bias_at(self.temperature_c(t))

    def _bias_at(self, temp_c: float) -> tuple[float, float, float]:
        if self.ideal:
            return (0.0, 0.0, 0.0)
        dt = self.params.tempco_dps_per_k * (temp_c - self.params.temp_ref_c)
        b = self.bias0_dps
        return (b[0] + dt, b[1] + dt, b[2] + dt)

    def prepare(self, dt: float, n: int = 1) -> int:
        """The Python half of n samples each dt after the last: the filter's constants and the noise sigma
        for a new step length; where the samples' normals (three each, in order) are in `noise.buf`."""
        if self.ideal:
            return 0
        if dt != self._h:
            self._h = dt
            _set_step(self.st, dt, self._tau)
            self.st[ST_SIGMA] = self.params.sens_v_per_dps * self.params.noise_dps_rthz * math.sqrt(0.5 / dt)
        return self.noise.take(3 * n)

    def sample_into(
        self, out: list[float], i0: int, t: float, dt: float, p: float, q: float, r: float, i_temp: int = -1
    ) -> None:
        """One sample of the three rate outputs into out[i0:i0+3], and of the three temperature outputs
        into out[i_temp:i_temp+3] if i_temp >= 0 (all parts on one board: one temperature); dt is the
        time since the last sample."""
        i = self.prepare(dt)
        a = np.array(out, dtype=np.float64)
        _gyro_sample(a, i0, i_temp, self.st, self.cst, self.noise.buf, i, self.temperature_c(t), p, q, r,
                     self.ideal)
        out[:] = a.tolist()

    def sample(self, t: float, dt: float, rates_rad_s: Sequence[float]) -> list[float]:
        """Convenience form of `sample_into`: the three rate voltages."""
        out = [0.0, 0.0, 0.0]
        self.sample_into(out, 0, t, dt, rates_rad_s[0], rates_rad_s[1], rates_rad_s[2])
        return out


class Accel:
    """Three accelerometer axes (body x, y, z) from the specific force in m/s^2: volts on AN6-AN8.

    v = clip(Vs/2 + S (LP(clip(f/g + offset, +-range*overrange)) + noise), margin..Vs - margin)."""

    def __init__(self, params: AccelParams | None = None, ideal: bool = False, seed: SeedLike = 0) -> None:
        self.params = p = params or AccelParams()
        self.ideal = ideal
        s_off, s_noise = spawn_seeds(seed, 2)
        if ideal:
            self.offsets_g: tuple[float, float, float] = (0.0, 0.0, 0.0)
        else:
            o = np.random.default_rng(s_off).normal(0.0, p.offset_sigma_mg * 1e-3, 3)
            self.offsets_g = (float(o[0]), float(o[1]), float(o[2]))
        self.noise = NormalStream(s_noise)
        self._h = -1.0
        self._lim = p.range_g * p.overrange
        self._inv_g = 1.0 / p.g_ms2
        self._tau = 1.0 / (2.0 * math.pi * p.bandwidth_hz)
        self.st = _new_state()
        self.cst = np.array([p.zero_g_v, p.sens_v_per_g, self._lim, self._inv_g, p.swing_margin_v,
                             p.supply_v - p.swing_margin_v, *self.offsets_g])

    def prepare(self, dt: float, n: int = 1) -> int:
        """The Python half of n samples: as `Gyro.prepare`."""
        if self.ideal:
            return 0
        if dt != self._h:
            self._h = dt
            _set_step(self.st, dt, self._tau)
            self.st[ST_SIGMA] = self.params.noise_ug_rthz * 1e-6 * math.sqrt(0.5 / dt)
        return self.noise.take(3 * n)

    def sample_into(self, out: list[float], i0: int, dt: float, fx: float, fy: float, fz: float) -> None:
        """One sample of the three outputs into out[i0:i0+3]; dt is the time since the last sample."""
        i = self.prepare(dt)
        a = np.array(out, dtype=np.float64)
        _accel_sample(a, i0, self.st, self.cst, self.noise.buf, i, fx, fy, fz, self.ideal)
        out[:] = a.tolist()

    def sample(self, dt: float, f_body: Sequence[float]) -> list[float]:
        """Convenience form of `sample_into`: the three output voltages."""
        out = [0.0, 0.0, 0.0]
        self.sample_into(out, 0, dt, f_body[0], f_body[1], f_body[2])
        return out


# the gyros' constants in `Gyro.cst`, the accelerometers' in `Accel.cst`
G_K, G_NULL, G_LIM, G_LO, G_HI, G_B0, G_TEMPCO, G_TREF, G_TV_REF, G_TV_K = 0, 1, 2, 3, 4, 5, 8, 9, 10, 11
A_ZERO, A_S, A_LIM, A_IG, A_LO, A_HI, A_O0 = 0, 1, 2, 3, 4, 5, 6
N_GCST, N_ACST = G_TV_K + 1, A_O0 + 3  # their lengths


@njit(cache=True)
def _gyro_sample(out: np.ndarray, i0: int, i_temp: int, st: np.ndarray, c: np.ndarray, buf: np.ndarray,
                 i: int, temp: float, p: float, q: float, r: float, ideal: bool) -> None:
    """v = clip(null + sens LP(clip(rate + bias(T), +-lim)) + sigma n, swing); the temperature outputs."""
    k, null, lim, lo, hi = c[G_K], c[G_NULL], c[G_LIM], c[G_LO], c[G_HI]
    if i_temp >= 0:
        tv = c[G_TV_REF] + c[G_TV_K] * (temp - c[G_TREF])
        out[i_temp] = out[i_temp + 1] = out[i_temp + 2] = tv
    if ideal:
        out[i0] = _clip(null + k * _clip(p * DEG, -lim, lim), lo, hi)
        out[i0 + 1] = _clip(null + k * _clip(q * DEG, -lim, lim), lo, hi)
        out[i0 + 2] = _clip(null + k * _clip(r * DEG, -lim, lim), lo, hi)
        return
    dt = c[G_TEMPCO] * (temp - c[G_TREF])
    _lowpass3(st, _clip(p * DEG + (c[G_B0] + dt), -lim, lim), _clip(q * DEG + (c[G_B0 + 1] + dt), -lim, lim),
              _clip(r * DEG + (c[G_B0 + 2] + dt), -lim, lim))
    sig = st[ST_SIGMA]
    for j in range(3):
        out[i0 + j] = _clip(null + k * st[ST_Y + j] + sig * buf[i + j], lo, hi)


@njit(cache=True)
def _accel_sample(out: np.ndarray, i0: int, st: np.ndarray, c: np.ndarray, buf: np.ndarray, i: int,
                  fx: float, fy: float, fz: float, ideal: bool) -> None:
    """v = clip(Vs/2 + S (LP(clip(f/g + offset, +-lim)) + sigma n), margin .. Vs - margin)."""
    zero, s, lim, ig, lo, hi = c[A_ZERO], c[A_S], c[A_LIM], c[A_IG], c[A_LO], c[A_HI]
    if ideal:
        out[i0] = _clip(zero + s * _clip(fx * ig, -lim, lim), lo, hi)
        out[i0 + 1] = _clip(zero + s * _clip(fy * ig, -lim, lim), lo, hi)
        out[i0 + 2] = _clip(zero + s * _clip(fz * ig, -lim, lim), lo, hi)
        return
    _lowpass3(st, _clip(fx * ig + c[A_O0], -lim, lim), _clip(fy * ig + c[A_O0 + 1], -lim, lim),
              _clip(fz * ig + c[A_O0 + 2], -lim, lim))
    sig = st[ST_SIGMA]
    for j in range(3):
        out[i0 + j] = _clip(zero + s * (st[ST_Y + j] + sig * buf[i + j]), lo, hi)


@njit(cache=True)
def imu_sample(out: np.ndarray, g_st: np.ndarray, g_cst: np.ndarray, g_buf: np.ndarray, g_i: int,
               a_st: np.ndarray, a_cst: np.ndarray, a_buf: np.ndarray, a_i: int, ideal: bool,
               temp: float, x: np.ndarray, xdot: np.ndarray, held: bool, g: float) -> None:
    """The board's analog sensors at one sampling instant into the ATD inputs `out`: the gyros (AN0-AN2)
    and their temperatures (AN3-AN5) on the body rates, the accelerometers (AN6-AN8) on the specific force
    of the plant state x and its derivative xdot (held: at rest, zero rates, gravity alone)."""
    if held:
        p = q = r = ax = ay = az = 0.0
    else:
        p, q, r, ax, ay, az = x[9], x[10], x[11], xdot[3], xdot[4], xdot[5]
    _gyro_sample(out, AN_GYRO, AN_TEMP, g_st, g_cst, g_buf, g_i, temp, p, q, r, ideal)
    fx, fy, fz = specific_force(ax, ay, az, x[6], x[7], x[8], g)
    _accel_sample(out, AN_ACCEL, a_st, a_cst, a_buf, a_i, fx, fy, fz, ideal)
