"""`quadsitl study embedded`: its plan, its summary's rules, and a factor flown end to end on a real local
Dask cluster."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autopilot.params import preset
from quadsitl import cli
from quadsitl.engines.config import RunConfig
from quadsitl.studies.embedded import (
    FACTORS,
    RADIO,
    RADIO_SCRIPT,
    Flight,
    base_config,
    best_levels,
    combinations,
    combine,
    fly_processes,
    levels,
    plan,
    results_md,
)
from quadsitl.sweeps import results


def test_the_plan_flies_every_level_of_every_factor_over_the_seeds_from_the_firmware_as_built() -> None:
    full, quick = plan(False), plan(True)
    assert len(full) == 1 + 4 * sum(len(f.levels) for f in FACTORS)
    assert len(quick) == 1 + 2 * sum(len(f.levels) for f in FACTORS)
    assert full[0].factor == "" and full[0].cfg.engine == "ideal"  # the float law on the true state
    assert all(f.cfg.engine == "firmware" and f.cfg.sensors == "real" and f.cfg.duration == 300.0
               for f in full[1:] if f.factor != RADIO)
    radio = [f for f in full if f.factor == RADIO]
    assert len(radio) == 16 and {f.level for f in radio} == {0.0, 0.2, 0.4, 0.6}
    assert all(f.cfg.duration == 150.0 for f in radio)  # the hover the three processes hold
    by = {(f.factor, f.level, f.seed): f.cfg for f in full}
    built = by[("adc_bits", 10, 1)]
    assert built == by[("inner_hz", 50, 1)] == by[("weight_bits", 32, 1)] == by[("hash_size", 512, 1)]
    assert by[("adc_bits", 8, 3)].adc_bits == 8 and by[("adc_bits", 8, 3)].seed == 3
    assert by[("scope", "all", 1)].controller_params().scope == "all"
    c100 = by[("inner_hz", 100, 1)]
    cp = c100.controller_params()
    assert (cp.f_inner, cp.f_outer, c100.dt_physics) == (100.0, 10.0, 6.25e-4)  # 2.5 ms frames: 4 steps
    assert cp.b_hat == preset("mcu").b_hat  # the rate alone differs
    assert by[("inner_hz", 200, 1)].dt_physics == 6.25e-4 and by[("inner_hz", 25, 1)].dt_physics == 1e-3
    with pytest.raises(ValueError, match="no factor radio; the factors: adc_bits, inner_hz"):
        plan(True, ["radio"])


def _row(factor: str, level: str, seed: int, x: float, z: float, error: str = "") -> dict[str, object]:
    r = results.no_metrics() | {"factor": factor, "level": level, "seed": seed, "error": error}
    if not error:
        r |= {"rms_x_m": x, "rms_y_m": x, "rms_z_m": z, "ram_bytes": 20000 if level != "small" else 9000,
              "cpu_load_max": 0.06, "overflows": 0, "chatter2": 2400.0,
              **{f"growth{i}": 1.0 for i in range(1, 5)}}
    return r


def test_the_summary_names_the_smallest_configuration_that_meets_the_bars_or_the_closest_and_why() -> None:
    base = _row("", "float, true state", 0, 0.009, 0.02)
    rows = [base, _row("hash_size", "small", 1, 0.008, 0.014), _row("hash_size", "small", 2, 0.009, 0.014),
            _row("hash_size", "512", 1, 0.009, 0.012),
            _row("hash_size", "8192", 1, 0, 0, error="ValueError: RAM")]
    lv = {x.level: x for x in levels(rows)}
    assert lv["small"].meets and lv["512"].meets and not lv["8192"].meets
    assert math.isinf(lv["8192"].distance) and lv["small"].rms[0] == pytest.approx(0.0085)
    md = results_md(rows, True, [])
    assert "hash_size = small: X0 0.85 cm" in md and "9000 bytes of RAM" in md  # the least RAM that meets
    assert "ValueError: RAM" in md
    rows = [base, _row("hash_size", "512", 1, 0.03, 0.02), _row("hash_size", "64", 1, 0.012, 0.02),
            _row("noise_scale", "0.5", 1, 0.011, 0.02)]  # the parts' noise: no choice, never named
    md = results_md(rows, True, [])
    assert "No configuration meets" in md and "The closest is hash_size = 64" in md
    assert "The law itself does not meet the Z0 bar" in md and "measurement chain" in md


def test_the_best_level_of_each_factor_is_flown_together() -> None:
    """Each designed factor's level closest to the bars, where it beats the built one by more than the
    seeds' spread; a factor that does not help stays as built, the sensors' noise is not a choice; the
    combination carries every chosen level."""
    base = _row("", "float, true state", 0, 0.009, 0.02)
    rows = [base, _row("inner_hz", "50", 1, 0.04, 0.02), _row("inner_hz", "200", 1, 0.016, 0.02),
            _row("scope", "active", 1, 0.04, 0.02), _row("scope", "all", 1, 0.02, 0.02),
            _row("adc_bits", "10", 1, 0.04, 0.02), _row("adc_bits", "8", 1, 0.05, 0.02),
            _row("noise_scale", "1.0", 1, 0.04, 0.02), _row("noise_scale", "2.0", 1, 0.03, 0.02),
            _row("hash_size", "512", 1, 0.04, 0.02), _row("hash_size", "512", 2, 0.045, 0.02),
            _row("hash_size", "64", 1, 0.036, 0.02), _row("hash_size", "64", 2, 0.041, 0.02)]
    choice = best_levels(rows)
    assert choice == {"inner_hz": 200, "scope": "all"}
    cfg = combine(base_config(True), choice)
    cp = cfg.controller_params()
    assert (cp.f_inner, cp.f_outer, cp.scope) == (200.0, 20.0, "all")
    assert (cfg.dt_physics, cfg.adc_bits) == (6.25e-4, 10)
    assert combinations(choice) == [choice]  # two: the pair is all of them
    three = {"inner_hz": 200, "scope": "all", "hash_size": 64}
    assert combinations(three) == [{"inner_hz": 200, "scope": "all"}, {"inner_hz": 200, "hash_size": 64},
                                   {"scope": "all", "hash_size": 64}, three]
    rows.append(_row("combined", "inner_hz 200, scope all", 1, 0.012, 0.02))
    md = results_md(rows, True, [])
    assert "## combined" in md and "The closest is inner_hz 200, scope all (X0 1.20 cm" in md


def test_the_radio_table_says_what_the_ground_station_saw_and_where_a_script_stopped() -> None:
    base = _row("", "float, true state", 0, 0.009, 0.02)
    radio = [results.no_metrics() | {"factor": RADIO, "level": lv, "seed": k, "error": "", "rms_x_m": 0.03,
                                     "rms_y_m": 0.03, "rms_z_m": 0.04, "telemetry_received": 900,
                                     "telemetry_lost": lost, "script_exit": int(stop != ""),
                                     "stopped_at": stop}
             for lv, k, lost, stop in (("0.0", 1, 0, ""), ("0.6", 1, 100, "radio_hover.gcs:12> land"),
                                       ("0.6", 2, 100, ""))]
    md = results_md([base, *radio], True, [])
    assert "| 0 (built) | 1 | 3.00 | 3.00 | 4.00 | 0.00 | 0.0% | 0 |  |" in md
    assert "| 0.6 | 2 | 3.00 | 3.00 | 4.00 | 0.00 | 10.0% | 1 | stopped at radio_hover.gcs:12> land |" in md


@pytest.mark.system
def test_a_radio_level_flies_the_three_processes(tmp_path: Path) -> None:
    """One radio level, a short hover: the real processes on loopback, the ground station's figures."""
    script = tmp_path / "radio_hover.gcs"
    script.write_text(RADIO_SCRIPT.format(settle=2, hold=6))
    row = fly_processes(Flight(RADIO, 0.4, 1, base_config(True), str(script)))
    assert row["script_exit"] == 0 and row["stopped_at"] == ""
    assert row["telemetry_received"] > 100 and 0 < row["rms_x_m"] < 0.2 and 0 < row["rms_z_m"] < 0.3
    assert (tmp_path / "radio_0.4_1" / "radio_hover.tlog").stat().st_size > 10_000


