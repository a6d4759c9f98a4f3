"""The position fix: a vision / motion-capture system sampling the truth at its rate on the physics-step
grid and delivering each fix after its latency, in arrays that a compiled window (`sim.vehicle_kernel`)
shares with the Python path."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.sensors.noise import NormalStream, SeedLike, spawn_seeds
from sim.sensors.params import FixParams


@njit(cache=True)
def wrap_pi(a: float) -> float:
    """Angle into (-pi, pi]. Compiled: the fix model's kernel wraps its yaw with it."""
    w = float(np.fmod(a + math.pi, 2.0 * math.pi))  # C fmod, as math.fmod: exact
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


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
        self.noise = NormalStream(spawn_seeds(seed, 1)[0])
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
