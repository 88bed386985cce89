"""``python -m tire_core.identify targets.toml``: the identification's command line
(:mod:`tire_core.cli.identify`, which, at the edge of the package, may draw the progress bar)."""
import sys

from ..cli.identify import main

if __name__ == "__main__":
    sys.exit(main())
