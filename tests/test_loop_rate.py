"""`quadsitl study loop-rate`: the held linear loops' stability boundary against flights at rates on both
sides of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from autopilot.params import preset
from quadsitl.studies.loop_rate import boundary, clipped_share, run_study
from quadsitl.studies.tune import largest_poles
from sim import QuadParams


def test_the_boundary_is_where_the_held_loop_s_gain_reaches_two() -> None:
    """A channel's auxiliary error z' = -(b / b^) k z held over T has its pole at 1 - T b k / b^, inside
    while T b k / b^ < 2: the boundary is at b k / (2 b^), 3.0, 58.3 and 334.5 Hz for Table 2's gains (the
    whole loop's other pole, Lambda's, is slower and inside)."""
    cp, qp = preset("paper-literal"), QuadParams()
    for i in range(4):
        g = qp.input_gains[i] * cp.k[i] / cp.b_hat[i]
        assert boundary(cp, i) == pytest.approx(g / 2, rel=1e-6)
    assert [round(boundary(cp, i), 1) for i in range(4)] == [3.0, 58.3, 58.3, 334.5]
    assert max(largest_poles(cp, 50.0)) > 1 and max(largest_poles(cp, 1000.0)) < 1


def test_a_command_the_rotors_cannot_give_is_counted_clipped() -> None:
    """Hover (u2 = u3 = u4 = 0) asks every rotor for u1/4; a yaw command |u4| > u1 asks two of them to
    pull."""
    u = np.array([[4.0, 0.0, 0.0, 0.0], [4.0, 0.0, 0.0, 3.9], [4.0, 0.0, 0.0, -4.1], [4.0, 8.1, 0.0, 0.0]])
    assert clipped_share(u[:1]) == 0.0 and clipped_share(u[:2]) == 0.0
    assert clipped_share(u) == 0.5


@pytest.mark.system
def test_flown_rates_on_both_sides_of_the_boundary(tmp_path: Path) -> None:
    """50 Hz (roll, pitch and yaw predicted unstable) is lost; 250 Hz (yaw alone outside) ends in a limit
    cycle held by the rotors' clip at zero; 1 kHz (all inside) flies clean. The table says which channels
    the analysis puts outside and where the flights and the analysis agree."""
    rows = run_study(tmp_path, workers=2, progress=False, rates=(50.0, 250.0, 1000.0))
    by = {r["rate"]: r for r in rows}
    assert by[50.0]["verdict"] == "lost" and by[50.0]["unstable"]
    cycle = by[250.0]
    assert cycle["verdict"] == "limit cycle" and not cycle["unstable"]
    assert cycle["clipped"] > 0.9 and cycle["yaw_cmd"] > 2.0 and max(cycle["amp"].values()) < 0.01
    clean = by[1000.0]
    assert clean["verdict"] == "stable" and clean["clipped"] == 0.0 and clean["yaw_cmd"] < 0.5
    md = (tmp_path / "results.md").read_text()
    assert "| 50 |" in md and "unstable (roll, pitch, yaw)" in md and "lost at" in md
    assert "unstable (yaw) | limit cycle" in md and "agree at 3 of 3 rates" in md
    assert (tmp_path / "loop_rate.png").stat().st_size > 10_000
