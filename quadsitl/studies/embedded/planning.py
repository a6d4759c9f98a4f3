"""The embedded study's plan: the factors and their levels, the firmware as built, and the flights a study
flies (a factor's levels over the seeds; the best levels flown together)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from firmware_model.devices.ac4490 import RadioParams
from quadsitl.engines.config import RunConfig, physics_step


@dataclass(frozen=True)
class Factor:
    """One of the chip's or the design's choices: its levels, the firmware's own first."""

    name: str
    what: str
    levels: tuple[Any, ...]
    built: Any  # the level the firmware is built with
    designed: bool = True  # a choice of the chip's build or the firmware's design (not the parts' noise)


AS_BUILT = RunConfig(engine="firmware")  # the firmware engine's defaults: the chip as built
AS_BUILT_PARAMS = AS_BUILT.controller_params()
FACTORS = (
    Factor("adc_bits", "the ATD's resolution, bits (the S12 ATD has two)", (8, 10), AS_BUILT.adc_bits),
    Factor("inner_hz", "the inner loop's rate, Hz (the preset's B^)", (25, 50, 100, 200, 500, 1000),
           round(AS_BUILT_PARAMS.f_inner)),
    Factor("weight_bits", "the CMAC weights' storage word, bits (the HCS12X's word and long)", (16, 32),
           AS_BUILT.weight_bits),
    Factor("hash_size", "CMAC slots a channel", (64, 128, 256, 512), AS_BUILT_PARAMS.hash_size),
    Factor("noise_scale", "every sensor noise figure times", (0.5, 1.0, 2.0, 4.0), AS_BUILT.noise_scale,
           designed=False),
    Factor("scope", "the update laws' Gamma-free terms on", ("active", "all"), AS_BUILT_PARAMS.scope),
    Factor("radio_loss", f"the AC4490's RF loss per attempt (three processes, {RadioParams().retries} "
           "retries)", (0.0, 0.2, 0.4, 0.6), RadioParams().loss, designed=False),
)
RADIO = "radio_loss"
COMBINED = "combined"  # the best level of every in-process factor at once

# the radio's flight: the ground station's script, its hover phase measured after the settling time
RADIO_SCRIPT = """\
# the embedded study's radio flight: a takeoff and a hover in the paper's disturbance, over the AC4490
wait until disarmed timeout 60
arm
takeoff 1
wait until hover timeout 30
goto 0 0 -1
wind paper 1 0.5 6.283
phase hover settle {settle}
wait {hold}
phase end
wind off
land
wait until disarmed timeout 60
"""


def level_config(base: RunConfig, factor: str, level: Any) -> RunConfig:
    """The firmware as built (`base`) with one factor at one level: the built level is `base` itself."""
    if level == next(fa.built for fa in FACTORS if fa.name == factor):
        return base
    ov = dict(base.overrides)
    if factor == "inner_hz":
        f = float(level)
        ov |= base.controller_params().rate(f)
        return replace(base, overrides=ov, dt_physics=physics_step(f, "firmware"))
    if factor in ("hash_size", "scope"):
        return replace(base, overrides=ov | {factor: level})
    return replace(base, **{factor: level})


@dataclass(frozen=True)
class Flight:
    factor: str  # "" for the ideal baseline
    level: Any
    seed: int
    cfg: RunConfig  # for the radio, its duration is the hover the script holds
    script: str = ""  # the radio's: where its ground-station script is


def combine(base: RunConfig, choice: dict[str, Any]) -> RunConfig:
    """The firmware as built with every factor of `choice` at its level."""
    cfg = base
    for name, level in choice.items():
        one = level_config(base, name, level)
        cfg = replace(cfg, overrides=cfg.overrides | one.overrides,
                      **{k: getattr(one, k) for k in ("adc_bits", "weight_bits", "noise_scale", "dt_physics")
                         if getattr(one, k) != getattr(base, k)})
    return cfg


def base_config(quick: bool) -> RunConfig:
    duration = 60.0 if quick else 300.0
    return RunConfig(engine="firmware", sensors="real", duration=duration, window_s=min(30.0, duration / 2))


def seeds(quick: bool) -> tuple[int, ...]:
    return (1, 2) if quick else (1, 2, 3, 4)


def plan(quick: bool, factors: Sequence[str] | None = None) -> list[Flight]:
    """The baseline, then every factor's levels (or those of `factors`) over the seeds."""
    unknown = set(factors or ()) - {fa.name for fa in FACTORS}
    if unknown:
        raise ValueError(f"no factor {', '.join(sorted(unknown))}; the factors: "
                         f"{', '.join(fa.name for fa in FACTORS)}")
    base = base_config(quick)
    out = [Flight("", "float, true state", 0, RunConfig(duration=base.duration, window_s=base.window_s))]
    for fa in FACTORS:
        if factors and fa.name not in factors:
            continue
        for level in fa.levels:
            for seed in seeds(quick):
                if fa.name == RADIO:
                    cfg = replace(base, seed=seed, duration=base.duration / 2)
                    out.append(Flight(RADIO, level, seed, cfg))
                else:
                    out.append(Flight(fa.name, level, seed, replace(level_config(base, fa.name, level),
                                                                    seed=seed)))
    return out


def combinations(choice: dict[str, Any]) -> list[dict[str, Any]]:
    """The best levels flown together: every pair of them, and all of them (a level alone is its own
    factor's row), so where the whole does worse than its best part the pairs say which two interact."""
    names = list(choice)
    pairs = [{a: choice[a], b: choice[b]} for i, a in enumerate(names) for b in names[i + 1:]]
    return pairs + ([choice] if len(names) > 2 else [])


def describe(choice: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v}" for k, v in choice.items())
