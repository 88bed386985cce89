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

from .assembly import DofMap
from .constraints import Constraints
from .director import nodal_bases, update_directors
from .element import element_strains, section_energy, shell_assemble, shell_force, strain_energy
from .errors import ConvergenceError, ModelError
from .linsolve import LinearSolver
from .mass import MassMatrix
from .newton import Backtracking, Evaluation, NewtonProblem, SolveFailed, State, reduce_force, solve, vdot, vnorm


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
    carry: "StepCarry" = None   # what the step that returned this state leaves to the next one
    Z: np.ndarray = None   # (branches, ne, NF) strains of the viscoelastic branches (tire_core.viscoelastic); None: zero

    def __post_init__(self):
        if self.T is None:
            self.T = nodal_bases(self.D)

    def copy(self):
        """A copy without the ``carry``: a copy is the start of a new motion (callers
        copy a state to change it), and a step from it starts afresh."""
        return DynamicState(self.t, self.X.copy(), self.D.copy(), self.V.copy(), self.W.copy(), self.T.copy(),
                            None if self.H is None else self.H.copy(), None, None if self.Z is None else self.Z.copy())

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
class StepCarry:
    """What a step leaves, with the state it returned, to the step that continues it:
    the chord predictor needs the start velocities, and the start strains are the end
    strains of its last residual (bit for bit those of the state)."""
    V0: np.ndarray      # (nn, 3) start velocities of the step that returned the state [m/s]
    W0: np.ndarray      # (nn, 3) its start director rates [1/s]
    E: np.ndarray       # (ne, NF) strains of the returned state


@dataclass
class StepStart:
    """What one midpoint step starts from: fixed while Newton iterates on its end."""
    X: np.ndarray       # (nn, 3) positions at the start [m]
    D: np.ndarray       # (nn, 3) directors
    V: np.ndarray       # (nn, 3) velocities [m/s]
    W: np.ndarray       # (nn, 3) director rates [1/s]
    E: np.ndarray       # (ne, NF) strains
    H: np.ndarray       # (k, 3) state of the loads
    dt: float           # step [s]
    lam: float          # load factor at the midpoint time
    Z: np.ndarray = None        # (branches, ne, NF) viscoelastic branch strains at the start, or None
    visc: float = 0.0           # the weight of the end strains added to 1/2: Kelvin-Voigt's beta/dt and the branches'
    offset: np.ndarray = None   # (ne, NF) the branches' constant part of the blended strains, or None


@dataclass(frozen=True)
class FactorRecipe:
    """Where the factorized Jacobian in use was formed: the step start and the iterate
    of its assembly (copies, never changed).  Assembling and factorizing there again
    gives the same factorization bit for bit (one thread), so a saved state that carries
    its recipe steps on exactly as the run it was taken from, with the factorization
    kept from step to step (:meth:`MidpointIntegrator.restore_factorization`)."""
    start: StepStart
    x: State

    @classmethod
    def capture(cls, start, x):
        def c(a):
            return None if a is None else np.array(a, copy=True)
        st = StepStart(c(start.X), c(start.D), c(start.V), c(start.W), c(start.E), c(start.H), float(start.dt),
                       float(start.lam), c(start.Z), float(start.visc), c(start.offset))
        return cls(st, State(c(x.X), c(x.D), c(x.T)))


@dataclass
class MidpointEvaluation(Evaluation):
    """The step residual at one iterate (the loop's fields, and what a step returns)."""
    r6: np.ndarray = None   # (nn, 6) residual
    E1: np.ndarray = None   # (ne, NF) strains at the iterate
    H1: np.ndarray = None   # (k, 3) state of the loads at the iterate
    report: dict = None     # what the loads did at the iterate (tire_core.loads.Load)


