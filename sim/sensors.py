"""Sensor models of the sim: what the parts put on the ATD pins and what the vision system sends.

- `Gyro`: three ADXRS150-class analog rate gyros (roll p, pitch q, yaw r) with their temperature outputs,
  a bias that drifts with the board's warm-up, 40 Hz output bandwidth and white rate noise.
- `Accel`: two ADXL203-class dual-axis parts (A on body x and y, B on body z; B's second output is not
  wired), ratiometric to their supply, sensing the specific force f_b = R^T (a_w + g e3).
- `DividerParams`: the battery divider into AN9.
- `PositionFix`: a vision / motion-capture fix of X0, Y0, Z0 and yaw at a rate, with noise and latency.

Why compiled kernels and block noise: the lockstep harness samples these 200 times per simulated second
and the firmware engine must run far faster than real time, so a sample must cost a microsecond or two.
Each part keeps its filter and noise state in small arrays that one compiled call (`imu_sample`, or a
part's own `_gyro_sample` / `_accel_sample`) updates; what changes rarely (a new step length's filter
constants, the warm-up's exponential) is computed in Python, once. Noise is drawn 4096 normals at a time
and consumed in order.

Noise convention (both analog parts): white noise of density n is added to each sample with
sigma = n * sqrt(1 / (2 dt)), dt the time since the previous sample, i.e. the density integrated up to the
sampling's Nyquist frequency. It is added after the bandwidth filter and is not itself filtered: at the
200 Hz frame this gives 0.5 deg/s and 1.1 mg rms, a little more than the analog output's in-band noise
(n sqrt(pi/2 f_3dB)), which is the safe side for a controller.

Bandwidth filters are first-order and discretised exactly for an input linear between two samples
(first-order hold), stepped by the time since the previous sample; the first sample starts them settled.

Ideal mode (for reproducing the paper): no noise, no bias or offsets, no bandwidth filter, constant
temperature (ambient). The parts' range and output swing still clip: they are limits, not errors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Literal, NamedTuple

import numpy as np
from numba import njit

from harness.frames import AN_ACCEL, AN_GYRO, AN_NAMES, AN_TEMP

SeedLike = int | np.random.SeedSequence

DEG = 180.0 / math.pi  # deg per rad

ADC_CHANNELS = AN_NAMES  # what the sensors put on each ATD input (harness.frames: the board's wiring)
N_ADC = len(ADC_CHANNELS)


@njit(cache=True)
def wrap_pi(a: float) -> float:
    """Angle into (-pi, pi]. Compiled: the fix model's kernel wraps its yaw with it."""
    w = float(np.fmod(a + math.pi, 2.0 * math.pi))  # C fmod, as math.fmod: exact
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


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


class NormalStream:
    """Standard normals drawn in blocks from a seeded Generator and handed out one at a time, in order.
    A compiled sample path reads them from `buf` at the index `take` gives."""

    __slots__ = ("_block", "_i", "_rng", "buf")

    def __init__(self, seed: SeedLike, block: int = 4096) -> None:
        if block < 1:
            raise ValueError(f"a noise block holds at least one normal, got {block}")
        self._rng = np.random.default_rng(seed)
        self._block = block
        self.buf = np.zeros(0)
        self._i = 0

    def take(self, n: int) -> int:
        """Where in `buf` the next n normals are (the rest of the block, then a new one, when it runs out)."""
        i = self._i
        if i + n > self.buf.shape[0]:
            i = self.reserve(n)
        self._i = i + n
        return i

    def reserve(self, n: int) -> int:
        """Where in `buf` the next n normals are, none of them taken yet: a compiled window that may take
        up to n reads them there, then `skip`s what it took. The values come in the same order either way."""
        i = self._i
        while i + n > self.buf.shape[0]:
            self.buf = np.concatenate((self.buf[i:], self._rng.standard_normal(self._block)))
            i = 0
        self._i = i
        return i

    def skip(self, n: int) -> None:
        """Take n normals after `reserve` has made room for them."""
        if not 0 <= n <= self.buf.shape[0] - self._i:
            raise ValueError(f"skip {n} normals: {self.buf.shape[0] - self._i} are reserved")
        self._i += n

    def __call__(self) -> float:
        i = self._i
        if i >= self.buf.shape[0]:
            self.buf = self._rng.standard_normal(self._block)
            i = 0
        self._i = i + 1
        return float(self.buf[i])

    def three(self) -> tuple[float, float, float]:
        i = self.take(3)
        b = self.buf
        return float(b[i]), float(b[i + 1]), float(b[i + 2])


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


def _seeds(seed: SeedLike, n: int) -> list[np.random.SeedSequence]:
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return ss.spawn(n)


