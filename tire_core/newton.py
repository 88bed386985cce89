"""Newton's method for statics and dynamics: one loop, the round-off floor test, and a
result that says why the iteration stopped.

:func:`solve` iterates on a :class:`NewtonProblem`.  The problem evaluates the residual
at an iterate, says whether it has converged, and gives a correction (its tangent, its
factorization and whether to reuse it are its own business).  The loop gathers nothing
itself: it checks finiteness, tests the round-off floor, scatters the correction to the
nodes, moves the iterate through a :class:`LineSearch` policy (:class:`FullStep` for
statics, :class:`Backtracking` for dynamics) and returns a :class:`NewtonResult`.  What
statics and dynamics keep to themselves: load stepping, the predictor, the reuse of the
factorization with Broyden updates (:mod:`tire_core.static`, :mod:`tire_core.dynamics`).

The round-off floor.  A residual cannot be driven below the round-off of its own
evaluation.  Estimating that floor from the terms of the sum (the ``noise`` of the
element kernels) is a good guide, but only an estimate: on a stiff shell at tiny strains
the actual floor was found 13 times above ten times the estimate, and a tolerance tied
to the estimate alone then never holds.  The test here holds by construction instead:
when Newton's last correction moved no coordinate by more than :data:`FLOOR_ULPS` units
in the last place of the coordinates, and the residual did not fall by half with it,
another iteration can change nothing but the round-off.  The iterate is then as
converged as the arithmetic allows, and the result says so.
"""
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .director import update_directors

#: a correction within this many units in the last place of the coordinates is round-off
#: (1e3: the floor of the Scordelis-Lo roof at 1e-3 of its load is reached with
#: corrections of 1-3 ulps of its 25 m coordinates; quadratic convergence from a
#: correction of 1e3 ulps would reach 1e-26 of the coordinates in one more iteration)
FLOOR_ULPS = 1e3
#: a residual more than this many times the least of the iteration is no floor, however
#: small the correction that led to it: the residual jumped (a pressure correction that
#: amplified round-off made a dropped tire's residual jump from 4e-7 to 59 N between
#: iterates 1e-14 m apart, and that was accepted as converged)
FLOOR_RISE = 10.0
EPS = float(np.finfo(float).eps)

# why Newton stopped (NewtonResult.status)
CONVERGED = "converged"                 # below the problem's tolerance
AT_FLOOR = "round-off floor"            # as converged as the arithmetic allows (accepted)
NOT_FINITE = "not finite"               # a residual or a correction with inf or NaN
SOLVE_FAILED = "solve failed"           # the tangent could not be factorized or solved
MAX_ITERATIONS = "max iterations"       # out of iterations, the residual below its start
DIVERGED = "diverged"                   # out of iterations, the residual above its start


def correction_size(full, size):
    """Largest nodal correction [m] of a (nn, 5) Newton correction: translations, and
    director rotations [rad] times the model size ``size`` [m]."""
    if full.size == 0:
        return 0.0
    return float(max(np.abs(full[:, :3]).max(), size * np.abs(full[:, 3:]).max()))


def at_round_off_floor(residuals, correction, coordinates):
    """True if the iteration has stalled at the round-off floor.

    Parameters
    ----------
    residuals : sequence of float
        Residual norms, the current one last.
    correction : float
        Size of the correction that led to the current iterate [m]
        (:func:`correction_size`).
    coordinates : float
        Magnitude of the coordinates [m] (the largest |X| and the model size): their
        unit in the last place sets what a correction can still change.

    A residual above :data:`FLOOR_RISE` times the least one of the iteration is not at
    the floor.
    """
    return (len(residuals) >= 2 and residuals[-1] > 0.5 * residuals[-2]
            and correction <= FLOOR_ULPS * EPS * coordinates and residuals[-1] <= FLOOR_RISE * min(residuals))


def floor_note(rn, scale, correction):
    """The words a result gives for an iterate accepted at the round-off floor."""
    return (f"converged at the round-off floor: residual {rn:.3e} ({rn / max(scale, 1e-300):.1e} of the force "
            f"scale), last correction {correction:.1e} m")


@njit(cache=True)
def _dot(a, b):
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


def vdot(a, b):
    """``a . b`` of two arrays of the same size (flattened), summed in index order on
    this thread: never BLAS, whose dot and norm start threads for vectors of over 10k
    entries (OpenBLAS), which cost a 2-core machine with other jobs on it four times the
    time of the loop and make the sum depend on the thread count."""
    return float(_dot(np.ascontiguousarray(a).ravel(), np.ascontiguousarray(b).ravel()))


