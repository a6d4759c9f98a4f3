"""Controller parameters: Table 2 of the paper, plus every value the paper leaves unsaid, by name.

Presets:
- ``paper-literal``: Table 2 exactly, inner loop at 50 Hz. Unstable under the zero-order hold (the loop
  gains b_i / b_i^ of about 6, 117, 117, 669 /s are far above what a 20 ms sample period supports).
- ``paper``: Table 2 gains, inner loop fast enough (1 kHz) for the sampled loop to behave like the
  continuous one the paper must have simulated.
- ``mcu``: 50 Hz inner loop as the real MC9S12 runs it, B^ retuned so every loop gain times the sample
  period is about 0.4-0.5, with Lambda and the learning rates scaled to match (docs/reproduction.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

# Table 2's input cell sizes, plus 0.5 rad for the desired angles (q in (48) lists them; Table 2 doesn't).
TABLE2_CELL_WIDTHS: dict[str, float] = {
    "phi": 0.5,
    "theta": 0.5,
    "dphi": 0.5,
    "dtheta": 0.5,
    "dpsi": 0.05,
    "z1": 2.5,
    "z2": 0.25,
    "z3": 0.25,
    "z4": 0.025,
    "wdelta": 250.0,
    "phi_d": 0.5,
    "theta_d": 0.5,
}

INPUT_NAMES = tuple(TABLE2_CELL_WIDTHS)
ADAPT_LAWS = ("alt", "emod")  # alternate weights (27)-(28), e-modification (21)


@dataclass(frozen=True)
class ControllerParams:
    """All controller parameters. Tuples of four are per channel: (Z0, roll, pitch, yaw)."""

    # --- Table 2
    k: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    b_hat: tuple[float, float, float, float] = (1e-5, 1e-5, 1e-5, 1e-7)
    beta: tuple[float, float, float, float] = (0.4, 0.2, 0.2, 0.2)
    layers: int = 10
    cell_widths: dict[str, float] = field(default_factory=lambda: dict(TABLE2_CELL_WIDTHS))
    # --- Section 5: update-law constants
    adapt: str = "alt"  # "alt" (alternate weights, (27)-(28)) or "emod" (e-modification, (21))
    nu: float = 0.05
    alpha: float = 5.0
    zeta1: float = 0.1
    zeta2: float = 10.0
    kappa: float = 0.5
    eta: float = 0.026
    rho: float = 0.02
    delta: float = 0.01
    # --- not in the paper: chosen by experiment (docs/reproduction.md)
    lam: tuple[float, float, float, float] = (5.0, 5.0, 5.0, 5.0)  # Lambda of (47), one per channel
    K1: float = 0.1  # outer loop position gain (5)-(6)
    K2: float = 0.14  # outer loop velocity gain
    asin_clip: float = 0.5  # |argument| of the asin in (5), (6), (40) is clipped here (30 deg)
    inputs: tuple[tuple[str, ...], ...] = (
        ("z1", "phi", "theta"),
        ("z2", "dtheta", "dpsi", "wdelta"),
        ("z3", "dphi", "dpsi", "wdelta"),
        ("z4", "dphi", "dtheta"),
    )
    hash_size: int = 2048  # weight slots per channel (each slot holds w and p)
    displacement: tuple[int, ...] = (1, 3, 7, 9, 11, 13)  # layer offset of input i: (j * d_i mod m) / m
    tau_norm: str = "vector"  # "vector": ||tau|| over all four, as printed; "channel": |tau_i| per channel
    pbar: str = "table"  # "table": mean of p over the channel's allocated cells; "active": its active cells
    scope: str = "active"  # "active": update the activated weights; "all": every allocated weight
    ref_hold: str = "extrapolate"  # between 5 Hz outer updates: "extrapolate" (Taylor) or "zoh"
    u1_max: float = 0.0  # optional clip of u1 in the controller; 0 = none
    # --- loop rates
    f_inner: float = 50.0
    f_outer: float = 5.0
    # --- orientation mode
    orient_tol: float = 0.02  # rad: |psi - heading| below this (and |dpsi| below 10x) ends the mode
    orient_yaw_step: float = 0.3  # rad: largest yaw error the orientation mode commands at once
    g: float = 9.81  # used only to estimate accelerations for the analytic derivatives of phi_d, theta_d

    def __post_init__(self) -> None:
        check(self)

    def with_(self, **kw: Any) -> ControllerParams:
        return replace(self, **kw)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def outer_ratio(self) -> int:
        return round(self.f_inner / self.f_outer)

    def rate(self, f_inner: float) -> dict[str, float]:
        """The overrides that run the inner loop at f_inner: the outer loop keeps its share of the ticks
        (a tenth in mcu and paper-literal)."""
        return {"f_inner": float(f_inner), "f_outer": f_inner / self.outer_ratio}


def _positive(name: str, v: float) -> None:
    if not (v > 0.0 and v < float("inf")):
        raise ValueError(f"{name} must be a positive finite number, got {v}")


def check(p: ControllerParams) -> None:
    """Refuse a configuration that cannot work, with a message that names the culprit."""
    if p.adapt not in ADAPT_LAWS:
        raise ValueError(f"adapt must be 'alt' or 'emod', not {p.adapt!r}")
    for name in ("k", "b_hat", "beta", "lam"):
        vals = getattr(p, name)
        if len(vals) != 4:
            raise ValueError(f"{name} needs four values (Z0, roll, pitch, yaw), got {len(vals)}")
        for i, v in enumerate(vals):
            _positive(f"{name}[{i}]", v)
    for name in ("alpha", "zeta1", "zeta2", "kappa", "eta", "rho", "K1", "K2", "f_inner", "f_outer",
                 "orient_tol", "orient_yaw_step", "g"):
        _positive(name, getattr(p, name))
    for name in ("nu", "delta", "u1_max"):
        v = getattr(p, name)
        if not (v >= 0.0 and v < float("inf")):
            raise ValueError(f"{name} must be a non-negative finite number, got {v}")
    if not (0.0 < p.asin_clip < 1.0):
        raise ValueError(f"asin_clip must be in (0, 1), got {p.asin_clip}")
    if p.layers < 1 or p.hash_size < p.layers:
        raise ValueError(f"need layers >= 1 and hash_size >= layers, got {p.layers}, {p.hash_size}")
    if len(p.inputs) != 4:
        raise ValueError("inputs needs one tuple of input names per channel (four)")
    for ch in p.inputs:
        if not ch:
            raise ValueError("every approximator needs at least one input")
        for n in ch:
            if n not in p.cell_widths:
                raise ValueError(f"unknown CMAC input {n!r}; known: {', '.join(sorted(p.cell_widths))}")
            _positive(f"cell_widths[{n}]", p.cell_widths[n])
    if len(p.displacement) < max(len(ch) for ch in p.inputs):
        raise ValueError("displacement needs one entry per input of the widest approximator")
    for name, allowed in (
        ("tau_norm", ("channel", "vector")),
        ("pbar", ("table", "active")),
        ("scope", ("active", "all")),
        ("ref_hold", ("extrapolate", "zoh")),
    ):
        if getattr(p, name) not in allowed:
            raise ValueError(f"{name} must be one of {allowed}, not {getattr(p, name)!r}")
    ratio = p.f_inner / p.f_outer
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise ValueError(f"f_inner / f_outer must be a whole number >= 1, got {ratio}")


PRESETS: dict[str, ControllerParams] = {
    "paper-literal": ControllerParams(f_inner=50.0),
    "paper": ControllerParams(f_inner=1000.0),
    "mcu": ControllerParams(
        f_inner=50.0,
        b_hat=(2.5e-6, 5e-5, 5e-5, 3e-6),
        lam=(3.0, 4.0, 4.0, 4.0),
        hash_size=512,  # fits the MC9S12's 32 KB with w and p in 32 bits (docs/firmware.md)
    ),
}

DEFAULT_PRESET = "mcu"


FIELDS = tuple(f.name for f in fields(ControllerParams))


def _number(name: str, text: str, kind: type) -> float | int:
    try:
        v: float | int = int(text) if kind is int else float(text)
    except ValueError:
        raise ValueError(f"{name} takes {'a whole number' if kind is int else 'a number'}, got {text!r}") \
            from None
    if kind is float and not math.isfinite(v):
        raise ValueError(f"{name} takes a finite number, got {text!r}")
    return v


def field_value(base: ControllerParams, name: str, text: str) -> Any:
    """A field's value from its text, typed as the field is: numbers, words, per-channel lists
    comma-separated ("2.5e-6,5e-5,5e-5,3e-6"), the inputs as channels separated by ";" of names by ","
    ("z1,phi,theta;z2,dtheta,dpsi,wdelta;..."), and one cell width as `cell_widths.NAME`. The ranges
    are `check`'s, when the parameters are built with it."""
    if name.startswith("cell_widths."):
        cell = name.removeprefix("cell_widths.")
        if cell not in base.cell_widths:
            raise ValueError(f"unknown CMAC input {cell!r}; known: {', '.join(sorted(base.cell_widths))}")
        return {**base.cell_widths, cell: _number(name, text, float)}
    if name not in FIELDS:
        raise ValueError(f"unknown controller parameter {name!r}; the parameters: {', '.join(FIELDS)}")
    now = getattr(base, name)
    if isinstance(now, dict):
        raise ValueError(f"set one cell width at a time: cell_widths.NAME=VALUE (NAME one of "
                         f"{', '.join(sorted(now))})")
    if name == "inputs":
        return tuple(tuple(n.strip() for n in ch.split(",") if n.strip()) for ch in text.split(";"))
    if isinstance(now, tuple):
        kind = type(now[0])
        return tuple(_number(f"{name}[{i}]", v.strip(), kind) for i, v in enumerate(text.split(",")))
    if isinstance(now, bool | str):
        return text
    return _number(name, text, type(now))


def field_values(base: ControllerParams, texts: dict[str, str]) -> dict[str, Any]:
    """These fields' values from their texts (`field_value`), checked over `base` (`check` refuses one out
    of its range, naming it and the range)."""
    values: dict[str, Any] = {}
    for name, text in texts.items():  # (cell widths set one by one add up)
        now = replace(base, cell_widths=values["cell_widths"]) if "cell_widths" in values else base
        values[name.split(".")[0]] = field_value(now, name, text)
    base.with_(**values)
    return values


def preset(name: str) -> ControllerParams:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}") from None
