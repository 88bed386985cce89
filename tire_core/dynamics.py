"""Energy-momentum time stepping: the modified midpoint rule, paper eq. (13)-(14).

One step from q_n = (phi_n, d_n) with velocities (v_n, w_n = d_dot_n) solves, for q_{n+1},

    M (v_{n+1} - v_n) / dt + f_int - f_ext = G^T lambda,    v_{n+1} = 2 (q_{n+1} - q_n)/dt - v_n,

with the internal force ``f_int = sum_k S_k(1/2 (E(q_n) + E(q_{n+1}))) B_k(q_{n+1/2})``
(strain variations at the midpoint, stresses at the average strain; DESIGN.md point 6)
and the external force at the midpoint.  The constraint forces G^T lambda, along the
midpoint director, are eliminated with the discrete null space: the director equations
are projected on two vectors orthogonal to ``d_{n+1/2}``, and ``d_{n+1}`` is the rotation
of the current iterate (5 unknowns per node, DESIGN.md point 3).  Since
``|d_{n+1}|^2 - |d_n|^2 = 2 d_{n+1/2} . (d_{n+1} - d_n)`` and the strains are quadratic,
the step conserves the energy, the linear and the angular momentum exactly (up to the
Newton tolerance) when no external force acts.

Newton's method solves each step with the exact Jacobian; the factorization is reused
while the iteration contracts fast and refreshed when it does not.
"""
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .assembly import DofMap, internal
from .constraints import Constraints
from .director import nodal_bases, update_directors
from .element import assemble_shell, element_strains, shell_force_step
from .errors import ConvergenceError, ModelError
from .linsolve import LinearSolver
from .mass import MassMatrix
from .newton import at_round_off_floor, correction_size, floor_note


@dataclass
class DynamicState:
    """Positions, directors and their rates at time t."""
    t: float
    X: np.ndarray     # (nn, 3) [m]
    D: np.ndarray     # (nn, 3) unit directors
    V: np.ndarray     # (nn, 3) [m/s]
    W: np.ndarray     # (nn, 3) director rates [1/s]
    T: np.ndarray = None   # (nn, 3, 2) nodal bases orthogonal to D
    H: np.ndarray = None   # (k, 3) state of the loads (brush friction: tread deflections [m]); None: zero

    def __post_init__(self):
        if self.T is None:
            self.T = nodal_bases(self.D)

    def copy(self):
        return DynamicState(self.t, self.X.copy(), self.D.copy(), self.V.copy(), self.W.copy(), self.T.copy(),
                            None if self.H is None else self.H.copy())

    @classmethod
    def at_rest(cls, model, X=None, D=None, t=0.0):
        X = model.X0.copy() if X is None else np.array(X, float)
        D = model.D0.copy() if D is None else np.array(D, float)
        return cls(t, X, D, np.zeros_like(X), np.zeros_like(D))

    @classmethod
    def rigid(cls, model, velocity, omega, about=(0.0, 0.0, 0.0), X=None, D=None, t=0.0):
        """A state moving rigidly: translation ``velocity`` and spin ``omega`` about a point."""
        X = model.X0.copy() if X is None else np.array(X, float)
        D = model.D0.copy() if D is None else np.array(D, float)
        om = np.asarray(omega, float)
        V = np.asarray(velocity, float) + np.cross(om, X - np.asarray(about, float))
        W = np.cross(om, D)
        return cls(t, X, D, V, W)


@dataclass
class StepInfo:
    """What one step did."""
    converged: bool
    iterations: int
    factorizations: int
    residuals: list = field(default_factory=list)
    reason: str = ""
    reaction: np.ndarray = None     # (nn, 6) residual at constrained unknowns: force of the supports on the shell


class Motion(ABC):
    """Prescribed motion of some nodes (positions and directors) as a function of time.

    Subclasses set ``nodes`` and define ``pose(t) -> (X (k, 3), D (k, 3))`` and
    ``velocity(t) -> (V, W)`` (the latter for start states).
    """
    nodes = np.zeros(0, np.int64)

    @abstractmethod
    def pose(self, t):
        """Positions and directors of ``nodes`` at time t."""

    @abstractmethod
    def velocity(self, t):
        """Velocities and director rates of ``nodes`` at time t."""


