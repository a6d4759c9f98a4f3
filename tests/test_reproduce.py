"""`quadsitl reproduce --quick` end to end: every run, every claim, every figure."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from tests.processes import run

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    p = run([sys.executable, "-m", "quadsitl.cli", "reproduce", "--quick", "--out", str(out)],
            capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "20/20" in p.stderr  # the progress bar reached the end
    return out


def test_results_json_has_runs_and_claims(quick: Path) -> None:
    doc = json.loads((quick / "results.json").read_text())
    names = {r["name"] for r in doc["runs"]}
    for pr in ("mcu", "paper"):
        for n in ("nodist-emod-0.05", "nodist-alt", "dist-emod-0.5", "dist-emod-5", "dist-emod-50",
                  "dist-alt", "long-emod-0.05", "long-alt"):
            assert f"{pr}/{n}" in names
    assert "paper-literal/dist-alt" in names
    for c in doc["claims"]:
        assert {"claim", "paper", "ours", "holds"} <= set(c)
        assert isinstance(c["holds"], bool)
    ids = {(c["preset"], c["id"]) for c in doc["claims"]}
    assert ("paper-literal", "literal-50hz-unstable") in ids and ("mcu", "alt-accuracy") in ids


def test_issue_bars_on_the_mcu_preset(quick: Path) -> None:
    """The quick study runs mcu at full length, so the acceptance bars are checked on it."""
    doc = json.loads((quick / "results.json").read_text())
    runs = {r["name"]: r for r in doc["runs"]}
    alt = runs["mcu/dist-alt"]
    assert alt["sim_s"] == 120.0 and not alt["unstable"]
    assert alt["rms_m"]["x"] <= 0.015 and alt["rms_m"]["y"] <= 0.015 and alt["rms_m"]["z"] <= 0.025
    def total(r: dict[str, dict[str, float]]) -> float:
        return float(np.sqrt(sum(v * v for v in r["rms_m"].values())))
    assert total(runs["mcu/dist-emod-50"]) >= 5.0 * total(alt)
    # nu = 5 sags visibly in Z0
    assert runs["mcu/dist-emod-5"]["rms_m"]["z"] > 4 * alt["rms_m"]["z"]
    literal = runs["paper-literal/dist-alt"]
    assert literal["unstable"]
    # long runs: e-mod with small nu chatters far more in the attitude channels
    le, la = runs["mcu/long-emod-0.05"], runs["mcu/long-alt"]
    assert le["sim_s"] == 600.0
    assert min(le["chatter"][i] / la["chatter"][i] for i in (1, 2, 3)) >= 10.0
    # the paper's central claim, from 120 s to 600 s: e-mod's weights grow at least 1.5x in every attitude
    # channel; alternate weights' roll and pitch level off (at most 1.2x), their yaw is still converging
    # at 120 s (1.4x; docs/reproduction.md), and the study's check says so, with the reason
    def growth(r: dict[str, dict[str, list[float]]], i: int) -> float:
        return r["max_abs_w_at"]["600"][i] / r["max_abs_w_at"]["120"][i]
    assert max(growth(la, i) for i in (1, 2)) <= 1.2, [growth(la, i) for i in range(4)]
    assert min(growth(le, i) for i in (1, 2, 3)) >= 1.5, [growth(le, i) for i in range(4)]
    drift = next(c for c in doc["claims"] if (c["preset"], c["id"]) == ("mcu", "drift-chatter"))
    assert drift["holds"] == (max(growth(la, i) for i in (1, 2, 3)) <= 1.2), drift
    if not drift["holds"]:
        assert "in yaw (bar 1.2x), still converging" in drift["why_not"], drift


def test_results_md_explains_every_failed_claim(quick: Path) -> None:
    doc = json.loads((quick / "results.json").read_text())
    md = (quick / "results.md").read_text()
    assert "| run |" in md and "## Claims" in md
    failed = [c for c in doc["claims"] if not c["holds"]]
    if failed:
        assert "Claims that do not hold, and why" in md
    for c in failed:
        assert c["why_not"] and c["claim"] in md


@pytest.mark.parametrize("preset", ["mcu", "paper"])
@pytest.mark.parametrize("n", range(6, 13))
def test_figures_exist_and_are_not_blank(quick: Path, preset: str, n: int) -> None:
    path = quick / f"fig{n}_{preset}.png"
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 500
    assert float(np.std(img[..., :3])) > 0.02  # something was drawn
