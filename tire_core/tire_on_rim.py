"""A tire mounted on a rigid rim over a road: the one place where the contact, the
inflation pressure, the rim and the time integrator are put together.

:class:`TireOnRim` owns

* the tire and the road, and the penalty contact between them
  (:class:`~tire_core.contact.Contact`, with the friction law of the settings);
* the inflation pressure, on the cavity closed by the rim band at constant gauge
  pressure (:class:`~tire_core.settings.PressureSettings` states why this one semantics
  serves the static inflation, the static press-down and the dynamics alike);
* gravity on the tire's own mass;
* the rim: its pose and motion (:class:`~tire_core.rim.RimMotion`), to which the bead
  nodes are attached, and the bead reactions, summed into the force and moment of the
  tire on the rim;
* the modified-midpoint integrator (:class:`~tire_core.dynamics.MidpointIntegrator`).

The press-down of :mod:`tire_core.experiments`, the rolling runs of
:mod:`tire_core.rolling` and the force element of :mod:`tire_core.force_element` (which
the FMU wraps) are thin callers of it: they place the rim and the road and choose where
to press to, and it does the work.
"""
from dataclasses import dataclass, field

import numpy as np

from .constraints import Constraints
from .contact import Contact
from .director import nodal_bases
from .dynamics import DynamicState, MidpointIntegrator
from .errors import ConvergenceError, ModelError
from .loads import Loads
from .pressure import Pressure
from .rim import RimMotion, rim_load
from .road import Flat, make_road
from .settings import SPIN_INERTIA, Settings, for_tire  # noqa: F401 (SPIN_INERTIA re-exported)
from .static import State, solve_static


#: largest load step of a static press-down [m].  The calibrated tire's steel belt has a
#: second equilibrium with the middle of the patch lifted off: on 48 x 10 (gravity on),
#: pressed to 18 mm in steps of 4.5 mm it lands there (4880 N on 290 contact points,
#: against 5361 N on 596 pressed in 2.25 mm steps); the FMU's initialization at a vertical
#: load then put the rim 1.7 mm too low, and the flat-track rig's load control failed at
#: 4.5 kN and -4 deg camber.  Steps of 2 mm follow the loading path
#: (tests/test_force_element.py)
STATIC_PRESS_STEP = 0.002


def press_steps(drop, least=2):
    """Load steps of a static press-down by ``drop`` [m]: at least ``least``, each at most
    :data:`STATIC_PRESS_STEP`."""
    return max(int(least), int(np.ceil(abs(float(drop)) / STATIC_PRESS_STEP - 1e-9)))


def cavity_pressure(tire, pressure, follow_load_factor=False):
    """The inflation pressure [Pa] on the tire's cavity, closed by the rim band.

    ``follow_load_factor`` True ramps it with the load factor (a static inflation from
    0 to p); False holds it at p (press-down, dynamics)."""
    return Pressure(tire.model, pressure, closure=tire.rim_band(), follow_load_factor=follow_load_factor)


def rim_constraints(tire):
    """Beads held by the rim: translations fixed, directors clamped."""
    return Constraints(tire.model.n_nodes).fix(tire.bead, "xyz").clamp_director(tire.bead)


def inflate(tire, pressure, steps=4, progress=None):
    """Static inflation to ``pressure`` [Pa] (gauge) in ``steps`` load steps, the beads
    held by the rim.

    Returns the :class:`~tire_core.static.StaticResult`; its ``state`` is the inflated
    tire.  At 0 Pa the reference state is returned.
    """
    if not np.isfinite(pressure) or pressure < 0:
        raise ModelError(f"inflation pressure {pressure!r} must be finite and >= 0 [Pa]")
    loads = Loads(tire.model).add(cavity_pressure(tire, pressure, follow_load_factor=True))
    return solve_static(tire.model, loads, rim_constraints(tire), steps=steps, progress=progress)