class MidpointIntegrator:
    """The modified midpoint rule for one model, constraints, loads and prescribed motion.

    Parameters
    ----------
    model : ShellModel
    constraints : Constraints, optional
        Held translations and directors stay where they are (velocity zero).
    loads : Loads, optional
        External loads, evaluated at the midpoint configuration; ``load_factor(t)``
        scales them (default 1).
    motion : Motion, optional
        Nodes whose positions and directors follow a prescribed motion (the rim).
    rtol : float
        Newton tolerance relative to the largest of the inertia, internal and external
        force norms.
    damping : float
        Kelvin-Voigt material damping time beta [s]: the stress is ``D (E + beta dE/dt)``,
        with dE/dt = (E_{n+1} - E_n)/dt over a step, so the step dissipates exactly
        ``beta/dt dE.D.dE >= 0``.  Stiffness-proportional (Rayleigh beta) damping of the
        shell's strains; 0 (default) keeps the scheme conservative.
    reuse : bool
        Reuse the factorized Jacobian while the residual falls by at least ``contraction``
        per iteration (a modified Newton), refresh it otherwise.
    contraction : float
        Default 0.7.  A factorization costs as much as 10 to 20 iterations with it
        (10k unknowns), so a slowly contracting iteration with Broyden updates is cheaper
        than a refresh: in the 20 km/h cleat run (96 x 20, bench/bench_cleat.py) 0.7 took
        14 % less time per step than 0.2 at dt = 1e-4 s and 34 % less at 5e-4 s, with the
        same solution to the Newton tolerance.
    predictor : {"chord", "velocity"}
        Start of Newton's iteration.  "velocity": ``q_n + dt v_n``.  "chord" (default):
        ``q_n + dt (q_n - q_{n-1})/dt_{n-1}`` when the step continues the previous one (the
        mean velocity of the last step), else as "velocity".  The midpoint rule does not
        damp its highest frequencies, and the end velocities of nodes held by contact and
        friction alternate in sign from step to step while the positions move smoothly;
        the chord follows the positions and starts the slip velocities of the viscous
        friction law within its regularisation width, where the endpoint velocity does
        not (with that law, about half the Newton iterations and a tenth of the
        factorizations in the cleat run; with the brush law, whose force depends on the
        positions only, the two starts cost the same).  Only the starting guess changes:
        convergence is judged on the same residual.
    broyden : bool
        With a reused factorization, correct its steps by Broyden's (good) rank-one
        updates from the steps already taken in this step (default True; False: plain
        modified Newton).  Superlinear instead of linear convergence for the price of a
        few dot products; the memory is dropped at every refresh, after a damped step and
        after ``broyden_memory`` steps.
    linear_solver : {"auto", "superlu", "pardiso"}, optional
        Sparse direct solver of the tangent (:class:`~tire_core.linsolve.LinearSolver`;
        default: ``SHELLTIRE_LINEAR_SOLVER`` or "auto", PARDISO when MKL is installed).
    linear_precision : {"single", "double"}
        Precision of PARDISO's factors (SuperLU: always double).  Default "single": the
        solve gives Newton's direction only, and its relative error of about 1e-5 is far
        below that of the reused tangent; convergence is judged on the double-precision
        residual.  In the cleat run (96 x 20) it takes the same iterations and changes
        the rim force by under 0.01 N, 15 % faster at dt = 1e-4 s and 18 % at 5e-4 s.
    """

    def __init__(self, model, constraints=None, loads=None, motion=None, rtol=1e-10, max_iter=20,
                 reuse=True, contraction=0.7, load_factor=None, damping=0.0, predictor="chord",
                 broyden=True, broyden_memory=10, linear_solver=None, linear_precision="single"):
        self.model = model
        self.broyden, self.broyden_memory = bool(broyden), int(broyden_memory)
        if predictor not in ("chord", "velocity"):
            raise ModelError(f"predictor {predictor!r} must be 'chord' or 'velocity'")
        self.predictor = predictor
        self._last = None     # (state returned by the last step, its start velocities)
        if not np.isfinite(damping) or damping < 0:
            raise ModelError(f"damping time {damping!r} must be finite and >= 0 [s]")
        self.damping = float(damping)
        cons = Constraints(model.n_nodes) if constraints is None else constraints
        if cons.n_nodes != model.n_nodes:
            raise ModelError(f"constraints are for {cons.n_nodes} nodes, the model has {model.n_nodes}")
        if cons.prescribed:
            raise ModelError("prescribed displacements are for statics; give a Motion for prescribed dynamics")
        self.cons, self.loads, self.motion = cons, loads, motion
        free = cons.free_mask()
        if motion is not None:
            free[motion.nodes] = False
        self.free = free
        self.dofs = DofMap(model.conn, free, extra=None if loads is None else loads.coupling_quads())
        self.mass = MassMatrix(model)
        self.rtol, self.max_iter = float(rtol), int(max_iter)
        self.reuse, self.contraction = bool(reuse), float(contraction)
        self.load_factor = (lambda t: 1.0) if load_factor is None else load_factor
        self._lu = None
        self.linear = LinearSolver(linear_solver, linear_precision)
        self.size = float(np.ptp(model.X0, axis=0).max())
        self.n_history = 0 if loads is None else int(loads.history_size())
        self.held_trans = ~free[:, :3]
        self.held_dir = ~free[:, 3]
        if motion is not None:
            self.held_trans[motion.nodes] = False
            self.held_dir[motion.nodes] = False

    # -- energy and momenta --------------------------------------------------------
    def total_energy(self, state):
        """Kinetic + strain energy + the potential of the loads (e.g. -p V) [J]."""
        T, W = self.energy(state)
        V = 0.0 if self.loads is None else self.loads.potential(state.X, self.load_factor(state.t))
        return T + W + V

    def energy(self, state):
        """Kinetic and strain energy [J]."""
        W = internal(self.model, state.X, state.D, state.T, want_tangent=False)[2]
        return self.mass.kinetic_energy(state.V, state.W), W

    def momenta(self, state, about=(0.0, 0.0, 0.0)):
        return self.mass.linear_momentum(state.V), self.mass.angular_momentum(state.X, state.D, state.V, state.W, about)

    # -- one step ------------------------------------------------------------------------
    def step(self, state, dt):
        """Advance ``state`` by ``dt``; returns ``(new_state, StepInfo)``.

        The new state is None when Newton did not converge (the input is unchanged).
        """
        if not np.isfinite(dt) or dt <= 0:
            raise ModelError(f"time step {dt!r} must be finite and > 0 [s]")
        chord = self.predictor == "chord" and self._last is not None and self._last[0] is state
        new, info = self._step(state, dt, chord)
        if new is None and chord:
            # the chord start failed (an impact within the step): start again from the
            # endpoint velocity before the caller halves the step
            new, info2 = self._step(state, dt, False)
            info2.iterations += info.iterations
            info2.factorizations += info.factorizations
            info2.residuals = info.residuals + info2.residuals
            info = info2
        return new, info

    def _step(self, state, dt, chord):
        m = self.model
        t1 = state.t + dt
        X0, D0, V0, W0 = state.X, state.D, state.V, state.W
        # predictor: constant velocity -- the mean velocity of the previous step when this
        # step continues it (see ``predictor``); directors turned along their rate
        Vp, Wp = V0, W0
        if chord:
            Vp = 0.5 * (V0 + self._last[1])
            Wp = 0.5 * (W0 + self._last[2])
        X1 = X0 + dt * Vp
        beta = dt * np.einsum("ncj,nc->nj", state.T, Wp)
        D1, T1 = update_directors(D0, state.T, beta)
        X1[self.held_trans] = X0[self.held_trans]
        D1[self.held_dir], T1[self.held_dir] = D0[self.held_dir], state.T[self.held_dir]
        if self.motion is not None:
            nodes = self.motion.nodes
            Xp, Dp = self.motion.pose(t1)
            X1[nodes] = Xp
            D1[nodes] = Dp
            T1[nodes] = nodal_bases(Dp)
        # strains at the start: those of the last step's end when this step continues it
        if self._last is not None and self._last[0] is state:
            E0 = self._last[3]
        else:
            E0 = element_strains(X0, D0, m.conn, m.s0)
        E1 = np.empty_like(E0)      # strains at the iterate, written by each residual
        # the loads' state (brush friction): at the start, and at the iterate (written by
        # each residual; the last one is that of the accepted iterate)
        nh = self.n_history
        H0 = np.zeros((nh, 3)) if state.H is None else state.H
        if H0.shape != (nh, 3):
            raise ModelError(f"the state carries load history of shape {H0.shape}, the loads need ({nh}, 3)")
        H1 = np.zeros((nh, 3))
        lam = self.load_factor(state.t + 0.5 * dt)
        res = []
        nfact = 0
        dofs = self.dofs
        last_du, step_size = np.inf, 0.0
        refresh = self._lu is None or not self.reuse
        hist = []       # Broyden: the full steps taken since the last factorization
        # the round-off size of the residual (noise) is estimated once per step, and only
        # when the residual may have come down to it: below 1e-6 of the force scale, or
        # below 1e-4 of it in an iteration that did not halve it (a stall; the floor of a
        # steel cantilever vibrating at strains of 1e-7 lies at 3e-8 of its scale).  It
        # hardly changes within a step, and estimating it costs as much as the shell force
        noise, have_noise = 0.0, False
        r5, r6, _, scale, _ = self._residual(X0, D0, V0, W0, X1, D1, T1, E0, dt, lam, False, noise, E1, H0, H1)
        rf = r5.ravel()[dofs.free_flat]
        rn = float(np.linalg.norm(rf))
        for it in range(self.max_iter + 1):
            res.append(rn)
            if not have_noise and (rn <= 1e-6 * scale or (it > 0 and rn > 0.5 * res[-2] and rn <= 1e-4 * scale)):
                noise = self._noise(X0, D0, X1, D1, E0, dt)
                have_noise = True
            if not np.isfinite(rn):
                self._lu = None
                return None, StepInfo(False, it, nfact, res, f"residual not finite at iteration {it} (t = {t1:.6g} s)")
            # converged: below the tolerance, or at the round-off floor of the force with a
            # last correction that no longer moves the step
            at_floor = ((rn <= 10.0 * noise and last_du <= 1e-9 * step_size)
                        or at_round_off_floor(res, last_du, max(float(np.abs(X1).max()), self.size)))
            if rn <= max(self.rtol * scale, 1e-300) or at_floor or dofs.n_free == 0:
                V1 = 2.0 * (X1 - X0) / dt - V0
                W1 = 2.0 * (D1 - D0) / dt - W0
                V1[self.held_trans] = 0.0
                W1[self.held_dir] = 0.0
                new = DynamicState(t1, X1, D1, V1, W1, T1, H1 if nh else None)
                self._last = (new, V0, W0, E1)
                tol = self.rtol * scale
                why = "converged" if rn <= tol or dofs.n_free == 0 else floor_note(rn, scale, last_du)
                return new, StepInfo(True, it, nfact, res, why, r6)
            if it == self.max_iter:
                break
            if refresh:
                # the Jacobian is assembled only when it is factorized anew
                data = self._residual(X0, D0, V0, W0, X1, D1, T1, E0, dt, lam, True, noise, None, H0)[2]
                try:
                    self._lu = self.linear.factorize(dofs.matrix(data))
                except RuntimeError as exc:
                    self._lu = None
                    return None, StepInfo(False, it, nfact, res, f"singular Jacobian at t = {t1:.6g} s ({exc})")
                nfact += 1
            du = self._lu.solve(-rf)
            if refresh or not self.broyden:
                hist = []
            elif hist:
                # Broyden's good update of the reused factorization, in the recursive form
                # for full steps (Kelley 1995, algorithm brsol): z = -J0^-1 r corrected by
                # the previous steps
                for j in range(len(hist) - 1):
                    sj, nj = hist[j]
                    du += hist[j + 1][0] * (float(sj @ du) / nj)
                sl, nl = hist[-1]
                den = 1.0 - float(sl @ du) / nl
                if abs(den) < 0.1:      # nearly singular update: plain modified Newton again
                    du = self._lu.solve(-rf)
                    hist = []
                else:
                    du /= den
            if not np.all(np.isfinite(du)):
                self._lu = None
                return None, StepInfo(False, it, nfact, res, f"Newton correction not finite at t = {t1:.6g} s")
            full = np.zeros(m.n_nodes * 5)
            full[dofs.free_flat] = du
            full = full.reshape(-1, 5)
            # backtracking line search on the residual norm (fresh factorizations only): the
            # regularised friction law saturates, and a full Newton step can overshoot it
            alpha = 1.0
            stale = not refresh and rn > 1e-6 * scale     # (near round-off: see below)
            rejected = False
            # (near convergence the residual is dominated by round-off: take the full step)
            for _ in range(6 if rn > 1e-6 * scale else 1):
                Xt = X1 + alpha * full[:, :3]
                Dt, Tt = update_directors(D1, T1, alpha * full[:, 3:])
                r5t, r6t, _, scale_t, _ = self._residual(X0, D0, V0, W0, Xt, Dt, Tt, E0, dt, lam, False, noise, E1,
                                                         H0, H1)
                rft = r5t.ravel()[dofs.free_flat]
                rnt = float(np.linalg.norm(rft))
                if rnt <= (1.0 - 1e-4 * alpha) * rn or rnt <= 10.0 * noise:
                    break
                if stale:
                    # a reused factorization's step that does not descend: refactorize at
                    # the iterate and take a fresh Newton step instead of damping this one
                    rejected = True
                    break
                alpha *= 0.5
            if rejected:
                refresh = True
                hist = []
                continue
            last_du = alpha * correction_size(full, self.size)
            # refresh the factorization when the iteration does not contract fast
            refresh = not self.reuse or alpha < 1.0 or rnt > self.contraction * rn
            if alpha == 1.0 and len(hist) < self.broyden_memory:
                hist.append((du, float(du @ du)))
            else:
                hist = []
            X1, D1, T1 = Xt, Dt, Tt
            r5, r6, scale, rf, rn = r5t, r6t, scale_t, rft, rnt
            step_size = max(np.abs(X1 - X0).max(), self.size * np.abs(D1 - D0).max(), 1e-15 * self.size)
        self._lu = None
        return None, StepInfo(False, self.max_iter, nfact, res,
                              f"no convergence in {self.max_iter} iterations at t = {t1:.6g} s "
                              f"(residual {res[-1]:.3e})")

    def _residual(self, X0, D0, V0, W0, X1, D1, T1, E0, dt, lam, want_tangent, noise_est=None, E1=None, H0=None,
                  H1=None):
        """Reduced residual r5, full residual r6, tangent data (if wanted), force scale and
        the round-off size of the residual (``noise_est`` when given, else estimated).
        ``E1`` (ne, NF), if given, receives the strains at (X1, D1) (force path only).
        H0: the loads' state at the start of the step (None: zero); H1, if given,
        receives it at (X1, D1)."""
        m, dofs = self.model, self.dofs
        Xm = 0.5 * (X0 + X1)
        Dm = 0.5 * (D0 + D1)
        # left basis: T1 projected orthogonal to the midpoint director, orthonormalised
        Tm, mhat, dm_len = _midpoint_basis(Dm, T1)
        f6 = np.zeros((m.n_nodes, 6))
        data = np.zeros(dofs.nnz) if want_tangent else np.zeros(0)
        pos = dofs.pos if want_tangent else np.zeros((0, 20, 20), np.int64)
        noise = np.zeros(1)
        want_noise = noise_est is None
        if want_tangent:
            assemble_shell(Xm, Dm, Tm, X1, D1, T1, m.conn, m.s0, E0, 0.5, self.damping / dt, m.Dw, pos, f6,
                           data, True, noise, False)
        else:       # the same force, to round-off, without the tangent work
            shell_force_step(Xm, Dm, X1, D1, m.conn, m.s0, E0, 0.5, self.damping / dt, m.Dw, f6, noise,
                             False, want_noise, np.zeros((0, 0)) if E1 is None else E1)
        V1 = 2.0 * (X1 - X0) / dt - V0
        W1 = 2.0 * (D1 - D0) / dt - W0
        inertia = self.mass.times((V1 - V0) / dt, (W1 - W0) / dt)
        r6 = inertia + f6
        ext = balanced = np.zeros_like(f6)
        if self.loads is not None:
            ext, balanced = self.loads.force_step(X0, D0, X1, D1, lam, dt, H0, H1, split=True)
            r6 -= ext
        r5 = _reduce(r6, Tm)
        if want_tangent:
            self.mass.add_tangent(2.0 / dt ** 2, Tm, T1, pos, data)
            if self.loads is not None:
                self.loads.add_tangent_step(X0, D0, X1, D1, Tm, T1, lam, dt, dofs, data, H0)
            # derivative of the projector onto the plane orthogonal to d_{n+1/2}
            _add_projector_tangent(mhat, dm_len, r6, Tm, T1, dofs.dir_block_pos, data)
        scale = _force_scale(inertia, f6, ext, balanced)
        if not want_noise:
            return r5, r6, data, scale, noise_est
        return r5, r6, data, scale, float(np.hypot(np.sqrt(noise[0]), self._inertia_noise(X1, D1, dt)))

    def _noise(self, X0, D0, X1, D1, E0, dt):
        """The round-off size of the residual at (X1, D1) alone (as :meth:`_residual`
        estimates it): the shell force's and the inertia term's."""
        m = self.model
        noise = np.zeros(1)
        # (every argument given: numba does not cache a specialisation for an omitted
        # array default, and would compile it anew in each process, 2 s)
        shell_force_step(0.5 * (X0 + X1), 0.5 * (D0 + D1), X1, D1, m.conn, m.s0, E0, 0.5, self.damping / dt, m.Dw,
                         np.zeros((m.n_nodes, 6)), noise, False, True, np.zeros((0, 0)))
        return float(np.hypot(np.sqrt(noise[0]), self._inertia_noise(X1, D1, dt)))

    def _inertia_noise(self, X1, D1, dt):
        """Round-off of the inertia term: the positions enter as differences over dt^2."""
        return 4.4e-16 / dt ** 2 * (np.linalg.norm(self.mass.M_phi @ np.abs(X1))
                                    + np.linalg.norm(self.mass.M_d @ np.abs(D1)))


