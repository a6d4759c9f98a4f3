"""The vehicle's compiled kernel: the physics steps between events and a hold window's frames, on the
vehicle's packed arrays (`sim.vehicle.Vehicle` builds them and enters the kernel at events and frames).

Speed: one compiled kernel (`run_packed`) does n RK4 steps (the plant's `sim.plant.rk4_step`) with the
motor lag and the battery updated per step; Python is entered only at events and frames. Motor lag: exact
first-order update of W per step with W_ss held, the plant sees the step mean of W^2 (see sim/esc.py).
Battery: the bus voltage and current solved from the rotor speeds at each step start, the SoC integrated by
the left-point rule (it changes by ~1e-6 per step). Numba's cache keys on this file only: after editing
plant.py, esc.py, battery.py or the sensors' modules, the tests comparing this kernel with `Plant`, the
stand-alone models and the frame-at-a-time path catch a stale cache (remove
sim/__pycache__/vehicle_kernel.*.nb* to rebuild).

A hold window's frames (`Vehicle.frames`, the kernel `run_frames`) run the same `_steps` and `_felt` as
`Vehicle.advance` and `Vehicle.adc_voltages` do one frame at a time, so the two paths give the same
numbers (tests/test_vehicle.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from harness.frames import AN_BATTERY
from sim.battery import BatteryParams, bus_point, ocv_from_tables
from sim.esc import EscParams, lag_coeffs, lag_step, w_steady
from sim.params import P_D
from sim.plant import PHI, PSI, THETA, VX, VY, VZ, P, Q, R, X, Y, Z, crash, lost, rk4_step, state_derivative
from sim.sensors.analog import N_ACST, N_GCST, N_ST, Accel, Gyro, imu_sample, part_temperature
from sim.sensors.fix import FP_IDEAL, FQ_SEQ, FQ_X, FQ_YAW, FS_NEXT, fix_arrived, fix_take

# layout of the packed motor/battery constants handed to the kernel
_KM, _A, _C1, _C2, _WMAX, _ETA, _IAV, _RTOT, _CAP, _CELLS, _GROUND = range(11)
# layout of the battery state array: state of charge, terminal volts, current, charge drawn (C)
BAT_SOC, BAT_VOLT, BAT_AMP, BAT_CHARGE = range(4)
# the vehicle's one work array (fewer arguments = cheaper calls into the kernel, ~0.15 us each):
# plant state, rotor speeds, W^2, plant derivative, battery state, throttles, the touchdown's velocity
# change not yet felt and the wreck flag (1: crashed on the ground, `sim.plant.crash`)
W_X, W_W, W_W2, W_XD, W_BAT, W_THR, W_LEG, W_END = 0, 12, 16, 20, 32, 36, 40, 42
W_CRASH = W_LEG + 1
# a touchdown stops the airframe within one physics step, but the legs and frame spread the stop over tens
# of milliseconds, and the accelerometers feel it so: the upward velocity change not yet felt decays
# with this time constant, its rate added to what they read (it does not act on the dynamics)
LEG_TAU_S = 0.05
_NMC = 11  # the constants array: motor/battery constants and the ground flag, table length, SoC, OCV


@njit(cache=True)
def _on_ground(x: np.ndarray) -> None:
    """Contact with flat ground at Z0 = 0: no sinking, the legs level the airframe, friction holds it."""
    x[Z] = 0.0
    if x[VZ] < 0.0:
        x[VZ] = 0.0
    for m in (VX, VY, PHI, THETA, P, Q, R):
        x[m] = 0.0


@njit(cache=True)
def _steps(
    x: np.ndarray, w: np.ndarray, w2: np.ndarray, bat: np.ndarray, thr: np.ndarray, leg: np.ndarray,
    prm: np.ndarray, dist: np.ndarray, mc: np.ndarray, soc_tab: np.ndarray, ocv_tab: np.ndarray, k0: int,
    n: int, dt: float, wn: np.ndarray, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray,
    tmp: np.ndarray,
) -> None:
    """n physics steps from step k0, in place: plant state x, rotor speeds w, battery bat, the touchdown's
    velocity change not yet felt leg[0], the wreck flag leg[1] (wn, k1..k4, tmp: scratch). A touchdown
    that `crash`es sets the flag and leaves the state as it struck: the run stops at that frame."""
    km, a, c1, c2, wmax = mc[_KM], mc[_A], mc[_C1], mc[_C2], mc[_WMAX]
    eta, iav, rtot, cap, cells = mc[_ETA], mc[_IAV], mc[_RTOT], mc[_CAP], mc[_CELLS]
    ground = mc[_GROUND] > 0.5
    drag = prm[P_D]
    soc, v, cur, q = bat[BAT_SOC], bat[BAT_VOLT], bat[BAT_AMP], bat[BAT_CHARGE]
    for i in range(n):
        t = (k0 + i) * dt
        for j in range(4):
            wn[j], w2[j] = lag_step(w[j], w_steady(thr[j], v, km, wmax), a, c1, c2)
        airborne = x[Z] > 0.0
        rk4_step(x, t, w2, prm, dist, dt, k1, k2, k3, k4, tmp)
        leg[0] -= leg[0] * dt / LEG_TAU_S
        if ground and x[Z] <= 0.0:
            if leg[1] > 0.0 or (airborne and crash(x)):
                leg[1] = 1.0
            else:
                if airborne and x[VZ] < 0.0:
                    leg[0] -= x[VZ]
                _on_ground(x)
        q += cur * dt
        soc = min(1.0, max(0.0, soc - cur * dt / cap))
        for j in range(4):
            w[j] = wn[j]
        p_mech = drag * (w[0] ** 3 + w[1] ** 3 + w[2] ** 3 + w[3] ** 3)
        v, cur = bus_point(cells * ocv_from_tables(soc, soc_tab, ocv_tab), rtot, p_mech / eta, iav)
    bat[BAT_SOC], bat[BAT_VOLT], bat[BAT_AMP], bat[BAT_CHARGE] = soc, v, cur, q


@njit(cache=True)
def _felt(x: np.ndarray, w: np.ndarray, w2: np.ndarray, xdot: np.ndarray, leg: np.ndarray, prm: np.ndarray,
          dist: np.ndarray, mc: np.ndarray, k: int, dt: float) -> None:
    """At step k: W^2 now into w2, and into xdot the acceleration the accelerometers feel now (the plant
    derivative, and the touchdown)."""
    for j in range(4):
        w2[j] = w[j] * w[j]
    d = state_derivative(x, k * dt, w2, prm, dist)
    if mc[_GROUND] > 0.5 and x[Z] <= 0.0 and d[VZ] <= 0.0:  # resting: the ground cancels the net force
        for m in range(VX, R + 1):  # every rate
            d[m] = 0.0
    for m in range(12):
        xdot[m] = d[m]
    xdot[VZ] += leg[0] / LEG_TAU_S


@njit(cache=True)
def _run(
    x: np.ndarray, w: np.ndarray, w2: np.ndarray, xdot: np.ndarray, bat: np.ndarray, thr: np.ndarray,
    leg: np.ndarray, prm: np.ndarray, dist: np.ndarray, mc: np.ndarray, soc_tab: np.ndarray,
    ocv_tab: np.ndarray, k0: int, n: int, dt: float,
) -> None:
    """n physics steps from step k0 (`_steps`); on return w2 and xdot are those of now (`_felt`). n = 0
    only refreshes these, the bus solved for the present speeds."""
    _steps(x, w, w2, bat, thr, leg, prm, dist, mc, soc_tab, ocv_tab, k0, n, dt, np.empty(4), np.empty(12),
           np.empty(12), np.empty(12), np.empty(12), np.empty(12))
    if n == 0:  # initial state or a parameter change: solve the bus for the present speeds
        p_mech = prm[P_D] * (w[0] ** 3 + w[1] ** 3 + w[2] ** 3 + w[3] ** 3)
        bat[BAT_VOLT], bat[BAT_AMP] = bus_point(mc[_CELLS] * ocv_from_tables(bat[BAT_SOC], soc_tab, ocv_tab),
                                          mc[_RTOT], p_mech / mc[_ETA], mc[_IAV])
    _felt(x, w, w2, xdot, leg, prm, dist, mc, k0 + n, dt)


@njit(cache=True)
def run_packed(work: np.ndarray, prm: np.ndarray, dist: np.ndarray, cst: np.ndarray, k0: int, n: int,
               dt: float) -> None:
    """`_run` on the vehicle's packed work and constants arrays (views, no copies)."""
    nt = int(cst[_NMC])
    _run(work[W_X:W_W], work[W_W:W_W2], work[W_W2:W_XD], work[W_XD:W_BAT], work[W_BAT:W_THR],
         work[W_THR:W_LEG], work[W_LEG:W_END], prm, dist, cst[:_NMC], cst[_NMC + 1:_NMC + 1 + nt],
         cst[_NMC + 1 + nt:_NMC + 1 + 2 * nt], k0, n, dt)