def vnorm(a):
    """The Euclidean norm of an array (flattened), as :func:`vdot` (no BLAS)."""
    a = np.ascontiguousarray(a).ravel()
    return float(np.sqrt(_dot(a, a)))


@njit(cache=True)
def reduce_force(f6, T):
    """Reduced nodal forces (nn, 5) from 6-vector forces (nn, 6): ``P^T f``, the
    translations unchanged and the director part projected on the basis T (nn, 3, 2)."""
    nn = f6.shape[0]
    r5 = np.empty((nn, 5))
    for n in range(nn):
        r5[n, 0], r5[n, 1], r5[n, 2] = f6[n, 0], f6[n, 1], f6[n, 2]
        for j in range(2):
            r5[n, 3 + j] = T[n, 0, j] * f6[n, 3] + T[n, 1, j] * f6[n, 4] + T[n, 2, j] * f6[n, 5]
    return r5


@dataclass
class State:
    """Configuration of a shell: positions X, directors D and nodal bases T."""
    X: np.ndarray   # (nn, 3) [m]
    D: np.ndarray   # (nn, 3) unit
    T: np.ndarray   # (nn, 3, 2)

    @classmethod
    def reference(cls, model):
        return cls(model.X0.copy(), model.D0.copy(), model.T0.copy())

    def copy(self):
        return State(self.X.copy(), self.D.copy(), self.T.copy())

    def moved(self, full, alpha=1.0):
        """A new configuration, moved by ``alpha`` times the nodal correction ``full``
        (nn, 5): translations added, directors rotated (:func:`update_directors`)."""
        D, T = update_directors(self.D, self.T, alpha * full[:, 3:])
        return State(self.X + alpha * full[:, :3], D, T)


@dataclass
class Evaluation:
    """The residual at one iterate, as far as the loop needs it; problems add their own
    fields (the full residual, the tangent data, the energy)."""
    rf: np.ndarray      # (n_free,) residual at the unknowns solved for
    rn: float           # its 2-norm
    scale: float        # the force scale the tolerance is relative to
    noise: float = 0.0  # round-off size of the residual (0: not estimated)


@dataclass
class NewtonResult:
    """Why and where Newton stopped, with the last iterate and its evaluation."""
    status: str                 # CONVERGED, AT_FLOOR, NOT_FINITE, SOLVE_FAILED, MAX_ITERATIONS, DIVERGED
    message: str                # in words, with the residual and where
    iterations: int             # corrections tried
    residuals: list = field(default_factory=list)   # residual norm at each iterate, the last one last
    state: State = None         # the last iterate (the accepted one if converged)
    evaluation: Evaluation = None
    factorizations: int = 0
    where: str = ""             # the problem's place: "load factor 0.5", "t = 0.012 s"

    @property
    def converged(self):
        return self.status in (CONVERGED, AT_FLOOR)

    @property
    def residual(self):
        return self.residuals[-1] if self.residuals else float("nan")


class SolveFailed(Exception):
    """A problem could not give a correction (singular or inaccurate tangent)."""


class NewtonProblem(ABC):
    """One nonlinear system for :func:`solve`.

    Attributes a problem sets: ``free_flat`` (indices of the unknowns solved for in the
    flat (nn * 5) nodal vector), ``n_nodes``, ``size`` (model size [m], the scale of the
    director rotations), ``where`` (for the messages) and ``factorizations`` (counted by
    the problem).
    """
    free_flat = np.zeros(0, np.int64)
    n_nodes = 0
    size = 1.0
    where = ""
    factorizations = 0

    @abstractmethod
    def evaluate(self, state):
        """The :class:`Evaluation` of the residual at ``state``."""

    @abstractmethod
    def converged(self, state, ev):
        """True if ``ev`` is below the problem's tolerance."""

    @abstractmethod
    def direction(self, state, ev):
        """Newton's correction at the free unknowns and whether it comes from a tangent
        factorized at ``state`` (``fresh``); raises :class:`SolveFailed`."""

    def at_floor(self, state, ev, residuals, last_du):
        """True if the iteration has stalled at the round-off floor (:func:`at_round_off_floor`)."""
        return at_round_off_floor(residuals, last_du, max(float(np.abs(state.X).max()), self.size))

    def round_off(self, ev):
        """Round-off size of the residual of ``ev`` (a line search accepts a step below ten times it)."""
        return ev.noise

    def accepted(self, alpha, du, ev, ev_new):
        """Called after a step of ``alpha`` times ``du`` from ``ev`` was taken."""

    def rejected(self):
        """Called when the line search rejected a step from a reused tangent."""

    def failed(self):
        """Called when the iteration stops without converging."""


