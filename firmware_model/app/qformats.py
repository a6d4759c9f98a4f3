"""The Q formats of the firmware's signals: how many fractional bits each carries, written once.

The estimator produces the measurement in MEAS_FRAC's formats, the controller computes in the rest and
the vehicle link reads them back as floats; `docs/firmware.md` has the table (`Q_FORMATS`) and the error
bound the formats give.
"""

from __future__ import annotations

import numpy as np

from autopilot.params import INPUT_NAMES
from firmware_model.app.fxmath import G_FRAC
from firmware_model.chip.cpu import QFormat

# ---- the Q formats (fractional bits) of every signal
F_POS, F_VEL, F_ANG, F_RATE = 16, 12, 13, 12  # estimator outputs: Q15.16 (32 bit), Q3.12, Q2.13, Q3.12
MEAS_FRAC = np.array([F_POS] * 3 + [F_VEL] * 3 + [F_ANG] * 3 + [F_RATE] * 3, dtype=np.int64)  # MEASURED order
F_Z = 24  # sliding errors z_i: Q7.24, 32 bit
F_GAM = 15  # normalised basis Gamma_j: Q0.15
F_WHI = (13, 15, 15, 15)  # weight high words (what the output multiplies): Q2.13 (Z0), Q0.15 (attitude)
F_W = tuple(f + 16 for f in F_WHI)  # the 32-bit weights w and p: Q2.29, Q0.31
F_C = tuple(f + F_GAM for f in F_WHI)  # c_i = Gamma w: Q2.28, Q0.30 (32 bit)
F_U = 4  # controls u (eq. 41 units, rad^2/s^2): Q27.4, 32 bit
F_WR = 6  # rotor speeds and W_r: Q9.6
F_NORM = 16  # ||z||, ||tau||: Q15.16
SIG_FRAC = {n: G_FRAC for n in INPUT_NAMES} | {"z1": F_Z, "z2": F_Z, "z3": F_Z, "z4": F_Z, "wdelta": F_WR}

Q_FORMATS: dict[str, tuple[QFormat, str]] = {
    "position X0 Y0 Z0": (QFormat(F_POS, 32), "m"),
    "velocity": (QFormat(F_VEL), "m/s"),
    "roll, pitch, yaw": (QFormat(F_ANG), "rad"),
    "angular rates": (QFormat(F_RATE), "rad/s"),
    "outer loop (G) and attitude reference": (QFormat(G_FRAC, 32), "rad, rad/s, rad/s^2"),
    "z1..z4": (QFormat(F_Z, 32), "m/s, rad/s"),
    "Gamma_j": (QFormat(F_GAM), "1"),
    "w, p (Z0)": (QFormat(F_W[0], 32), "c units"),
    "w, p (roll, pitch, yaw)": (QFormat(F_W[1], 32), "c units"),
    "c, tau (Z0)": (QFormat(F_C[0], 32), "c units"),
    "c, tau (roll, pitch, yaw)": (QFormat(F_C[1], 32), "c units"),
    "||z||, ||tau||": (QFormat(F_NORM, 32), "1"),
    "u1..u4": (QFormat(F_U, 32), "rad^2/s^2"),
    "W_i, W_r": (QFormat(F_WR), "rad/s"),
}


def quantise_measurement(v: list[float] | tuple[float, ...] | np.ndarray) -> np.ndarray:
    """A float state (x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi) in the estimator's formats."""
    out = np.zeros(12, dtype=np.int64)
    for i in range(12):
        q = QFormat(int(MEAS_FRAC[i]), 32 if i < 3 else 16)
        out[i] = q.from_float(float(v[i]))
    return out


def measurement_floats(m: np.ndarray) -> list[float]:
    """The estimator's output (MEAS_FRAC's formats) as floats: exact, each a power-of-two fraction."""
    return [float(m[i]) / (1 << int(MEAS_FRAC[i])) for i in range(12)]


def quantise_wr(w_r: float) -> int:
    return QFormat(F_WR).from_float(w_r)