@njit(cache=True)
def run_frames(work: np.ndarray, prm: np.ndarray, dist: np.ndarray, cst: np.ndarray, k0: int, gap: int,
               n: int, dt: float, ev: np.ndarray, n_pend: int, fix_sched: np.ndarray, fix_prm: np.ndarray,
               fix_queue: np.ndarray, fix_latest: np.ndarray, fix_buf: np.ndarray, fix_i: int,
               imu: np.ndarray, g_buf: np.ndarray, g_i: int, a_buf: np.ndarray, a_i: int, ideal: bool,
               temp_prm: np.ndarray, t_held: float, g: float, ratio: float, out: np.ndarray,
               fixes: np.ndarray) -> int:
    """n sampling instants `gap` steps apart after step k0, in one call, as `Vehicle.advance`,
    `adc_voltages` and `position_fix` make them one at a time: the same `_steps` between the same events,
    then `_felt` and the sample into its row of `out`, the newest fix into its row of `fixes` (seq, x, y, z,
    yaw). The events: pulses (throttles ev[i, 1:5]) from step ev[i, 0] for the first n_pend rows of ev, and
    the fix samples (`fix_take`, their noise from fix_buf at fix_i on). imu: the gyros' and accelerometers'
    state and constants (`Vehicle._imu`). Stops after a frame that loses the aircraft (`lost`, or a crash);
    returns the frames made."""
    nt = int(cst[_NMC])
    mc, soc_tab, ocv_tab = cst[:_NMC], cst[_NMC + 1:_NMC + 1 + nt], cst[_NMC + 1 + nt:_NMC + 1 + 2 * nt]
    x, w, w2, xdot = work[W_X:W_W], work[W_W:W_W2], work[W_W2:W_XD], work[W_XD:W_BAT]
    bat, thr, leg = work[W_BAT:W_THR], work[W_THR:W_LEG], work[W_LEG:W_END]
    g_st, g_cst, a_st, a_cst = imu[0, :N_ST], imu[1, :N_GCST], imu[2, :N_ST], imu[3, :N_ACST]
    wn = np.empty(4)
    k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    k = k0
    ip = 0
    noisy = fix_prm[FP_IDEAL] == 0.0
    for i in range(n):
        k_end = k0 + (i + 1) * gap
        while k < k_end:
            nxt = k_end
            if ip < n_pend and ev[ip, 0] < nxt:
                nxt = int(ev[ip, 0])
            if fix_sched[FS_NEXT] < nxt:
                nxt = fix_sched[FS_NEXT]
            _steps(x, w, w2, bat, thr, leg, prm, dist, mc, soc_tab, ocv_tab, k, nxt - k, dt, wn, k1, k2, k3,
                   k4, tmp)
            k = nxt
            while ip < n_pend and ev[ip, 0] <= k:
                for j in range(4):
                    thr[j] = ev[ip, 1 + j]
                ip += 1
            if fix_sched[FS_NEXT] == k:
                fix_take(fix_sched, fix_prm, fix_queue, fix_latest, fix_buf, fix_i, k, x[X], x[Y], x[Z],
                         x[PSI])
                if noisy:
                    fix_i += 4
        fix_arrived(fix_sched, fix_queue, fix_latest, k)
        fixes[i, 0] = fix_latest[FQ_SEQ]
        fixes[i, 1:5] = fix_latest[FQ_X:FQ_YAW + 1]
        _felt(x, w, w2, xdot, leg, prm, dist, mc, k, dt)
        row = out[i]
        if i > 0:
            row[:] = out[i - 1]
        temp = part_temperature(k * dt + t_held, temp_prm)  # the sensors' power-on clock, as in `_sample`
        imu_sample(row, g_st, g_cst, g_buf, g_i + 3 * i, a_st, a_cst, a_buf, a_i + 3 * i, ideal, temp, x,
                   xdot, False, g)
        row[AN_BATTERY] = bat[BAT_VOLT] * ratio
        if lost(x) or leg[1] > 0.0:
            return i + 1
    return n


