"""The controller's interface, and the rules every implementation of it follows.

Two implementations fly the paper's law: `autopilot.Controller` in floating point (the reference) and the
MCU's fixed-point port (`firmware_model.app.controller_fx.FxController`). Whatever hosts one (the ideal
engine, the emulated firmware, its vehicle link) uses only `ControlLaw`. The rules they share live here
or beside the algorithm (the CMAC hash in `autopilot.cmac`, the slot rule in `autopilot.update_laws`), as
public names the port imports, so that the two cannot drift apart:

- the modes and their names (Appendix B): ORIENT, HOVER, FLY;
- the end of ORIENT: the yaw within `orient_tol` of the heading and its rate within 10x that;
- the flying frame: leaving ORIENT puts its origin at the aircraft's position and yaw, and the position
  setpoint at that origin;
- the CMAC inputs: one signal vector in `INPUT_NAMES` order, from which each channel takes its inputs;
- the measurement as a vector, in `MEASURED` order (the estimator's output, the plant's state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import StrEnum
from typing import Protocol, TypeVar

import numpy as np
from numba import njit

from autopilot.params import INPUT_NAMES, ControllerParams


class Mode(StrEnum):
    """The controller's modes (Appendix B)."""

    ORIENT = "orient"  # yaw to the heading, roll and pitch level, height held
    HOVER = "hover"  # hold the position setpoint in the flying frame, (5)-(6)
    FLY = "fly"  # forward at a speed, (40)


def check_mode(mode: str) -> Mode:
    """The mode named, or ValueError naming the choices."""
    try:
        return Mode(mode)
    except ValueError:
        raise ValueError(f"mode must be one of {', '.join(Mode)}; got {mode!r}") from None


@dataclass
class Setpoint:
    """Where to be, in the flying frame (after the orientation mode re-zeroes it)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float | None = None  # forward speed for FLY (eq. 40)
    heading: float = 0.0  # world yaw the ORIENT mode turns to
    attitude: tuple[float, float] | None = None  # phi_d, theta_d flown instead of the outer loop's (5)-(6)


@dataclass(frozen=True)
class Measurement:
    """What the controller is told: position, velocity (world, Z up), attitude and its rates."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    phi: float
    theta: float
    psi: float
    dphi: float
    dtheta: float
    dpsi: float
    w_r: float = 0.0  # W_r of the previous control period (W_Delta of Appendix C.1)

    @staticmethod
    def from_vec(v: list[float] | tuple[float, ...], w_r: float = 0.0) -> Measurement:
        """From a vector in MEASURED order (the plant's state and the estimator's output are)."""
        a = [float(e) for e in v[:12]]
        return Measurement(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], w_r)


# the measurement as a vector (an estimator's output, a plant's state): its order, and where each sits
MEASURED = tuple(f.name for f in fields(Measurement))[:12]
M_X, M_Y, M_Z, M_VX, M_VY, M_VZ, M_PHI, M_THETA, M_PSI, M_DPHI, M_DTHETA, M_DPSI = range(len(MEASURED))


ORIENT_RATE_FACTOR = 10.0  # ORIENT ends once |dpsi| is within this times orient_tol (rad/s)


def orient_tolerances(p: ControllerParams) -> tuple[float, float]:
    """ORIENT ends when |psi - heading| < the first (rad) and |dpsi| < the second (rad/s)."""
    return p.orient_tol, ORIENT_RATE_FACTOR * p.orient_tol


def orient_done(yaw_err: float, yaw_rate: float, tol_angle: float, tol_rate: float) -> bool:
    """The end of ORIENT, in floats or in an implementation's integers (same comparisons)."""
    return abs(yaw_err) < tol_angle and abs(yaw_rate) < tol_rate


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """A yaw error into (-pi, pi], unchanged (bit for bit) if it is there already: the estimators' yaw is
    wrapped, so an error across +-pi is the short way round, never a full turn (the port's gwrap; the
    wire's own, in NED, is mavdialect.ned.wrap_pi: the two layers may not import each other). Compiled:
    the float controller's inner loop calls it in its kernel."""
    if -math.pi < a <= math.pi:
        return a
    if not math.isfinite(a):
        return math.nan
    a = float(np.fmod(a + math.pi, 2.0 * math.pi))  # C fmod, as math.fmod: exact
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def to_flying_frame(origin: tuple[float, float, float, float], x: float, y: float,
                    z: float) -> tuple[float, float, float]:
    """A point of the measurement's frame in the flying frame of `origin` (x, y rotated by its psi)."""
    ox, oy, oz, opsi = origin
    if origin == (0.0, 0.0, 0.0, 0.0):
        return x, y, z  # the frame at boot: the same numbers, bit for bit
    c, s = math.cos(opsi), math.sin(opsi)
    dx, dy = x - ox, y - oy
    return c * dx + s * dy, -s * dx + c * dy, z - oz


