"""Sparse direct solves of the tangent.

Two backends, chosen by :class:`LinearSolver` (or the environment variable
``SHELLTIRE_LINEAR_SOLVER`` = ``auto`` | ``superlu`` | ``pardiso``; default ``auto``:
PARDISO when it can be loaded, else SuperLU):

* ``superlu`` (scipy, always there).  The tangent is structurally symmetric (element
  blocks) and mostly numerically symmetric; SuperLU in its symmetric mode with a
  minimum-degree ordering of A^T + A and diagonal pivots is several times faster here
  than its default column ordering.  If that factorization meets a zero pivot, it falls
  back to partial pivoting.
* ``pardiso``: Intel MKL PARDISO through its C interface, when the ``mkl`` package is
  installed (``pip install ".[pardiso]"``; or the library at ``SHELLTIRE_MKL_RT``).  Real unsymmetric mode, minimum-degree
  ordering, pivot perturbation 1e-13; the symbolic analysis is kept while the pattern
  stays the same, so a refactorization is the numeric phase only.  On the default tire's
  dynamic tangent (9,120 free unknowns, one core) it factorizes in 42 ms against
  SuperLU's 92 ms and solves in 3.2 ms against 4.7 ms.  It runs on one thread unless
  ``SHELLTIRE_PARDISO_THREADS`` says otherwise: one thread gives the same result bit for
  bit every time, which the FMU's state rollback relies on.  With ``precision="single"``
  it works in float32 (29 ms to factorize, 1.4 ms to solve): the time integrator's
  default, whose solves are Newton directions only.

A :class:`LinearSolver` holds one factorization at a time: factorizing again replaces
it, and a factor object of the replaced one refuses to solve.  Copies of solvers and
factors (``copy.deepcopy``) start without a factorization.
"""
import ctypes
import ctypes.util
import glob
import os
import sys

import numpy as np
import scipy.sparse.linalg as spla

from .errors import ModelError

BACKENDS = ("auto", "superlu", "pardiso")
PRECISIONS = ("double", "single")
_ENV = "SHELLTIRE_LINEAR_SOLVER"


def _none():
    return None


# -- SuperLU ---------------------------------------------------------------------------
class _SuperLUFactor:
    def __init__(self, lu):
        self._lu = lu

    def solve(self, b):
        return self._lu.solve(b)

    def __deepcopy__(self, memo):
        return None

    def __reduce__(self):
        return (_none, ())


def _superlu(K):
    Kc = K.tocsc()
    try:
        lu = spla.splu(Kc, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    except RuntimeError:
        lu = spla.splu(Kc, permc_spec="COLAMD")
    return _SuperLUFactor(lu)


# -- PARDISO ---------------------------------------------------------------------------
_MKL = []           # [CDLL or None] once looked for
_PARDISO_ERRORS = {-1: "input inconsistent", -2: "not enough memory", -3: "reordering problem",
                   -4: "zero pivot, numerical factorization or iterative refinement problem",
                   -5: "unclassified (internal) error", -6: "reordering failed", -7: "diagonal matrix is singular",
                   -8: "32-bit integer overflow problem", -9: "not enough memory for OOC",
                   -10: "error opening OOC files", -11: "read/write error with OOC files"}


def _load_mkl():
    """The MKL runtime library, or None if it is not installed."""
    if _MKL:
        return _MKL[0]
    lib = None
    # the mkl wheel puts its libraries in <prefix>/lib; an embedded interpreter (an FMU in
    # a C host) may have another sys.prefix and the environment's site-packages on its
    # path only (<prefix>/lib/pythonX.Y/site-packages)
    prefixes = [sys.prefix, sys.base_prefix]
    prefixes += [os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(p))))
                 for p in sys.path if p and os.path.basename(os.path.normpath(p)) == "site-packages"]
    names = [os.environ.get("SHELLTIRE_MKL_RT"), ctypes.util.find_library("mkl_rt")]
    for prefix in dict.fromkeys(prefixes):
        names += sorted(glob.glob(os.path.join(prefix, "lib", "libmkl_rt.so*")), key=len)
    for name in names:
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name)
            lib.pardiso.restype = None
            break
        except (OSError, AttributeError):
            lib = None
    if lib is not None:
        try:
            # MKL_DOMAIN_PARDISO = 4: the thread count of PARDISO only, not of other MKL users
            lib.MKL_Domain_Set_Num_Threads(ctypes.c_int(pardiso_threads()), ctypes.c_int(4))
        except AttributeError:      # an MKL without domain threading: PARDISO is not used
            lib = None
    _MKL.append(lib)
    return lib


