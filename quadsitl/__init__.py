"""quadsitl: the launcher, the headless runner and the paper study, over `sim` and `autopilot`."""

__version__ = "0.1.0"
