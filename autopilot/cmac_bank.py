"""The four channels' CMACs in one set of tables, and the approximator half of an inner-loop period for all
four in one compiled call.

A tick of (20) asks each channel's CMAC for its activation, its output c = Gamma w, the alternate
output Gamma p, then the update law. Made per channel from Python that is some thirty calls a tick, and
the calls, not the arithmetic, were most of the ideal engine's time (docs/performance.md). `bank_step`
runs the same kernels (`cmac.activate_cells`, `cmac.weighted_sum`, `update_laws.alt_update` /
`emod_update`) in the same order on the rows of the bank's tables, so every number is the one the
per-channel path gives. The `Cmac` objects stay the readable surface: each keeps its tables in its row of
the bank's (`Cmac.share`). Numba's cache keys on this file only: after editing cmac.py or update_laws.py,
tests/test_cmac_bank.py catches a stale `bank_step` (remove autopilot/__pycache__/cmac_bank.*.nb* to
rebuild).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from autopilot.cmac import Cmac, activate_cells, max_abs_allocated, weighted_sum
from autopilot.params import ControllerParams
from autopilot.update_laws import alt_update, emod_update

# the law's constants, as `bank_step` reads them from one float vector (`constants`)
C_K, C_BHAT, C_BETA = 0, 4, 8  # per channel: k_i, b^_i, beta_i
C_U1MAX, C_DELTA, C_ALPHA, C_ZETA1, C_ZETA2, C_KAPPA, C_ETA, C_RHO, C_NU, C_DT = range(12, 22)
N_CONSTANTS = 22
# and its switches, one int vector
F_ALT, F_TAU_VECTOR, F_SCOPE_ALL, F_PBAR_ACTIVE, F_LEARN = range(5)
N_FLAGS = 5


def constants(p: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """(constants, flags) of `bank_step` for these parameters (learning on)."""
    k = np.zeros(N_CONSTANTS)
    k[C_K:C_K + 4] = p.k
    k[C_BHAT:C_BHAT + 4] = p.b_hat
    k[C_BETA:C_BETA + 4] = p.beta
    k[C_U1MAX], k[C_DELTA], k[C_ALPHA], k[C_ZETA1], k[C_ZETA2] = p.u1_max, p.delta, p.alpha, p.zeta1, p.zeta2
    k[C_KAPPA], k[C_ETA], k[C_RHO], k[C_NU], k[C_DT] = p.kappa, p.eta, p.rho, p.nu, 1.0 / p.f_inner
    f = np.zeros(N_FLAGS, dtype=np.int64)
    f[F_ALT] = p.adapt == "alt"
    f[F_TAU_VECTOR] = p.tau_norm != "channel"
    f[F_SCOPE_ALL] = p.scope == "all"
    f[F_PBAR_ACTIVE] = p.pbar == "active"
    f[F_LEARN] = 1
    return k, f


class CmacBank:
    """One CMAC per channel (Z0, roll, pitch, yaw), their tables stacked row by row."""

    def __init__(self, p: ControllerParams, inputs: tuple[tuple[int, ...], ...]) -> None:
        n = len(p.inputs)
        size, layers = p.hash_size, p.layers
        width = max(len(names) for names in p.inputs)
        self.cmacs = [Cmac(tuple(p.cell_widths[name] for name in names), layers, size, p.displacement)
                      for names in p.inputs]
        self.w = np.zeros((n, size))
        self.p = np.zeros((n, size))
        self.tags = np.zeros((n, size), dtype=np.uint64)
        self.shared = np.zeros((n, size), dtype=np.uint8)
        self.alloc = np.zeros((n, size), dtype=np.int64)
        self.n_alloc = np.zeros(n, dtype=np.int64)
        self.slots = np.zeros((n, layers), dtype=np.int64)
        self.gam = np.zeros((n, layers))
        self.idx = np.zeros((n, width), dtype=np.int64)  # each channel's inputs in the signal vector
        self.n_in = np.zeros(n, dtype=np.int64)
        self.inv_w = np.zeros((n, width))
        self.offsets = np.zeros((n, layers, width))
        for i, cm in enumerate(self.cmacs):
            k = len(inputs[i])
            self.n_in[i] = k
            self.idx[i, :k] = inputs[i]
            self.inv_w[i, :k] = cm.inv_w
            self.offsets[i, :, :k] = cm.offsets
            cm.share(self.w[i], self.p[i], self.tags[i], self.shared[i], self.alloc[i], self.n_alloc[i:i + 1])
        self.q = np.zeros((n, width))  # scratch: each channel's input vector

    def step(self, sig: np.ndarray, z: np.ndarray, consts: np.ndarray, flags: np.ndarray, c: np.ndarray,
             tau: np.ndarray, u: np.ndarray) -> None:
        """c, tau (zero under e-modification) and u for the errors z, then the update law when learning."""
        bank_step(sig, self.idx, self.n_in, self.inv_w, self.offsets, self.tags, self.shared, self.alloc,
                  self.n_alloc, self.w, self.p, self.slots, self.gam, self.q, z, consts, flags, c, tau, u)

    def max_abs(self, w_out: np.ndarray, p_out: np.ndarray) -> None:
        """max |w| and max |p| over each channel's allocated slots."""
        bank_max_abs(self.w, self.p, self.alloc, self.n_alloc, w_out, p_out)


