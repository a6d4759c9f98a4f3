"""The engines that fly one `RunConfig` in one process (the ideal engine, the firmware engine), its
options and outputs; `run` flies a configuration with the engine it names."""

from __future__ import annotations

from typing import Any

import numpy as np

from quadsitl.engines.config import RunConfig, check


def run(cfg: RunConfig, warm: bool = True) -> tuple[dict[str, Any], np.ndarray]:
    """Fly one run; return (summary, trace array with the engine's `config.trace_columns`). `warm`: load
    the compiled kernels first (a short flight), so that `rtf` times the flight alone; a process that
    flies many (a sweep's worker) loads them once and passes False."""
    check(cfg)
    if cfg.engine == "firmware":
        from quadsitl.engines.firmware import run_firmware  # the emulated chip's modules only where it flies

        return run_firmware(cfg, warm)
    from quadsitl.engines.ideal import run_ideal

    return run_ideal(cfg, warm)


__all__ = ["run"]
