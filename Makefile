# One task runner for the habits of the project. `make help` lists the targets.
# The tools come from the test extras: python3 -m pip install '.[test]'

PYTHON ?= python3

.PHONY: help test-fast test lint bench clean-cache

help:
	@echo "make test-fast    the suite without the tests that start processes (-m \"not system\")"
	@echo "make test         the whole suite, as CI runs it (two pytest-xdist workers)"
	@echo "make lint         ruff check . and mypy (the packages listed in pyproject.toml)"
	@echo "make bench        the speed of each path (docs/performance.md): engines, processes, sweeps"
	@echo "make clean-cache  delete the numba cache (*.nbi, *.nbc) and __pycache__ directories"

test-fast:
	$(PYTHON) -m pytest -m "not system"

test:
	$(PYTHON) -m pytest

lint:
	$(PYTHON) -m ruff check .
	$(PYTHON) -m mypy

# docs/performance.md says what each prints and how to read it; the machine's speed wanders, so compare
# ratios measured in one run (benchmarks/bench_compare.py), not figures from different moments.
bench:
	$(PYTHON) benchmarks/bench_engine.py
	$(PYTHON) benchmarks/bench_firmware.py
	$(PYTHON) benchmarks/bench_processes.py --commands 5
	$(PYTHON) benchmarks/bench_sweep.py

# After editing a kernel that another file's kernel calls, or a constant it reads (docs/architecture.md,
# "Compiled kernels"): numba keys its cache on the calling file only.
clean-cache:
	find . -name "*.nb[ic]" -delete
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
