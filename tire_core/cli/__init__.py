"""The command-line tools of tire_core, at the edge of the package: they may use
matplotlib, meshio and tqdm (the extras), which the core never imports.

- ``python -m tire_core.cli.press``: inflation and press-down curves, footprints, VTK;
- ``python -m tire_core.cli.cleat``: the fixed-axle cleat passage, histories and plots;
- ``python -m tire_core.cli.demo``: the Sze et al. shell benchmarks.
"""

import argparse

from ..errors import ModelError
from ..settings import MeshSettings


def mesh_arg(text):
    """argparse type of a ``--mesh AROUNDxACROSS`` option: (around, across), checked by
    :meth:`tire_core.settings.MeshSettings.parse`."""
    try:
        m = MeshSettings.parse(text)
    except ModelError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return m.n_around, m.n_across
