"""`quadsitl tune`: the inner loop's B^ for a rate from the zero-order-hold analysis, checked against the
analysis by hand, the presets and a flight."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.params import preset
from quadsitl.studies import tune
from sim import QuadParams
from tests.processes import run


def _quadsitl(*args: str) -> subprocess.CompletedProcess[str]:
    return run([sys.executable, "-m", "quadsitl.cli", *args], capture_output=True, text=True, timeout=300)


def test_the_held_error_loop_is_one_minus_t_b_k_over_b_hat() -> None:
    """The ZOH of z' = b u moves z by T b a period: the first-order pole 1 - T b k / b^ that
    docs/reproduction.md works out by hand (-1.33, -1.33, -12.4 for Table 2's B^ at 50 Hz)."""
    qp, lit = QuadParams(), preset("paper-literal")
    first = [1 - tune.error_gain(b, 0.02) * k / bh for b, k, bh in zip(qp.input_gains, lit.k, lit.b_hat,
                                                                        strict=True)]
    assert [round(p, 2) for p in first] == [0.88, -1.33, -1.33, -12.38]
    assert qp.input_gains[0] == pytest.approx(qp.b / qp.m)


def test_table_2_at_50_hz_is_outside_the_unit_circle_and_inside_at_1_khz() -> None:
    qp, lit = QuadParams(), preset("paper-literal")
    at50 = [max(abs(p) for p in ch) for ch in tune.poles(lit, qp, 50.0)]
    assert at50[0] < 1 and all(m > 1.3 for m in at50[1:]) and at50[3] > 12
    assert all(max(abs(p) for p in ch) < 1 for ch in tune.poles(lit, qp, 1000.0))


def test_the_mcu_preset_s_b_hat_is_tune_s_at_50_hz_rounded_up() -> None:
    mcu = preset("mcu")
    got = tune.b_hat_for(mcu, QuadParams(), 50.0, 0.5)
    assert all(1.0 <= have / want < 1.15 for have, want in zip(mcu.b_hat, got, strict=True))


def test_tune_json_gives_b_hat_whose_poles_are_inside_and_whose_flight_is_stable(tmp_path: Path) -> None:
    p = _quadsitl("tune", "--inner-hz", "50", "--json")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert len(r["b_hat"]) == 4 and len(r["poles"]) == 4
    assert all(abs(complex(re, im)) < 1 for ch in r["poles"] for re, im in ch)
    b_hat = ",".join(repr(v) for v in r["b_hat"])
    f = _quadsitl("run", "--duration", "40", "--window", "20", "--set", f"b_hat={b_hat}", "--out",
                  str(tmp_path))
    assert f.returncode == 0, f.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["unstable"] is False and s["config"]["controller"]["b_hat"] == r["b_hat"]
    assert max(s["rms_m"].values()) < 0.05
    text = _quadsitl("tune", "--inner-hz", "50").stdout
    assert "Z0" in text and "yaw" in text and "--set b_hat=" in text


@pytest.mark.parametrize("args, needle", [(["--inner-hz", "50", "--pole", "1.5"], "inside the unit circle"),
                                          (["--inner-hz", "0"], "must be positive")])
def test_tune_refuses_what_has_no_answer(args: list[str], needle: str) -> None:
    p = _quadsitl("tune", *args)
    assert p.returncode == 2 and needle in p.stderr and "Traceback" not in p.stderr