@pytest.mark.system
def test_a_factor_flies_end_to_end_on_the_executor(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The ATD's two resolutions, two seeds each, and the baseline: five flights on a local cluster of two
    workers; the table, results.md and the factor's figure."""
    out = tmp_path / "emb"
    assert cli.main(["study", "embedded", "--quick", "--factor", "adc_bits", "--workers", "2",
                     "--no-progress", "--out", str(out)]) == 0
    rows = results.read(out)
    assert len(rows) == 5 and not any(r["error"] for r in rows)
    assert {(r["factor"], r["level"]) for r in rows} == {("", "float, true state"), ("adc_bits", "8"),
                                                           ("adc_bits", "10")}
    chip = [r for r in rows if r["factor"]]
    assert all(r["ram_bytes"] == 24855 and 0 < r["cpu_load_max"] < 0.2 for r in chip)
    assert all(r["growth2"] > 0 for r in chip)
    # a seed's flight is the one `quadsitl run` flies with the same options
    from quadsitl.engines import run

    s, _ = run(RunConfig(engine="firmware", sensors="real", duration=60.0, window_s=30.0, seed=2, adc_bits=8),
               warm=False)
    r8 = next(r for r in chip if r["level"] == "8" and r["seed"] == 2)
    assert r8["rms_x_m"] == s["rms_m"]["x"]
    md = (out / "results.md").read_text()
    assert "## adc_bits" in md and "| 10 (built) | 2 | 0 |" in md and "## inner_hz" not in md
    assert (out / "embedded_adc_bits.png").stat().st_size > 10_000
    assert "results:" in capsys.readouterr().out