@dataclass
class PressResult:
    """Force-deflection curve of a press-down and the states along it."""
    deflection: np.ndarray            # rim travel since the start [m]
    force: np.ndarray                 # (n, 3) force of the tire on the rim [N] (Fz > 0: road pushes up)
    moment: np.ndarray                # (n, 3) moment on the rim about its centre [N m]
    contact_force: np.ndarray         # (n,) total vertical contact force [N]
    penetration: np.ndarray           # (n,) largest penetration [m]
    iterations: np.ndarray            # (n,) Newton iterations per step
    states: list = field(default_factory=list)
    road: object = None
    converged: bool = True
    message: str = ""
    contact_points: np.ndarray = None  # (n,) contact points in contact
    state: State = None               # the last state reached

    def stiffness(self, at=None):
        """Secant vertical stiffness Fz / deflection [N/m] at deflection ``at`` (default: the last)."""
        d, f = self.deflection, self.force[:, 2]
        if at is None:
            return float(f[-1] / d[-1])
        return float(np.interp(at, d, f) / at)


class TireOnRim:
    """A tire on a rigid rim over a road; see the module docstring.

    Parameters
    ----------
    tire : Tire
    settings : Settings, optional
        Pressure, contact and friction, solver, damping, gravity (default
        ``Settings()`` with the tire's own settings over it, :func:`~tire_core.settings.for_tire`;
        :mod:`tire_core.settings` gives each default and its source).  Given, it is
        used as it is: build it with ``for_tire(tire, base, changes)`` to start from
        the tire's.
    road : Road or dict, optional
        The road in the global frame (default flat at z = 0).

    Attributes
    ----------
    config : Settings
    contact, pressure, loads : the road contact, the cavity pressure, all loads (with gravity)
    rim : RimMotion
    integrator : MidpointIntegrator (built when first used)
    rim_radius : largest radius of the bead nodes [m]
    inflated : the static inflation (after :meth:`inflate`)
    unloaded_radius : outer radius of the inflated tire [m] (after :meth:`inflate`)
    """

    def __init__(self, tire, settings=None, road=None):
        s = for_tire(tire) if settings is None else settings
        if not isinstance(s, Settings):
            raise ModelError(f"settings must be a tire_core.settings.Settings, not {type(s).__name__}")
        self.config = s
        self.tire = tire
        self.model = m = tire.model
        self.road = Flat(0.0) if road is None else make_road(road)
        c, fr = s.contact, s.contact.friction
        self.contact = Contact(m, self.road, c.penalty, elements=tire.contact_elements, points=c.points_per_edge,
                               friction=fr.coefficient, v_reg=fr.v_reg, friction_model=fr.model,
                               tread_stiffness=fr.tread_stiffness)
        self.pressure = cavity_pressure(tire, s.pressure.inflation)
        self.loads = Loads(m).add(self.pressure).add(self.contact)
        self.rim = RimMotion(tire, s.solver.rim_extrapolation)
        self._integrator = None
        if s.gravity > 0:
            lumped = np.asarray(self.mass.M_phi.sum(axis=1)).ravel()
            self.loads.nodal_force(np.arange(m.n_nodes), lumped[:, None] * [0.0, 0.0, -s.gravity])
        self.rim_radius = float(np.hypot(m.X0[tire.bead, 0], m.X0[tire.bead, 2]).max())
        self.inflated = None
        self.unloaded_radius = None

    @property
    def integrator(self):
        """The midpoint integrator of the tire with these loads and the rim as its
        prescribed motion (built on first use: a static analysis does not need it)."""
        if self._integrator is None:
            s = self.config
            self._integrator = MidpointIntegrator(self.model, loads=self.loads, motion=self.rim, damping=s.damping,
                                                  rtol=s.solver.rtol, max_iter=s.solver.max_iterations,
                                                  contraction=s.solver.contraction,
                                                  viscoelastic=s.viscoelastic.prony())
        return self._integrator

    @property
    def mass(self):
        """The tire's mass matrix (the integrator's)."""
        return self.integrator.mass

    def set_road(self, road):
        """Put the tire over another road (a Road or a road dict)."""
        self.road = make_road(road)
        self.contact.road = self.road

    # -- statics ------------------------------------------------------------------------
    def inflate(self, progress=None):
        """The static inflation to the settings' pressure on the reference rim pose (done
        once, then kept); sets :attr:`unloaded_radius`.  Raises ConvergenceError if it
        fails."""
        if self.inflated is None:
            p = self.config.pressure
            inf = inflate(self.tire, p.inflation, steps=p.inflation_steps, progress=progress)
            self.use_inflated(inf)
        return self.inflated

    def use_inflated(self, inflated):
        """Take a static inflation done before (at this pressure) instead of :meth:`inflate`."""
        if not inflated.converged:
            raise ConvergenceError(f"inflation to {self.config.pressure.inflation:g} Pa failed: {inflated.message}")
        self.inflated = inflated
        self.unloaded_radius = self.tire.outer_radius_at(inflated.state.X, inflated.state.D)

    def press(self, state, drop, steps, centre=None, keep_states=False, progress=None):
        """Static press-down: the rim lowered by ``drop`` [m] from ``state``, the beads
        held by it in X and Y with their directors clamped, at constant pressure, with
        gravity ramped with the load factor; frictionless.

        Parameters
        ----------
        state : State
            Start (the rim centre at ``centre`` there, default the tire's reference one).
        drop : float
            Rim travel [m] (> 0 down).
        steps : int or sequence of float
            Load factors of :func:`~tire_core.static.solve_static` (output points).
        keep_states : bool
            Keep the state of every output point in ``states``.

        Returns
        -------
        PressResult
            Per output point the rim travel, the rim force and moment (about the rim
            centre there), the contact force, penetration and points in contact; not
            converged with the solver's message if the path could not be followed.
        """
        m, tire = self.model, self.tire
        start = tire.rim_centre if centre is None else np.asarray(centre, float)
        cons = Constraints(m.n_nodes).fix(tire.bead, "xy").clamp_director(tire.bead)
        for n in tire.bead:
            cons.prescribe(n, "z", -drop)
        res = solve_static(m, self.loads, cons, steps=steps, state=state, progress=progress)
        d, F, M, Fc, pen, npts, its, states = [0.0], [np.zeros(3)], [np.zeros(3)], [0.0], [0.0], [0], [0], []
        for s in res.steps:
            Fs, Ms = self.static_rim_load(s, start + [0.0, 0.0, -s.load_factor * drop])
            cs = self.contact.statistics(s.X, s.D)
            d.append(s.load_factor * drop)
            F.append(Fs)
            M.append(Ms)
            Fc.append(cs.normal_force)
            pen.append(cs.max_penetration)
            npts.append(cs.points)
            its.append(s.iterations)
            if keep_states:
                states.append(State(s.X, s.D, nodal_bases(s.D)))
        return PressResult(np.array(d), np.array(F), np.array(M), np.array(Fc), np.array(pen), np.array(its),
                           states, self.road, res.converged, res.message, np.array(npts), res.state)

    def static_rim_load(self, step, centre):
        """Force and moment of the tire on the rim [N, N m] about ``centre`` in a
        converged static step: the bead reactions."""
        r6 = np.hstack([step.reactions, step.director_reactions])
        return self.tire.rim_load(step.X, step.D, r6, centre=centre)

    # -- dynamics -----------------------------------------------------------------------
    def start(self, t, centre, quaternion, velocity, omega, X, D):
        """Put the rim at a pose moving at constant linear and angular velocity from time
        ``t``, and return the tire in configuration (X, D) moving rigidly with it.  A new
        motion starts with a new factorization (so a restart steps as a new instance)."""
        self.rim.set(t, centre, quaternion, velocity, omega)
        self.fresh_factorization()
        return DynamicState.rigid(self.model, velocity, omega, about=centre, X=X, D=D, t=float(t))

    def step_to(self, state, t, max_halvings=None):
        """One time step from ``state`` to time ``t``, halved where Newton fails (at most
        ``max_halvings`` times, default the settings').  Returns the new state (at
        exactly ``t``), the step's information and the force and moment of the tire on
        the rim over the step (:func:`~tire_core.rim.rim_load`)."""
        h = self.config.solver.max_halvings if max_halvings is None else int(max_halvings)
        new, info, F, M = self._halving_step(state, t - state.t, h)
        new.t = t
        return new, info, F, M

    def _halving_step(self, state, dt, halvings):
        """A step of dt, split in halves where Newton fails (up to ``halvings`` times):
        (state, last info, F, M), the rim load the mean over the substeps (each of
        :func:`~tire_core.rim.rim_load`, from its own start and end), so that a halved
        step gives the rim the impulse of all its substeps."""
        new, info = self.integrator.step(state, dt)
        if new is not None:
            return (new, info) + tuple(rim_load(self.tire, self.rim, state, new, info))
        if halvings <= 0:
            raise ConvergenceError(f"time step failed at t = {state.t + dt:.6g} s with dt = {dt:.3g} s: {info.reason}")
        mid, _, F1, M1 = self._halving_step(state, 0.5 * dt, halvings - 1)
        end, info, F2, M2 = self._halving_step(mid, 0.5 * dt, halvings - 1)
        return end, info, 0.5 * (F1 + F2), 0.5 * (M1 + M2)

    def share_spin(self, new, t, h, w0, F, M, torque, inertia, axle, base_velocity, base_omega):
        """The corrector of a wheel spinning freely on its bearing (rim, hub and brake of
        spin inertia ``inertia`` about the unit ``axle``), after the tire's step ``new``
        of length h to time t, in which the rim turned from the spin rate w0 towards the
        predictor's rate; ``F, M`` are the rim load of that step.

        The bead nodes end the step as the midpoint recursion leaves them (near the
        predictor's rate).  The rim brings them to its own new spin w1: to the field
        ``base_velocity + base_omega x r + w1 axle x r`` (r from the rim centre at t;
        directors ``(base_omega + w1 axle) x d``), an impulse on the tire of
        ``(dP0, dL0) + w1 (P1, L1)``.  Rim and tire share the step's angular momentum
        about the axle, ``I_w (w1 - w0) = h (M_a + T) - dL_a(w1)``, solved for w1.  The
        step's rim load is that of the bead reactions less the impulse over h, so that
        ``I_w (w1 - w0) = h (M_a + T)`` holds in it.  Sets the bead velocities of
        ``new`` and returns ``(w1, F, M)``."""
        b = self.tire.bead
        c1 = self.rim.centre(t)
        axle = np.asarray(axle, float)
        r = new.X[b] - c1
        dV0, dW0 = np.zeros_like(new.V), np.zeros_like(new.W)
        V1, W1 = np.zeros_like(new.V), np.zeros_like(new.W)
        base_V = np.asarray(base_velocity, float) + np.cross(base_omega, r)
        base_W = np.cross(base_omega, new.D[b])
        dV0[b] = base_V - new.V[b]
        dW0[b] = base_W - new.W[b]
        V1[b] = np.cross(axle, r)
        W1[b] = np.cross(axle, new.D[b])
        mass = self.mass
        dP0, dL0 = mass.linear_momentum(dV0), mass.angular_momentum(new.X, new.D, dV0, dW0, c1)
        P1, L1 = mass.linear_momentum(V1), mass.angular_momentum(new.X, new.D, V1, W1, c1)
        w1 = (inertia * w0 + h * (float(M @ axle) + torque) - dL0 @ axle) / (inertia + L1 @ axle)
        new.V[b] = base_V + w1 * V1[b]          # the rim's velocity field
        new.W[b] = base_W + w1 * W1[b]
        return float(w1), F - (dP0 + w1 * P1) / h, M - (dL0 + w1 * L1) / h

    def fresh_factorization(self):
        """Forget the integrator's factorization, so that the next step depends on its
        state alone (bit-identical after a state is restored)."""
        self.integrator.forget_factorization()