@dataclass
class StepInfo:
    """What one step did."""
    converged: bool
    iterations: int
    factorizations: int
    residuals: list = field(default_factory=list)
    reason: str = ""
    reaction: np.ndarray = None     # (nn, 6) residual at constrained unknowns: force of the supports on the shell
    status: str = ""                # Newton's stop (tire_core.newton: converged, round-off floor, ...)
    loads: dict = None              # what the loads did at the converged iterate, by load name
                                    # (the contact: tire_core.contact.ContactStats)
    dissipation: float = 0.0        # energy dissipated by the material damping over the step [J]
                                    # (0 unless the integrator's track_dissipation)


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
        shell's strains; 0 (default) keeps the scheme conservative.  Its loss factor
        ``beta omega`` grows with frequency.
    viscoelastic : Prony, optional
        Viscoelastic branches on the section stiffness (:mod:`tire_core.viscoelastic`):
        a loss factor that can be held constant over a band of frequencies, the relaxed
        stiffness that of the section.  Each step dissipates exactly
        ``sum_k g_k dt / tau_k zm_k.D.zm_k >= 0``; the branches' strains are part of the
        state (:attr:`DynamicState.Z`) and their stored energy part of
        :meth:`total_energy`.
    track_dissipation : bool
        Evaluate the energy each step dissipates by the material damping
        (:attr:`StepInfo.dissipation`; default True).  It costs an energy evaluation per
        branch and step (a fifth of a residual with ten branches); False leaves it 0.
    reuse : bool
        Reuse the factorized Jacobian while the residual falls by at least ``contraction``
        per iteration (a modified Newton), refresh it otherwise.
    contraction : float
        Default 0.7.  A factorization costs as much as 10 to 20 iterations with it
        (10k unknowns), so a slowly contracting iteration with Broyden updates is cheaper
        than a refresh: in the 20 km/h cleat run (96 x 20) 0.7 takes less time per step
        than 0.2, with the same solution to the Newton tolerance (measured with
        bench/bench_cleat.py).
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
    corotate : bool
        Turn the kept factorization and the chord predictor with the held motion (the
        rim; default True): the solve with a factorization formed before the rim turned
        is made in coordinates turned with it (:meth:`_MidpointStep._solve`), and the
        chord is turned by the rim's turn over the step.  Only the iteration changes;
        the converged step is judged on the same residual.  In the 20 km/h cleat run on
        the FMU's settings (128 x 20, 3 substeps of a 1 ms step) it cuts the
        factorizations per step from 2.2 to 1.0 and the CPU time by 20-40 % with the
        calibrated tire, whose steel belt made the unturned factorization useless after
        one substep, and the iterations by 17 % (CPU 0-10 %) with the paper's tire
        (bench/bench_corotate.py).
    linear_solver : {"auto", "superlu", "pardiso"}, optional
        Sparse direct solver of the tangent (:class:`~tire_core.linsolve.LinearSolver`;
        default: ``SHELLTIRE_LINEAR_SOLVER`` or "auto", PARDISO when MKL is installed).
    linear_precision : {"single", "double"}
        Precision of PARDISO's factors (SuperLU: always double).  Default "single": the
        solve gives Newton's direction only, and its relative error of about 1e-5 is far
        below that of the reused tangent; convergence is judged on the double-precision
        residual.  In the cleat run (96 x 20) it takes the same iterations, changes the
        rim force by under 0.01 N, and is faster (bench/bench_cleat.py).
    line_search : LineSearch, optional
        Step length policy of Newton's iteration (:mod:`tire_core.newton`).  Default
        :class:`~tire_core.newton.Backtracking`: the regularised friction law saturates,
        and a full Newton step can overshoot it.

    A step continues the previous one when it starts from the state the previous one
    returned (its ``carry``: start velocities for the chord predictor, end strains).
    The factorized Jacobian is kept from step to step; :meth:`forget_factorization`
    drops it (a caller that changes the motion or restores a state).
    """

    def __init__(self, model, constraints=None, loads=None, motion=None, rtol=1e-10, max_iter=20,
                 reuse=True, contraction=0.7, load_factor=None, damping=0.0, predictor="chord",
                 broyden=True, broyden_memory=10, linear_solver=None, linear_precision="single",
                 line_search=None, viscoelastic=None, track_dissipation=True, corotate=True):
        self.model = model
        self.prony = viscoelastic
        self.track_dissipation = bool(track_dissipation)
        self.broyden, self.broyden_memory = bool(broyden), int(broyden_memory)
        if predictor not in ("chord", "velocity"):
            raise ModelError(f"predictor {predictor!r} must be 'chord' or 'velocity'")
        self.predictor = predictor
        self.line_search = Backtracking() if line_search is None else line_search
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
        self._lu = None       # the factorized Jacobian, kept from step to step (forget_factorization)
        self._recipe = None   # where it was formed (FactorRecipe)
        self._pending = None  # a restored recipe whose factorization is to be formed again
        self.linear = LinearSolver(linear_solver, linear_precision)
        self.size = float(np.ptp(model.X0, axis=0).max())
        self.n_history = 0 if loads is None else int(loads.history_size)
        self.held_trans = ~free[:, :3]
        self.held_dir = ~free[:, 3]
        # a kept factorization is turned with the motion (_MidpointStep._solve) only where
        # each node's translations are all free or all held
        ft, fd = free[:, :3], free[:, 3:]
        self.turnable = bool(np.all(ft.all(axis=1) | (~ft).all(axis=1)) and np.all(fd[:, 0] == fd[:, 1]))
        self.corotate = bool(corotate)
        self.where = np.full(free.shape, -1, np.int64)      # each free unknown's place in the system
        self.where[free] = np.arange(int(free.sum()))
        if motion is not None:
            self.held_trans[motion.nodes] = False
            self.held_dir[motion.nodes] = False

    # -- energy and momenta --------------------------------------------------------
    def total_energy(self, state):
        """Kinetic + strain energy + the potential of the loads (e.g. -p V) + the energy
        stored in the viscoelastic branches [J]."""
        T, W = self.energy(state)
        V = 0.0 if self.loads is None else self.loads.potential(state.X, self.load_factor(state.t))
        return T + W + V + self.branch_energy(state)

    def branch_energy(self, state):
        """Energy stored in the springs of the viscoelastic branches,
        ``sum_k g_k 1/2 z_k.D.z_k`` [J] (0 without them)."""
        if self.prony is None or state.Z is None:
            return 0.0
        m = self.model
        return float(sum(g * section_energy(z, m.Dw) for g, z in zip(self.prony.moduli, state.Z)))

    def energy(self, state):
        """Kinetic and strain energy [J]."""
        m = self.model
        W = strain_energy(state.X, state.D, m.conn, m.s0, m.Dw)
        return self.mass.kinetic_energy(state.V, state.W), W

    def momenta(self, state, about=(0.0, 0.0, 0.0)):
        return self.mass.linear_momentum(state.V), self.mass.angular_momentum(state.X, state.D, state.V, state.W, about)

    def forget_factorization(self):
        """Drop the factorized Jacobian: the next step factorizes anew."""
        self._lu = None
        self._recipe = None
        self._pending = None

    def factorization_recipe(self):
        """The :class:`FactorRecipe` of the factorized Jacobian in use (None if there is
        none): what a saved state needs to step on with the same factorization."""
        return self._recipe if self._lu is not None else self._pending

    def restore_factorization(self, recipe):
        """Step on with the factorization of ``recipe`` (:meth:`factorization_recipe`),
        formed again at the first step that needs it; None: factorize anew."""
        self._lu, self._recipe, self._pending = None, None, recipe

    def _factorize_at(self, start, x, noise):
        """Assemble the step Jacobian at (start, x), factorize it and remember where."""
        data = self.tangent(start, x, noise)[2]
        try:
            self._lu = self.linear.factorize(self.dofs.matrix(data))
        except RuntimeError as exc:
            self._lu = self._recipe = self._pending = None
            raise SolveFailed(f"singular Jacobian ({exc})") from None
        self._recipe, self._pending = FactorRecipe.capture(start, x), None

    # -- one step ------------------------------------------------------------------------
    def step(self, state, dt):
        """Advance ``state`` by ``dt``; returns ``(new_state, StepInfo)``.

        The new state is None when Newton did not converge (the input is unchanged).
        """
        if not np.isfinite(dt) or dt <= 0:
            raise ModelError(f"time step {dt!r} must be finite and > 0 [s]")
        chord = self.predictor == "chord" and state.carry is not None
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
        t1 = state.t + dt
        start = self._start(state, dt)
        nr = solve(_MidpointStep(self, start, t1), self._predict(state, dt, chord), self.max_iter, self.line_search)
        if not nr.converged:
            return None, StepInfo(False, nr.iterations, nr.factorizations, nr.residuals, nr.message,
                                  status=nr.status)
        x, ev = nr.state, nr.evaluation
        V1 = 2.0 * (x.X - start.X) / dt - start.V
        W1 = 2.0 * (x.D - start.D) / dt - start.W
        V1[self.held_trans] = 0.0
        W1[self.held_dir] = 0.0
        Z1, lost = self._dissipation(start, ev.E1)
        new = DynamicState(t1, x.X, x.D, V1, W1, x.T, ev.H1 if self.n_history else None,
                           StepCarry(start.V, start.W, ev.E1), Z1)
        return new, StepInfo(True, nr.iterations, nr.factorizations, nr.residuals, nr.message, ev.r6, nr.status,
                             ev.report, lost)

    def _dissipation(self, start, E1):
        """The branch strains at the step's end and the energy the damping dissipated over
        the step: Kelvin-Voigt's ``beta/dt dE.D.dE`` and the branches'
        ``sum_k g_k dt/tau_k zm_k.D.zm_k`` (each a sum of ``2 x 1/2 s.D.s``)."""
        dt, Dw = start.dt, self.model.Dw
        lost = 0.0
        if self.damping > 0.0 and self.track_dissipation:
            lost += 2.0 * self.damping / dt * section_energy(E1 - start.E, Dw)
        if self.prony is None:
            return None, lost
        Z1 = self.prony.update(start.Z, start.E, E1, dt)
        if self.track_dissipation:
            for g, tau, z0, z1 in zip(self.prony.moduli, self.prony.times, start.Z, Z1):
                lost += 2.0 * g * dt / tau * section_energy(0.5 * (z0 + z1), Dw)
        return Z1, lost

    def _start(self, state, dt):
        """The :class:`StepStart` of a step of ``dt`` from ``state``."""
        # strains at the start: those of the last step's end when this step continues it
        carry = state.carry
        E0 = carry.E if carry is not None else element_strains(state.X, state.D, self.model.conn, self.model.s0)
        # the loads' state (brush friction) at the start
        nh = self.n_history
        H0 = np.zeros((nh, 3)) if state.H is None else state.H
        if H0.shape != (nh, 3):
            raise ModelError(f"the state carries load history of shape {H0.shape}, the loads need ({nh}, 3)")
        visc, Z0, off = self.damping / dt, None, None
        if self.prony is not None:
            shape = (self.prony.size,) + E0.shape
            Z0 = np.zeros(shape) if state.Z is None else state.Z
            if Z0.shape != shape:
                raise ModelError(f"the state carries viscoelastic branch strains of shape {Z0.shape}, the "
                                 f"integrator's {self.prony.size} branches need {shape}")
            visc += self.prony.step_weights(dt)[0]
            off = self.prony.offset(Z0, dt)
        return StepStart(state.X, state.D, state.V, state.W, E0, H0, dt, self.load_factor(state.t + 0.5 * dt), Z0,
                         visc, off)

    def _predict(self, state, dt, chord):
        """Start of Newton's iteration: constant velocity -- the mean velocity of the
        previous step when this step continues it (see ``predictor``); directors turned
        along their rate; held and prescribed nodes where they must be."""
        X0, D0, V0, W0 = state.X, state.D, state.V, state.W
        Vp, Wp = V0, W0
        if chord:
            Vp = 0.5 * (V0 + state.carry.V0)
            Wp = 0.5 * (W0 + state.carry.W0)
            if self.corotate and self.motion is not None:
                # the last step's chord turned on with the held motion (the rim): a
                # spinning tire's nodes move on circles, which the chord alone leaves
                # off by a dt^2 at every step (the steel belt's membrane then gives the
                # start a residual of hundreds of newtons)
                nodes = self.motion.nodes
                Q = _fit_turn(X0[nodes], self.motion.pose(state.t + dt)[0])
                if Q is not None:
                    vc = Vp[nodes].mean(axis=0)
                    Vp = vc + (Vp - vc) @ Q.T
                    Wp = Wp @ Q.T
        X1 = X0 + dt * Vp
        beta = dt * np.einsum("ncj,nc->nj", state.T, Wp)
        D1, T1 = update_directors(D0, state.T, beta)
        X1[self.held_trans] = X0[self.held_trans]
        D1[self.held_dir], T1[self.held_dir] = D0[self.held_dir], state.T[self.held_dir]
        if self.motion is not None:
            nodes = self.motion.nodes
            Xp, Dp = self.motion.pose(state.t + dt)
            X1[nodes] = Xp
            D1[nodes] = Dp
            T1[nodes] = nodal_bases(Dp)
        return State(X1, D1, T1)

    # -- the step residual ----------------------------------------------------------------
    def residual(self, start, x, noise=None, E1=None, H1=None, report=None):
        """The step residual from ``start`` (:class:`StepStart`) at the end configuration
        ``x`` (:class:`~tire_core.newton.State`): reduced r5 (nn, 5), full r6 (nn, 6), the
        force scale, and the round-off size of the residual (``noise`` when given, else
        estimated).  ``E1`` (ne, NF), if given, receives the strains at x; ``H1`` (k, 3),
        if given, the loads' state at x; ``report`` (dict), if given, what the loads did
        at x."""
        r5, r6, _, scale, noise = self._evaluate(start, x, False, noise, E1, H1, report)
        return r5, r6, scale, noise

    def tangent(self, start, x, noise=None):
        """As :meth:`residual`, with the tangent: r5, r6, tangent data (on ``dofs``),
        force scale, noise."""
        return self._evaluate(start, x, True, noise, None, None)

    def _evaluate(self, start, x, want_tangent, noise_est, E1, H1, report=None):
        m, dofs, dt = self.model, self.dofs, start.dt
        Xm = 0.5 * (start.X + x.X)
        Dm = 0.5 * (start.D + x.D)
        # left basis: T1 projected orthogonal to the midpoint director, orthonormalised
        Tm, mhat, dm_len = _midpoint_basis(Dm, x.T)
        f6 = np.zeros((m.n_nodes, 6))
        data = np.zeros(dofs.nnz) if want_tangent else np.zeros(0)
        pos = dofs.pos if want_tangent else np.zeros((0, 20, 20), np.int64)
        noise = np.zeros(1)
        want_noise = noise_est is None
        if want_tangent:
            shell_assemble((Xm, Dm, Tm), (x.X, x.D, x.T), (m.conn, m.s0, m.Dw), start.E, 0.5, start.visc,
                           pos, f6, data, noise, True, False, m.colors, start.offset)
        else:       # the same force, to round-off, without the tangent work
            shell_force((Xm, Dm), (x.X, x.D), (m.conn, m.s0, m.Dw), start.E, 0.5, start.visc, f6, noise,
                        False, want_noise, np.zeros((0, 0)) if E1 is None else E1, m.colors, start.offset)
        V1 = 2.0 * (x.X - start.X) / dt - start.V
        W1 = 2.0 * (x.D - start.D) / dt - start.W
        inertia = self.mass.times((V1 - start.V) / dt, (W1 - start.W) / dt)
        r6 = inertia + f6
        ext = balanced = np.zeros_like(f6)
        if self.loads is not None:
            ext, balanced = self.loads.force_step(start.X, start.D, x.X, x.D, start.lam, dt, start.H, H1, split=True,
                                                  report=report)
            r6 -= ext
        r5 = reduce_force(r6, Tm)
        if want_tangent:
            self.mass.add_tangent(2.0 / dt ** 2, Tm, x.T, pos, data)
            if self.loads is not None:
                self.loads.add_tangent_step(start.X, start.D, x.X, x.D, Tm, x.T, start.lam, dt, dofs, data, start.H)
            # derivative of the projector onto the plane orthogonal to d_{n+1/2}
            _add_projector_tangent(mhat, dm_len, r6, Tm, x.T, dofs.dir_block_pos, data)
        scale = _force_scale(inertia, f6, ext, balanced)
        if not want_noise:
            return r5, r6, data, scale, noise_est
        return r5, r6, data, scale, float(np.hypot(np.sqrt(noise[0]), self._inertia_noise(x.X, x.D, dt)))

    def _noise(self, start, x):
        """The round-off size of the residual at x alone (as :meth:`residual` estimates
        it): the shell force's and the inertia term's."""
        m = self.model
        noise = np.zeros(1)
        # (every argument given: numba does not cache a specialisation for an omitted
        # array default, and would compile it anew in each process, 2 s)
        shell_force((0.5 * (start.X + x.X), 0.5 * (start.D + x.D)), (x.X, x.D), (m.conn, m.s0, m.Dw), start.E, 0.5,
                    start.visc, np.zeros((m.n_nodes, 6)), noise, False, True, np.zeros((0, 0)), m.colors, start.offset)
        return float(np.hypot(np.sqrt(noise[0]), self._inertia_noise(x.X, x.D, start.dt)))

    def _inertia_noise(self, X1, D1, dt):
        """Round-off of the inertia term: the positions enter as differences over dt^2."""
        return 4.4e-16 / dt ** 2 * (vnorm(self.mass.M_phi @ np.abs(X1)) + vnorm(self.mass.M_d @ np.abs(D1)))


class _MidpointStep(NewtonProblem):
    """Newton's problem of one midpoint step, with the dynamic policies' state of the
    step: whether to factorize the Jacobian anew, the Broyden memory, the round-off
    estimate.  The factorization itself is the integrator's, kept from step to step."""

    def __init__(self, integ, start, t1):
        self.integ, self.start = integ, start
        self.free_flat, self.n_nodes, self.size = integ.dofs.free_flat, integ.model.n_nodes, integ.size
        self.where, self.t1 = f"t = {t1:.6g} s", t1
        self.factorizations = 0
        if integ._lu is None and integ._pending is not None and integ.reuse:
            # a restored state's factorization, formed again where it was formed first
            r = integ._pending
            try:
                integ._factorize_at(r.start, r.x, 0.0)
                self.factorizations += 1
            except SolveFailed:
                pass            # singular there: this step factorizes at its own iterate
        self.refresh = integ._lu is None or not integ.reuse
        self.hist = []       # Broyden: the full steps taken since the last factorization
        self.turn = False    # the turn of the held motion since the kept factorization (_kept_turn)
        self.x0 = None       # the step's first iterate
        # the round-off size of the residual (noise) is estimated once per step, and only
        # when the residual may have come down to it: below 1e-6 of the force scale, or
        # below 1e-4 of it in an iteration that did not halve it (a stall; the floor of a
        # steel cantilever vibrating at strains of 1e-7 lies at 3e-8 of its scale).  It
        # hardly changes within a step, and estimating it costs as much as the shell force
        self.noise, self.have_noise = 0.0, False

    def evaluate(self, x):
        E1 = np.empty_like(self.start.E)
        # (every load with history writes all its rows of H1: the contact kernel clears
        # its own, 2.4 MB on 128 x 20 at 8 points per edge, so no second clearing here)
        H1 = np.empty((self.integ.n_history, 3))
        report = {}
        r5, r6, scale, _ = self.integ.residual(self.start, x, self.noise, E1, H1, report)
        rf = r5.ravel()[self.free_flat]
        return MidpointEvaluation(rf, vnorm(rf), scale, self.noise, r6, E1, H1, report)

    def converged(self, x, ev):
        return ev.rn <= max(self.integ.rtol * ev.scale, 1e-300) or self.integ.dofs.n_free == 0

    def at_floor(self, x, ev, residuals, last_du):
        rn, scale = ev.rn, ev.scale
        if not self.have_noise and (rn <= 1e-6 * scale or (len(residuals) > 1 and rn > 0.5 * residuals[-2]
                                                           and rn <= 1e-4 * scale)):
            self.noise, self.have_noise = self.integ._noise(self.start, x), True
        # at the round-off floor of the force with a last correction that no longer moves
        # the step, or by the shared test
        if rn <= 10.0 * self.noise and last_du <= 1e-9 * self._step_size(x):
            return True
        return super().at_floor(x, ev, residuals, last_du)

    def _step_size(self, x):
        s = self.start
        return max(np.abs(x.X - s.X).max(), self.size * np.abs(x.D - s.D).max(), 1e-15 * self.size)

    def round_off(self, ev):
        return self.noise

    def direction(self, x, ev):
        integ = self.integ
        fresh = self.refresh
        if self.x0 is None:
            self.x0 = x
        if fresh:
            # the Jacobian is assembled only when it is factorized anew
            integ._factorize_at(self.start, x, self.noise)
            self.factorizations += 1
            self.turn = None        # formed at this step's rim pose: no turn since
        du = self._solve(-ev.rf)
        if fresh or not integ.broyden:
            self.hist = []
        elif self.hist:
            du = self._broyden(du, ev)
        return du, fresh

    def _solve(self, rhs):
        """The kept factorization's solve, turned with the held motion (the rim).

        A Jacobian J_f formed before the rim turned is that of the turned tire only in
        turned coordinates: J ~ P J_f P^T, with P a rotation Q_i on each node's
        translations and a 2 x 2 map C_i of its director unknowns (in the nodal bases of
        then and now), so the solve is P J_f^-1 P^T rhs (:func:`_kept_turn`).  The steel
        belt's membrane is a few hundred times stiffer than the mass term 4 M / dt^2: an
        unturned Jacobian one substep old at 20 km/h (6 mrad) is already off by about a
        third, and a kept factorization no longer contracts (with the calibrated tire,
        a factorization at nearly every substep).  Broyden's updates and the contraction
        test work on the turned solve as on any other approximate inverse."""
        integ = self.integ
        if self.turn is False:
            self.turn = _kept_turn(integ, self.t1, self.x0) if integ.corotate else None
        if self.turn is None:
            return integ._lu.solve(rhs)
        Q, C = self.turn
        return _turned(integ._lu.solve(_turned(rhs, integ.where, Q, C, False)), integ.where, Q, C, True)

    def _broyden(self, du, ev):
        """Broyden's good update of the reused factorization, in the recursive form for
        full steps (Kelley 1995, algorithm brsol): z = -J0^-1 r corrected by the previous
        steps."""
        hist = self.hist
        for j in range(len(hist) - 1):
            sj, nj = hist[j]
            du += hist[j + 1][0] * (vdot(sj, du) / nj)
        sl, nl = hist[-1]
        den = 1.0 - vdot(sl, du) / nl
        if abs(den) < 0.1:      # nearly singular update: plain modified Newton again
            self.hist = []
            return self._solve(-ev.rf)
        du /= den
        return du

    def accepted(self, alpha, du, ev, ev_new):
        integ = self.integ
        # refresh the factorization when the iteration does not contract fast
        self.refresh = not integ.reuse or alpha < 1.0 or ev_new.rn > integ.contraction * ev.rn
        if alpha == 1.0 and len(self.hist) < integ.broyden_memory:
            self.hist.append((du, vdot(du, du)))
        else:
            self.hist = []

    def rejected(self):
        # a reused factorization's step that does not descend: refactorize at the iterate
        # and take a fresh Newton step instead of damping this one
        self.refresh = True
        self.hist = []

    def failed(self):
        self.integ.forget_factorization()


