"""ruff and mypy are part of the suite, so CI enforces what the developers' guide asks."""

from __future__ import annotations

import sys

from tests import ROOT
from tests.processes import run


def test_ruff_clean() -> None:
    p = run([sys.executable, "-m", "ruff", "check", "."], cwd=ROOT, capture_output=True, text=True,
            timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr


def test_mypy_clean() -> None:
    p = run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
