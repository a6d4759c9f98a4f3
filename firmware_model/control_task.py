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
from firmware_model.controller_fx import F_U, F_WR, FxController, FxMeasurement, measurement_floats
from firmware_model.fixedpoint import OP_STORE, add32, charge, ediv, emul, isqrt32, sat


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

    @property
    def w_q6(self) -> np.ndarray:
        """The rotor speeds the last `mix` asked for, Q9.6 (rad/s)."""


class FixedPointTask:
    """The integer port, every operation charged to the CPU's counters."""

    def __init__(self, cp: ControllerParams, mode: Mode, sp: Setpoint, ctr: np.ndarray) -> None:
        self.law = FxController(cp, mode, sp, ctr)
        self.ctr = ctr
        self.w_q6 = np.zeros(4, dtype=np.int64)  # the rotor speeds the mixer computed

    def step(self, m: np.ndarray, wr_q6: int) -> np.ndarray:
        return self.law.step(FxMeasurement(m, wr_q6))

    def mix(self, u: np.ndarray, kmv_q6: int, span: int, lo: int, duty: np.ndarray) -> int:
        return mix_fixed(u, kmv_q6, span, lo, duty, self.w_q6, self.ctr)


class FloatTask:
    """The float reference on the same estimator output, converted from its Q formats; charged nothing."""

    def __init__(self, cp: ControllerParams, mode: Mode, sp: Setpoint) -> None:
        self.law = Controller(cp, mode, sp)
        self.w_q6 = np.zeros(4, dtype=np.int64)

    def step(self, m: np.ndarray, wr_q6: int) -> list[float]:
        return self.law.step(Measurement.from_vec(measurement_floats(m), wr_q6 / (1 << F_WR)))

    def mix(self, u: list[float], kmv_q6: int, span: int, lo: int, duty: np.ndarray) -> int:
        d, wr, w = mix_float(u, kmv_q6 / 64.0, span, lo)
        duty[:] = d
        self.w_q6[:] = [min(round(v * 64), 0xFFFF) for v in w]
        return round(wr * (1 << F_WR))


def control_task(arith: str, cp: ControllerParams, mode: Mode, sp: Setpoint, ctr: np.ndarray) -> ControlTask:
    """The task the firmware is built with: "fixed" (the port) or "float" (the reference)."""
    if check_arith(arith) == "fixed":
        return FixedPointTask(cp, mode, sp, ctr)
    return FloatTask(cp, mode, sp)