#: the tolerance's scale is at most this many times the forces that move the tire
#: (see :func:`_force_scale`)
MOTION_SCALE_FACTOR = 10.0


def _force_scale(inertia, f6, ext, balanced):
    """The force scale that Newton's tolerance is relative to.

    The largest of the inertia, internal and external force norms, but at most
    :data:`MOTION_SCALE_FACTOR` times the larger of the inertia (the step's change of
    momentum) and the external forces other than the balanced ones (a pressure on a
    closed cavity).  An inflated tire's internal and pressure forces are large and
    balance each other; measured against them alone, a load that moves the tire but is
    small beside them, its weight in the air, lay below the default tolerance 1e-3 and
    was never applied (issue 13).  Rolling on the road, inertia and contact are within
    a factor of 7-8 of the pressure forces (48 x 10, 20 km/h), so the factor 10 leaves
    that tolerance as it was.
    """
    full = max(np.linalg.norm(inertia), np.linalg.norm(f6), np.linalg.norm(ext))
    motion = max(np.linalg.norm(inertia), np.linalg.norm(ext - balanced))
    return min(full, MOTION_SCALE_FACTOR * motion)


@njit(cache=True)
def _midpoint_basis(Dm, T1):
    """Unit midpoint directors mhat = Dm/|Dm|, |Dm|, and the basis Tm (nn, 3, 2): t1 of T1
    projected orthogonal to mhat and normalised, t2 = mhat x t1."""
    nn = Dm.shape[0]
    Tm = np.empty((nn, 3, 2))
    mhat = np.empty((nn, 3))
    dm_len = np.empty(nn)
    for n in range(nn):
        L = np.sqrt(Dm[n, 0] ** 2 + Dm[n, 1] ** 2 + Dm[n, 2] ** 2)
        m0, m1, m2 = Dm[n, 0] / L, Dm[n, 1] / L, Dm[n, 2] / L
        p = T1[n, 0, 0] * m0 + T1[n, 1, 0] * m1 + T1[n, 2, 0] * m2
        u0, u1, u2 = T1[n, 0, 0] - p * m0, T1[n, 1, 0] - p * m1, T1[n, 2, 0] - p * m2
        r = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / r, u1 / r, u2 / r
        Tm[n, 0, 0], Tm[n, 1, 0], Tm[n, 2, 0] = u0, u1, u2
        Tm[n, 0, 1] = m1 * u2 - m2 * u1
        Tm[n, 1, 1] = m2 * u0 - m0 * u2
        Tm[n, 2, 1] = m0 * u1 - m1 * u0
        mhat[n, 0], mhat[n, 1], mhat[n, 2] = m0, m1, m2
        dm_len[n] = L
    return Tm, mhat, dm_len