#: turns of the held motion smaller than this [rad] leave the kept factorization as it is
SMALLEST_TURN = 1e-9


def _fit_turn(A, B):
    """The rotation Q (3, 3) that best carries the points A (k, 3) onto B about their
    centroids, by least squares (Kabsch 1976, Acta Cryst. A32, 922: the SVD of their
    centred cross-covariance).  None for a turn below :data:`SMALLEST_TURN` (its sine,
    from the skew part of Q, which round-off does not lift to 1e-8 as the trace does),
    or for points on a line, whose turn about it is not defined."""
    A = A - A.mean(axis=0)
    B = B - B.mean(axis=0)
    if len(A) < 3 or np.linalg.svd(A, compute_uv=False)[1] <= 1e-9 * np.abs(A).max():
        return None
    U, _, Vt = np.linalg.svd(A.T @ B)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    Q = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    sine = 0.5 * np.linalg.norm([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])
    return None if sine < SMALLEST_TURN and np.trace(Q) > 0 else Q


@njit(cache=True)
def _node_turns(Q, Df, D1, Tf, T1):
    """Each node's turn since a factorization: Q (3, 3), the rim's, followed by the least
    rotation (about a x b, Rodrigues: R = I + K + K^2 / (1 + a.b)) from its director
    then turned, a = Q d_f, to its director now, b = d_1 (none where they are more than
    90 degrees apart, which a director does not turn in a step); and the map of its
    director unknowns, C = T_1^T Q_i T_f.  Returns Qn (nn, 3, 3), C (nn, 2, 2)."""
    nn = Df.shape[0]
    Qn = np.empty((nn, 3, 3))
    C = np.empty((nn, 2, 2))
    a = np.empty(3)
    b = np.empty(3)
    k = np.empty(3)
    R = np.empty((3, 3))
    for n in range(nn):
        na = nb = 0.0
        for i in range(3):
            a[i] = Q[i, 0] * Df[n, 0] + Q[i, 1] * Df[n, 1] + Q[i, 2] * Df[n, 2]
            b[i] = D1[n, i]
            na += a[i] * a[i]
            nb += b[i] * b[i]
        na, nb = np.sqrt(na), np.sqrt(nb)
        c = 0.0
        for i in range(3):
            a[i] /= na
            b[i] /= nb
            c += a[i] * b[i]
        k[0] = a[1] * b[2] - a[2] * b[1]
        k[1] = a[2] * b[0] - a[0] * b[2]
        k[2] = a[0] * b[1] - a[1] * b[0]
        if c <= 0.0:
            k[:] = 0.0
            c = 0.0
        f = 1.0 / (1.0 + c)
        # R = I + K + K K / (1 + c), K the cross-product matrix of k: K K = k k^T - |k|^2 I
        kk = k[0] * k[0] + k[1] * k[1] + k[2] * k[2]
        for i in range(3):
            for j in range(3):
                R[i, j] = f * k[i] * k[j]
            R[i, i] += 1.0 - f * kk
        R[0, 1] -= k[2]
        R[0, 2] += k[1]
        R[1, 2] -= k[0]
        R[1, 0] += k[2]
        R[2, 0] -= k[1]
        R[2, 1] += k[0]
        for i in range(3):
            for j in range(3):
                Qn[n, i, j] = R[i, 0] * Q[0, j] + R[i, 1] * Q[1, j] + R[i, 2] * Q[2, j]
        for p in range(2):
            for q in range(2):
                acc = 0.0
                for i in range(3):
                    qt = Qn[n, i, 0] * Tf[n, 0, q] + Qn[n, i, 1] * Tf[n, 1, q] + Qn[n, i, 2] * Tf[n, 2, q]
                    acc += T1[n, i, p] * qt
                C[n, p, q] = acc
    return Qn, C