def pardiso_threads():
    """PARDISO's thread count: ``SHELLTIRE_PARDISO_THREADS``, default 1."""
    text = os.environ.get("SHELLTIRE_PARDISO_THREADS", "1")
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ModelError(f"SHELLTIRE_PARDISO_THREADS={text!r} must be a whole number >= 1")
    return n


def pardiso_available():
    """True if MKL PARDISO can be loaded."""
    return _load_mkl() is not None


class _Pardiso:
    """One PARDISO handle: the analysis of one pattern and one numeric factorization, in
    double or (``single``) single precision."""

    _i32 = ctypes.POINTER(ctypes.c_int32)

    def __init__(self, lib, single=False):
        self.lib = lib
        self.dtype = np.float32 if single else np.float64
        self._real = ctypes.POINTER(ctypes.c_float if single else ctypes.c_double)
        self.pt = np.zeros(64, np.int64)
        self.iparm = np.zeros(64, np.int32)
        ip = self.iparm
        ip[0] = 1           # the values below, the rest 0 (defaults)
        ip[1] = 0           # minimum-degree ordering (faster here than nested dissection in bench/bench_cleat.py)
        ip[9] = 13          # pivot perturbation 1e-13
        ip[27] = 1 if single else 0     # matrix, factors, right-hand side and solution in float32
        ip[34] = 1          # zero-based ia, ja
        self.pattern = None
        self.n = 0
        self.generation = 0
        self.live = False

    def _call(self, phase, a, ia, ja, nrhs, b, x):
        err = ctypes.c_int32(0)
        one = ctypes.c_int32(1)
        self.lib.pardiso(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), ctypes.byref(one), ctypes.byref(one),
                         ctypes.byref(ctypes.c_int32(11)), ctypes.byref(ctypes.c_int32(phase)),
                         ctypes.byref(ctypes.c_int32(self.n)), a.ctypes.data_as(self._real),
                         ia.ctypes.data_as(self._i32), ja.ctypes.data_as(self._i32), None,
                         ctypes.byref(ctypes.c_int32(nrhs)), self.iparm.ctypes.data_as(self._i32),
                         ctypes.byref(ctypes.c_int32(0)), b.ctypes.data_as(self._real), x.ctypes.data_as(self._real),
                         ctypes.byref(err))
        if err.value != 0:
            raise RuntimeError(f"PARDISO phase {phase} failed: error {err.value} "
                               f"({_PARDISO_ERRORS.get(err.value, 'unknown')})")

    def factorize(self, K):
        K = K.tocsr()
        if not K.has_sorted_indices:
            K = K.sorted_indices()
        n = K.shape[0]
        ia = K.indptr.astype(np.int32)
        ja = K.indices.astype(np.int32)
        a = np.ascontiguousarray(K.data, dtype=self.dtype)
        dummy = np.zeros(1, self.dtype)
        if self.pattern is None or self.n != n or not (np.array_equal(self.pattern[0], ia)
                                                       and np.array_equal(self.pattern[1], ja)):
            self.release()
            self.n = n
            self._call(11, a, ia, ja, 1, dummy, dummy)
            self.pattern = (ia, ja)
        self.generation += 1
        self.live = False
        self._call(22, a, self.pattern[0], self.pattern[1], 1, dummy, dummy)
        self.live = True
        self.a = a
        return _PardisoFactor(self, self.generation)

    def solve(self, generation, b):
        if generation != self.generation or not self.live:
            raise RuntimeError("this PARDISO factorization was replaced by a newer one")
        b = np.ascontiguousarray(b, dtype=self.dtype)
        x = np.empty_like(b)
        self._call(33, self.a, self.pattern[0], self.pattern[1], 1, b, x)
        return x.astype(np.float64)

    def release(self):
        if self.pattern is not None and self.lib is not None:
            dummy = np.zeros(1, self.dtype)
            idx = np.zeros(1, np.int32)
            try:
                self._call(-1, dummy, idx, idx, 1, dummy, dummy)
            except RuntimeError:
                pass
        self.pattern = None
        self.live = False

    def __del__(self):
        try:
            self.release()
        except Exception:       # at interpreter exit the library may be gone already
            pass


class _PardisoFactor:
    def __init__(self, handle, generation):
        self._handle, self._generation = handle, generation

    def solve(self, b):
        return self._handle.solve(self._generation, b)

    def __deepcopy__(self, memo):
        return None

    def __reduce__(self):
        return (_none, ())


