"""The fixed-point port of `autopilot.Controller`: CMAC, e-modification, alternate weights, both loops.

Integers only, through the HCS12X primitives of `firmware_model.chip.cpu` (each charges its cycles, every
clamp is an overflow counted). It implements `autopilot.law.ControlLaw` on the estimator's Q formats and
imports the rules of `autopilot.law` (modes, the end of ORIENT, the flying frame, the CMAC's signal vector),
the CMAC's hash and the slot rule of the update laws; the algorithm and its order of operations are the float
reference's, so the two can be compared step by step; `docs/firmware.md` has the table of Q formats (also in
`firmware_model.app.qformats`) and the error bound they give.

The trap of fixed-point learning: an increment dt beta Gamma z is often far below one LSB of a 16-bit
weight and would round to nothing, freezing the learning. Weights are therefore 32 bits: the output uses
the rounded high word (an EMACS per layer, as a 16-bit MCU would), and the low word accumulates what the
high word cannot yet show. Only increments below 2^-16 of a high-word LSB still vanish. The firmware can
be built with 16-bit weights instead (`weight_bits`, the study's question of what the trap costs): w and p
are stored as their rounded high words (Q2.13 for Z0, Q0.15 for the attitude channels), the update still
computed in 32 bits, so an increment below half a stored LSB is lost at the store; a slot then takes 49
bits instead of 81, and the same 32 KB hold more of them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from autopilot.cmac import hash_mix, hash_seed
from autopilot.law import (
    M_DPHI,
    M_DPSI,
    M_DTHETA,
    M_PHI,
    M_PSI,
    M_THETA,
    M_VX,
    M_VY,
    M_VZ,
    M_X,
    M_Y,
    M_Z,
    N_SIGNALS,
    TR_C,
    TR_PHI_D,
    TR_PMAX,
    TR_THETA_D,
    TR_U,
    TR_WMAX,
    TR_Z,
    CmacStatus,
    Mode,
    Setpoint,
    channel_inputs,
    check_mode,
    enters_flying_frame,
    fill_signals,
    orient_done,
    orient_tolerances,
    zero_position,
)
from autopilot.params import ControllerParams
from autopilot.update_laws import first_use
from firmware_model.app.fxmath import G_FRAC, G_ONE, const, gasin, gcos, gdiv, gmul, gsin, gsqrt, gwrap, scale
from firmware_model.app.qformats import (
    F_ANG,
    F_C,
    F_GAM,
    F_NORM,
    F_RATE,
    F_U,
    F_W,
    F_Z,
    SIG_FRAC,
)
from firmware_model.chip.cpu import (
    OP_ADD,
    OP_BRANCH,
    OP_EMUL,
    OP_LOAD,
    OP_SHIFT,
    OP_STORE,
    QFormat,
    add32,
    charge,
    div32,
    ediv,
    emacs,
    emul,
    isqrt32,
    isqrt_bits,
    mul32x16,
    mul32x32,
    sat16,
    sat32,
    shift_round,
)

MAX_INPUTS = 4
WEIGHT_BITS = (16, 32)  # the weights' storage words: the HCS12X's word and long


def check_weight_bits(bits: int) -> int:
    """The weights' storage word, refused outside the two the firmware is built for."""
    if isinstance(bits, bool) or bits not in WEIGHT_BITS:
        raise ValueError(f"the CMAC weights are stored in 32-bit or 16-bit words (the HCS12X's long and "
                         f"word), not {bits!r}")
    return bits


# ---- the constants vector: named slots
(K_LAM, K_K, K_INVB, K_AB, K_AN, K_CR, K_CE, K_AKA, K_ALPHA, K_ABZ1, K_ABZ2) = (
    0, 8, 16, 24, 32, 40, 48, 56, 64, 72, 80)  # each: 4 mantissas then 4 exponents
K_FZ, K_FT = 88, 92
K_DELTA, K_U1MAX, K_ADAPT, K_SCOPE_ALL, K_PBAR_ACTIVE, K_TAU_VECTOR, K_LEARN = 96, 97, 98, 99, 100, 101, 102
K_K1, K_K2, K_CLIP, K_ASIN_CLIP, K_GRAV, K_EXTRAP, K_WORD16 = 103, 104, 105, 106, 107, 108, 109
N_CONSTS = 110


@njit(cache=True)
def _whi(v: int, ctr: np.ndarray) -> int:
    """The rounded high word of a 32-bit weight."""
    charge(ctr, OP_LOAD, 2)
    charge(ctr, OP_ADD, 1)
    return sat16((v + 32768) >> 16, ctr)


@njit(cache=True)
def _stored(v: int, K: np.ndarray, ctr: np.ndarray) -> int:
    """A weight as its storage word keeps it: 32 bits as computed; 16 bits, the rounded high word (the
    rounding add charged; the store it saves is not credited)."""
    if K[K_WORD16] == 0:
        return v
    charge(ctr, OP_ADD, 1)
    return sat16((v + 32768) >> 16, ctr) << 16


