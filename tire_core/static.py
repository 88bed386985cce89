"""Static equilibrium by Newton's method with adaptive load stepping (paper eq. 10-11).

The equations are ``P^T (f_int(q) - f_ext(q, lambda)) = 0`` in the 5 unknowns per node
(DESIGN.md points 3 and 8).  The tangent is exact: element part, load part, and the
nodal term ``-(r_d . d) I_2`` from the second derivative of the director
parametrisation.  Prescribed translations move with the load factor, which gives
displacement control.
"""
from dataclasses import dataclass, field

import numpy as np

from .assembly import DofMap, internal
from .constraints import Constraints
from .errors import ConvergenceError, ModelError
from .linsolve import solve_checked
from .newton import FULL_STEP, Evaluation, NewtonProblem, SolveFailed, State, reduce_force, solve, vnorm

__all__ = ["State", "Step", "StaticResult", "NewtonSolver", "solve_static", "require_converged"]


@dataclass
class Step:
    """One converged load increment."""
    load_factor: float
    X: np.ndarray                  # (nn, 3) positions
    D: np.ndarray                  # (nn, 3) directors
    iterations: int
    residuals: list                # residual norm before each Newton solve, and the last
    reactions: np.ndarray          # (nn, 3) force of the supports on the shell at constrained translations [N]
    energy: float                  # strain energy [J]
    director_reactions: np.ndarray = None   # (nn, 3) force of the supports on clamped directors
    stop: str = "converged"        # why Newton stopped: "converged", or at the round-off floor and where


@dataclass
class StaticResult:
    """The equilibrium path and why it ended."""
    steps: list = field(default_factory=list)
    converged: bool = False
    message: str = ""
    state: State = None
    failures: list = field(default_factory=list)     # (load factor tried, reason)

    @property
    def at_floor(self):
        """The increments whose Newton iteration stopped at the round-off floor."""
        return [s for s in self.steps if s.stop != "converged"]

    @property
    def load_factors(self):
        return np.array([s.load_factor for s in self.steps])

    def displacement(self, node, comp, model):
        """Path of one displacement component, ``X[node, comp] - X0[node, comp]`` per step."""
        return np.array([s.X[node, comp] - model.X0[node, comp] for s in self.steps])

    def reaction(self, node, comp):
        """Path of the support reaction on one constrained component [N]."""
        return np.array([s.reactions[node, comp] for s in self.steps])


@dataclass
class StaticEvaluation(Evaluation):
    """The static residual at one iterate."""
    r6: np.ndarray = None       # (nn, 6) residual f_int - f_ext
    data: np.ndarray = None     # tangent data on the DofMap's pattern
    W: float = 0.0              # strain energy [J]
    gap: np.ndarray = None      # current minus target value of each prescribed translation [m]