@njit(cache=True)
def _reduce(r6, T):
    """Reduced residual (nn, 5): translations, and the director part projected on T."""
    nn = r6.shape[0]
    r5 = np.empty((nn, 5))
    for n in range(nn):
        r5[n, 0], r5[n, 1], r5[n, 2] = r6[n, 0], r6[n, 1], r6[n, 2]
        for j in range(2):
            r5[n, 3 + j] = T[n, 0, j] * r6[n, 3] + T[n, 1, j] * r6[n, 4] + T[n, 2, j] * r6[n, 5]
    return r5


@njit(cache=True)
def _add_projector_tangent(mhat, dm_len, r6, Tm, T1, dir_block_pos, data):
    """Nodal 2x2 blocks ``c_n Tm_i . T1_j`` with ``c_n = -mhat . f_d / (2 |Dm|)``: the
    derivative of the projection on the plane orthogonal to d_{n+1/2}."""
    for n in range(mhat.shape[0]):
        c = -(mhat[n, 0] * r6[n, 3] + mhat[n, 1] * r6[n, 4] + mhat[n, 2] * r6[n, 5]) / (2.0 * dm_len[n])
        for i in range(2):
            for j in range(2):
                p = dir_block_pos[n, i, j]
                if p >= 0:
                    data[p] += c * (Tm[n, 0, i] * T1[n, 0, j] + Tm[n, 1, i] * T1[n, 1, j] + Tm[n, 2, i] * T1[n, 2, j])