@njit(cache=True)
def _norm(v: np.ndarray, ctr: np.ndarray) -> int:
    """||v|| of four Q7.24 values, in Q15.16."""
    acc = 0
    for i in range(4):
        a = v[i] >> 8
        acc += a * a
        charge(ctr, OP_EMUL, 4)
        charge(ctr, OP_ADD, 8)
    isqrt32(0, ctr)
    isqrt32(0, ctr)
    return isqrt_bits(acc)


@njit(cache=True)
def _activate(
    sig: np.ndarray, idx: np.ndarray, n_in: int, invw: np.ndarray, qsh: np.ndarray, offs: np.ndarray,
    tags: np.ndarray, shared: np.ndarray, n_alloc: int, slots: np.ndarray, gam: np.ndarray,
    graw: np.ndarray, mask: int, ctr: np.ndarray,
) -> int:
    """The m activated slots and Gamma_j (Q0.15), as the float Cmac.activate, in integers: the same cell
    hash; a 16-bit tag instead of a 64-bit fingerprint, the slot by a mask (the table is a power of two)."""
    layers = slots.shape[0]
    total = 0
    for j in range(layers):
        g = 32768
        h = hash_seed(j)
        fp = 0x9DC5 ^ j
        for i in range(n_in):
            s = mul32x16(sig[idx[i]], invw[i], qsh[i], ctr) + offs[j, i]
            charge(ctr, OP_ADD, 2)
            ci = s >> 16
            hf = s & 0xFFFF
            a = ((hf << 16) - emul(hf, hf, ctr)) >> 16  # h (1 - h), Q0.16
            gi = (emul(a, a, ctr) + 4096) >> 13  # 16 a^2, Q1.15
            g = (emul(g, gi, ctr) + 16384) >> 15
            charge(ctr, OP_ADD, 6)
            h = hash_mix(h, np.int64(ci), i)
            charge(ctr, OP_EMUL, 6)
            charge(ctr, OP_ADD, 10)
            charge(ctr, OP_SHIFT, 3)
            fp = (emul((fp ^ (ci & 0xFFFF)) & 0xFFFF, 0x0193, ctr)) & 0xFFFF
        fp = fp | 1
        slot = np.int64(h & np.uint64(mask))
        charge(ctr, OP_LOAD, 2)
        charge(ctr, OP_BRANCH, 2)
        tag = tags[slot]
        if tag == 0:
            tags[slot] = fp
            n_alloc += 1
            charge(ctr, OP_STORE, 1)
        elif tag != fp:
            shared[slot] = 1
        slots[j] = slot
        graw[j] = g
        total += g
        charge(ctr, OP_ADD, 2)
    if total == 0:
        for j in range(layers):
            gam[j] = (32768 + layers // 2) // layers
        return n_alloc
    # normalise the divisor to 16 bits (EDIV is 32/16)
    sh = 0
    while (total >> sh) > 0xFFFF:
        sh += 1
    den = total >> sh
    for j in range(layers):
        num = (graw[j] << F_GAM) >> sh
        q, _ = ediv(num + (den >> 1), den, ctr)
        gam[j] = min(q, 32767)
    charge(ctr, OP_SHIFT, 2 * layers)
    return n_alloc


@njit(cache=True)
def _pbar(p: np.ndarray, tags: np.ndarray, n_alloc: int, slots: np.ndarray, active: bool,
          ctr: np.ndarray) -> int:
    """Mean of p over the table's allocated cells (or over the active ones), in the weight format."""
    if active:
        acc = 0
        cnt = 0
        for j in range(slots.shape[0]):
            if first_use(slots, j):
                acc += p[slots[j]]
                cnt += 1
                charge(ctr, OP_ADD, 4)
        return div32(acc >> 4, cnt, ctr) << 4
    if n_alloc == 0:
        return 0
    acc = 0
    for s in range(tags.shape[0]):
        charge(ctr, OP_LOAD, 1)
        charge(ctr, OP_BRANCH, 1)
        if tags[s] != 0:
            acc += p[s] >> 10
            charge(ctr, OP_ADD, 4)
            charge(ctr, OP_SHIFT, 4)
    return div32(acc, n_alloc, ctr) << 10


@njit(cache=True)
def _inner(
    m: np.ndarray, wr: int, ref: np.ndarray, sp: np.ndarray, orient: bool, origin: np.ndarray,
    K: np.ndarray, idx: np.ndarray, n_in: np.ndarray, invw: np.ndarray, qsh: np.ndarray, offs: np.ndarray,
    w: np.ndarray, p: np.ndarray, tags: np.ndarray, shared: np.ndarray, n_alloc: np.ndarray,
    slots: np.ndarray, gam: np.ndarray, graw: np.ndarray, mask: int, sig: np.ndarray,
    z: np.ndarray, c: np.ndarray, tau: np.ndarray, u: np.ndarray, ctr: np.ndarray,
) -> None:
    """One inner-loop period (20) with the update law; the reference `ref` is already extrapolated."""
    # flying frame: height and yaw relative to the origin (x, y go to the outer loop only)
    zz = add32(m[M_Z], -origin[2], ctr)
    vz = m[M_VZ] << 4
    if orient:
        psi = m[M_PSI] << 3
    else:
        psi = add32(m[M_PSI] << 3, -origin[3], ctr)
    ph, th = m[M_PHI] << 3, m[M_THETA] << 3
    dph, dth, dps = m[M_DPHI] << 4, m[M_DTHETA] << 4, m[M_DPSI] << 4
    charge(ctr, OP_SHIFT, 9)
    # z (Q7.24): Lambda e + e'
    e1 = sat32((zz - sp[2]) << (F_Z - G_FRAC), ctr)
    z[0] = add32(scale(e1, K[K_LAM], K[K_LAM + 4], ctr), vz << (F_Z - G_FRAC), ctr)
    e2 = sat32((ph - ref[0]) << (F_Z - G_FRAC), ctr)
    z[1] = add32(scale(e2, K[K_LAM + 1], K[K_LAM + 5], ctr), (dph - ref[1]) << (F_Z - G_FRAC), ctr)
    e3 = sat32((th - ref[3]) << (F_Z - G_FRAC), ctr)
    z[2] = add32(scale(e3, K[K_LAM + 2], K[K_LAM + 6], ctr), (dth - ref[4]) << (F_Z - G_FRAC), ctr)
    if orient:
        e4g = gwrap(psi - sp[3])
        lim = sp[4]
        e4g = lim if e4g > lim else (-lim if e4g < -lim else e4g)
    else:
        e4g = gwrap(psi)
    e4 = sat32(e4g << (F_Z - G_FRAC), ctr)
    z[3] = add32(scale(e4, K[K_LAM + 3], K[K_LAM + 7], ctr), dps << (F_Z - G_FRAC), ctr)
    charge(ctr, OP_SHIFT, 16)
    fill_signals(sig, ph, th, dph, dth, dps, z[0], z[1], z[2], z[3], wr, ref[0], ref[3])
    alt = K[K_ADAPT] == 1
    taus = np.zeros(4, dtype=np.int64)
    for i in range(4):
        n_alloc[i] = _activate(sig, idx[i], n_in[i], invw[i], qsh[i], offs[i], tags[i], shared[i],
                               n_alloc[i], slots[i], gam[i], graw[i], mask, ctr)
        acc = 0
        for j in range(slots.shape[1]):
            acc = emacs(acc, gam[i, j], _whi(w[i, slots[i, j]], ctr), ctr)
        c[i] = shift_round(acc, F_C[i] - F_Z, ctr) if i == 0 else shift_round(acc, F_C[1] - F_Z, ctr)
        if alt:
            pa = 0
            for j in range(slots.shape[1]):
                pa = emacs(pa, gam[i, j], _whi(p[i, slots[i, j]], ctr), ctr)
            pz = shift_round(pa, F_C[0] - F_Z, ctr) if i == 0 else shift_round(pa, F_C[1] - F_Z, ctr)
            tau[i] = add32(c[i], -pz, ctr)
        else:
            tau[i] = 0
        taus[i] = tau[i]
        # u = -(c + k z) / b_hat, in Q27.4
        s = add32(c[i], scale(z[i], K[K_K + i], K[K_K + 4 + i], ctr), ctr)
        u[i] = -scale(s, K[K_INVB + i], K[K_INVB + 4 + i] + F_Z - F_U, ctr)
    if K[K_U1MAX] > 0 and u[0] > K[K_U1MAX]:
        u[0] = K[K_U1MAX]
    if K[K_LEARN] == 0:
        return
    if not alt:
        zn = _norm(z, ctr)
        for i in range(4):
            fz = K[K_FZ + i]
            za = scale(z[i], K[K_AB + i], K[K_AB + 4 + i] + F_Z - fz, ctr)
            leak = scale(zn, K[K_AN + i], K[K_AN + 4 + i] + F_NORM - 31, ctr)
            fw = F_W[0] if i == 0 else F_W[1]
            layers = slots.shape[1]
            if K[K_SCOPE_ALL] == 1:  # the leak on the whole weight vector, as (21) writes it
                for s in range(tags.shape[1]):
                    charge(ctr, OP_LOAD, 1)
                    charge(ctr, OP_BRANCH, 1)
                    if tags[i, s] != 0:
                        w[i, s] = _stored(add32(w[i, s], -mul32x32(w[i, s], leak, 31, ctr), ctr), K, ctr)
            else:
                for j in range(layers):
                    if first_use(slots[i], j):
                        s = slots[i, j]
                        w[i, s] = _stored(add32(w[i, s], -mul32x32(w[i, s], leak, 31, ctr), ctr), K, ctr)
            for j in range(layers):
                s = slots[i, j]
                w[i, s] = _stored(add32(w[i, s], mul32x16(za, gam[i, j], F_GAM + fz - fw, ctr), ctr), K, ctr)
                charge(ctr, OP_STORE, 2)
        return
    tn = 0
    if K[K_TAU_VECTOR] == 1:
        tn = _norm(taus, ctr)
    for i in range(4):
        if K[K_TAU_VECTOR] == 1:
            big = tn > K[K_DELTA]
        else:
            big = (abs(taus[i]) >> (F_Z - F_NORM)) > K[K_DELTA]
        charge(ctr, OP_BRANCH, 1)
        fz = K[K_FZ + i]
        ft = K[K_FT + i]
        fw = F_W[0] if i == 0 else F_W[1]
        pbar = _pbar(p[i], tags[i], n_alloc[i], slots[i], K[K_PBAR_ACTIVE] == 1, ctr)
        zeta_m = K[K_ABZ1 + i] if big else K[K_ABZ2 + i]
        zeta_e = K[K_ABZ1 + 4 + i] if big else K[K_ABZ2 + 4 + i]
        layers = slots.shape[1]
        # Gamma-free terms from the old weights
        if K[K_SCOPE_ALL] == 1:  # the whole vectors, as (27)-(28) write them: a scan of the table's tags
            for s in range(tags.shape[1]):
                charge(ctr, OP_LOAD, 1)
                charge(ctr, OP_BRANCH, 1)
                if tags[i, s] != 0:
                    _free(w[i], p[i], s, pbar, K, i, zeta_m, zeta_e, ctr)
        else:
            for j in range(layers):
                if first_use(slots[i], j):
                    _free(w[i], p[i], slots[i, j], pbar, K, i, zeta_m, zeta_e, ctr)
        # Gamma terms
        if big:
            at = scale(taus[i], K[K_ALPHA + i], K[K_ALPHA + 4 + i], ctr)
            e = add32(z[i], -at, ctr)
            ta = scale(taus[i], K[K_AKA + i], K[K_AKA + 4 + i] + F_Z - ft, ctr)
        else:
            e = z[i]
            ta = 0
        ze = scale(e, K[K_AB + i], K[K_AB + 4 + i] + F_Z - fz, ctr)
        for j in range(layers):
            s = slots[i, j]
            if big:
                p[i, s] = _stored(add32(p[i, s], mul32x16(ta, gam[i, j], F_GAM + ft - fw, ctr), ctr), K, ctr)
            w[i, s] = _stored(add32(w[i, s], mul32x16(ze, gam[i, j], F_GAM + fz - fw, ctr), ctr), K, ctr)
            charge(ctr, OP_STORE, 4)


@njit(cache=True)
def _free(w: np.ndarray, p: np.ndarray, s: int, pbar: int, K: np.ndarray, i: int, zeta_m: int, zeta_e: int,
          ctr: np.ndarray) -> None:
    """p += dt kappa (rho (pbar - p) - eta p), w += dt beta zeta (p - w), from the old p and w."""
    ps = p[s]
    ws = w[s]
    charge(ctr, OP_LOAD, 4)
    dp = add32(scale(pbar, K[K_CR + i], K[K_CR + 4 + i], ctr), -scale(ps, K[K_CE + i], K[K_CE + 4 + i], ctr),
               ctr)
    p[s] = _stored(add32(ps, dp, ctr), K, ctr)
    w[s] = _stored(add32(ws, scale(add32(ps, -ws, ctr), zeta_m, zeta_e, ctr), ctr), K, ctr)
    charge(ctr, OP_STORE, 4)


@njit(cache=True)
def _asin_rates(a: int, da: int, dda: int, clip: int, asin_clip: int, out: np.ndarray, k: int,
                ctr: np.ndarray) -> None:
    charge(ctr, OP_BRANCH, 2)
    if a > clip:
        out[k], out[k + 1], out[k + 2] = asin_clip, 0, 0
        return
    if a < -clip:
        out[k], out[k + 1], out[k + 2] = -asin_clip, 0, 0
        return
    c = add32(G_ONE, -gmul(a, a, ctr), ctr)
    r = gdiv(G_ONE, gsqrt(c, ctr), ctr)
    out[k] = gasin(a, ctr)
    out[k + 1] = gmul(da, r, ctr)
    out[k + 2] = add32(gmul(dda, r, ctr), gdiv(gmul(gmul(a, gmul(da, da, ctr), ctr), r, ctr), c, ctr), ctr)


@njit(cache=True)
def _outer(
    x: int, y: int, vx: int, vy: int, ph: int, th: int, dph: int, dth: int, xd: int, yd: int, fly: bool,
    vxd: int, K: np.ndarray, out: np.ndarray, ctr: np.ndarray,
) -> None:
    """(5)-(6) or (40) with the analytic derivatives of autopilot.outer_loop, all in G (Q15.16)."""
    K1, K2, g = K[K_K1], K[K_K2], K[K_GRAV]
    ct, st = gcos(th, ctr), gsin(th, ctr)
    cp, sp = gcos(ph, ctr), gsin(ph, ctr)
    tt = gdiv(st, ct, ctr)
    tp = gdiv(sp, cp, ctr)
    ct2 = gmul(ct, ct, ctr)
    ax = -gmul(g, tt, ctr)
    ay = gdiv(gmul(g, tp, ctr), ct, ctr)
    jx = -gdiv(gmul(g, dth, ctr), ct2, ctr)
    jy = gmul(g, add32(gdiv(dph, gmul(gmul(cp, cp, ctr), ct, ctr), ctr),
                       gdiv(gmul(gmul(tp, st, ctr), dth, ctr), ct2, ctr), ctr), ctr)
    a = add32(gmul(K1, add32(yd, -y, ctr), ctr), -gmul(K2, vy, ctr), ctr)
    da = add32(-gmul(K1, vy, ctr), -gmul(K2, ay, ctr), ctr)
    dda = add32(-gmul(K1, ay, ctr), -gmul(K2, jy, ctr), ctr)
    _asin_rates(a, da, dda, K[K_CLIP], K[K_ASIN_CLIP], out, 0, ctr)
    if fly:
        n = gmul(K2, add32(vxd, -vx, ctr), ctr)
        dn = -gmul(K2, ax, ctr)
        ddn = -gmul(K2, jx, ctr)
    else:
        n = add32(gmul(K1, add32(xd, -x, ctr), ctr), -gmul(K2, vx, ctr), ctr)
        dn = add32(-gmul(K1, vx, ctr), -gmul(K2, ax, ctr), ctr)
        ddn = add32(-gmul(K1, ax, ctr), -gmul(K2, jx, ctr), ctr)
    s = gdiv(G_ONE, cp, ctr)
    ds = gmul(gmul(sp, dph, ctr), gmul(s, s, ctr), ctr)
    dds = gmul(gmul(gmul(dph, dph, ctr), s, ctr), add32(2 * gmul(tp, tp, ctr), G_ONE, ctr), ctr)
    b = gmul(n, s, ctr)
    db = add32(gmul(dn, s, ctr), gmul(n, ds, ctr), ctr)
    ddb = add32(add32(gmul(ddn, s, ctr), 2 * gmul(dn, ds, ctr), ctr), gmul(n, dds, ctr), ctr)
    _asin_rates(b, db, ddb, K[K_CLIP], K[K_ASIN_CLIP], out, 3, ctr)
    out[3], out[4], out[5] = -out[3], -out[4], -out[5]


@njit(cache=True)
def _extrapolate(ref: np.ndarray, t: int, t2h: int, out: np.ndarray, ctr: np.ndarray) -> None:
    """AttitudeRef.at: phi + phi' t + phi'' t^2 / 2 and phi' + phi'' t (t and t^2/2 in G)."""
    for k in (0, 3):
        out[k] = add32(add32(ref[k], gmul(ref[k + 1], t, ctr), ctr), gmul(ref[k + 2], t2h, ctr), ctr)
        out[k + 1] = add32(ref[k + 1], gmul(ref[k + 2], t, ctr), ctr)
        out[k + 2] = ref[k + 2]


@njit(cache=True)
def _frame_xy(m: np.ndarray, origin: np.ndarray, ctr: np.ndarray) -> tuple[int, int, int, int]:
    """Position and velocity in the flying frame (rotated by the origin's yaw), G."""
    dx, dy = add32(m[M_X], -origin[0], ctr), add32(m[M_Y], -origin[1], ctr)
    vx, vy = m[M_VX] << 4, m[M_VY] << 4
    if origin[5] == 0:
        return dx, dy, vx, vy
    c, s = origin[4], origin[5]
    return (add32(gmul(c, dx, ctr), gmul(s, dy, ctr), ctr), add32(-gmul(s, dx, ctr), gmul(c, dy, ctr), ctr),
            add32(gmul(c, vx, ctr), gmul(s, vy, ctr), ctr), add32(-gmul(s, vx, ctr), gmul(c, vy, ctr), ctr))


@njit(cache=True)
def control_step(
    m: np.ndarray, wr: int, k: int, orient: bool, fly: bool, sp: np.ndarray, t: int, t2h: int,
    origin: np.ndarray, K: np.ndarray, idx: np.ndarray, n_in: np.ndarray, invw: np.ndarray, qsh: np.ndarray,
    offs: np.ndarray, w: np.ndarray, p: np.ndarray, tags: np.ndarray, shared: np.ndarray, n_alloc: np.ndarray,
    slots: np.ndarray, gam: np.ndarray, graw: np.ndarray, mask: int, sig: np.ndarray, z: np.ndarray,
    c: np.ndarray, tau: np.ndarray, u: np.ndarray, ref: np.ndarray, ref_now: np.ndarray, ctr: np.ndarray,
) -> None:
    """One inner-loop period of `FxController.step` after its mode check, compiled whole: on the k-th tick
    of the outer period, k = 0 runs the outer loop first (ORIENT has none: its reference is zero); the
    reference extrapolated to the tick (t and t^2/2 since the outer loop, G) or held; then `_inner`. The
    arrays after `t2h` are the controller's `kernel_state`, so the firmware's control task can run this in
    its own compiled tick. `sp`: the setpoint in G (x, y, z, heading, ORIENT's yaw step, vx, then 1 with an
    attitude setpoint's phi_d, theta_d, which replace the outer loop's, held to the next)."""
    if k == 0:
        if orient:
            ref[:] = 0
        elif sp[6] == 1:  # its cycles: the test and the six stores of the reference
            ref[:] = 0
            ref[0], ref[3] = sp[7], sp[8]
            charge(ctr, OP_BRANCH, 1)
            charge(ctr, OP_STORE, 6)
        else:
            x, y, vx, vy = _frame_xy(m, origin, ctr)
            _outer(x, y, vx, vy, m[M_PHI] << 3, m[M_THETA] << 3, m[M_DPHI] << 4, m[M_DTHETA] << 4, sp[0],
                   sp[1], fly, sp[5], K, ref, ctr)
    if K[K_EXTRAP] == 1:
        _extrapolate(ref, t, t2h, ref_now, ctr)
    else:
        ref_now[:] = ref
    _inner(m, wr, ref_now, sp, orient, origin, K, idx, n_in, invw, qsh, offs, w, p, tags, shared, n_alloc,
           slots, gam, graw, mask, sig, z, c, tau, u, ctr)


@njit(cache=True)
def _max_abs_used(arr: np.ndarray, tags: np.ndarray) -> np.ndarray:
    """max |weight| over the allocated slots of each channel (a debug read-out: no cycles charged)."""
    out = np.zeros(arr.shape[0], dtype=np.int64)
    for i in range(arr.shape[0]):
        for s in range(arr.shape[1]):
            if tags[i, s] != 0 and abs(arr[i, s]) > out[i]:
                out[i] = abs(arr[i, s])
    return out


@njit(cache=True)
def _trace_into(row: np.ndarray, ref_now: np.ndarray, u: np.ndarray, z: np.ndarray, c: np.ndarray,
               w: np.ndarray, pw: np.ndarray, tags: np.ndarray, wscale: np.ndarray) -> None:
    """The trace's controller columns phi_d, theta_d, u1-4, z1-4, wmax1-4, pmax1-4, c1-4 as floats."""
    row[TR_PHI_D] = ref_now[0] / G_ONE
    row[TR_THETA_D] = ref_now[3] / G_ONE
    for i in range(4):
        row[TR_U + i] = u[i] / (1 << F_U)
        row[TR_Z + i] = z[i] / (1 << F_Z)
        mw, mp = 0, 0
        for s in range(tags.shape[1]):
            if tags[i, s] != 0:
                mw = max(mw, abs(w[i, s]))
                mp = max(mp, abs(pw[i, s]))
        row[TR_WMAX + i] = mw * wscale[i]
        row[TR_PMAX + i] = mp * wscale[i]
        row[TR_C + i] = c[i] / (1 << F_Z)


_WSCALE = np.array([2.0 ** -f for f in F_W])


def _g(x: float) -> int:
    return QFormat(G_FRAC, 32).from_float(x)


def _frac_for(bound: float) -> int:
    """Fractional bits of a 32-bit value that must hold |x| <= bound."""
    return min(30, 31 - max(0, math.ceil(math.log2(bound)) + 1)) if bound > 0 else 30


class FxMeasurement(NamedTuple):
    """What the fixed-point controller is told: the estimator's output and W_r of the previous period."""

    state: np.ndarray  # x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi in MEAS_FRAC's formats
    w_r: int  # Q9.6


class FxController:
    """The fixed-point controller: `step` takes an FxMeasurement and returns u in Q27.4. Modes and
    setpoints as `autopilot.Controller`."""

    def __init__(self, params: ControllerParams, mode: str = Mode.HOVER, setpoint: Setpoint | None = None,
                 ctr: np.ndarray | None = None, weight_bits: int = 32) -> None:
        self.mode = check_mode(mode)
        self.weight_bits = check_weight_bits(weight_bits)
        size = params.hash_size
        if size & (size - 1):
            raise ValueError(
                f"hash_size {size} must be a power of two on the MCU (a mask instead of a 32-bit modulo)")
        self.p = params
        self.ctr = ctr if ctr is not None else np.zeros(16, dtype=np.int64)
        layers = params.layers
        self.mask = size - 1
        self.w = np.zeros((4, size), dtype=np.int64)
        self.pw = np.zeros((4, size), dtype=np.int64)
        self.tags = np.zeros((4, size), dtype=np.int64)
        self.shared = np.zeros((4, size), dtype=np.uint8)
        self.n_alloc = np.zeros(4, dtype=np.int64)
        self.slots = np.zeros((4, layers), dtype=np.int64)
        self.gam = np.zeros((4, layers), dtype=np.int64)
        self.graw = np.zeros((4, layers), dtype=np.int64)
        self.idx = np.zeros((4, MAX_INPUTS), dtype=np.int64)
        self.n_in = np.zeros(4, dtype=np.int64)
        self.invw = np.zeros((4, MAX_INPUTS), dtype=np.int64)
        self.qsh = np.zeros((4, MAX_INPUTS), dtype=np.int64)
        self.offs = np.zeros((4, layers, MAX_INPUTS), dtype=np.int64)
        for i, (names, idx) in enumerate(zip(params.inputs, channel_inputs(params), strict=True)):
            if len(names) > MAX_INPUTS:
                raise ValueError(f"the firmware's CMAC takes at most {MAX_INPUTS} inputs per channel")
            self.n_in[i] = len(names)
            for k, name in enumerate(names):
                self.idx[i, k] = idx[k]
                mnt, ex = const(1.0 / params.cell_widths[name])
                self.invw[i, k] = mnt
                self.qsh[i, k] = SIG_FRAC[name] + ex - 16
                if self.qsh[i, k] < 0:
                    raise ValueError(f"cell width of {name} too small for its Q format")
                for j in range(layers):
                    self.offs[i, j, k] = round(((j * params.displacement[k]) % layers) / layers * 65536)
        self.K = self._constants(params)
        self.K[K_WORD16] = 1 if weight_bits == 16 else 0
        self.sig = np.zeros(N_SIGNALS, dtype=np.int64)
        self.z = np.zeros(4, dtype=np.int64)
        self.c = np.zeros(4, dtype=np.int64)
        self.tau = np.zeros(4, dtype=np.int64)
        self.u = np.zeros(4, dtype=np.int64)
        self.ref = np.zeros(6, dtype=np.int64)
        self.ref_now = np.zeros(6, dtype=np.int64)
        self.origin = np.array([0, 0, 0, 0, G_ONE, 0], dtype=np.int64)
        self.setpoint = setpoint or Setpoint()
        self.tick = 0
        dt = 1.0 / params.f_inner
        self._age = [(_g(k * dt), _g(0.5 * (k * dt) ** 2)) for k in range(params.outer_ratio)]
        self._sp_key: tuple[object, ...] = ()
        self.setpoint_g = np.zeros(9, dtype=np.int64)  # the setpoint in G: x, y, z, heading, ORIENT's
        # yaw step, vx, an attitude's flag, phi_d and theta_d (`prepare` converts it when it changes)
        # the arrays `control_step` works on, in its order (created here once: never rebound)
        self.kernel_state = (self.origin, self.K, self.idx, self.n_in, self.invw, self.qsh, self.offs, self.w,
                             self.pw, self.tags, self.shared, self.n_alloc, self.slots, self.gam, self.graw,
                             self.mask, self.sig, self.z, self.c, self.tau, self.u, self.ref, self.ref_now)
        tol, tol_rate = orient_tolerances(params)
        self._tol = QFormat(F_ANG).from_float(tol) << 3  # in G, as the yaw error
        self._tol_rate = QFormat(F_RATE).from_float(tol_rate)

    @staticmethod
    def _constants(p: ControllerParams) -> np.ndarray:
        K = np.zeros(N_CONSTS, dtype=np.int64)
        dt = 1.0 / p.f_inner

        def put(base: int, vals: list[float]) -> None:
            for i, v in enumerate(vals):
                K[base + i], K[base + 4 + i] = const(v)

        ab = [dt * b for b in p.beta]
        ak = dt * p.kappa
        put(K_LAM, list(p.lam))
        put(K_K, list(p.k))
        put(K_INVB, [1.0 / b for b in p.b_hat])
        put(K_AB, ab)
        put(K_AN, [a * p.nu for a in ab])
        put(K_CR, [ak * p.rho] * 4)
        put(K_CE, [ak * (p.rho + p.eta)] * 4)
        put(K_AKA, [ak * p.alpha] * 4)
        put(K_ALPHA, [p.alpha] * 4)
        put(K_ABZ1, [a * p.zeta1 for a in ab])
        put(K_ABZ2, [a * p.zeta2 for a in ab])
        zmax = 2.0 ** (31 - F_Z)  # the largest z Q7.24 holds
        for i in range(4):
            K[K_FZ + i] = _frac_for(zmax * ab[i])  # |z - alpha tau| saturates at zmax too
            K[K_FT + i] = _frac_for(zmax * ak * p.alpha)
        K[K_DELTA] = QFormat(F_NORM, 32).from_float(p.delta)
        K[K_U1MAX] = QFormat(F_U, 32).from_float(p.u1_max) if p.u1_max > 0 else 0
        K[K_ADAPT] = 1 if p.adapt == "alt" else 0
        K[K_SCOPE_ALL] = 1 if p.scope == "all" else 0
        K[K_PBAR_ACTIVE] = 1 if p.pbar == "active" else 0
        K[K_TAU_VECTOR] = 1 if p.tau_norm == "vector" else 0
        K[K_LEARN] = 1
        K[K_K1], K[K_K2] = _g(p.K1), _g(p.K2)
        K[K_CLIP], K[K_ASIN_CLIP] = _g(p.asin_clip), _g(math.asin(p.asin_clip))
        K[K_GRAV] = _g(p.g)
        K[K_EXTRAP] = 1 if p.ref_hold == "extrapolate" else 0
        return K

    @property
    def learning_on(self) -> bool:
        return bool(self.K[K_LEARN])

    def set_learning(self, on: bool) -> None:
        self.K[K_LEARN] = 1 if on else 0

    def set_law(self, adapt: str, nu: float) -> None:
        """Switch the update law in flight (the weights stay): its flag and the e-mod leak constants."""
        self.p = self.p.with_(adapt=adapt, nu=nu)
        K = self._constants(self.p)
        self.K[K_ADAPT] = K[K_ADAPT]
        self.K[K_AN:K_AN + 8] = K[K_AN:K_AN + 8]

    def frame_origin(self) -> tuple[float, float, float, float]:
        g = float(1 << G_FRAC)
        o = self.origin
        return float(o[0]) / g, float(o[1]) / g, float(o[2]) / g, float(o[3]) / g

    def set_mode(self, mode: str, m: FxMeasurement | None = None) -> None:
        """As autopilot.Controller.set_mode: leaving ORIENT re-zeroes position and yaw at `m`."""
        new = check_mode(mode)
        if enters_flying_frame(self.mode, new) and m is not None:
            s = m.state
            opsi = int(s[M_PSI]) << 3
            self.origin[:] = (s[M_X], s[M_Y], s[M_Z], opsi, gcos(opsi, self.ctr), gsin(opsi, self.ctr))
            zero_position(self.setpoint)
        self.mode = new

    def step(self, meas: FxMeasurement) -> np.ndarray:
        """One inner-loop period; the outer loop first on every outer_ratio-th tick."""
        k, orient, fly, t, t2h = self.prepare(meas)
        control_step(meas.state, meas.w_r, k, orient, fly, self.setpoint_g, t, t2h, *self.kernel_state,
                     self.ctr)
        self.tick += 1
        return self.u

    def prepare(self, meas: FxMeasurement) -> tuple[int, bool, bool, int, int]:
        """What a step decides before `control_step`: ORIENT's end (back to HOVER, re-zeroed), the setpoint
        in G when it has changed; returns the tick within the outer period, whether it is ORIENT or FLY, and
        the reference's age (t and t^2/2, G)."""
        if self.mode == Mode.ORIENT:
            m = meas.state
            yaw_err = gwrap((int(m[M_PSI]) << 3) - _g(self.setpoint.heading))
            charge(self.ctr, OP_BRANCH, 4)
            if orient_done(yaw_err, int(m[M_DPSI]), self._tol, self._tol_rate):
                self.set_mode(Mode.HOVER, meas)
        sp = self.setpoint
        key = (sp.x, sp.y, sp.z, sp.heading, sp.vx, sp.attitude)
        if key != self._sp_key:  # the setpoint in G, converted when it changes
            self._sp_key = key
            att = sp.attitude
            self.setpoint_g[:] = (_g(sp.x), _g(sp.y), _g(sp.z), _g(sp.heading), _g(self.p.orient_yaw_step),
                                  _g(sp.vx or 0.0), 0 if att is None else 1, 0 if att is None else _g(att[0]),
                                  0 if att is None else _g(att[1]))
        k = self.tick % len(self._age)  # the age table has a row a tick of the outer period
        t, t2h = self._age[k]
        return k, self.mode == Mode.ORIENT, self.mode == Mode.FLY, t, t2h

    # ---- float views, for telemetry, traces and the agreement tests
    def _max_abs(self, arr: np.ndarray) -> list[float]:
        m = _max_abs_used(arr, self.tags)
        return [float(m[i]) / (1 << F_W[i]) for i in range(4)]

    def max_abs_w(self) -> list[float]:
        return self._max_abs(self.w)

    def max_abs_p(self) -> list[float]:
        return self._max_abs(self.pw)

    def trace_into(self, row: np.ndarray) -> None:
        _trace_into(row, self.ref_now, self.u, self.z, self.c, self.w, self.pw, self.tags, _WSCALE)

    def status(self) -> CmacStatus:
        used = [self.tags[i] != 0 for i in range(4)]
        w_norm = [float(np.linalg.norm(self.w[i][used[i]] / 2.0 ** F_W[i])) for i in range(4)]
        p_norm = [float(np.linalg.norm(self.pw[i][used[i]] / 2.0 ** F_W[i])) for i in range(4)]
        return CmacStatus(w_norm, p_norm, [abs(float(v)) / 2.0 ** F_Z for v in self.tau], self.max_abs_w(),
                          self.max_abs_p(), [int(n) for n in self.n_alloc], self.p.adapt, self.learning_on)

    def cells(self) -> list[dict[str, int]]:
        return [{"used": int(self.n_alloc[i]), "size": self.p.hash_size,
                 "collisions": int(self.shared[i].sum())} for i in range(4)]
