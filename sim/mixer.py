"""Eq. (41)/(42): controls u <-> squared rotor speeds W^2.

u = M W^2 with M rows [1 1 1 1], [0 -1 0 1], [-1 0 1 0], [1 -1 1 -1]. The inverse is applied and then
clipped at zero (a rotor cannot pull) and at the optional speed cap, so the plant gets only what real
rotors can give.
"""

from __future__ import annotations

import numpy as np
from numba import njit

M = np.array([[1, 1, 1, 1], [0, -1, 0, 1], [-1, 0, 1, 0], [1, -1, 1, -1]], dtype=np.float64)


def rotor_speeds_sq(u1: float, u2: float, u3: float, u4: float, w_max: float = 0.0) -> np.ndarray:
    """W^2 = M^-1 u, each clipped to [0, w_max^2] (no upper clip when w_max is 0)."""
    w2 = np.empty(4)
    mix_into(u1, u2, u3, u4, w_max, w2)
    return w2


@njit(cache=True)
def mix_into(u1: float, u2: float, u3: float, u4: float, w_max: float, w2: np.ndarray) -> float:
    """`rotor_speeds_sq` into w2 (compiled: the engine mixes every tick); returns W_r of (3) for it. The clip
    is numpy's maximum and minimum: NaN stays NaN, and a negative or zero W^2 becomes +0."""
    a = 0.25 * u1
    q = 0.25 * u4
    w2[0] = a - 0.5 * u3 + q
    w2[1] = a - 0.5 * u2 - q
    w2[2] = a + 0.5 * u3 + q
    w2[3] = a + 0.5 * u2 - q
    cap = w_max * w_max
    for i in range(4):
        v = w2[i]
        if v == v:
            if not v > 0.0:
                w2[i] = 0.0
            elif w_max > 0.0 and v > cap:
                w2[i] = cap
    return float(-np.sqrt(w2[0]) + np.sqrt(w2[1]) - np.sqrt(w2[2]) + np.sqrt(w2[3]))


def controls_from_speeds_sq(w2: np.ndarray) -> np.ndarray:
    """u = M W^2: what the rotors actually deliver after the clip."""
    return M @ np.asarray(w2, dtype=np.float64)


def rotor_rate_sum(w2: np.ndarray) -> float:
    """Eq. (3): W_r = -W1 + W2 - W3 + W4 (the net rotor speed behind the gyroscopic term)."""
    w = np.sqrt(np.maximum(np.asarray(w2, dtype=np.float64), 0.0))
    return float(-w[0] + w[1] - w[2] + w[3])