# -- the solver ------------------------------------------------------------------------
def resolve_backend(backend=None):
    """The backend that ``backend`` (None: the environment's choice) names."""
    name = os.environ.get(_ENV, "auto") if backend is None else backend
    if name not in BACKENDS:
        src = f"{_ENV}={name!r}" if backend is None else f"linear solver {name!r}"
        raise ModelError(f"{src} is not one of {', '.join(BACKENDS)}")
    if name == "auto":
        return "pardiso" if pardiso_available() else "superlu"
    if name == "pardiso" and not pardiso_available():
        raise ModelError("linear solver 'pardiso' needs Intel MKL (pip install mkl, or the project's [pardiso] "
                         "extra); 'superlu' needs nothing")
    return name


class LinearSolver:
    """Factorizes the tangents of one caller (an integrator), one at a time.

    Parameters
    ----------
    backend : {"auto", "superlu", "pardiso"}, optional
        Default: ``SHELLTIRE_LINEAR_SOLVER`` or "auto".
    precision : {"double", "single"}
        "single": PARDISO factorizes and solves in float32 (its mixed-precision mode),
        for callers that use the solve as a Newton direction only, where a relative
        error of about 1e-5 is far below that of a reused tangent.  On the default
        tire's dynamic tangent (one core) that factorizes in 29 instead of 42 ms and
        solves in 1.4 instead of 2.5 ms.  SuperLU always works in double precision (its
        float32 solve measured slower here).
    """

    def __init__(self, backend=None, precision="double"):
        if precision not in PRECISIONS:
            raise ModelError(f"linear solver precision {precision!r} is not one of {', '.join(PRECISIONS)}")
        self.backend = resolve_backend(backend)
        self.precision = precision if self.backend == "pardiso" else "double"     # (the precision in use)
        self._handle = None

    def factorize(self, K):
        """Factors of the sparse matrix K; an object with ``solve(b)``.

        Raises
        ------
        RuntimeError
            If K is singular (SuperLU with pivoting too), or PARDISO fails.
        """
        if self.backend == "superlu":
            return _superlu(K)
        if self._handle is None:
            self._handle = _Pardiso(_load_mkl(), single=self.precision == "single")
        return self._handle.factorize(K)

    def __deepcopy__(self, memo):
        return LinearSolver(self.backend, self.precision)

    def __reduce__(self):
        return (LinearSolver, (self.backend, self.precision))


def factorize(K, backend=None):
    """One-off factors of K (see :class:`LinearSolver`); an object with ``solve(b)``."""
    return LinearSolver(backend).factorize(K)


#: normwise backward error that :func:`solve_checked` accepts
CHECK_RTOL = 1e-12


def backward_error(K, x, b):
    """Normwise backward error ``||K x - b|| / (||K|| ||x|| + ||b||)`` (infinity norms;
    Rigal and Gaches 1967): the smallest relative change of K and b that makes x exact.
    A backward stable solve gives a small multiple of the machine epsilon, however
    ill-conditioned K is."""
    r = float(np.abs(K @ x - b).max())
    Kn = float(abs(K).sum(axis=1).max())
    den = Kn * float(np.abs(x).max()) + float(np.abs(b).max())
    return r / den if den > 0 else 0.0


def solve_checked(K, b, backend=None, rtol=CHECK_RTOL, refinements=2):
    """Solve ``K x = b`` and check the answer, for callers whose convergence rests on
    an accurate solve (statics).

    The normwise backward error (:func:`backward_error`) is measured after the solve.
    Above ``rtol`` the solution is improved by up to ``refinements`` steps of iterative
    refinement with the same factors; if that does not bring it below ``rtol``, the
    system is solved again by SuperLU with partial pivoting (COLAMD), whatever the
    backend.  PARDISO's pivot perturbation (1e-13) can leave a factorization that is a
    little off on a nearly singular tangent; this makes the statics independent of
    that, of the MKL version and of the CPU.

    Returns
    -------
    x : ndarray
    backward_error : float

    Raises
    ------
    RuntimeError
        If K is singular for both solvers, or the answer is still off by more than
        ``rtol`` after the fallback (the message gives the backward error).
    """
    if not np.any(b):
        return np.zeros_like(b), 0.0
    f = factorize(K, backend)
    x = f.solve(b)
    err = backward_error(K, x, b)
    for _ in range(refinements):
        if err <= rtol or not np.isfinite(err):
            break
        x = x + f.solve(b - K @ x)
        err = backward_error(K, x, b)
    if err <= rtol:
        return x, err
    x2 = spla.splu(K.tocsc(), permc_spec="COLAMD").solve(b)
    err2 = backward_error(K, x2, b)
    if err2 <= rtol:
        return x2, err2
    raise RuntimeError(f"the tangent solve is inaccurate: backward error {min(err, err2):.1e} "
                       f"(both {LinearSolver(backend).backend} and SuperLU with partial pivoting), {rtol:.0e} needed")