class LineSearch(ABC):
    """How far along Newton's correction the iterate moves."""

    @abstractmethod
    def search(self, problem, state, ev, full, fresh):
        """``(alpha, new state, its evaluation)``, or None to reject the correction
        (the problem is then asked for a new one at the same iterate)."""


class FullStep(LineSearch):
    """The full Newton step, always."""

    def search(self, problem, state, ev, full, fresh):
        new = state.moved(full)
        return 1.0, new, problem.evaluate(new)


@dataclass(frozen=True)
class Backtracking(LineSearch):
    """Backtracking on the residual norm: halve the step until the residual falls by the
    fraction ``armijo * alpha`` (at most ``tries`` trials), or lies within ten times its
    round-off.  A regularised friction law saturates, and a full Newton step can
    overshoot it.  A step from a reused (not ``fresh``) tangent that does not descend
    is rejected instead of damped: a fresh tangent gives a better one.  Near convergence
    (residual below ``near`` of the force scale) the residual is dominated by round-off:
    the full step is taken."""
    tries: int = 6
    near: float = 1e-6
    armijo: float = 1e-4

    def search(self, problem, state, ev, full, fresh):
        far = ev.rn > self.near * ev.scale
        stale = not fresh and far
        alpha = 1.0
        for _ in range(self.tries if far else 1):
            new = state.moved(full, alpha)
            ev_new = problem.evaluate(new)
            if ev_new.rn <= (1.0 - self.armijo * alpha) * ev.rn or ev_new.rn <= 10.0 * problem.round_off(ev):
                break
            if stale:
                return None
            alpha *= 0.5
        # (after the last failed trial alpha is half the step taken, as before issue 14:
        # the last correction's size and the refresh decision see the smaller one)
        return alpha, new, ev_new


FULL_STEP = FullStep()


def solve(problem, state, max_iter, line_search=FULL_STEP):
    """Newton's iteration on ``problem`` from ``state``; returns a :class:`NewtonResult`.

    Each iterate is evaluated, tested (finite, converged, at the round-off floor), and
    moved by the problem's correction through ``line_search``; ``max_iter`` corrections
    at most.  ``state`` is not modified.
    """
    res = []
    last_du = np.inf

    def stop(status, message, it, st, ev):
        if status not in (CONVERGED, AT_FLOOR):
            problem.failed()
        return NewtonResult(status, message, it, res, st, ev, problem.factorizations, problem.where)

    ev = problem.evaluate(state)
    for it in range(max_iter + 1):
        res.append(ev.rn)
        if not np.isfinite(ev.rn):
            return stop(NOT_FINITE, f"residual not finite at iteration {it} ({problem.where})", it, state, ev)
        if problem.converged(state, ev):
            return stop(CONVERGED, "converged", it, state, ev)
        if problem.at_floor(state, ev, res, last_du):
            return stop(AT_FLOOR, floor_note(ev.rn, ev.scale, last_du), it, state, ev)
        if it == max_iter:
            break
        try:
            du, fresh = problem.direction(state, ev)
        except SolveFailed as exc:
            return stop(SOLVE_FAILED, f"tangent solve failed at iteration {it} ({problem.where}): {exc}", it,
                        state, ev)
        if not np.all(np.isfinite(du)):
            return stop(NOT_FINITE, f"Newton correction not finite at iteration {it} ({problem.where})", it,
                        state, ev)
        full = np.zeros(problem.n_nodes * 5)
        full[problem.free_flat] = du
        full = full.reshape(-1, 5)
        step = line_search.search(problem, state, ev, full, fresh)
        if step is None:
            problem.rejected()
            continue
        alpha, new, ev_new = step
        last_du = alpha * correction_size(full, problem.size)
        problem.accepted(alpha, du, ev, ev_new)
        state, ev = new, ev_new
    status = DIVERGED if res[-1] > res[0] else MAX_ITERATIONS
    rel = res[-1] / max(ev.scale, 1e-300)
    return stop(status, f"no convergence in {max_iter} iterations ({problem.where}): residual {res[-1]:.3e} "
                        f"({rel:.1e} of the force scale, {res[0]:.3e} at the start)"
                        f"{', diverged' if status == DIVERGED else ''}", max_iter, state, ev)
