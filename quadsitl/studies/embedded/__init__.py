"""`quadsitl study embedded --out DIR [--quick]`: what each of the chip's choices costs the controller.

One factor at a time, from the firmware as built (10-bit ATD, 50 Hz, 32-bit weights, 512 slots, the real
sensors' noise, the update laws on the activated weights), each flown at every level over several seeds
through the emulated MC9S12XDP512 (fixed point, real sensors, the paper's disturbance), against the float
controller on the true state (the ideal engine: what the law does without the chip). The flights run on
the sweeps' executor (quadsitl.sweeps.executor). DIR gets results.parquet and results.csv (a row a flight),
results.md (a table a factor, and the smallest configuration that meets the paper's 1 cm in X0 and Y0 and
1.5 cm in Z0, or the closest and why) and a figure a factor. `planning` holds the factors and the flights,
`flying` flies them, `reporting` turns the rows into results.md and the figures.

An inner-loop rate changes the PIT's period alone: the preset's B^, Lambda and learning rates stay, so the
continuous-time loop is the same design and the rate is the one thing that differs (`quadsitl tune
--inner-hz` would instead keep the held pole per tick at 0.5, which at 500 Hz is a loop ten times as fast:
measured, its roll chatter grows 180-fold over 50 Hz's, the sensors' noise amplified). Each rate flies with
a physics step that divides its frame period; results.md gives the preset's held poles at each rate, and a
rate the firmware cannot run (its tick past the period, a fix latency past the estimator's history) is
refused, its row saying why.

The radio is in the loop only through the ground station: the firmware flies on its own sensors and fix,
and the AC4490 carries the commands and the telemetry. So its levels fly the three processes (`quadsitl
fly`, the same firmware with real sensors, a takeoff and a hover in the paper's disturbance, commanded
over the radio) and its table is its own: the hover's RMS as the ground station sees it, the telemetry
lost, and whether every command went through.

After the factors, the best level of each of the chip's and the design's choices (the closest to the
paper's accuracy, where it beats the built one by more than the seeds' spread) is flown together over the
same seeds, in pairs and all at once: the combined rows. The sensors' noise and the radio are what the
parts give, not choices.
"""

from __future__ import annotations

from quadsitl.studies.embedded.flying import RADIO_TIMEOUT_S, fly, fly_processes, growth, run_study
from quadsitl.studies.embedded.planning import (
    AS_BUILT,
    COMBINED,
    FACTORS,
    RADIO,
    RADIO_SCRIPT,
    Factor,
    Flight,
    base_config,
    combinations,
    combine,
    describe,
    level_config,
    plan,
    seeds,
)
from quadsitl.studies.embedded.reporting import (
    BAR_XY_M,
    BAR_Z_M,
    Level,
    best_levels,
    figures,
    levels,
    radio_table,
    results_md,
)

__all__ = ["AS_BUILT", "BAR_XY_M", "BAR_Z_M", "COMBINED", "FACTORS", "RADIO", "RADIO_SCRIPT",
           "RADIO_TIMEOUT_S", "Factor", "Flight", "Level", "base_config", "best_levels", "combinations",
           "combine", "describe", "figures", "fly", "fly_processes", "growth", "level_config", "levels",
           "plan", "radio_table", "results_md", "run_study", "seeds"]