def simulate(integrator, state, dt, t_end, max_halvings=6, callback=None):
    """Integrate from ``state`` to ``t_end`` with steps ``dt``; a failed step is retried as
    two half steps, recursively up to ``max_halvings`` times.

    Communication times are ``t0 + k dt`` from an integer counter.  ``callback(state,
    info)`` is called after each full step.  Raises :class:`ConvergenceError` with the
    time and the reason when a step fails at the smallest size.

    Returns
    -------
    state : DynamicState at t_end
    """
    t0 = state.t
    n = int(round((t_end - t0) / dt))
    if n < 1 or not np.isclose(t0 + n * dt, t_end, rtol=0, atol=1e-9 * max(1.0, abs(t_end))):
        raise ModelError(f"t_end - t0 = {t_end - t0!r} must be a positive multiple of dt = {dt!r}")
    for k in range(n):
        target = t0 + (k + 1) * dt
        state, info = advance(integrator, state, target - state.t, max_halvings)
        state.t = target
        if callback is not None:
            callback(state, info)
    return state


def advance(integrator, state, dt, max_halvings=6):
    """One step of ``dt``, split in halves where Newton fails; returns (state, last info)."""
    new, info = integrator.step(state, dt)
    if new is not None:
        return new, info
    if max_halvings <= 0:
        raise ConvergenceError(f"time step failed at t = {state.t + dt:.6g} s with dt = {dt:.3g} s: {info.reason}")
    mid, _ = advance(integrator, state, 0.5 * dt, max_halvings - 1)
    return advance(integrator, mid, 0.5 * dt, max_halvings - 1)
