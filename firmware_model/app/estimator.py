"""State estimation in the firmware, in fixed point, at the 50 Hz tick from the oversampled ATD.

- Gyros: the ATD samples four times per tick; the sum of four 10-bit codes is a 12-bit reading. At boot,
  with the aircraft held still, the firmware averages the gyro and temperature channels: the gyro nulls
  and the temperature at calibration. In flight the null follows the temperature channel with the
  part's nominal temperature coefficient.
- Roll and pitch at boot: the accelerometers' tilt at rest. In flight the accelerometers cannot give the
  tilt: the paper's airframe has no force but thrust along body z (no drag, the disturbance acts on Z0 and
  the angles), so the x and y channels read their zero-g offsets only. The firmware learns those offsets
  there (`accel_bias_tau_s`), and takes the tilt from the position fix: the position filter's
  acceleration-bias state is, in the heading frame, g times the tilt error. Roll and pitch integrate the
  gyros and are corrected by it (`tau_tilt_s`) with an integral that learns the gyro nulls the boot
  calibration missed (`tau_gbias_s`): a Mahony-style PI correction with the fix as the reference, as
  ArduPilot's DCM corrects its drift with GPS velocity. Before the first fix it takes the
  accelerometers' tilt; after a fix is lost, the gyros alone, and the position filter dead reckons on
  its averaged bias.
- Yaw: the yaw-rate gyro integrated, pulled gently to the position fix's yaw when it has one.
- A failed gyro (the monitor, `firmware_model.app.failsafe`, says which) is not read: its rate comes from the
  airframe model, the angular acceleration the rotor speeds the mixer commanded give (the paper's (44)-(46)
  with Table 1's figures), plus a disturbance state, corrected by the fix. Roll and pitch see the fix
  through the position: the heading-frame acceleration is g times the tilt, so position, velocity, tilt,
  rate and disturbance are a chain of integrators observed from the position (five poles at `model_w`).
  Yaw sees the fix's yaw directly (three poles at `model_w_yaw`). Failed accelerometers are replaced by the
  thrust the rotor speeds give, along body z (in flight the only force they would read).
- Position and velocity: a third-order complementary filter per axis (triple pole at `fix_hz`): the world
  acceleration from the accelerometers rotated by the attitude estimate, minus g and an acceleration bias
  that the fix residual integrates; the fix is compared with the estimate of `fix_latency_s` ago.
Everything is in G (Q15.16) inside, except the slow states (roll, pitch, the offsets, the biases) in the
fine format Q7.24, whose per-tick increments are below one LSB of G; the outputs are the controller's
measurement formats.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

from firmware_model.app.fxmath import G_FRAC, G_ONE, const, gasin, gcos, gdiv, gmul, gsin, gsqrt, gwrap, scale
from firmware_model.app.qformats import MEAS_FRAC
from firmware_model.chip.cpu import OP_ADD, OP_LOAD, OP_SHIFT, add32, charge, div32, emul, shift_round
from harness.frames import AN_ACCEL, AN_BATTERY, AN_GYRO, AN_TEMP

GRAVITY = 9.81
HIST = 16  # ticks of position history for the latency compensation (0.32 s at 50 Hz)


@dataclass(frozen=True)
class EstimatorParams:
    """The estimator's knowledge of its sensors (data-sheet nominal figures) and its filter settings."""

    adc_vref: float = 5.0  # V, VRH - VRL (the sensors are ratiometric to it)
    gyro_mv_per_dps: float = 12.5  # ADXRS150 nominal sensitivity
    gyro_tempco_dps_per_k: float = 0.05  # nominal null drift with temperature
    temp_mv_per_k: float = 8.4  # gyro temperature output slope
    accel_v_per_g: float = 1.0  # ADXL203 at 5 V, ratiometric
    battery_divider: float = 3.0  # V_batt / V_pin: R1 20k over R2 10k
    tau_att_s: float = 2.0  # complementary filter time constant
    yaw_gain: float = 0.02  # fraction of the fix's yaw error taken per fix (per tick if the tick is slower)
    fix_hz: float = 1.0  # the position filter's triple pole
    tau_tilt_s: float = 1.0  # in flight: time constant of the fix-aided roll and pitch correction
    tau_gbias_s: float = 2.0  # its integral: the roll and pitch gyro nulls (critically damped at 2 x tilt)
    fix_latency_s: float = 0.02  # age of a position fix when it arrives
    fix_rate_hz: float = 50.0  # how often the position system sends a fix
    fix_sigma_m: float = 1e-3  # its specified noise, 1 sigma per axis: the accuracy GPS_RAW_INT reports
    fix_gps: bool = True  # FIX_TYPE: it is a GPS-like receiver (else vision / motion capture), as reported
    calib_s: float = 2.0  # boot calibration time, aircraft held still
    accel_bias_tau_s: float = 5.0  # in flight: time constant of the x and y zero-g offset learning
    bias_avg_s: float = 2.0  # the acceleration bias's average, dead reckoned on without a fix
    # the airframe model that stands in for a failed gyro or accelerometer: the nominal figures the
    # firmware is built with (the paper's Table 1), and the poles of its fix-aided observers
    thrust_factor: float = 3.13e-5  # b, N s^2
    drag_factor: float = 7.5e-7  # d, N m s^2
    arm_m: float = 0.232  # L, m
    inertia: tuple[float, float, float] = (6.228e-3, 6.225e-3, 1.121e-2)  # Jx, Jy, Jz, kg m^2
    mass_kg: float = 0.52
    model_w: float = 8.0  # rad/s: the roll and pitch observer's quintuple pole
    model_w_yaw: float = 8.0  # rad/s: the yaw observer's triple pole

    def __post_init__(self) -> None:
        for name in ("thrust_factor", "drag_factor", "arm_m", "mass_kg", "model_w", "model_w_yaw",
                     "bias_avg_s", "fix_rate_hz"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"estimator {name} must be positive, got {v}")
        if not (self.fix_sigma_m >= 0 and math.isfinite(self.fix_sigma_m)):
            raise ValueError(f"estimator fix_sigma_m must be >= 0, got {self.fix_sigma_m}")
        if len(self.inertia) != 3 or not all(j > 0 and math.isfinite(j) for j in self.inertia):
            raise ValueError(f"estimator inertia must be three positive moments, got {self.inertia}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# ---- the constants vector
(E_KG, E_KT, E_KA, E_KB, E_KATT, E_KYAW, E_KX, E_KV, E_DT, E_GRAV, E_LAT, E_HALF_DT2, E_KOFF, E_KBETA,
 E_KTILT, E_KGB, E_KDT) = (0, 2, 4, 6, 8, 10, 12, 14, 16, 17, 18, 19, 20, 22, 24, 26, 28)
E_KM = 30  # the airframe model: roll, pitch, yaw angular acceleration and thrust acceleration per W^2
E_ML = E_KM + 8  # the roll and pitch observer's five gains, the last three over g
E_MY = E_ML + 10  # the yaw observer's three gains
E_KBAVG = E_MY + 6  # the acceleration bias's average, per fix
E_NSETTLE = E_KBAVG + 2  # fixes the position filter takes to settle: the average follows its bias after
N_ECONSTS = E_NSETTLE + 1
# ---- the state vector (G unless noted). The slow states are in the fine format Q7.24 (G << FINE): their
# increments per tick (a tilt correction of 5e-6 rad, a gyro null step of 1e-6 rad/s) are below one LSB of G
FINE = 8
S_PHI, S_THETA, S_PSI, S_X, S_Y, S_Z, S_VX, S_VY, S_VZ = range(9)  # roll and pitch: fine
S_BIAS, S_T0, S_HEAD, S_HIST = 9, 12, 15, 16  # gyro nulls and temperatures at calibration: Q.8 counts
S_AOFF = S_HIST + 3 * HIST  # the x and y accelerometers' zero-g offsets learnt in flight (fine, m/s^2)
S_BETA = S_AOFF + 2  # the position filter's world acceleration bias, x y z (fine, m/s^2)
S_FIXOK = S_BETA + 3  # the position fixes taken, counted up to E_NSETTLE (0: none yet)
S_GB = S_FIXOK + 1  # roll and pitch gyro null corrections learnt in flight (fine, rad/s)
# the airframe model's observers, run only while a gyro has failed: position and velocity (x, y), the
# rates and disturbances (roll, pitch, yaw; rad/s and rad/s^2), the position history, and 1 once started
S_MP = S_GB + 2
S_MV = S_MP + 2
S_MR = S_MV + 2
S_MD = S_MR + 3
S_MH = S_MD + 3
S_MON = S_MH + 2 * HIST
# the position filter's acceleration bias averaged over `bias_avg_s` (fine, m/s^2): without a fix it stands
# in for the bias, whose last value carries the fix's noise (1 sigma 0.007 m/s^2, 0.7 m in 12 s). It starts
# from the boot calibration's (z: the accelerometers' 1 g at rest) and follows the bias once the filter
# has settled, so a fix lost right after takeoff dead reckons on a bias that is not the filter's transient
S_BAVG = S_MON + 1
N_STATE = S_BAVG + 3
# which parts have failed: the bits of the `failed` argument
FAILED_GYRO = (1, 2, 4)  # roll, pitch, yaw
FAILED_ACCEL = 8
FAILED_FIX = 16  # the position fix is lost: what the filter last learnt from it is no new evidence


@njit(cache=True)
def _thrust_code(wq6: np.ndarray, k_per_mass: float, v_per_g: float, vref: float) -> float:
    """`Estimator.thrust_code`: the sum of the squared speeds in order, then the scale, in float64."""
    w2 = 0.0
    for w in wq6:
        x = w / 64.0
        w2 += x * x
    f = k_per_mass * w2
    return (0.5 + f / GRAVITY * v_per_g / vref) * 1024


@njit(cache=True)
def _tilt(fx: int, fy: int, fz: int, ctr: np.ndarray) -> tuple[int, int]:
    """Roll and pitch from the specific force at rest: f = g (sin th, -sin ph cos th, cos ph cos th)."""
    nyz = gsqrt(add32(gmul(fy, fy, ctr), gmul(fz, fz, ctr), ctr), ctr)
    n = gsqrt(add32(gmul(nyz, nyz, ctr), gmul(fx, fx, ctr), ctr), ctr)
    if n == 0 or nyz == 0:
        return 0, 0
    th = gasin(gdiv(fx, n, ctr), ctr)
    ph = gasin(gdiv(-fy, nyz, ctr), ctr)
    return ph, th


@njit(cache=True)
def _squares(wq6: np.ndarray, ctr: np.ndarray) -> np.ndarray:
    """The rotor speeds squared, W^2 in Q.8 from W in Q9.6."""
    sq = np.zeros(4, dtype=np.int64)
    for i in range(4):
        sq[i] = shift_round(emul(wq6[i], wq6[i], ctr), 4, ctr)
    return sq


@njit(cache=True)
def _model(st: np.ndarray, E: np.ndarray, failed: int, sq: np.ndarray, rates: np.ndarray, fix: np.ndarray,
           new_fix: bool, ctr: np.ndarray) -> None:
    """One tick of the airframe model's observers, for the failed gyros: their rates into `rates`, their
    angles (roll and pitch in the fine format, yaw in G) into the state, corrected by a new fix."""
    dt = E[E_DT]
    # the angular accelerations the commanded rotor speeds give: (44)-(46)
    u = (add32(sq[3], -sq[1], ctr), add32(sq[2], -sq[0], ctr),
         add32(add32(sq[0], -sq[1], ctr), add32(sq[2], -sq[3], ctr), ctr))
    acc = np.zeros(3, dtype=np.int64)
    for i in range(3):
        if failed & FAILED_GYRO[i]:
            acc[i] = scale(u[i], E[E_KM + 2 * i], E[E_KM + 2 * i + 1] + 8 - G_FRAC, ctr)
    if st[S_MON] == 0:  # started: from the position filter, the rates of the gyros that still work, no
        # disturbance (what the controller commands then is no measure of it: a railed gyro's first
        # samples, before the monitor saw a whole tick of them, have just driven it)
        for ax in range(2):
            st[S_MP + ax], st[S_MV + ax] = st[S_X + ax], st[S_VX + ax]
            for k in range(HIST):
                st[S_MH + ax * HIST + k] = st[S_X + ax]
        for i in range(3):
            st[S_MR + i] = 0 if failed & FAILED_GYRO[i] else rates[i]
            st[S_MD + i] = 0
        st[S_MON] = 1
    # position and velocity (x, y): the heading-frame acceleration g (-theta, phi), turned by the yaw
    ph, th = shift_round(st[S_PHI], FINE, ctr), shift_round(st[S_THETA], FINE, ctr)
    cps, sps = gcos(st[S_PSI], ctr), gsin(st[S_PSI], ctr)
    ahx, ahy = -gmul(E[E_GRAV], th, ctr), gmul(E[E_GRAV], ph, ctr)
    aw = (add32(gmul(cps, ahx, ctr), -gmul(sps, ahy, ctr), ctr),
          add32(gmul(sps, ahx, ctr), gmul(cps, ahy, ctr), ctr))
    for ax in range(2):
        p, v = S_MP + ax, S_MV + ax
        st[p] = add32(add32(st[p], gmul(st[v], dt, ctr), ctr), gmul(aw[ax], E[E_HALF_DT2], ctr), ctr)
        st[v] = add32(st[v], gmul(aw[ax], dt, ctr), ctr)
        st[S_MH + ax * HIST + st[S_HEAD]] = st[p]
    # the failed axes: that acceleration plus the disturbance
    for i in range(3):
        if failed & FAILED_GYRO[i]:
            a = add32(acc[i], st[S_MD + i], ctr)
            w = st[S_MR + i]
            half = gmul(a, E[E_HALF_DT2], ctr)
            if i < 2:
                inc = add32(scale(w, E[E_KDT], E[E_KDT + 1] - FINE, ctr), half << FINE, ctr)
                charge(ctr, OP_SHIFT, FINE)
                st[S_PHI + i] = add32(st[S_PHI + i], inc, ctr)
            else:
                st[S_PSI] = gwrap(add32(st[S_PSI], add32(gmul(w, dt, ctr), half, ctr), ctr))
            st[S_MR + i] = add32(w, gmul(a, dt, ctr), ctr)
    if new_fix:
        if failed & (FAILED_GYRO[0] | FAILED_GYRO[1]):
            r = np.zeros(2, dtype=np.int64)
            for ax in range(2):
                base = S_MH + ax * HIST
                r[ax] = add32(fix[ax], -st[base + (st[S_HEAD] - E[E_LAT]) % HIST], ctr)
                dp = scale(r[ax], E[E_ML], E[E_ML + 1], ctr)
                st[S_MP + ax] = add32(st[S_MP + ax], dp, ctr)
                st[S_MV + ax] = add32(st[S_MV + ax], scale(r[ax], E[E_ML + 2], E[E_ML + 3], ctr), ctr)
                for k in range(HIST):
                    st[base + k] = add32(st[base + k], dp, ctr)
            # in the heading frame the y residual is roll's, the x residual minus pitch's
            rh = (add32(gmul(cps, r[0], ctr), gmul(sps, r[1], ctr), ctr),
                  add32(gmul(cps, r[1], ctr), -gmul(sps, r[0], ctr), ctr))
            for i in range(2):
                if failed & FAILED_GYRO[i]:
                    ra = rh[1] if i == 0 else -rh[0]
                    st[S_PHI + i] = add32(st[S_PHI + i], scale(ra, E[E_ML + 4], E[E_ML + 5] - FINE, ctr), ctr)
                    st[S_MR + i] = add32(st[S_MR + i], scale(ra, E[E_ML + 6], E[E_ML + 7], ctr), ctr)
                    st[S_MD + i] = add32(st[S_MD + i], scale(ra, E[E_ML + 8], E[E_ML + 9], ctr), ctr)
        if failed & FAILED_GYRO[2]:
            e = gwrap(add32(fix[3], -st[S_PSI], ctr))
            st[S_PSI] = gwrap(add32(st[S_PSI], scale(e, E[E_MY], E[E_MY + 1], ctr), ctr))
            st[S_MR + 2] = add32(st[S_MR + 2], scale(e, E[E_MY + 2], E[E_MY + 3], ctr), ctr)
            st[S_MD + 2] = add32(st[S_MD + 2], scale(e, E[E_MY + 4], E[E_MY + 5], ctr), ctr)
    for i in range(3):
        if failed & FAILED_GYRO[i]:
            rates[i] = st[S_MR + i]


@njit(cache=True)
def _battery(batt4: int, E: np.ndarray, ctr: np.ndarray) -> int:
    """Battery volts in Q5.10 from a four-sample sum of AN9."""
    return scale(batt4, E[E_KB], E[E_KB + 1] - 10, ctr)


@njit(cache=True)
def _tick(st: np.ndarray, E: np.ndarray, sums: np.ndarray, fix: np.ndarray, new_fix: bool, wq6: np.ndarray,
          out: np.ndarray, ctr: np.ndarray) -> int:
    """`Estimator.battery` then `update` with no part failed, on the ATD's sums of AN0..AN9; the battery."""
    vq10 = _battery(sums[AN_BATTERY], E, ctr)
    _update(st, E, sums[AN_GYRO:AN_GYRO + 3], sums[AN_TEMP:AN_TEMP + 3], sums[AN_ACCEL:AN_ACCEL + 3], fix,
            new_fix, 0, wq6, out, ctr)
    return vq10


@njit(cache=True)
def _update(
    st: np.ndarray, E: np.ndarray, gyro4: np.ndarray, temp4: np.ndarray, acc4: np.ndarray,
    fix: np.ndarray, new_fix: bool, failed: int, wq6: np.ndarray, out: np.ndarray, ctr: np.ndarray,
) -> None:
    """One tick: sums of four ATD codes in, the measurement (controller formats) out. `failed` has the
    FAILED_* bits of the parts not to read; `wq6` the rotor speeds the mixer last commanded (Q9.6)."""
    rates = np.zeros(3, dtype=np.int64)
    for i in range(3):
        dtq8 = add32(temp4[i] << 8, -st[S_T0 + i], ctr)
        null = add32(st[S_BIAS + i], scale(dtq8, E[E_KT], E[E_KT + 1], ctr), ctr)
        rates[i] = scale(add32(gyro4[i] << 8, -null, ctr), E[E_KG], E[E_KG + 1] + 8 - G_FRAC, ctr)
    rates[0] = add32(rates[0], -shift_round(st[S_GB], FINE, ctr), ctr)
    rates[1] = add32(rates[1], -shift_round(st[S_GB + 1], FINE, ctr), ctr)
    f = np.zeros(3, dtype=np.int64)
    sq = _squares(wq6, ctr) if failed & (FAILED_ACCEL | 7) else np.zeros(4, dtype=np.int64)
    if failed & FAILED_ACCEL:  # the thrust the rotor speeds give, along body z
        f[2] = scale(add32(add32(sq[0], sq[1], ctr), add32(sq[2], sq[3], ctr), ctr), E[E_KM + 6],
                     E[E_KM + 7] + 8 - G_FRAC, ctr)
    else:
        for i in range(3):
            f[i] = scale(add32(acc4[i] << 8, -(2048 << 8), ctr), E[E_KA], E[E_KA + 1] + 8 - G_FRAC, ctr)
        # in flight the airframe's only force is thrust along body z: the x and y channels read their offsets
        for i in range(2):
            o = S_AOFF + i
            st[o] = add32(st[o], scale(add32(f[i] << FINE, -st[o], ctr), E[E_KOFF], E[E_KOFF + 1], ctr), ctr)
            f[i] = add32(f[i], -shift_round(st[o], FINE, ctr), ctr)
    if failed & (FAILED_GYRO[0] | FAILED_GYRO[1] | FAILED_GYRO[2]):
        _model(st, E, failed, sq, rates, fix, new_fix, ctr)
    dt = E[E_DT]
    # attitude: integrate the gyros (into the fine format), then correct roll and pitch (a failed gyro's
    # axis the model has moved and corrected)
    ph, th = st[S_PHI], st[S_THETA]
    if not failed & FAILED_GYRO[0]:
        ph = add32(ph, scale(rates[0], E[E_KDT], E[E_KDT + 1] - FINE, ctr), ctr)
    if not failed & FAILED_GYRO[1]:
        th = add32(th, scale(rates[1], E[E_KDT], E[E_KDT + 1] - FINE, ctr), ctr)
    if st[S_FIXOK] and not failed & FAILED_FIX:
        # fix-aided: the position filter's acceleration bias is the tilt error seen from the fix. World
        # (a_x, a_y) = g Rz(psi) (-theta, phi), so in the heading frame b = Rz(-psi) beta gives
        # the errors d_phi = b_y / g, d_theta = -b_x / g.
        cps, sps = gcos(st[S_PSI], ctr), gsin(st[S_PSI], ctr)
        bx = add32(gmul(cps, st[S_BETA], ctr), gmul(sps, st[S_BETA + 1], ctr), ctr)
        by = add32(gmul(cps, st[S_BETA + 1], ctr), -gmul(sps, st[S_BETA], ctr), ctr)
        # each with its integral: an error that persists is a gyro null the boot calibration missed
        if not failed & FAILED_GYRO[0]:
            ph = add32(ph, -scale(by, E[E_KTILT], E[E_KTILT + 1], ctr), ctr)
            st[S_GB] = add32(st[S_GB], scale(by, E[E_KGB], E[E_KGB + 1], ctr), ctr)
        if not failed & FAILED_GYRO[1]:
            th = add32(th, scale(bx, E[E_KTILT], E[E_KTILT + 1], ctr), ctr)
            st[S_GB + 1] = add32(st[S_GB + 1], -scale(bx, E[E_KGB], E[E_KGB + 1], ctr), ctr)
    elif not st[S_FIXOK]:  # no fix yet: the accelerometers' tilt, right while not accelerating
        # (a fix lost since: the tilt on the gyros alone; a correction frozen would keep turning it)
        ph_a, th_a = _tilt(f[0], f[1], f[2], ctr)
        ph = add32(ph, scale(add32(ph_a << FINE, -ph, ctr), E[E_KATT], E[E_KATT + 1], ctr), ctr)
        th = add32(th, scale(add32(th_a << FINE, -th, ctr), E[E_KATT], E[E_KATT + 1], ctr), ctr)
    st[S_PHI], st[S_THETA] = ph, th
    phi, theta = shift_round(ph, FINE, ctr), shift_round(th, FINE, ctr)
    if not failed & FAILED_GYRO[2]:
        st[S_PSI] = gwrap(add32(st[S_PSI], gmul(rates[2], dt, ctr), ctr))
    # world acceleration: R f - g e3, R = Rz(psi) Ry(-theta) Rx(-phi)
    cph, sph = gcos(phi, ctr), gsin(phi, ctr)
    cth, sth = gcos(theta, ctr), gsin(theta, ctr)
    cps, sps = gcos(st[S_PSI], ctr), gsin(st[S_PSI], ctr)
    # Rx(-phi) f
    y1 = add32(gmul(cph, f[1], ctr), gmul(sph, f[2], ctr), ctr)
    z1 = add32(-gmul(sph, f[1], ctr), gmul(cph, f[2], ctr), ctr)
    # Ry(-theta)
    x2 = add32(gmul(cth, f[0], ctr), -gmul(sth, z1, ctr), ctr)
    z2 = add32(gmul(sth, f[0], ctr), gmul(cth, z1, ctr), ctr)
    # Rz(psi)
    acc = np.zeros(3, dtype=np.int64)
    acc[0] = add32(gmul(cps, x2, ctr), -gmul(sps, y1, ctr), ctr)
    acc[1] = add32(gmul(sps, x2, ctr), gmul(cps, y1, ctr), ctr)
    acc[2] = add32(z2, -E[E_GRAV], ctr)
    # position: predict, keep history, correct with the (delayed) fix
    bias = S_BAVG if failed & FAILED_FIX else S_BETA
    for ax in range(3):
        p, v = S_X + ax, S_VX + ax
        a = add32(acc[ax], -shift_round(st[bias + ax], FINE, ctr), ctr)
        st[p] = add32(add32(st[p], gmul(st[v], dt, ctr), ctr), gmul(a, E[E_HALF_DT2], ctr), ctr)
        st[v] = add32(st[v], gmul(a, dt, ctr), ctr)
        st[S_HIST + ax * HIST + st[S_HEAD]] = st[p]
    lat = E[E_LAT]
    if new_fix:
        for ax in range(3):
            p, v = S_X + ax, S_VX + ax
            base = S_HIST + ax * HIST
            old = st[base + (st[S_HEAD] - lat) % HIST]
            r = add32(fix[ax], -old, ctr)
            dp = scale(r, E[E_KX], E[E_KX + 1], ctr)
            st[p] = add32(st[p], dp, ctr)
            st[v] = add32(st[v], scale(r, E[E_KV], E[E_KV + 1], ctr), ctr)
            st[S_BETA + ax] = add32(st[S_BETA + ax], -scale(r, E[E_KBETA], E[E_KBETA + 1] - FINE, ctr), ctr)
            if st[S_FIXOK] >= E[E_NSETTLE]:
                db = add32(st[S_BETA + ax], -st[S_BAVG + ax], ctr)
                st[S_BAVG + ax] = add32(st[S_BAVG + ax], scale(db, E[E_KBAVG], E[E_KBAVG + 1], ctr), ctr)
            for k in range(HIST):
                st[base + k] = add32(st[base + k], dp, ctr)
        if not failed & FAILED_GYRO[2]:
            dpsi = gwrap(add32(fix[3], -st[S_PSI], ctr))
            st[S_PSI] = gwrap(add32(st[S_PSI], scale(dpsi, E[E_KYAW], E[E_KYAW + 1], ctr), ctr))
        if st[S_FIXOK] < E[E_NSETTLE]:
            st[S_FIXOK] = add32(st[S_FIXOK], 1, ctr)
    st[S_HEAD] = (st[S_HEAD] + 1) % HIST
    charge(ctr, OP_LOAD, 12)
    # outputs in the controller's formats, in autopilot.law.MEASURED's order
    vals = (st[S_X], st[S_Y], st[S_Z], st[S_VX], st[S_VY], st[S_VZ], phi, theta, st[S_PSI],
            rates[0], rates[1], rates[2])
    for i in range(12):
        sh = G_FRAC - MEAS_FRAC[i]
        out[i] = shift_round(vals[i], sh, ctr) if sh > 0 else vals[i]


class Estimator:
    """The firmware's estimator: `calibrate` while held still at boot, then `update` every tick."""

    def __init__(self, params: EstimatorParams, f_tick: float, ctr: np.ndarray) -> None:
        self.p = params
        self.ctr = ctr
        dt = 1.0 / f_tick
        # a fix corrects the filters once a tick that brings one: at the slower of the tick's and the fix's
        # rates, so each correction's gains are for that interval (50 Hz both: the tick's)
        dt_fix = max(dt, 1.0 / params.fix_rate_hz)
        lsb_mv = params.adc_vref / 1024 * 1000
        E = np.zeros(N_ECONSTS, dtype=np.int64)
        # rad/s per count of a four-sample sum; gyro counts per temperature count; m/s^2 per count
        E[E_KG], E[E_KG + 1] = const(lsb_mv / params.gyro_mv_per_dps * math.pi / 180 / 4)
        E[E_KT], E[E_KT + 1] = const(params.gyro_tempco_dps_per_k * params.gyro_mv_per_dps
                                     / params.temp_mv_per_k)
        E[E_KA], E[E_KA + 1] = const(lsb_mv / 1000 / params.accel_v_per_g * GRAVITY / 4)
        E[E_KB], E[E_KB + 1] = const(params.adc_vref / 1024 / 4 * params.battery_divider)
        E[E_KATT], E[E_KATT + 1] = const(dt / params.tau_att_s)
        E[E_KYAW], E[E_KYAW + 1] = const(params.yaw_gain * (dt_fix * params.fix_rate_hz))  # per fix
        E[E_KOFF], E[E_KOFF + 1] = const(dt / params.accel_bias_tau_s)
        E[E_KBAVG], E[E_KBAVG + 1] = const(dt_fix / params.bias_avg_s)  # once a fix
        E[E_NSETTLE] = round(2.0 / params.fix_hz / dt_fix)  # its triple pole settles in about 1.1 / fix_hz
        w = 2 * math.pi * params.fix_hz
        E[E_KX], E[E_KX + 1] = const(3 * w * dt_fix)  # (s + w)^3: position, velocity, acceleration bias
        E[E_KV], E[E_KV + 1] = const(3 * w * w * dt_fix)
        E[E_KBETA], E[E_KBETA + 1] = const(w ** 3 * dt_fix)
        E[E_KTILT], E[E_KTILT + 1] = const(dt / (params.tau_tilt_s * GRAVITY))
        E[E_KGB], E[E_KGB + 1] = const(dt / (params.tau_gbias_s ** 2 * GRAVITY))
        E[E_KDT], E[E_KDT + 1] = const(dt)
        jx, jy, jz = params.inertia
        b, arm = params.thrust_factor, params.arm_m
        for i, k in enumerate((arm * b / jx, arm * b / jy, params.drag_factor / jz, b / params.mass_kg)):
            E[E_KM + 2 * i], E[E_KM + 2 * i + 1] = const(k)  # (44)-(46) and (37): per W^2
        w = params.model_w  # (s + w)^5 on position, velocity, tilt, rate, disturbance
        gains = (5 * w, 10 * w ** 2, 10 * w ** 3 / GRAVITY, 5 * w ** 4 / GRAVITY, w ** 5 / GRAVITY)
        for i, k in enumerate(gains):  # the observers' corrections come with the fix too
            E[E_ML + 2 * i], E[E_ML + 2 * i + 1] = const(k * dt_fix)
        w = params.model_w_yaw  # (s + w)^3 on yaw, its rate, its disturbance
        for i, k in enumerate((3 * w, 3 * w ** 2, w ** 3)):
            E[E_MY + 2 * i], E[E_MY + 2 * i + 1] = const(k * dt_fix)
        g = 1 << G_FRAC
        E[E_DT] = round(dt * g)
        E[E_GRAV] = round(GRAVITY * g)
        E[E_HALF_DT2] = round(0.5 * dt * dt * g)
        lat = round(params.fix_latency_s * f_tick)
        if not (0 <= lat < HIST):
            raise ValueError(f"a fix latency of {params.fix_latency_s:g} s is {lat} ticks at {f_tick:g} Hz, "
                             f"beyond the estimator's {HIST}-tick position history")
        E[E_LAT] = lat
        self.E = E
        self.st = np.zeros(N_STATE, dtype=np.int64)
        self.out = np.zeros(12, dtype=np.int64)
        self._cal: list[np.ndarray] = []
        self._no_rotors = np.zeros(4, dtype=np.int64)
        self.calibrated = False
        self.vbatt_q10 = 0

    def calibrate(self, gyro4: np.ndarray, temp4: np.ndarray, acc4: np.ndarray) -> None:
        """Accumulate one tick of readings while the aircraft is held still."""
        self._cal.append(np.concatenate([gyro4, temp4, acc4]))
        charge(self.ctr, OP_ADD, 18)

    def finish_calibration(self, fix: np.ndarray | None) -> None:
        """Gyro nulls and calibration temperature from the average; attitude from the tilt at rest."""
        if not self._cal:
            raise ValueError("no calibration samples: the boot calibration needs at least one tick")
        tot = np.sum(np.array(self._cal, dtype=np.int64), axis=0)
        n = len(self._cal)
        ctr = self.ctr
        for i in range(3):
            self.st[S_BIAS + i] = div32(int(tot[i]) << 8, n, ctr)
            self.st[S_T0 + i] = div32(int(tot[3 + i]) << 8, n, ctr)
        acc = [scale(add32(div32(int(tot[6 + i]) << 8, n, ctr), -(2048 << 8), ctr), int(self.E[E_KA]),
                     int(self.E[E_KA + 1]) + 8 - G_FRAC, ctr) for i in range(3)]
        ph, th = _tilt(acc[0], acc[1], acc[2], ctr)
        self.st[S_PHI], self.st[S_THETA] = ph << FINE, th << FINE
        sq = add32(add32(gmul(acc[0], acc[0], ctr), gmul(acc[1], acc[1], ctr), ctr),
                   gmul(acc[2], acc[2], ctr), ctr)
        self.st[S_BAVG + 2] = add32(gsqrt(sq, ctr), -int(self.E[E_GRAV]), ctr) << FINE  # |f| - g at rest
        if fix is not None:
            self.st[S_X], self.st[S_Y], self.st[S_Z], self.st[S_PSI] = fix
            for ax in range(3):
                self.st[S_HIST + ax * HIST: S_HIST + (ax + 1) * HIST] = fix[ax]
        self.calibrated = True
        self._cal = []

    def update(self, gyro4: np.ndarray, temp4: np.ndarray, acc4: np.ndarray, fix: np.ndarray,
               new_fix: bool, failed: int = 0, wq6: np.ndarray | None = None) -> np.ndarray:
        """One tick. `failed`: the FAILED_* bits of the parts the monitor has found failed, which are not
        read (the airframe model, driven by `wq6`, the rotor speeds commanded last tick, stands in)."""
        if not 0 <= failed <= FAILED_FIX | FAILED_ACCEL | 7:
            raise ValueError("failed parts are bits 1 2 4 (gyros), 8 (accelerometers) and 16 (the fix), "
                             f"got {failed}")
        w = self._no_rotors if wq6 is None else wq6
        _update(self.st, self.E, gyro4, temp4, acc4, fix, new_fix, failed, w, self.out, self.ctr)
        return self.out

    def thrust_code(self, wq6: np.ndarray) -> float:
        """The z accelerometer's ATD code that the thrust of these rotor speeds (Q9.6) gives, by the
        airframe model and the part's nominal scale (the monitor's plausibility check)."""
        p = self.p
        return float(_thrust_code(wq6, p.thrust_factor / p.mass_kg, p.accel_v_per_g, p.adc_vref))

    def excess_accel(self, acc_z4: int, wq6: np.ndarray) -> float:
        """What the z accelerometer (a four-sample sum) reads beyond the thrust of these rotor speeds, m/s^2:
        in flight minus the external vertical force per mass, on the ground the ground's reaction."""
        p = self.p
        return (acc_z4 / 4 - self.thrust_code(wq6)) / 1024 * p.adc_vref / p.accel_v_per_g * GRAVITY

    def battery(self, batt4: int) -> int:
        """Battery volts in Q5.10 from a four-sample sum of AN9."""
        self.vbatt_q10 = _battery(batt4, self.E, self.ctr)
        return self.vbatt_q10

    def tick(self, sums: np.ndarray, fix: np.ndarray, new_fix: bool, wq6: np.ndarray) -> int:
        """`battery` then `update` in one compiled call, from the ATD's sums of AN0..AN9 (four samples each)
        with no part failed (a build without the monitor reads every part); returns the battery, Q5.10."""
        self.vbatt_q10 = _tick(self.st, self.E, sums, fix, new_fix, wq6, self.out, self.ctr)
        return self.vbatt_q10

    def state_float(self) -> dict[str, float]:
        g, fine = float(G_ONE), float(G_ONE << FINE)
        st = self.st.tolist()
        return {"phi": st[S_PHI] / fine, "theta": st[S_THETA] / fine, "psi": st[S_PSI] / g,
                "x": st[S_X] / g, "y": st[S_Y] / g, "z": st[S_Z] / g,
                "vx": st[S_VX] / g, "vy": st[S_VY] / g, "vz": st[S_VZ] / g}
