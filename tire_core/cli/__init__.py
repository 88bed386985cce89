"""The command-line tools of tire_core, at the edge of the package: they may use
matplotlib, meshio and tqdm (the extras), which the core never imports.

- ``python -m tire_core.cli.press``: inflation and press-down curves, footprints, VTK;
- ``python -m tire_core.cli.cleat``: the fixed-axle cleat passage, histories and plots;
- ``python -m tire_core.cli.demo``: the Sze et al. shell benchmarks.
"""