@njit(cache=True)
def bank_step(
    sig: np.ndarray, idx: np.ndarray, n_in: np.ndarray, inv_w: np.ndarray, offsets: np.ndarray,
    tags: np.ndarray, shared: np.ndarray, alloc: np.ndarray, n_alloc: np.ndarray, w: np.ndarray,
    p: np.ndarray, slots: np.ndarray, gam: np.ndarray, q: np.ndarray, z: np.ndarray, k: np.ndarray,
    flags: np.ndarray, c: np.ndarray, tau: np.ndarray, u: np.ndarray,
) -> None:
    """u = -B^-1 (Gamma w + K z) per channel, then the update law (`constants` and `flags` say which)."""
    n = w.shape[0]
    alt = flags[F_ALT] == 1
    for i in range(n):
        m = n_in[i]
        for j in range(m):
            q[i, j] = sig[idx[i, j]]
        n_alloc[i] = activate_cells(q[i, :m], inv_w[i, :m], offsets[i, :, :m], tags[i], shared[i], alloc[i],
                               n_alloc[i], slots[i], gam[i])
        c[i] = weighted_sum(w[i], slots[i], gam[i])
        tau[i] = c[i] - weighted_sum(p[i], slots[i], gam[i]) if alt else 0.0
    for i in range(n):
        u[i] = -(c[i] + k[C_K + i] * z[i]) / k[C_BHAT + i]
    if k[C_U1MAX] > 0.0 and k[C_U1MAX] < u[0]:
        u[0] = k[C_U1MAX]
    if flags[F_LEARN] == 0:
        return
    dt = k[C_DT]
    scope_all = flags[F_SCOPE_ALL] == 1
    if not alt:
        acc = 0.0
        for i in range(n):
            acc += z[i] * z[i]
        zn = math.sqrt(acc)
        for i in range(n):
            emod_update(w[i], slots[i], gam[i], z[i], zn, k[C_BETA + i], k[C_NU], dt, scope_all, alloc[i],
                  n_alloc[i])
        return
    acc = 0.0
    for i in range(n):
        acc += tau[i] * tau[i]
    tn = math.sqrt(acc)
    for i in range(n):
        big = (tn if flags[F_TAU_VECTOR] == 1 else abs(tau[i])) > k[C_DELTA]
        alt_update(w[i], p[i], slots[i], gam[i], z[i], tau[i], big, k[C_BETA + i], k[C_ALPHA], k[C_ZETA1],
             k[C_ZETA2], k[C_KAPPA], k[C_ETA], k[C_RHO], dt, scope_all, flags[F_PBAR_ACTIVE] == 1, alloc[i],
             n_alloc[i])


@njit(cache=True)
def bank_max_abs(w: np.ndarray, p: np.ndarray, alloc: np.ndarray, n_alloc: np.ndarray, w_out: np.ndarray,
                 p_out: np.ndarray) -> None:
    for i in range(w.shape[0]):
        w_out[i] = max_abs_allocated(w[i], alloc[i], n_alloc[i])
        p_out[i] = max_abs_allocated(p[i], alloc[i], n_alloc[i])