@njit(cache=True)
def _turned(x, where, Qn, C, back):
    """The free unknowns ``x`` turned node by node: P^T x (``back`` False) or P x (True),
    with P the rotation Qn_i on each node's translations and C_i on its director
    unknowns; ``where`` (nn, 5): each unknown's place in x, -1 where held (a node's
    translations, and its director unknowns, are all free or all held)."""
    y = np.empty_like(x)
    nn = where.shape[0]
    for n in range(nn):
        if where[n, 0] >= 0:
            for i in range(3):
                acc = 0.0
                for j in range(3):
                    acc += (Qn[n, i, j] if back else Qn[n, j, i]) * x[where[n, j]]
                y[where[n, i]] = acc
        if where[n, 3] >= 0:
            for p in range(2):
                acc = 0.0
                for q in range(2):
                    acc += (C[n, p, q] if back else C[n, q, p]) * x[where[n, 3 + q]]
                y[where[n, 3 + p]] = acc
    return y


def _kept_turn(integ, t1, x0):
    """How the tire turned since the kept factorization was formed: ``(Q, C)`` with
    Q (nn, 3, 3) a rotation of each node's translations and C (nn, 2, 2) the map of its
    director unknowns, or None (no held motion, no factorization recipe, a turn below
    :data:`SMALLEST_TURN`, or a node whose translations or director are free in part).

    The rim's turn is fitted to the held nodes (:func:`_fit_turn`: from where they were
    at the factorization to where the motion puts them at this step's end).  Each node
    turns with it, corrected by the least rotation from its director so turned to its
    director at this step's first iterate ``x0``: the tread in the contact patch, which
    the road holds flat while the rim turns, then keeps its orientation.  C maps the
    director unknowns in the nodal basis of the factorization, turned, to those in the
    basis of ``x0``: the bases are transported without drill, so a sidewall node spun
    about its own director keeps its basis while the rim turns, and without C its
    unknowns would be mixed up by the whole turn since the factorization."""
    motion, recipe = integ.motion, integ._recipe
    if motion is None or recipe is None or not integ.turnable:
        return None
    Q = _fit_turn(recipe.x.X[motion.nodes], motion.pose(t1)[0])
    if Q is None:
        return None
    return _node_turns(Q, recipe.x.D, x0.D, recipe.x.T, x0.T)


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
    full = max(vnorm(inertia), vnorm(f6), vnorm(ext))
    motion = max(vnorm(inertia), vnorm(ext - balanced))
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
