"""Identification (issue 16.2): fit chosen parameters of a tire definition to a user's
target data with the virtual test rig (:mod:`tire_core.rig`).

``python -m tire_core.identify targets.toml --out DIR`` (:mod:`tire_core.cli.identify`:
the command line and its progress bar) reads a targets file
(:mod:`tire_core.identify.targets`: the tire to start from, the mesh, the parameters with
bounds and initial values, the targets with value, unit, weight, and hold-outs), fits
with ``scipy.optimize.least_squares`` (:mod:`tire_core.identify.fit`), and writes the
fitted tire definition ``fitted.toml`` and a report, ``report.json`` and ``report.md``:
each target's value, initial and fitted model values and residuals, each parameter's
bounds, initial and fitted values, the sensitivity matrix d(target)/d(ln parameter) at
the solution, the cost, the evaluations and the wall time.

From Python::

    from tire_core.identify import load_targets, identify, write
    result = identify(load_targets("targets.toml"), workers=2)
    write(result, "results/identify")

>>> from tire_core.identify import MEASURES
>>> sorted(MEASURES)[:4]
['footprint_length', 'footprint_width', 'kx', 'kx_fz']
"""
from .evaluate import build, calls, evaluate  # noqa: F401
from .fit import FitResult, IdentificationError, Objective, identify, write  # noqa: F401
from .targets import MEASURES, PARAMETER_HELP, Parameter, Problem, Target, load_targets, parse_targets  # noqa: F401
