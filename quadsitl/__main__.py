"""`python -m quadsitl`: the `quadsitl` command (the embedded study flies its radio levels so)."""

import sys

from quadsitl.cli import main

sys.exit(main())
