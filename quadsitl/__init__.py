"""quadsitl: the commands over the emulator (`quadsitl run`, `up`, `fly`, `sweep`, `reproduce`, `study`,
`tune`, `fw-report`): the engines, the launcher, the sweeps and the studies."""

from mavdialect.wire import VERSION

__version__ = VERSION
__all__ = ["__version__"]
