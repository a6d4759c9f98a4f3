"""Table 1 of the paper: the physical parameters of the real quadrotor."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

# where each parameter sits in QuadParams.as_array (the compiled kernels take the array)
P_B, P_D, P_JX, P_JY, P_JZ, P_JR, P_M, P_L, P_G, P_WMAX = range(10)


@dataclass(frozen=True)
class QuadParams:
    """Physical parameters (SI). Defaults are the paper's Table 1."""

    b: float = 3.13e-5  # thrust factor, N s^2
    d: float = 7.5e-7  # drag factor, N m s^2
    Jx: float = 6.228e-3  # kg m^2
    Jy: float = 6.225e-3
    Jz: float = 1.121e-2
    Jr: float = 6e-5  # rotor inertia, kg m^2
    m: float = 0.52  # kg
    L: float = 0.232  # m, rotor centre to centre of mass
    g: float = 9.81
    w_max: float = 0.0  # rotor speed cap in rad/s; 0 = no cap (the paper has none)

    def as_array(self) -> np.ndarray:
        """Packed for the compiled integrator: b, d, Jx, Jy, Jz, Jr, m, L, g, w_max (the P_* indices)."""
        return np.array(
            [self.b, self.d, self.Jx, self.Jy, self.Jz, self.Jr, self.m, self.L, self.g, self.w_max],
            dtype=np.float64,
        )

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @property
    def input_gains(self) -> tuple[float, float, float, float]:
        """b1..b4 of (41)-(46) about hover (level, cos ph cos th = 1): each channel's acceleration per
        unit of its control u_i, in (rad/s)^2 of rotor speed squared: b/m (Z0), L b/Jx, L b/Jy, d/Jz."""
        return (self.b / self.m, self.L * self.b / self.Jx, self.L * self.b / self.Jy, self.d / self.Jz)

    @property
    def hover_speed(self) -> float:
        """Rotor speed at hover, each rotor carrying a quarter of the weight."""
        return float(np.sqrt(self.m * self.g / (4.0 * self.b)))