def pack_constants(esc: EscParams, w_max: float, battery: BatteryParams, dt: float,
                   ground: bool) -> np.ndarray:
    """The motors', the battery's and the ground's constants in the layout the kernel reads (`_KM` ...,
    then the SoC-OCV table's length and the table)."""
    a, c1, c2 = lag_coeffs(dt, esc.tau_m_s)
    soc_tab, ocv_tab = battery.tables()
    return np.concatenate([
        [esc.km_rad_s_per_v, a, c1, c2, w_max, esc.eta, esc.i_avionics_a, battery.r_total_ohm,
         battery.capacity_c, float(battery.cells), 1.0 if ground else 0.0, float(len(soc_tab))],
        soc_tab, ocv_tab])


def pack_imu(gyro: Gyro, accel: Accel) -> np.ndarray:
    """The gyros' and accelerometers' state and constants in one array, the rows `run_frames` reads; the
    parts keep views of their rows, so both paths update the same numbers."""
    imu = np.zeros((4, max(N_ST, N_GCST, N_ACST)))
    for row, (part, name, n) in enumerate(((gyro, "st", N_ST), (gyro, "cst", N_GCST),
                                           (accel, "st", N_ST), (accel, "cst", N_ACST))):
        arr = getattr(part, name)
        assert arr.shape == (n,), (name, arr.shape)  # the kernel's slices of the array
        imu[row, :n] = arr
        setattr(part, name, imu[row, :n])
    return imu
