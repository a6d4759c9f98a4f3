"""Weight update laws, interchangeable: e-modification (21) and alternate weights (24)-(28).

Each law advances one channel's weights by one controller period dt (forward Euler of the paper's
continuous laws, every term from the weights at the start of the step). `scope_all` False updates the
activated slots only (the CMAC's local learning, what an MCU can afford); True applies the leakage and
coupling terms, which do not depend on Gamma, to every allocated slot as the paper's vector equations
literally say. A slot shared by two layers (a hash collision) gets both layers' Gamma terms and the
Gamma-free terms once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from autopilot.cmac import Cmac


@njit(cache=True)
def first_use(slots: np.ndarray, j: int) -> bool:
    """Layer j is the first to activate its slot: a slot two layers share (a hash collision) gets the
    Gamma-free terms once."""
    for k in range(j):
        if slots[k] == slots[j]:
            return False
    return True


@njit(cache=True)
def emod_update(
    w: np.ndarray, slots: np.ndarray, gam: np.ndarray, z: float, z_norm: float, beta: float, nu: float,
    dt: float, scope_all: bool, alloc: np.ndarray, n_alloc: int,
) -> None:
    a = dt * beta
    leak = a * nu * z_norm
    m = slots.shape[0]
    old = np.empty(m)
    for j in range(m):
        old[j] = w[slots[j]]
    if scope_all:
        for k in range(n_alloc):
            w[alloc[k]] -= leak * w[alloc[k]]
    else:
        for j in range(m):
            if first_use(slots, j):
                w[slots[j]] -= leak * old[j]
    for j in range(m):
        w[slots[j]] += a * gam[j] * z


def emod_step(
    cm: Cmac, slots: np.ndarray, gam: np.ndarray, z: float, z_norm: float, beta: float, nu: float,
    dt: float, scope: str = "active",
) -> None:
    """Eq. (21): w' = beta (Gamma^T z - nu ||z|| w)."""
    emod_update(cm.w, slots, gam, z, z_norm, beta, nu, dt, scope == "all", cm.alloc, cm.n_alloc)


@njit(cache=True)
def alt_update(
    w: np.ndarray, p: np.ndarray, slots: np.ndarray, gam: np.ndarray, z: float, tau: float,
    learning: bool, beta: float, alpha: float, zeta1: float, zeta2: float, kappa: float, eta: float,
    rho: float, dt: float, scope_all: bool, pbar_active: bool, alloc: np.ndarray, n_alloc: int,
) -> None:
    m = slots.shape[0]
    if pbar_active:
        acc = 0.0
        cnt = 0
        for j in range(m):
            if first_use(slots, j):
                acc += p[slots[j]]
                cnt += 1
        pbar = acc / cnt
    else:
        acc = 0.0
        for k in range(n_alloc):
            acc += p[alloc[k]]
        pbar = acc / n_alloc if n_alloc > 0 else 0.0
    zeta = zeta1 if learning else zeta2
    ak = dt * kappa
    ab = dt * beta
    # Gamma-free terms first, from the old weights
    if scope_all:
        for k in range(n_alloc):
            s = alloc[k]
            ps = p[s]
            ws = w[s]
            p[s] = ps + ak * (rho * (pbar - ps) - eta * ps)
            w[s] = ws + ab * zeta * (ps - ws)
    else:
        for j in range(m):
            if first_use(slots, j):
                s = slots[j]
                ps = p[s]
                ws = w[s]
                p[s] = ps + ak * (rho * (pbar - ps) - eta * ps)
                w[s] = ws + ab * zeta * (ps - ws)
    # Gamma terms (tau and z were computed from the old weights by the caller)
    for j in range(m):
        s = slots[j]
        g = gam[j]
        if learning:
            p[s] += ak * alpha * g * tau
            w[s] += ab * g * (z - alpha * tau)
        else:
            w[s] += ab * g * z


def alt_step(
    cm: Cmac, slots: np.ndarray, gam: np.ndarray, z: float, tau: float, learning: bool, beta: float,
    alpha: float, zeta1: float, zeta2: float, kappa: float, eta: float, rho: float, dt: float,
    scope: str = "active", pbar_mode: str = "table",
) -> None:
    """Eqs. (27)-(28); `learning` is ||tau|| > delta (the learning dead zone), decided by the caller.

    p' = kappa [alpha Gamma^T tau + rho (p_bar - p) - eta p]  (learning), else without the tau term;
    w' = beta (Gamma^T z - alpha Gamma^T tau + zeta1 (p - w)) (learning),
    else beta (Gamma^T z + zeta2 (p - w)).
    """
    alt_update(
        cm.w, cm.p, slots, gam, z, tau, learning, beta, alpha, zeta1, zeta2, kappa, eta, rho, dt,
        scope == "all", pbar_mode == "active", cm.alloc, cm.n_alloc,
    )
