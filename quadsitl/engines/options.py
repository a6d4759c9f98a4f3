"""The options of `quadsitl run`, in one place: the command line's, and a sweep's (quadsitl.sweeps.spec),
which names them as the long options and checks each value as the command line would.

`--set FIELD=VALUE` (repeatable) sets any field of the controller's parameters over the preset
(`autopilot.params.field_value` reads its text; `check` refuses a value out of its range, by name).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any, NoReturn

from autopilot import Mode
from autopilot.params import ADAPT_LAWS, DEFAULT_PRESET, PRESETS, field_values, preset
from firmware_model.app.control_task import ARITHS
from firmware_model.app.controller_fx import check_weight_bits
from firmware_model.chip.atd import check_bits
from harness.options import finite, nonneg, positive
from quadsitl.engines.config import ENGINES, RunConfig, physics_step
from sim.scenario import SENSOR_MODES


def add_arguments(r: argparse.ArgumentParser) -> None:
    """The flight's options (every one but where its files go)."""
    r.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    r.add_argument("--adapt", choices=ADAPT_LAWS, default="alt",
                   help="alternate weights (27)-(28) or e-modification (21)")
    r.add_argument("--nu", type=nonneg, default=None, help="e-modification gain (default 0.05)")
    r.add_argument("--wind", choices=("none", "paper"), default="paper",
                   help="disturbance: none, or the paper's d_i = D1 + D2 sin(w t) on all four channels")
    r.add_argument("--D1", type=finite, default=1.0)
    r.add_argument("--D2", type=finite, default=0.5)
    r.add_argument("--omega", type=finite, default=2 * math.pi, help="rad/s")
    r.add_argument("--duration", type=positive, default=120.0, help="simulated seconds")
    r.add_argument("--window", type=positive, default=30.0, help="steady-state window, s")
    r.add_argument("--seed", type=int, default=0, help="sensor noise seed (firmware engine, real sensors)")
    r.add_argument("--payload", type=finite, default=0.0, help="kg added (or dropped if < 0)")
    r.add_argument("--payload-t", type=nonneg, default=0.0, help="when the payload changes, s")
    r.add_argument("--mode", choices=[m.value for m in Mode], default=Mode.HOVER.value)
    r.add_argument("--heading", type=finite, default=0.0, help="rad; orientation mode turns to it")
    r.add_argument("--vx", type=finite, default=0.0, help="m/s; forward speed of the flying mode")
    r.add_argument("--dt", type=positive, default=None,
                   help="physics step, s (default 1 ms, or with --inner-hz a step that divides its frames)")
    r.add_argument("--engine", choices=ENGINES, default="ideal",
                   help="ideal: the paper's loop on the true state; firmware: the emulated MC9S12XDP512")
    r.add_argument("--arith", choices=ARITHS, default="fixed",
                   help="firmware engine: the fixed-point controller or the float reference")
    r.add_argument("--sensors", choices=SENSOR_MODES, default="ideal",
                   help="firmware engine: sensors without noise and bias, or with them")
    r.add_argument("--boot", type=positive, default=2.0, help="firmware engine: held-still boot time, s")
    r.add_argument("--noise-scale", type=nonneg, default=1.0, metavar="K",
                   help="firmware engine, real sensors: every sensor noise figure times K")
    add_chip_arguments(r)
    r.add_argument("--hash-size", type=int, default=None, help="CMAC slots per channel (default: preset)")
    r.add_argument("--inner-hz", type=positive, default=None,
                   help="the inner loop rate; the outer loop keeps the preset's share of the ticks")
    r.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", type=_field_setting,
                   help="a controller parameter over the preset (repeatable; lists comma-separated, e.g. "
                        "b_hat=2.5e-6,5e-5,5e-5,3e-6; one cell width as cell_widths.phi=0.4)")


def add_chip_arguments(r: argparse.ArgumentParser) -> None:
    """The emulated chip's build choices (`quadsitl run` and `quadsitl fw-report`)."""
    r.add_argument("--adc-bits", type=_adc_bits, default=10, metavar="8|10",
                   help="firmware engine: the ATD's resolution (the S12 ATD's 10-bit or 8-bit mode)")
    r.add_argument("--weight-bits", type=_weight_bits, default=32, metavar="16|32",
                   help="firmware engine, fixed point: the CMAC weights' storage word")


def _chip_choice(check: Callable[[int], int]) -> Callable[[str], int]:
    """An option's parser that refuses what the chip cannot do, in the check's words."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        try:
            return check(n)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    return parse


_adc_bits, _weight_bits = _chip_choice(check_bits), _chip_choice(check_weight_bits)


def _field_setting(text: str) -> tuple[str, str]:
    name, eq, value = text.partition("=")
    if not eq or not name.strip():
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE, got {text!r}")
    return name.strip(), value.strip()


def config(a: argparse.Namespace) -> RunConfig:
    """The flight these options name; a controller parameter out of its range is refused by name."""
    overrides: dict[str, Any] = {"adapt": a.adapt}
    if a.nu is not None:
        overrides["nu"] = a.nu
    if a.hash_size is not None:
        overrides["hash_size"] = a.hash_size
    if a.inner_hz is not None:  # the outer loop keeps its share of ticks (a tenth in mcu and paper-literal)
        overrides |= preset(a.preset).rate(a.inner_hz)
    if a.set:  # over the options above: the same field set twice takes the --set
        overrides |= field_values(preset(a.preset).with_(**overrides), dict(a.set))
    dt = a.dt if a.dt is not None else (
        physics_step(a.inner_hz, a.engine) if a.inner_hz is not None else RunConfig.dt_physics)
    return RunConfig(
        preset=a.preset, overrides=overrides, wind=a.wind, D1=a.D1, D2=a.D2, omega=a.omega,
        duration=a.duration, window_s=a.window, seed=a.seed, payload_kg=a.payload,
        payload_t=a.payload_t, mode=a.mode, heading=a.heading, vx=a.vx, dt_physics=dt,
        engine=a.engine, arith=a.arith, sensors=a.sensors, boot_s=a.boot, noise_scale=a.noise_scale,
        adc_bits=a.adc_bits, weight_bits=a.weight_bits,
    )


class OptionError(ValueError):
    """A value `quadsitl run` would refuse on its command line: argparse's message."""


class _Refusing(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise OptionError(message)


def parser() -> argparse.ArgumentParser:
    """The flight's options as a parser that raises OptionError where the command line exits."""
    p = _Refusing(prog="quadsitl run", add_help=False)
    add_arguments(p)
    return p


def long_options(p: argparse.ArgumentParser) -> dict[str, str]:
    """Each option's long form by its destination ("payload_t": "--payload-t"): the names a sweep's spec
    gives them (dashes or underscores)."""
    return {act.dest: s for act in p._actions for s in act.option_strings if s.startswith("--")}
