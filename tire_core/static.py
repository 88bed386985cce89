"""Static equilibrium by Newton's method with adaptive load stepping (paper eq. 10-11).

The equations are ``P^T (f_int(q) - f_ext(q, lambda)) = 0`` in the 5 unknowns per node
(DESIGN.md points 3 and 8).  The tangent is exact: element part, load part, and the
nodal term ``-(r_d . d) I_2`` from the second derivative of the director
parametrisation.  Prescribed translations move with the load factor, which gives
displacement control.
"""
from dataclasses import dataclass, field

import numpy as np

from .assembly import DofMap, internal, reduce_force
from .constraints import Constraints
from .director import update_directors
from .errors import ConvergenceError, ModelError
from .linsolve import solve_checked
from .newton import at_round_off_floor, correction_size, floor_note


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


class NewtonSolver:
    """Newton iteration for one model, loads and constraints; the pattern is built once."""

    def __init__(self, model, loads, constraints, rtol=1e-8, max_iter=25):
        if constraints is None:
            constraints = Constraints(model.n_nodes)
        if constraints.n_nodes != model.n_nodes:
            raise ModelError(f"constraints are for {constraints.n_nodes} nodes, the model has {model.n_nodes}")
        self.model, self.loads, self.cons = model, loads, constraints
        self.rtol, self.max_iter = float(rtol), int(max_iter)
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
        """Reduced residual (nn, 5), 6-vector residual (nn, 6), tangent data, energy."""
        noise = np.zeros(1)
        f6, data, W = internal(self.model, state.X, state.D, state.T, self.dofs, want_tangent, noise)
        self.noise = float(np.sqrt(noise[0]))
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
            scale = max(np.linalg.norm(f6), np.linalg.norm(r6 - f6))
        else:
            scale = np.linalg.norm(f6)
        return r5, r6, data, W, scale

    def newton(self, state, lam):
        """Iterate to equilibrium at lam from state (modified in place).

        Returns
        -------
        ok : bool
        iterations : int
        residuals : list of float
        reason : str
        r6, W : residual (nn, 6) and strain energy at the last iterate
        """
        dofs = self.dofs
        res = []
        last_du = np.inf
        for it in range(self.max_iter + 1):
            r5, r6, data, W, scale = self.residual(state, lam)
            rf = r5.ravel()[dofs.free_flat]
            gap = self.prescribed_gap(state, lam)
            rf[self.pre_rows] = 0.0
            rn = float(np.linalg.norm(rf))
            res.append(rn)
            if not np.isfinite(rn):
                return False, it, res, f"residual is not finite at iteration {it}", r6, W
            gap_ok = gap.size == 0 or np.abs(gap).max() <= 1e-12 * self.size
            # tolerance: relative to the force scale, but never below the round-off floor
            tol = max(self.rtol * scale, 10.0 * self.noise, 1e-300)
            if gap_ok and (rn <= tol or dofs.n_free == 0):
                return True, it, res, "converged", r6, W
            # the last correction was round-off and did not lower the residual: no further
            # iteration can (newton.at_round_off_floor); a load cut would not either
            coords = max(float(np.abs(state.X).max()), self.size)
            if gap_ok and at_round_off_floor(res, last_du, coords):
                return True, it, res, floor_note(rn, scale, last_du), r6, W
            if it == self.max_iter:
                break
            # identity rows for the prescribed translations: du_p = target - current
            data[self.pre_data] = 0.0
            data[self.pre_diag] = 1.0
            rf[self.pre_rows] = gap
            try:
                du, _ = solve_checked(dofs.matrix(data), -rf)
            except RuntimeError as exc:     # singular or inaccurate
                return False, it, res, f"tangent solve failed at iteration {it} ({exc})", r6, W
            if not np.all(np.isfinite(du)):
                return False, it, res, f"Newton correction is not finite at iteration {it}", r6, W
            full = np.zeros(self.model.n_nodes * 5)
            full[dofs.free_flat] = du
            full = full.reshape(-1, 5)
            last_du = correction_size(full, self.size)
            state.X += full[:, :3]
            state.D, state.T = update_directors(state.D, state.T, full[:, 3:])
        return False, self.max_iter, res, (f"no convergence in {self.max_iter} iterations "
                                           f"(residual {res[-1]:.3e}, relative {res[-1] / max(scale, 1e-300):.3e})"), r6, W


def solve_static(model, loads=None, constraints=None, steps=10, state=None, rtol=1e-8, max_iter=25,
                 max_cuts=12, grow=1.5, progress=None):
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

    Returns
    -------
    StaticResult
        ``converged`` is False and ``message`` says where when the path could not be
        followed to the end; the steps up to there are kept.
    """
    if isinstance(steps, (int, np.integer)):
        if steps < 1:
            raise ModelError(f"steps = {steps} must be >= 1")
        targets = np.linspace(0.0, 1.0, int(steps) + 1)[1:]
    else:
        targets = np.asarray(steps, float)
        if targets.ndim != 1 or targets.size == 0 or np.any(np.diff(targets) <= 0) or not np.all(np.isfinite(targets)):
            raise ModelError(f"steps must be an int or increasing finite load factors, got {steps!r}")
    solver = NewtonSolver(model, loads, constraints, rtol=rtol, max_iter=max_iter)
    st = State.reference(model) if state is None else state.copy()
    solver.base = st.X.copy()
    sym, normals = solver.cons.symmetry_nodes()
    off = np.abs(np.einsum("ij,ij->i", model.D0[sym], normals)) > 1e-10
    if off.any():
        raise ModelError(f"the reference directors of symmetry nodes {sym[off][:10].tolist()} leave their plane; "
                         "a projection would strain the shell. Build the model with in-plane directors, e.g. "
                         "model.project_directors(nodes, normal) for each symmetry plane")
    st.D, st.T = solver.cons.apply_to_directors(st.D, st.T)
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
            ok, its, res, reason, r6, W = solver.newton(trial, trial_lam)
            if not ok:
                result.failures.append((trial_lam, reason))
                cuts += 1
                if cuts > max_cuts:
                    result.message = (f"stopped at load factor {lam:.6g}: the increment to {trial_lam:.6g} failed "
                                      f"after {max_cuts} cuts ({reason})")
                    result.state = st
                    return result
                dlam *= 0.5
                if dlam < min_dlam:
                    result.message = (f"stalled at load factor {lam:.6g}: increments below {min_dlam:.3g} keep "
                                      f"failing ({reason})")
                    result.state = st
                    return result
                continue
            cuts = 0
            lam, st = trial_lam, trial
            reac = np.where(~solver.free[:, :3], r6[:, :3], 0.0)
            dreac = np.where(~solver.free[:, 3:4], r6[:, 3:], 0.0)
            result.steps.append(Step(lam, st.X.copy(), st.D.copy(), its, res, reac, W, dreac, reason))
            if progress is not None:
                progress(lam)
            if its <= 4:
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


def require_converged(result):
    """Raise :class:`ConvergenceError` with the result's message if it did not converge."""
    if not result.converged:
        raise ConvergenceError(result.message)
    return result
