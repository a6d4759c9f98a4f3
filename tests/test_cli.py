"""The `quadsitl` command as a user runs it: real subprocesses, real files; the table of command lines it
refuses through its entry point in this process (`quadsitl.cli.main`)."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.params import preset
from firmware_model.app.resources import ram_budget
from quadsitl.engines.config import TRACE_COLUMNS
from tests.processes import run

REQUIRED_TRACE = ("t", "x", "y", "z", "phi", "theta", "psi", "phi_d", "theta_d", "u1", "u2", "u3", "u4",
                  "z1", "z2", "z3", "z4", "wmax1", "wmax2", "wmax3", "wmax4")


def _quadsitl(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return run([sys.executable, "-m", "quadsitl.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_run_writes_summary_and_trace(tmp_path: Path) -> None:
    out = tmp_path / "r"
    p = _quadsitl("run", "--adapt", "emod", "--nu", "5", "--duration", "65", "--window", "20",
                  "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "RMS" in p.stdout
    s = json.loads((out / "summary.json").read_text())
    for key in ("config", "sim_s", "wall_s", "rtf", "unstable", "t_unstable", "window_s", "rms_m",
                "max_abs_m", "max_abs_w", "max_abs_w_at", "chatter", "cells"):
        assert key in s, key
    assert s["config"]["controller"]["adapt"] == "emod" and s["config"]["controller"]["nu"] == 5.0
    assert s["config"]["controller"]["beta"] == list(preset("mcu").beta)  # every parameter recorded
    assert s["config"]["plant"]["m"] == 0.52
    assert set(s["rms_m"]) == {"x", "y", "z"} and len(s["max_abs_w"]) == 4 and len(s["chatter"]) == 4
    assert sorted(s["max_abs_w_at"]) == ["30", "60"] and len(s["max_abs_w_at"]["60"]) == 4
    assert s["sim_s"] == pytest.approx(65.0) and s["unstable"] is False and s["window_s"] == 20.0
    with (out / "trace.csv").open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == TRACE_COLUMNS and set(REQUIRED_TRACE) <= set(rows[0])
    assert len(rows) == 1 + 65 * 50


def test_run_sets_any_controller_parameter_over_the_preset(tmp_path: Path) -> None:
    p = _quadsitl("run", "--duration", "2", "--window", "1", "--set", "b_hat=2.5e-6,6e-5,6e-5,3e-6", "--set",
                  "K1=0.08", "--set", "cell_widths.phi=0.4", "--set", "scope=all", "--adapt", "emod",
                  "--set", "adapt=alt", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    c = json.loads((tmp_path / "summary.json").read_text())["config"]["controller"]
    assert c["b_hat"] == [2.5e-6, 6e-5, 6e-5, 3e-6] and c["K1"] == 0.08 and c["scope"] == "all"
    assert c["cell_widths"]["phi"] == 0.4 and c["cell_widths"]["theta"] == 0.5
    assert c["adapt"] == "alt" and c["hash_size"] == preset("mcu").hash_size  # --set over --adapt


@pytest.mark.parametrize("hz, stable", [(1000, True), (50, False)])
def test_table_2_s_gains_are_stable_at_1_khz_and_not_at_50_hz(hz: int, stable: bool, tmp_path: Path) -> None:
    """The paper's loop-rate question on `--inner-hz` (quadsitl tune's poles: inside at 1 kHz, outside at
    50 Hz); the outer loop keeps its tenth of the ticks."""
    p = _quadsitl("run", "--preset", "paper-literal", "--inner-hz", str(hz), "--duration", "20", "--window",
                  "10", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["unstable"] is not stable and s["config"]["controller"]["f_inner"] == hz
    assert s["config"]["controller"]["f_outer"] == hz / 10


def test_the_noise_scale_sets_how_much_the_real_sensors_spread_the_error(tmp_path: Path) -> None:
    rms = {}
    for k in ("0", "3"):
        p = _quadsitl("run", "--engine", "firmware", "--sensors", "real", "--noise-scale", k, "--duration",
                      "30", "--window", "10", "--out", str(tmp_path / k))
        assert p.returncode == 0, p.stderr
        s = json.loads((tmp_path / k / "summary.json").read_text())
        assert s["config"]["run"]["noise_scale"] == float(k)
        rms[k] = s["rms_m"]["x"]
    assert rms["3"] > 1.5 * rms["0"]


def test_unstable_run_ends_cleanly(tmp_path: Path) -> None:
    p = _quadsitl("run", "--preset", "paper-literal", "--duration", "30", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["unstable"] is True and 0 < s["t_unstable"] < 30 and "UNSTABLE" in p.stdout


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "--preset", "nope"], "invalid choice"),
        (["run", "--adapt", "sgd"], "invalid choice"),
        (["run", "--nu", "-1"], "must not be negative"),
        (["run", "--duration", "inf"], "must be finite"),
        (["run", "--duration", "abc"], "not a number"),
        (["run", "--D1", "nan"], "must be finite"),
        (["run", "--dt", "0.003", "--duration", "1"], "whole number of physics steps"),
        (["reproduce", "--jobs", "0"], "at least 1"),
        (["run", "--set", "K1=-1"], "K1 must be a positive finite number, got -1.0"),
        (["run", "--set", "K9=1"], "unknown controller parameter 'K9'; the parameters: k, b_hat"),
        (["run", "--set", "b_hat=1e-5,1e-5"], "b_hat needs four values (Z0, roll, pitch, yaw), got 2"),
        (["run", "--set", "layers=2.5"], "layers takes a whole number, got '2.5'"),
        (["run", "--set", "K1"], "expected FIELD=VALUE"),
        (["run", "--set", "cell_widths.phi=0"], "cell_widths[phi] must be a positive finite number"),
        (["run", "--noise-scale", "-1"], "must not be negative"),
        (["run", "--engine", "firmware", "--adc-bits", "12"],
         "the MC9S12XDP512's ATD converts 8 or 10 bits (ATDCTL4 SRES8), not 12"),
        (["run", "--engine", "firmware", "--weight-bits", "8"],
         "the CMAC weights are stored in 32-bit or 16-bit words (the HCS12X's long and word), not 8"),
        (["run", "--adc-bits", "8"], "adc-bits is the emulated chip's ATD: it needs the firmware engine"),
        (["run", "--engine", "firmware", "--inner-hz", "1000", "--dt", "0.00025", "--boot", "0.01"],
         "cannot run this rate"),
        (["run", "--engine", "firmware", "--inner-hz", "1000000"], "the firmware needs a whole number of us"),
        (["run", "--engine", "firmware", "--arith", "float", "--weight-bits", "16"],
         "the float reference keeps its weights in floating point"),
        (["study", "loop-rate", "--quick", "--out", "x"], "--quick and --factor are the embedded study's"),
        (["study", "embedded", "--factor", "radio", "--out", "x"], "no factor radio; the factors: adc_bits"),
        (["study", "atd", "--out", "x"], "invalid choice: 'atd'"),
        (["up", "--home=-35.363261,149.165230,584,400"], "heading 400 deg is outside 0 .. 360"),
        (["fly", "examples/hover_in_wind.gcs", "--home", "91,0,0"], "home latitude 91 is outside +-89 deg"),
        (["hover"], "invalid choice"),
        (["fly"], "required: script"),
        (["fly", "no/such/script.gcs"], "cannot read no/such/script.gcs: No such file"),
    ],
)
def test_bad_options_get_a_clear_error(args: list[str], needle: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    """The command's own entry point, in this process: argparse's refusals exit 2 (SystemExit), the
    commands' own return 2; the reason on stderr either way."""
    from quadsitl.cli import main

    argv = [*args, "--out", str(tmp_path)] if args[0] in ("run", "reproduce") else args
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert needle in err
    assert "Traceback" not in err


