"""tire_core: geometrically exact 4-node shells for tire simulation.

The solver stands alone: build a :class:`ShellModel` from any quad mesh, add
:class:`Constraints` and :class:`Loads`, and call :func:`solve_static`.
"""
from . import numba_cache

numba_cache.install()           # before any kernel is compiled: the cache keyed to the source

# the assembly kernels' thread count (SHELLTIRE_THREADS, default 1)
from .coloring import set_threads  # noqa: E402
from .errors import ConvergenceError, MaterialError, ModelError, ShellError  # noqa: E402
from .material import Isotropic, Orthotropic  # noqa: E402
from .model import Section, ShellModel  # noqa: E402

__all__ = ["ShellModel", "Section", "Isotropic", "Orthotropic",
           "ShellError", "MaterialError", "ModelError", "ConvergenceError", "set_threads"]
