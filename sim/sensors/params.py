"""The sensors' figures, as records: each part's data-sheet values, the battery divider, the fix system, and
`SensorParams`, which groups them with the mode (real or ideal)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Literal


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


# ------------------------------------------------------------------------------------------- grouping
@dataclass(frozen=True)
class SensorParams:
    """All sensor figures, and the mode: "real" (noise, biases, offsets, filters, warm-up, latency) or
    "ideal" (the paper's perfect measurements, see `sim.sensors`)."""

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