def enters_flying_frame(old: Mode, new: Mode) -> bool:
    """Leaving ORIENT for HOVER or FLY re-zeroes position and yaw at the aircraft: the flying frame."""
    return old == Mode.ORIENT and new != Mode.ORIENT


def zero_position(sp: Setpoint) -> None:
    """The position setpoint at the new flying frame's origin."""
    sp.x = sp.y = sp.z = 0.0


_SIGNAL = {n: i for i, n in enumerate(INPUT_NAMES)}
S_PHI, S_THETA, S_DPHI, S_DTHETA, S_DPSI = (_SIGNAL[n] for n in ("phi", "theta", "dphi", "dtheta", "dpsi"))
S_Z1, S_Z2, S_Z3, S_Z4 = (_SIGNAL[n] for n in ("z1", "z2", "z3", "z4"))
S_WDELTA, S_PHI_D, S_THETA_D = (_SIGNAL[n] for n in ("wdelta", "phi_d", "theta_d"))
N_SIGNALS = len(INPUT_NAMES)


@njit(cache=True)
def fill_signals(sig: np.ndarray, phi: float, theta: float, dphi: float, dtheta: float, dpsi: float,
                 z1: float, z2: float, z3: float, z4: float, w_delta: float, phi_d: float,
                 theta_d: float) -> None:
    """The CMAC signal vector, in INPUT_NAMES order (floats, or integers in their Q formats)."""
    sig[S_PHI] = phi
    sig[S_THETA] = theta
    sig[S_DPHI] = dphi
    sig[S_DTHETA] = dtheta
    sig[S_DPSI] = dpsi
    sig[S_Z1] = z1
    sig[S_Z2] = z2
    sig[S_Z3] = z3
    sig[S_Z4] = z4
    sig[S_WDELTA] = w_delta
    sig[S_PHI_D] = phi_d
    sig[S_THETA_D] = theta_d


def channel_inputs(p: ControllerParams) -> tuple[tuple[int, ...], ...]:
    """Per channel (Z0, roll, pitch, yaw), the indices into the signal vector of its CMAC's inputs."""
    return tuple(tuple(_SIGNAL[n] for n in names) for names in p.inputs)


# what `ControlLaw.trace_into` writes: the trace's controller columns, and where each group starts
CONTROLLER_COLUMNS = ("phi_d", "theta_d", "u1", "u2", "u3", "u4", "z1", "z2", "z3", "z4",
                      "wmax1", "wmax2", "wmax3", "wmax4", "pmax1", "pmax2", "pmax3", "pmax4",
                      "c1", "c2", "c3", "c4")
TR_PHI_D, TR_THETA_D, TR_U, TR_Z, TR_WMAX, TR_PMAX, TR_C = (
    CONTROLLER_COLUMNS.index(n) for n in ("phi_d", "theta_d", "u1", "z1", "wmax1", "pmax1", "c1"))


@dataclass(frozen=True)
class CmacStatus:
    """The CMACs as the vehicle link reports them (QS_CMAC_STATUS), per channel Z0, roll, pitch, yaw."""

    w_norm: list[float]  # ||w|| (a slot never allocated holds 0)
    p_norm: list[float]  # ||p||
    tau_norm: list[float]  # |tau_i|
    w_max: list[float]  # max |w|
    p_max: list[float]  # max |p|
    cells: list[int]  # slots allocated
    adapt: str  # "alt" or "emod"
    learning: bool


MeasT = TypeVar("MeasT", contravariant=True)
OutT = TypeVar("OutT", covariant=True)


class ControlLaw(Protocol[MeasT, OutT]):
    """One inner-loop period at a time (the outer loop inside, every outer_ratio-th tick), on the
    implementation's own numbers: floats for the reference, Q formats for the port."""

    setpoint: Setpoint
    tick: int  # inner-loop periods run
    mode: Mode

    @property
    def learning_on(self) -> bool: ...

    def step(self, m: MeasT) -> OutT:
        """The controls u of this period (eq. 41 units)."""

    def set_law(self, adapt: str, nu: float) -> None:
        """Switch the update law in flight; the weights stay."""

    def set_learning(self, on: bool) -> None:
        """Let the weights learn, or freeze them (the CMAC still outputs)."""

    def set_mode(self, mode: str, m: MeasT | None = None) -> None:
        """Switch mode; leaving ORIENT with a measurement enters the flying frame there."""

    def status(self) -> CmacStatus: ...

    def frame_origin(self) -> tuple[float, float, float, float]:
        """The flying frame's origin x, y, z (m) and psi (rad), in the measurement's frame: HOVER holds
        position relative to it, and the yaw psi; height is relative to its z in every mode."""

    def trace_into(self, row: np.ndarray) -> None:
        """The CONTROLLER_COLUMNS of this period, as floats, into row."""

    def max_abs_w(self) -> list[float]: ...

    def max_abs_p(self) -> list[float]: ...

    def cells(self) -> list[dict[str, int]]:
        """Per channel: slots used, table size, slots shared by a collision."""