class NewtonSolver:
    """Newton iteration for one model, loads and constraints; the pattern is built once.

    ``line_search``: a :class:`~tire_core.newton.LineSearch` (default: the full step).
    """

    def __init__(self, model, loads, constraints, rtol=1e-8, max_iter=25, line_search=FULL_STEP):
        if constraints is None:
            constraints = Constraints(model.n_nodes)
        if constraints.n_nodes != model.n_nodes:
            raise ModelError(f"constraints are for {constraints.n_nodes} nodes, the model has {model.n_nodes}")
        self.model, self.loads, self.cons = model, loads, constraints
        self.rtol, self.max_iter = float(rtol), int(max_iter)
        self.line_search = line_search
        self.free = constraints.free_mask()
        # prescribed translations stay in the system with an identity row, so that the
        # first Newton iteration of an increment is the consistent linear predictor
        # (K_ff du_f = -r_f - K_fp du_p) rather than a jump of the prescribed nodes alone
        solved = self.free.copy()
        pre = sorted(constraints.prescribed.items())
        for (n, c), _ in pre:
            solved[n, c] = True
        self.dofs = DofMap(model.conn, solved, extra=None if loads is None else loads.coupling_quads())
        self.pre_node = np.array([n for (n, c), _ in pre], np.int64)
        self.pre_comp = np.array([c for (n, c), _ in pre], np.int64)
        self.pre_disp = np.array([u for _, u in pre], float)
        rows = self.dofs.fid[5 * self.pre_node + self.pre_comp]
        self.pre_rows = rows
        self.pre_data = np.concatenate([np.arange(self.dofs.indptr[r], self.dofs.indptr[r + 1]) for r in rows]) \
            if rows.size else np.zeros(0, np.int64)
        self.pre_diag = self.dofs._find(rows, rows) if rows.size else np.zeros(0, np.int64)
        self.size = float(np.ptp(model.X0, axis=0).max())
        self.base = model.X0      # positions the prescribed displacements start from

    def prescribed_gap(self, state, lam):
        """Current minus target value of each prescribed translation [m]; the target is
        the start position plus ``lam`` times the prescribed displacement."""
        target = self.base[self.pre_node, self.pre_comp] + lam * self.pre_disp
        return state.X[self.pre_node, self.pre_comp] - target

    def residual(self, state, lam, want_tangent=True):
        """Reduced residual (nn, 5), 6-vector residual (nn, 6), tangent data, energy,
        force scale and the round-off size of the residual (its noise)."""
        noise = np.zeros(1)
        f6, data, W = internal(self.model, state.X, state.D, state.T, self.dofs, want_tangent, noise)
        r6 = f6 - self.loads.force(state.X, state.D, lam) if self.loads is not None else f6
        r5 = reduce_force(r6, state.T)
        if want_tangent:
            if self.loads is not None:
                self.loads.add_tangent(state.X, state.D, state.T, lam, self.dofs, data)
            # second derivative of the director parametrisation: -(r_d . d) I2
            rd = -np.einsum("nc,nc->n", r6[:, 3:], state.D)
            for i in range(2):
                p = self.dofs.dir_block_pos[:, i, i]
                ok = p >= 0
                np.add.at(data, p[ok], rd[ok])
            scale = max(vnorm(f6), vnorm(r6 - f6))
        else:
            scale = vnorm(f6)
        return r5, r6, data, W, scale, float(np.sqrt(noise[0]))

    def newton(self, state, lam):
        """Iterate to equilibrium at lam from state (modified in place: the last iterate).

        Returns
        -------
        NewtonResult
            Its ``evaluation`` (a :class:`StaticEvaluation`) has the residual r6 and the
            strain energy W at the last iterate.
        """
        res = solve(_Increment(self, lam), state, self.max_iter, self.line_search)
        state.X, state.D, state.T = res.state.X, res.state.D, res.state.T
        return res


class _Increment(NewtonProblem):
    """Equilibrium at one load factor: Newton's problem of one load increment."""

    def __init__(self, solver, lam):
        self.solver, self.lam = solver, lam
        self.free_flat, self.n_nodes, self.size = solver.dofs.free_flat, solver.model.n_nodes, solver.size
        self.where = f"load factor {lam:.6g}"

    def evaluate(self, state):
        s = self.solver
        r5, r6, data, W, scale, noise = s.residual(state, self.lam)
        rf = r5.ravel()[s.dofs.free_flat]
        gap = s.prescribed_gap(state, self.lam)
        rf[s.pre_rows] = 0.0
        return StaticEvaluation(rf, vnorm(rf), scale, noise, r6, data, W, gap)

    def _gap_ok(self, ev):
        return ev.gap.size == 0 or np.abs(ev.gap).max() <= 1e-12 * self.size

    def converged(self, state, ev):
        # tolerance: relative to the force scale, but never below the round-off floor
        tol = max(self.solver.rtol * ev.scale, 10.0 * ev.noise, 1e-300)
        return self._gap_ok(ev) and (ev.rn <= tol or self.solver.dofs.n_free == 0)

    def at_floor(self, state, ev, residuals, last_du):
        # the last correction was round-off and did not lower the residual: no further
        # iteration can; a load cut would not either
        return self._gap_ok(ev) and super().at_floor(state, ev, residuals, last_du)

    def direction(self, state, ev):
        s = self.solver
        # identity rows for the prescribed translations: du_p = target - current
        data = ev.data
        data[s.pre_data] = 0.0
        data[s.pre_diag] = 1.0
        rhs = ev.rf.copy()
        rhs[s.pre_rows] = ev.gap
        try:
            du, _ = solve_checked(s.dofs.matrix(data), -rhs)
        except RuntimeError as exc:     # singular or inaccurate
            raise SolveFailed(str(exc)) from None
        self.factorizations += 1
        return du, True


