"""The test suite: `python3 -m pytest` from the repository root (see README.md and tests/README.md)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]  # the repository
