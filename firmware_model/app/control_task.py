"""The 50 Hz control task as the firmware runs it: the control law on the estimator's output, then the
mixer into PWM duties.

The firmware is built with one of two: the fixed-point port (`FixedPointTask`: FxController and the
integer mixer, every cycle charged) or autopilot's float reference on the same estimator output
(`FloatTask`: the float Controller and the same mixer in double precision, charged nothing). Both hold
their law as `law`, the `autopilot.law.ControlLaw` the firmware and its vehicle link talk to.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
from numba import njit

from autopilot import Controller, ControllerParams, Measurement, Mode, Setpoint
from autopilot.law import ControlLaw
from firmware_model.app.controller_fx import FxController, FxMeasurement, control_step
from firmware_model.app.fxmath import scale
from firmware_model.app.qformats import F_U, F_WR, measurement_floats
from firmware_model.chip.cpu import OP_STORE, add32, charge, ediv, emul, isqrt32, sat


@njit(cache=True)
def mix_fixed(u: np.ndarray, kmv_q6: int, span: int, lo: int, duty: np.ndarray, w: np.ndarray,
              ctr: np.ndarray) -> int:
    """W^2 = M^-1 u (clipped at 0), W = sqrt, duty = lo + span W / (Km V); returns W_r in Q9.6."""
    u1, u2, u3, u4 = u[0], u[1], u[2], u[3]
    w2 = (add32(add32(u1, -2 * u3, ctr), u4, ctr), add32(add32(u1, -2 * u2, ctr), -u4, ctr),
          add32(add32(u1, 2 * u3, ctr), u4, ctr), add32(add32(u1, 2 * u2, ctr), -u4, ctr))
    for i in range(4):
        q = (w2[i] + 2) >> 2  # W_i^2 in Q27.4
        q = q if q > 0 else 0
        wi = isqrt32(sat(q << (2 * F_WR - F_U), 0, 0xFFFFFFFF, ctr), ctr)  # Q.6
        wi = wi if wi < 0xFFFF else 0xFFFF
        w[i] = wi
        num = emul(wi, span, ctr) + (kmv_q6 >> 1)
        c, _ = ediv(num, kmv_q6, ctr)
        duty[i] = lo + (c if c < span else span)
        charge(ctr, OP_STORE, 2)
    return int(-w[0] + w[1] - w[2] + w[3])


@njit(cache=True)
def full_speed_q6(vq10: int, km_m: int, km_e: int, ctr: np.ndarray) -> int:
    """Km V, the rotor speed of full throttle at the battery's volts (Q5.10), in Q9.6 (1 to 0xFFFF): what
    the mixer scales the duties by and the commanded speeds are clipped to. km: (mantissa, exponent)."""
    return min(max(scale(vq10, km_m, km_e + 10 - F_WR, ctr), 1), 0xFFFF)


@njit(cache=True)
def _step_mix_fixed(m: np.ndarray, wr: int, k: int, orient: bool, fly: bool, sp: np.ndarray, t: int, t2h: int,
                    state: tuple[Any, ...], u: np.ndarray, vq10: int, km_m: int, km_e: int, span: int,
                    lo: int, duty: np.ndarray, w: np.ndarray, w_cmd: np.ndarray,
                    ctr: np.ndarray) -> tuple[int, int]:
    """`FixedPointTask.step_mix` in one compiled call: the law's step, the cycle count there, the mixer.
    Numba's cache keys on this file only: after editing controller_fx's kernels, edit this one too (or
    remove firmware_model/app/__pycache__/control_task.*.nb*), or it runs the kernels it was built with."""
    control_step(m, wr, k, orient, fly, sp, t, t2h, *state, ctr)  # type: ignore[call-arg]  # (the stub)
    c_law = ctr[0]
    kmv = full_speed_q6(vq10, km_m, km_e, ctr)
    wr_new = mix_fixed(u, kmv, span, lo, duty, w, ctr)
    for i in range(4):
        w_cmd[i] = min(w[i], kmv)  # as the duty has them: at most full throttle
    return wr_new, c_law


def mix_float(u: list[float], kmv: float, span: int, lo: int) -> tuple[list[int], float, list[float]]:
    """The float reference's mixer: the same steps in double precision, the duty rounded to a count; the
    duties, W_r and the rotor speeds."""
    u1, u2, u3, u4 = u
    w2 = [0.25 * u1 - 0.5 * u3 + 0.25 * u4, 0.25 * u1 - 0.5 * u2 - 0.25 * u4,
          0.25 * u1 + 0.5 * u3 + 0.25 * u4, 0.25 * u1 + 0.5 * u2 - 0.25 * u4]
    w = [math.sqrt(max(v, 0.0)) for v in w2]
    duty = [lo + min(span, max(0, math.floor(span * wi / kmv + 0.5))) for wi in w]
    return duty, -w[0] + w[1] - w[2] + w[3], w


ARITHS = ("fixed", "float")  # the two builds: the integer port, the float reference


def check_arith(arith: str) -> str:
    if arith not in ARITHS:
        raise ValueError(f"arith must be one of {', '.join(ARITHS)}, not {arith!r}")
    return arith


class ControlTask(Protocol):
    """The control law and the mixer, on the firmware's numbers: the estimator's Q formats in, W_r and the
    motor constant in Q9.6, duties in PWM counts out."""

    @property
    def law(self) -> ControlLaw[Any, Any]: ...

    def step(self, m: np.ndarray, wr_q6: int) -> Any:
        """The law's controls u for this tick, in the law's own numbers."""

    def mix(self, u: Any, kmv_q6: int, span: int, lo: int, duty: np.ndarray) -> int:
        """The duties for u into `duty`; W_r of the new rotor speeds, Q9.6."""

    def step_mix(self, m: np.ndarray, wr_q6: int, vq10: int, km: tuple[int, int], span: int, lo: int,
                 duty: np.ndarray, w_cmd: np.ndarray) -> tuple[int, int]:
        """The tick's `step`, then `mix` at full speed Km V (`full_speed_q6`, km as (mantissa, exponent),
        vq10 the battery in Q5.10) and the commanded speeds clipped to it into `w_cmd`: W_r of the new
        speeds (Q9.6), and the cycle counter between the law and the mixer (the firmware books them
        apart)."""

    @property
    def w_q6(self) -> np.ndarray:
        """The rotor speeds the last `mix` asked for, Q9.6 (rad/s)."""


class FixedPointTask:
    """The integer port, every operation charged to the CPU's counters."""

    def __init__(self, cp: ControllerParams, mode: Mode, sp: Setpoint, ctr: np.ndarray,
                 weight_bits: int = 32) -> None:
        self.law = FxController(cp, mode, sp, ctr, weight_bits)
        self.ctr = ctr
        self.w_q6 = np.zeros(4, dtype=np.int64)  # the rotor speeds the mixer computed

    def step(self, m: np.ndarray, wr_q6: int) -> np.ndarray:
        return self.law.step(FxMeasurement(m, wr_q6))

    def mix(self, u: np.ndarray, kmv_q6: int, span: int, lo: int, duty: np.ndarray) -> int:
        return mix_fixed(u, kmv_q6, span, lo, duty, self.w_q6, self.ctr)

    def step_mix(self, m: np.ndarray, wr_q6: int, vq10: int, km: tuple[int, int], span: int, lo: int,
                 duty: np.ndarray, w_cmd: np.ndarray) -> tuple[int, int]:
        law = self.law
        meas = FxMeasurement(m, wr_q6)
        k, orient, fly, t, t2h = law.prepare(meas)
        out = _step_mix_fixed(m, wr_q6, k, orient, fly, law.setpoint_g, t, t2h, law.kernel_state, law.u, vq10,
                              km[0], km[1], span, lo, duty, self.w_q6, w_cmd, self.ctr)
        law.tick += 1
        return out