def solve_static(model, loads=None, constraints=None, steps=10, state=None, rtol=1e-8, max_iter=25,
                 max_cuts=12, grow=1.5, progress=None, line_search=FULL_STEP):
    """Follow the equilibrium path from lambda = 0 to the last target.

    Parameters
    ----------
    model : ShellModel
    loads : Loads, optional
    constraints : Constraints, optional
    steps : int or sequence of float
        Number of equal increments to lambda = 1, or the increasing load factors at which
        a converged state is wanted.  Between targets the increment is cut in half when
        Newton fails (at most ``max_cuts`` times in a row) and grown by ``grow`` after a
        quick convergence, never beyond the next target.
    state : State, optional
        Start configuration (default: the reference); it is not modified.  Prescribed
        displacements are measured from it: a component moves to ``start + lambda * u``.
    progress : callable, optional
        Called as ``progress(load_factor)`` after each converged increment.
    line_search : LineSearch, optional
        Step length policy of Newton's iteration (:mod:`tire_core.newton`; default the full step).

    Returns
    -------
    StaticResult
        ``converged`` is False and ``message`` says where when the path could not be
        followed to the end; the steps up to there are kept.
    """
    targets = _load_targets(steps)
    solver = NewtonSolver(model, loads, constraints, rtol=rtol, max_iter=max_iter, line_search=line_search)
    st = _start_state(solver, model, state)
    result = StaticResult(state=st)
    lam = 0.0
    dlam = targets[0]
    # smallest increment worth trying: below it Newton failing and succeeding in turn
    # (a contact point chattering in and out) would creep on for ever
    min_dlam = targets[0] * 0.5 ** max_cuts
    for target in targets:
        dlam = min(dlam, target - lam)
        cuts = 0
        while lam < target - 1e-14 * max(1.0, abs(target)):
            trial_lam = min(lam + dlam, target)
            if target - trial_lam < 1e-9 * dlam:
                trial_lam = target
            trial = st.copy()
            nr = solver.newton(trial, trial_lam)
            if not nr.converged:
                result.failures.append((trial_lam, nr.message))
                cuts += 1
                dlam *= 0.5
                if cuts > max_cuts:
                    result.message = (f"stopped at load factor {lam:.6g}: the increment to {trial_lam:.6g} failed "
                                      f"after {max_cuts} cuts ({nr.message})")
                elif dlam < min_dlam:
                    result.message = (f"stalled at load factor {lam:.6g}: increments below {min_dlam:.3g} keep "
                                      f"failing ({nr.message})")
                else:
                    continue
                result.state = st
                return result
            cuts = 0
            lam, st = trial_lam, trial
            result.steps.append(_step_record(solver, lam, st, nr))
            if progress is not None:
                progress(lam)
            if nr.iterations <= 4:
                dlam *= grow
    result.converged = True
    result.message = f"converged to load factor {lam:.6g} in {len(result.steps)} increments"
    floor = result.at_floor
    if floor:
        worst = max(floor, key=lambda s: s.residuals[-1])
        result.message += (f"; {len(floor)} of them at the round-off floor (largest: {worst.stop[len('converged at the round-off floor: '):]}"
                           f" at load factor {worst.load_factor:.6g})")
    result.state = st
    return result


def _load_targets(steps):
    """The load factors at which solve_static wants a converged state."""
    if isinstance(steps, (int, np.integer)):
        if steps < 1:
            raise ModelError(f"steps = {steps} must be >= 1")
        return np.linspace(0.0, 1.0, int(steps) + 1)[1:]
    targets = np.asarray(steps, float)
    if targets.ndim != 1 or targets.size == 0 or np.any(np.diff(targets) <= 0) or not np.all(np.isfinite(targets)):
        raise ModelError(f"steps must be an int or increasing finite load factors, got {steps!r}")
    return targets


def _start_state(solver, model, state):
    """The start configuration (a copy), its directors projected on the symmetry planes;
    the prescribed displacements of ``solver`` are measured from it."""
    st = State.reference(model) if state is None else state.copy()
    solver.base = st.X.copy()
    sym, normals = solver.cons.symmetry_nodes()
    off = np.abs(np.einsum("ij,ij->i", model.D0[sym], normals)) > 1e-10
    if off.any():
        raise ModelError(f"the reference directors of symmetry nodes {sym[off][:10].tolist()} leave their plane; "
                         "a projection would strain the shell. Build the model with in-plane directors, e.g. "
                         "model.project_directors(nodes, normal) for each symmetry plane")
    st.D, st.T = solver.cons.apply_to_directors(st.D, st.T)
    return st


def _step_record(solver, lam, st, nr):
    """The :class:`Step` of an increment converged to ``st`` at ``lam``."""
    r6, W = nr.evaluation.r6, nr.evaluation.W
    reac = np.where(~solver.free[:, :3], r6[:, :3], 0.0)
    dreac = np.where(~solver.free[:, 3:4], r6[:, 3:], 0.0)
    return Step(lam, st.X.copy(), st.D.copy(), nr.iterations, nr.residuals, reac, W, dreac, nr.message)


def require_converged(result):
    """Raise :class:`ConvergenceError` with the result's message if it did not converge."""
    if not result.converged:
        raise ConvergenceError(result.message)
    return result
