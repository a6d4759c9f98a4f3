"""`python -m quadsitl`: the `quadsitl` command (the embedded study flies its radio levels so)."""

import sys

from quadsitl.cli import main

if __name__ == "__main__":
    sys.exit(main())
