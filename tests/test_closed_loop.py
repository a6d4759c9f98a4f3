"""Short closed-loop flights of the ideal engine, and the controller's modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import Controller, Measurement, Mode, preset
from quadsitl.engines import run
from quadsitl.engines.config import TRACE_COLUMNS, RunConfig

COL = {n: i for i, n in enumerate(TRACE_COLUMNS)}


def test_short_hover_converges_without_disturbance() -> None:
    s, tr = run(RunConfig(wind="none", duration=20.0, window_s=5.0))
    assert not s["unstable"]
    # the initial pitch of 0.1 rad throws X0 off by several cm; the outer loop brings it back
    assert np.max(np.abs(tr[:, COL["x"]])) > 0.03
    assert s["max_abs_m"]["x"] < 0.05 and s["max_abs_m"]["y"] < 1e-3
    # the mass is unknown: the aircraft drops first, then the Z0 CMAC learns the weight
    assert np.min(tr[:, COL["z"]]) < -0.08
    assert s["max_abs_m"]["z"] < 0.5 * abs(np.min(tr[:, COL["z"]]))
    assert s["max_abs_w"][0] > 0.2  # a gravity weight has been learned
    assert s["cells"][0]["used"] > 0 and s["rtf"] > 0


def test_paper_literal_goes_unstable_at_50hz() -> None:
    s, _tr = run(RunConfig(preset="paper-literal", wind="none", duration=5.0))
    assert s["unstable"] and s["t_unstable"] < 2.0
    assert s["sim_s"] == s["t_unstable"]
    # the same gains with a 1 kHz inner loop stay up
    s2, _ = run(RunConfig(preset="paper", wind="none", duration=2.0))
    assert not s2["unstable"]


def test_payload_pick_up_is_learned() -> None:
    s, tr = run(RunConfig(wind="none", duration=60.0, payload_kg=0.25, payload_t=30.0, window_s=5.0))
    t, z = tr[:, 0], tr[:, COL["z"]]
    before = np.max(np.abs(z[(t > 25) & (t < 30)]))
    dip = -np.min(z[t > 30])
    assert dip > before + 0.02  # the extra 250 g pulls it down ...
    assert s["max_abs_m"]["z"] < 0.5 * dip  # ... and adaptation wins it back


def test_orientation_mode_turns_then_hovers_in_a_rezeroed_frame() -> None:
    cp = preset("mcu")
    s, tr = run(RunConfig(wind="none", mode="orient", heading=0.4, duration=30.0, window_s=5.0))
    assert not s["unstable"]
    assert abs(tr[-1, COL["psi"]] - 0.4) < 0.03
    ctrl = Controller(cp, mode="orient")
    ctrl.setpoint.heading = 0.4
    m = Measurement.from_vec([1.0, 2.0, 0.5, 0, 0, 0, 0, 0, 0.4, 0, 0, 0])
    ctrl.step(m)
    assert ctrl.mode == Mode.HOVER and ctrl.origin == (1.0, 2.0, 0.5, 0.4)
    # in the new frame the aircraft is at the origin with zero yaw: z errors vanish
    assert abs(ctrl.z[0]) < 1e-12 and abs(ctrl.z[3]) < 1e-12


def test_flying_mode_holds_forward_speed() -> None:
    s, tr = run(RunConfig(wind="none", mode="fly", vx=0.5, duration=40.0, window_s=10.0))
    assert not s["unstable"]
    t, x = tr[:, 0], tr[:, COL["x"]]
    sel = t > 30
    v = np.polyfit(t[sel], x[sel], 1)[0]
    assert math.isclose(v, 0.5, rel_tol=0.1)


def test_controller_is_deterministic() -> None:
    a, ta = run(RunConfig(duration=5.0))
    b, tb = run(RunConfig(duration=5.0))
    np.testing.assert_array_equal(ta, tb)
    assert a["max_abs_w"] == b["max_abs_w"]


def test_a_state_vector_steps_the_controller_as_its_measurement_does() -> None:
    """`step_state` (the ideal engine's, on the plant's array) and `step` (a Measurement) are one path: the
    same u, errors and reference, tick by tick, through an ORIENT turn into the re-zeroed frame."""
    rng = np.random.default_rng(7)
    a, b = Controller(preset("mcu"), mode="orient"), Controller(preset("mcu"), mode="orient")
    a.setpoint.heading = b.setpoint.heading = 0.3
    for k in range(120):
        v = rng.normal(0.0, 0.05, 12)
        v[8] = 0.3 + (0.2 if k < 40 else 0.0)  # the yaw reaches the heading at tick 40
        v[11] = 0.0 if k >= 40 else 0.1
        ua = a.step_state(v, 0.01 * k)
        ub = b.step(Measurement.from_vec(v.tolist(), 0.01 * k))
        assert ua == ub and a.z == b.z and a.c == b.c and a.ref_now == b.ref_now
    assert a.mode == b.mode == Mode.HOVER and a.origin == b.origin
    with pytest.raises(ValueError, match="12 entries"):
        a.step_state(np.zeros(3))