@pytest.mark.parametrize("args,needle", [(["run", "--duration", "-1"], "--duration"),
                                         (["fly", "no/such/script.gcs"], "cannot read no/such/script.gcs")])
def test_a_refusal_from_the_command_itself_exits_2_without_a_traceback(args: list[str], needle: str) -> None:
    """The refusal table above runs `main` in this process; here the installed command's own exit path
    (`sys.exit(main())`), once for argparse's refusal and once for a command's."""
    p = _quadsitl(*args, timeout=60)
    assert p.returncode == 2 and needle in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_run_on_the_firmware_engine_writes_the_fw_block_and_raw_columns(tmp_path: Path) -> None:
    out = tmp_path / "fw"
    p = _quadsitl("run", "--engine", "firmware", "--arith", "fixed", "--sensors", "real", "--duration", "6",
                  "--window", "4", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "firmware (10-bit ATD, 32-bit weights): RAM" in p.stdout
    s = json.loads((out / "summary.json").read_text())
    for key in ("ram_bytes", "ram_limit_bytes", "cpu_load_max", "cpu_load_mean", "overflows"):
        assert key in s["fw"]
    with (out / "trace.csv").open() as f:
        header = next(csv.reader(f))
    assert header[-14:] == [f"pwm{i}" for i in range(1, 5)] + [f"adc{i}" for i in range(10)]


def test_run_flies_the_chip_s_choices_and_reports_their_ram_and_cpu(tmp_path: Path) -> None:
    """The 8-bit ATD, 16-bit weights and a 100 Hz inner loop through the command line (the figures
    themselves: tests/test_firmware.py): the line names the build, its RAM (16-bit weights: 49 bits a slot)
    and its load of the 10 ms tick."""
    out = tmp_path / "chip"
    p = _quadsitl("run", "--engine", "firmware", "--sensors", "real", "--adc-bits", "8",
                  "--weight-bits", "16", "--inner-hz", "100", "--duration", "4",
                  "--window", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    ram = ram_budget(preset("mcu"), 16)["total"]
    assert f"firmware (8-bit ATD, 16-bit weights): RAM {ram} of 32768 bytes, CPU load" in p.stdout
    assert "mean of the 10 ms tick" in p.stdout
    fw = json.loads((out / "summary.json").read_text())
    assert fw["config"]["firmware"]["adc_bits"] == 8 and fw["config"]["firmware"]["weight_bits"] == 16
    assert fw["fw"]["ram_bytes"] == ram and 0 < fw["fw"]["cpu_load_max"] < 0.3
    assert fw["config"]["controller"]["f_inner"] == 100.0 and fw["fw"]["tick_cycles_budget"] == 400_000
    assert fw["config"]["run"]["dt_physics"] == 6.25e-4  # no --dt: a step that divides the 2.5 ms frames


def test_fw_report_prints_the_budget_and_refuses_what_does_not_fit(tmp_path: Path) -> None:
    p = _quadsitl("fw-report", "--duration", "3", "--json", str(tmp_path / "fw.json"))
    assert p.returncode == 0, p.stderr
    ram = ram_budget(preset("mcu"))["total"]
    assert f"RAM {ram} of 32768 bytes" in p.stdout and "% left at worst" in p.stdout
    assert json.loads((tmp_path / "fw.json").read_text())["ram_free_bytes"] == 32768 - ram
    # the whole-vector update's cost, flown: more cycles than the activated weights' update
    m = re.search(r"\(--set scope=all\) the worst tick takes (\d+) cycles: \+(\d+) \(\+[\d.]+% of the tick\)",
                  p.stdout)
    assert m and int(m.group(2)) > 0, p.stdout
    p = _quadsitl("fw-report", "--hash-size", "4096")
    assert p.returncode == 2
    assert "bytes of RAM and the MC9S12XDP512 has 32768" in p.stderr and "Traceback" not in p.stderr
    # at another rate: the same tasks against a shorter tick; past the chip's cycles, refused by them
    p = _quadsitl("fw-report", "--inner-hz", "200", "--duration", "2")
    assert p.returncode == 0 and "CPU per 5 ms tick (200000 cycles)" in p.stdout, p.stderr
    p = _quadsitl("fw-report", "--inner-hz", "1000", "--duration", "1")
    assert p.returncode == 2 and "the 1000 us period at 1000 Hz has 40000" in p.stderr
