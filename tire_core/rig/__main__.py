"""``python -m tire_core.rig``: the virtual test rig's command line (:mod:`tire_core.cli.rig`,
which, at the edge of the package, may draw the plots and the progress bar)."""
import sys

from ..cli.rig import main

if __name__ == "__main__":
    sys.exit(main())