def _positive(obj: object, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{type(obj).__name__}.{name} must be positive and finite, got {v}")


def _non_negative(obj: object, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"{type(obj).__name__}.{name} must be >= 0 and finite, got {v}")


# ---------------------------------------------------------------------------------------------- gyros
@dataclass(frozen=True)
class GyroParams:
    """ADXRS150-class rate gyro (one part per axis, all three alike)."""

    null_v: float = 2.50  # output at zero rate, V
    sens_v_per_dps: float = 0.0125  # 12.5 mV per deg/s
    range_dps: float = 150.0  # specified full-scale range, deg/s
    # the rate channel saturates at range x overrange: 180 deg/s is where 12.5 mV/(deg/s) around 2.5 V
    # meets the output swing, so the part reads linearly up to its rails
    overrange: float = 1.2
    swing_lo_v: float = 0.25  # output swing, V
    swing_hi_v: float = 4.75
    noise_dps_rthz: float = 0.05  # rate noise density, deg/s/sqrt(Hz)
    bandwidth_hz: float = 40.0  # first-order output bandwidth (set by the external capacitor), Hz
    bias_sigma_dps: float = 0.5  # spread of the null bias at 25 C between parts, deg/s (1 sigma)
    tempco_dps_per_k: float = 0.05  # bias drift with temperature, deg/s/K
    temp_ref_c: float = 25.0  # reference temperature of bias and temperature output, C
    temp_v_at_ref: float = 2.50  # temperature output at the reference, V
    temp_v_per_k: float = 0.0084  # temperature output slope, V/K
    ambient_c: float = 20.0  # board temperature at power-up, C
    self_heat_k: float = 8.0  # warm-up of the board above ambient, K
    thermal_tau_s: float = 300.0  # warm-up time constant, s

    def __post_init__(self) -> None:
        _positive(self, "sens_v_per_dps", "range_dps", "overrange", "bandwidth_hz", "thermal_tau_s",
                  "temp_v_per_k")
        _non_negative(self, "noise_dps_rthz", "bias_sigma_dps", "swing_lo_v")
        if not self.swing_hi_v > self.swing_lo_v:
            raise ValueError(f"gyro swing needs hi > lo, got {self.swing_lo_v}..{self.swing_hi_v} V")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@njit(cache=True)
def part_temperature(t: float, prm: np.ndarray) -> float:
    """A gyro's temperature t s after power-on, `Gyro.temp_prm` its figures: compiled, so that a window's
    frames (`sim.vehicle`) and a frame at a time share the one formula."""
    if prm[3] != 0.0:  # ideal sensors: ambient throughout
        return prm[0]  # type: ignore[no-any-return]
    return prm[0] - prm[1] * math.expm1(-t / prm[2])  # type: ignore[no-any-return]


class Gyro:
    """Three rate gyros on p, q, r (the plant's state[9:12], rad/s): volts on AN0-AN2, temperature AN3-AN5.

    v = clip(null + sens * LP(clip(rate + bias(T), +-range*overrange)) + sens * noise, swing)."""

    def __init__(self, params: GyroParams | None = None, ideal: bool = False, seed: SeedLike = 0) -> None:
        self.params = p = params or GyroParams()
        self.ideal = ideal
        s_bias, s_noise = _seeds(seed, 2)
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


# -------------------------------------------------------------------------------------- accelerometers
@dataclass(frozen=True)
class AccelParams:
    """ADXL203-class dual-axis accelerometer (part A on body x, y; part B on body z)."""

    supply_v: float = 5.0  # Vs; the output is ratiometric to it, V
    sens_v_per_g_at_5v: float = 1.0  # sensitivity at Vs = 5 V; scales with Vs / 5, V/g
    range_g: float = 1.7  # specified measurement range, g
    # the output saturates at range x overrange: beyond the specified range the data sheet promises
    # nothing, so the model stops there (1.0) rather than extrapolate to the rails
    overrange: float = 1.0
    swing_margin_v: float = 0.05  # the output stays this far inside 0..Vs, V
    noise_ug_rthz: float = 110.0  # noise density, micro-g/sqrt(Hz)
    cx_uf: float = 0.1  # filter capacitor C_X = C_Y; f_3dB = 5 uF / C_X (32 kOhm internal), uF
    offset_sigma_mg: float = 25.0  # zero-g offset spread between axes/parts, mg (1 sigma)
    g_ms2: float = 9.81  # the "g" of the sensitivity: the plant's Table 1 value, so level reads 1 g, m/s^2

    def __post_init__(self) -> None:
        _positive(self, "supply_v", "sens_v_per_g_at_5v", "range_g", "overrange", "cx_uf", "g_ms2")
        _non_negative(self, "swing_margin_v", "noise_ug_rthz", "offset_sigma_mg")

    @property
    def bandwidth_hz(self) -> float:
        return 5.0 / self.cx_uf

    @property
    def zero_g_v(self) -> float:
        return 0.5 * self.supply_v

    @property
    def sens_v_per_g(self) -> float:
        return self.sens_v_per_g_at_5v * self.supply_v / 5.0

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


class Accel:
    """Three accelerometer axes (body x, y, z) from the specific force in m/s^2: volts on AN6-AN8.

    v = clip(Vs/2 + S (LP(clip(f/g + offset, +-range*overrange)) + noise), margin..Vs - margin)."""

    def __init__(self, params: AccelParams | None = None, ideal: bool = False, seed: SeedLike = 0) -> None:
        self.params = p = params or AccelParams()
        self.ideal = ideal
        s_off, s_noise = _seeds(seed, 2)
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


# ------------------------------------------------------------------------------------ battery divider
@dataclass(frozen=True)
class DividerParams:
    """Battery divider into AN9: V_adc = V R2 / (R1 + R2); 20k/10k keeps a full 3S pack (12.6 V) at 4.2 V."""

    r1_ohm: float = 20e3  # top, pack side
    r2_ohm: float = 10e3  # bottom, ground side

    def __post_init__(self) -> None:
        _positive(self, "r1_ohm", "r2_ohm")

    @property
    def ratio(self) -> float:
        return self.r2_ohm / (self.r1_ohm + self.r2_ohm)

    def volts(self, v_batt: float) -> float:
        return v_batt * self.ratio


# ------------------------------------------------------------------------------------------ position fix
@dataclass(frozen=True)
class FixParams:
    """Vision / motion-capture fix of X0, Y0, Z0 and yaw."""

    rate_hz: float = 50.0  # samples per second
    pos_sigma_m: float = 1e-3  # white noise on each position axis, m (1 sigma)
    yaw_sigma_rad: float = 0.005  # white noise on yaw, rad (1 sigma)
    latency_s: float = 0.02  # from the sampling instant to the fix being available, s

    def __post_init__(self) -> None:
        _positive(self, "rate_hz")
        _non_negative(self, "pos_sigma_m", "yaw_sigma_rad", "latency_s")


class Fix(NamedTuple):
    """One position fix, paper frame (m, rad, yaw wrapped into (-pi, pi]). seq counts fixes from 1 (0 is
    free for "no fix yet"), so the receiver knows whether the one it holds is new; t_sample is the sim time
    the truth was sampled. (Immutable and cheap to make: one a fix, 50 a second.)"""

    seq: int
    t_sample: float
    x: float
    y: float
    z: float
    yaw: float


# the fix model's state, in arrays that the Python path and a compiled window share: its schedule (int64),
# its figures, and the fixes in flight (a ring of rows; `latest` is a row of the same layout, seq 0 and
# zeros before the first fix)
FS_N, FS_NEXT, FS_HEAD, FS_LEN = 0, 1, 2, 3  # samples taken, the step of the next, the ring's head and length
FP_STEPS, FP_LATENCY, FP_POS_SIGMA, FP_YAW_SIGMA, FP_DT, FP_IDEAL = 0, 1, 2, 3, 4, 5
FQ_DUE, FQ_SEQ, FQ_T, FQ_X, FQ_Y, FQ_Z, FQ_YAW = 0, 1, 2, 3, 4, 5, 6
N_FQ = 7


@njit(cache=True)
def fix_take(sched: np.ndarray, prm: np.ndarray, queue: np.ndarray, latest: np.ndarray, buf: np.ndarray,
             i: int, k: int, x: float, y: float, z: float, psi: float) -> None:
    """Sample the truth at step k (its noise, if any, the four normals at buf[i]) into the fixes in flight.
    The fixes already due by k arrive first: nobody reads the fix at a step before k any more, so the ring
    holds at most the latency's steps plus one."""
    fix_arrived(sched, queue, latest, k)
    if prm[FP_IDEAL] == 0.0:
        x += prm[FP_POS_SIGMA] * buf[i]
        y += prm[FP_POS_SIGMA] * buf[i + 1]
        z += prm[FP_POS_SIGMA] * buf[i + 2]
        psi += prm[FP_YAW_SIGMA] * buf[i + 3]
    n = sched[FS_N] + 1
    r = queue[(sched[FS_HEAD] + sched[FS_LEN]) % queue.shape[0]]
    r[FQ_DUE] = k + int(prm[FP_LATENCY])
    r[FQ_SEQ] = n
    r[FQ_T] = k * prm[FP_DT]
    r[FQ_X], r[FQ_Y], r[FQ_Z], r[FQ_YAW] = x, y, z, wrap_pi(psi)
    sched[FS_LEN] += 1
    sched[FS_N] = n
    sched[FS_NEXT] = max(k + 1, round(n * prm[FP_STEPS]))  # sample n + 1's step


@njit(cache=True)
def fix_arrived(sched: np.ndarray, queue: np.ndarray, latest: np.ndarray, k: int) -> None:
    """The fixes due by step k out of flight: the newest of them is the latest."""
    cap = queue.shape[0]
    while sched[FS_LEN] > 0 and queue[sched[FS_HEAD], FQ_DUE] <= k:
        latest[:] = queue[sched[FS_HEAD]]
        sched[FS_HEAD] = (sched[FS_HEAD] + 1) % cap
        sched[FS_LEN] -= 1


class PositionFix:
    """Samples the truth on the physics-step grid at `rate_hz` and delivers each fix `latency_s` later.

    Sample n is taken at step round(n / (rate dt)) from t = 0; ideal mode: no noise, no latency. The state
    is in arrays (`sched`, `queue`, `latest`) so that `Vehicle.frames` runs the same rules (`fix_take`,
    `fix_arrived`) inside its compiled window."""

    def __init__(self, params: FixParams | None, ideal: bool, dt: float, seed: SeedLike = 0) -> None:
        self.params = p = params or FixParams()
        self.ideal = ideal
        self.dt = dt
        latency = 0 if ideal else round(p.latency_s / dt)
        self.prm = np.array([1.0 / (p.rate_hz * dt), latency, p.pos_sigma_m, p.yaw_sigma_rad, dt,
                             1.0 if ideal else 0.0])
        self.noise = NormalStream(_seeds(seed, 1)[0])
        self.sched = np.zeros(4, dtype=np.int64)
        self.queue = np.zeros((latency + 2, N_FQ))
        self.latest_row = np.zeros(N_FQ)
        self._latest: Fix | None = None  # `latest_row` as a Fix, made when its seq changes

    @property
    def next_step(self) -> int:
        """The step of the next sample (the vehicle takes it when its clock reaches it)."""
        return int(self.sched[FS_NEXT])

    def take(self, k: int, x: float, y: float, z: float, psi: float) -> None:
        """Sample the truth at step k (the vehicle calls this when k reaches next_step)."""
        i = 0 if self.ideal else self.noise.take(4)  # the next four normals, in order
        fix_take(self.sched, self.prm, self.queue, self.latest_row, self.noise.buf, i, k, x, y, z, psi)

    def latest(self, k: int) -> Fix | None:
        """The newest fix available at step k, or None before the first arrives."""
        fix_arrived(self.sched, self.queue, self.latest_row, k)
        r = self.latest_row
        if r[FQ_SEQ] == 0.0:
            return None
        if self._latest is None or self._latest.seq != r[FQ_SEQ]:
            self._latest = Fix(int(r[FQ_SEQ]), *r[FQ_T:].tolist())
        return self._latest


# ------------------------------------------------------------------------------------------- grouping
@dataclass(frozen=True)
class SensorParams:
    """All sensor figures, and the mode: "real" (noise, biases, offsets, filters, warm-up, latency) or
    "ideal" (the paper's perfect measurements, see the module docstring)."""

    gyro: GyroParams = field(default_factory=GyroParams)
    accel: AccelParams = field(default_factory=AccelParams)
    divider: DividerParams = field(default_factory=DividerParams)
    fix: FixParams = field(default_factory=FixParams)
    mode: Literal["real", "ideal"] = "real"
    # the time since a "previous" sample that the very first ADC sample assumes (noise bandwidth): the
    # 200 Hz harness frame, s
    first_sample_dt_s: float = 0.005

    def __post_init__(self) -> None:
        if self.mode not in ("real", "ideal"):
            raise ValueError(f"sensor mode must be 'real' or 'ideal', not {self.mode!r}")
        _positive(self, "first_sample_dt_s")

    @classmethod
    def ideal(cls, **kwargs: object) -> SensorParams:
        """Ideal sensors (other figures as given or default)."""
        return cls(mode="ideal", **kwargs)  # type: ignore[arg-type]

    @property
    def is_ideal(self) -> bool:
        return self.mode == "ideal"

    def noise_scaled(self, k: float) -> SensorParams:
        """Every noise figure times k: the gyros' and accelerometers' densities and the fix's sigmas (the
        parts' biases, offsets and drifts stay as they are)."""
        if not (k >= 0.0 and math.isfinite(k)):
            raise ValueError(f"the noise scale must be a finite number >= 0, got {k}")
        g, a, f = self.gyro, self.accel, self.fix
        return replace(self, gyro=replace(g, noise_dps_rthz=g.noise_dps_rthz * k),
                       accel=replace(a, noise_ug_rthz=a.noise_ug_rthz * k),
                       fix=replace(f, pos_sigma_m=f.pos_sigma_m * k, yaw_sigma_rad=f.yaw_sigma_rad * k))

    def to_dict(self) -> dict[str, object]:
        return asdict(self)
