"""The golden flights (tests/golden_flights.py): every recorded flight flies bit for bit as recorded."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.golden_flights import PROCESSES, RECORD, SCENARIOS

RECORDED: dict[str, dict[str, str]] = json.loads(RECORD.read_text())


def test_every_scenario_is_recorded() -> None:
    assert set(RECORDED) == set(SCENARIOS)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.system) if n in PROCESSES else n
                                  for n in sorted(SCENARIOS)])
def test_the_flight_is_bit_identical(name: str, tmp_path: Path) -> None:
    assert SCENARIOS[name](tmp_path) == RECORDED[name]
