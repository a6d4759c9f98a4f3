"""The CMAC of (8)-(13): spline, normalised basis, locality, bounded hashing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.cmac import Cmac, spline


def test_spline_8() -> None:
    assert spline(0.0) == 0.0 and spline(1.0) == 0.0
    assert spline(0.5) == pytest.approx(1.0 / 16.0)
    h = 0.3
    assert spline(h) == pytest.approx(h**2 - 2 * h**3 + h**4)


@given(st.lists(st.floats(-50, 50), min_size=3, max_size=3))
@settings(max_examples=300, deadline=None)
def test_basis_sums_to_one(q: list[float]) -> None:
    cm = Cmac((2.5, 0.5, 0.5), layers=10, table_size=4096)
    slots, gam = cm.activate(q)
    assert gam.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(gam >= 0.0)
    assert len(slots) == 10


def test_basis_is_the_normalised_product_of_splines() -> None:
    cm = Cmac((1.0, 1.0), layers=4, table_size=256, displacement=(1, 1))
    q = (0.3, 1.6)
    _, gam = cm.activate(q)
    raw = []
    for j in range(4):
        g = 1.0
        for x in q:
            s = x + j / 4
            g *= 16 * spline(s - np.floor(s))
        raw.append(g)
    np.testing.assert_allclose(gam, np.array(raw) / sum(raw), rtol=1e-12)


def test_locality_far_input_is_untouched() -> None:
    cm = Cmac((0.25,), layers=10, table_size=4096)
    far = (5.0,)
    far_slots, _ = cm.activate(far)
    far_slots = far_slots.copy()
    before = cm(far)
    for _ in range(200):  # train hard near zero
        slots, gam = cm.activate((0.01,))
        cm.w[slots] += 0.5 * gam
    assert cm((0.01,)) > 10.0
    assert cm(far) == before == 0.0
    assert np.all(cm.w[far_slots] == 0.0)
    # generalisation: a neighbour within a cell shares most of the cells
    assert cm((0.1,)) > 0.3 * cm((0.01,))


def test_hash_table_is_bounded_and_collisions_counted() -> None:
    cm = Cmac((0.1, 0.1), layers=10, table_size=64)
    rng = np.random.default_rng(1)
    for q in rng.uniform(-20, 20, size=(500, 2)):
        cm.activate(q)
    assert cm.cells_used == 64
    assert cm.collisions > 0
    big = Cmac((0.1, 0.1), layers=10, table_size=1 << 16)
    for q in rng.uniform(-1, 1, size=(50, 2)):
        big.activate(q)
    assert big.cells_used <= 500 and big.collisions <= 2


def test_deterministic_hash() -> None:
    a = Cmac((0.5, 0.05), layers=10, table_size=2048)
    b = Cmac((0.5, 0.05), layers=10, table_size=2048)
    sa, _ = a.activate((0.3, -0.7))
    sb, _ = b.activate((0.3, -0.7))
    assert list(sa) == list(sb)


def test_bad_construction_refused() -> None:
    with pytest.raises(ValueError):
        Cmac((0.0,))
    with pytest.raises(ValueError):
        Cmac((1.0,), layers=10, table_size=5)