class FloatTask:
    """The float reference on the same estimator output, converted from its Q formats; charged nothing."""

    def __init__(self, cp: ControllerParams, mode: Mode, sp: Setpoint, ctr: np.ndarray) -> None:
        self.law = Controller(cp, mode, sp)
        self.ctr = ctr  # the firmware's own fixed-point work around the law (the motor constant's scale)
        self.w_q6 = np.zeros(4, dtype=np.int64)

    def step(self, m: np.ndarray, wr_q6: int) -> list[float]:
        return self.law.step(Measurement.from_vec(measurement_floats(m), wr_q6 / (1 << F_WR)))

    def mix(self, u: list[float], kmv_q6: int, span: int, lo: int, duty: np.ndarray) -> int:
        d, wr, w = mix_float(u, kmv_q6 / 64.0, span, lo)
        duty[:] = d
        self.w_q6[:] = [min(round(v * 64), 0xFFFF) for v in w]
        return round(wr * (1 << F_WR))

    def step_mix(self, m: np.ndarray, wr_q6: int, vq10: int, km: tuple[int, int], span: int, lo: int,
                 duty: np.ndarray, w_cmd: np.ndarray) -> tuple[int, int]:
        u = self.step(m, wr_q6)
        c_law = int(self.ctr[0])
        kmv = full_speed_q6(vq10, km[0], km[1], self.ctr)
        wr = self.mix(u, kmv, span, lo, duty)
        np.minimum(self.w_q6, kmv, out=w_cmd)
        return wr, c_law


def control_task(arith: str, cp: ControllerParams, mode: Mode, sp: Setpoint, ctr: np.ndarray,
                 weight_bits: int = 32) -> ControlTask:
    """The task the firmware is built with: "fixed" (the port, its weights in `weight_bits` words) or
    "float" (the reference)."""
    if check_arith(arith) == "fixed":
        return FixedPointTask(cp, mode, sp, ctr, weight_bits)
    return FloatTask(cp, mode, sp, ctr)
