"""The tire as a force element between a moving rim and the road (DESIGN.md point 7,
paper section 4.4, second approach).

:class:`TireForceElement` is what the FMU wraps and what a monolithic vehicle model calls
directly: its input is the rim's motion (position, unit quaternion, linear and angular
velocity, global frame), its output the force and moment that the tire puts on the rim,
about the rim centre, summed from the bead reactions.

* :meth:`TireForceElement.initialize` inflates the tire on the rim, places it at the
  initial rim pose and, where the tire then reaches into the road, lowers it statically
  from first contact to that pose (press-down at constant pressure, with gravity), so a
  dynamic run starts from equilibrium.  A rim high above the road starts in the air.
* :meth:`TireForceElement.advance` integrates one communication step of any length in
  equal substeps no longer than ``dt``.  The rim moves on a C1 blend from where the last
  step left it to the pose that the inputs at the step's start extrapolate to at its end
  (constant linear and angular velocity; :class:`~tire_core.rim.RimMotion`), so inputs
  that do not quite match the last extrapolation give a smooth motion and a sound
  force; a mismatch beyond plausible accelerations is refused.  A step that fails is
  retried with halved substeps; if that fails too the element is left exactly as it
  was at the start of the step and :class:`~tire_core.errors.ConvergenceError` says
  where.
* :meth:`get_state` / :meth:`set_state` copy the whole solver state;
  :func:`state_to_bytes` / :func:`state_from_bytes` serialize it in a plain binary format
  (a JSON header and raw float64 arrays, never pickle).

Each communication step starts from a fresh factorization of the Newton matrix, so the
results of a step depend on the state alone: restoring a state and stepping again gives
bit-identical outputs.
"""
import hashlib
import json

import numpy as np

from .contact import DEFAULT_TREAD_STIFFNESS, Contact
from .director import nodal_bases
from .dynamics import DynamicState, MidpointIntegrator, advance
from .errors import ConvergenceError, ModelError
from .experiments import DEFAULT_PENALTY, inflate
from .loads import Loads
from .mass import MassMatrix
from .pressure import Pressure
from .rim import RimMotion, rim_load
from .road import Flat, make_road
from .rolling import DEFAULT_DAMPING, DEFAULT_DYNAMIC_CONTACT_POINTS, DEFAULT_FRICTION, DEFAULT_RTOL
from .rotation import quat_to_matrix
from .constraints import Constraints
from .static import State, solve_static
from .state_io import ForceElementState, state_from_bytes, state_to_bytes  # noqa: F401 (re-exported)

#: standard gravity [m/s^2] (ISO 80000-3)
STANDARD_GRAVITY = 9.80665
#: largest |q| - 1 accepted for a rim quaternion before it is refused (it is normalised)
QUATERNION_TOLERANCE = 1e-6
#: the largest rim acceleration [m/s^2] with which :meth:`TireForceElement.advance`
#: absorbs a mismatch between the inputs and the last step's extrapolation (a mismatch
#: d over a step h needs 2 d / h^2).  A wheel's hub sees some 10 g over a cleat or a
#: pothole; 100 g is taken as beyond any plausible motion.  A master that holds its
#: inputs over a step (zero-order hold) leaves a mismatch of a h^2 / 2 for a rim
#: accelerating at a, well inside.
MAX_RIM_ACCELERATION = 1.0e3
#: the same for the rim's rotation [rad/s^2].  Braking a wheel from 100 km/h to lock
#: within 50 ms takes some 2e3 rad/s^2; over a cleat, the wheel of the quarter car
#: (spin inertia 0.6 kg m^2 besides the tire's) swings at up to 1e3-1e4 rad/s^2 with
#: the tire's wind-up mode.  Spin inputs left at zero at 100 km/h jump by 1.8e5.
MAX_RIM_ANGULAR_ACCELERATION = 1.0e5
#: deepest static press-down that an initialization at a vertical load tries, as a
#: fraction of the section height
MAX_PRESS_DOWN = 0.5
#: internal step of the dynamics [s]: resolves the belt modes up to about 500 Hz with
#: 20 steps per period, and a 20 mm cleat at 40 km/h with 18 steps
DEFAULT_STEP = 1e-4


class TireForceElement:
    """A tire on a rim driven by its pose, pressed on a road.

    Parameters
    ----------
    tire : Tire
    pressure : float
        Inflation pressure (gauge) [Pa].
    road : Road, dict, or None
        The road in the global frame (default: flat at z = 0).
    friction : float
        Coulomb friction coefficient (default :data:`tire_core.rolling.DEFAULT_FRICTION`).
    damping : float
        Kelvin-Voigt damping time [s] (default :data:`tire_core.rolling.DEFAULT_DAMPING`).
    penalty : float
        Contact stiffness per unit area [N/m^3].
    contact_points : int
        Contact points per element edge.
    dt : float
        Largest internal step [s].
    gravity : float
        Gravity acting on the tire's own mass along -Z [m/s^2] (0 to switch it off).
    v_reg : float
        Friction regularisation velocity of the "viscous" law [m/s].
    friction_model, tread_stiffness :
        The friction law and the brush law's tread stiffness [N/m^3] (see
        :class:`tire_core.contact.Contact`; default the brush law, 1e8 N/m^3).
    rtol : float
        Newton tolerance of the time steps, relative to the largest of the inertia,
        internal and external force norms (default ``rolling.DEFAULT_RTOL`` = 1e-3, where
        it is justified: in the cleat run it moves the rim force by under half the
        time-step error).
    max_iter : int
        Newton iterations allowed per substep.
    max_halvings : int
        How often a failing substep is halved before the communication step is refused.
    max_rim_acceleration, max_rim_angular_acceleration : float
        Plausibility limits [m/s^2, rad/s^2] of the inputs' mismatch with the last
        step's extrapolation (defaults :data:`MAX_RIM_ACCELERATION`,
        :data:`MAX_RIM_ANGULAR_ACCELERATION`): a larger jump is refused
        (:class:`~tire_core.errors.ModelError`), the element left as it was.
    rim_extrapolation : {"second", "end"}
        What the inputs of a step are (:class:`~tire_core.rim.RimMotion`): "second"
        (default), the rim's state at the step's start, extrapolated to second order;
        "end", the rim's state at the step's end (a Gauss-Seidel master's).
    """

    def __init__(self, tire, pressure=2.5e5, road=None, friction=DEFAULT_FRICTION, damping=DEFAULT_DAMPING,
                 penalty=DEFAULT_PENALTY, contact_points=DEFAULT_DYNAMIC_CONTACT_POINTS, dt=DEFAULT_STEP,
                 gravity=STANDARD_GRAVITY, v_reg=0.05, rtol=DEFAULT_RTOL, max_iter=20, max_halvings=4,
                 friction_model="brush", tread_stiffness=DEFAULT_TREAD_STIFFNESS,
                 max_rim_acceleration=MAX_RIM_ACCELERATION, max_rim_angular_acceleration=MAX_RIM_ANGULAR_ACCELERATION,
                 rim_extrapolation="second"):
        for name, v, lo in (("inflation pressure", pressure, 0.0), ("internal step dt", dt, None),
                            ("gravity", gravity, 0.0), ("max_rim_acceleration", max_rim_acceleration, None),
                            ("max_rim_angular_acceleration", max_rim_angular_acceleration, None)):
            if not np.isfinite(v) or (lo is None and v <= 0) or (lo is not None and v < lo):
                req = "> 0" if lo is None else f">= {lo:g}"
                raise ModelError(f"{name} = {v!r} must be finite and {req}")
        if int(max_iter) < 1 or int(max_halvings) < 0:
            raise ModelError(f"max_iter = {max_iter!r} must be >= 1 and max_halvings = {max_halvings!r} >= 0")
        if int(contact_points) < 2:
            raise ModelError(f"contact points per edge = {contact_points!r} must be an integer >= 2")
        self.tire = tire
        self.model = m = tire.model
        self.pressure_value = float(pressure)
        self.road = Flat(0.0) if road is None else make_road(road)
        self.dt = float(dt)
        self.gravity = float(gravity)
        self.max_halvings = int(max_halvings)
        self.max_rim_acceleration = float(max_rim_acceleration)
        self.max_rim_angular_acceleration = float(max_rim_angular_acceleration)
        self.contact = Contact(m, self.road, penalty, elements=tire.contact_elements, points=int(contact_points),
                               friction=friction, v_reg=v_reg, friction_model=friction_model,
                               tread_stiffness=tread_stiffness)
        self.pressure = Pressure(m, pressure, closure=tire.rim_band(), follow_load_factor=False)
        self.loads = Loads(m).add(self.pressure).add(self.contact)
        self.mass = MassMatrix(m)
        if self.gravity > 0:
            self.loads.nodal_force(np.arange(m.n_nodes),
                                   np.asarray(self.mass.M_phi.sum(axis=1)).ravel()[:, None] * [0.0, 0.0, -self.gravity])
        self.rim = RimMotion(tire, rim_extrapolation)
        self.integrator = MidpointIntegrator(m, loads=self.loads, motion=self.rim, damping=damping, rtol=rtol,
                                             max_iter=int(max_iter))
        self.rim_radius = float(np.hypot(m.X0[tire.bead, 0], m.X0[tire.bead, 2]).max())
        self._half_thickness = 0.5 * m.thickness_at_nodes()
        self.settings = dict(pressure=self.pressure_value, road=repr(self.road), friction=float(friction),
                             damping=float(damping), penalty=float(penalty), contact_points=int(contact_points),
                             dt=self.dt, gravity=self.gravity, v_reg=float(v_reg), rtol=float(rtol),
                             max_iter=int(max_iter), max_halvings=self.max_halvings,
                             friction_model=friction_model, tread_stiffness=float(tread_stiffness),
                             rim_extrapolation=rim_extrapolation)
        h = hashlib.sha256()
        for a in (m.X0, m.D0, m.conn, m.thickness):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(json.dumps(self.settings, sort_keys=True).encode())
        self.fingerprint = h.hexdigest()[:32]
        self.state = None
        self.outputs = None
        self.unloaded_radius = None
        self.initial_position = None
        self.static_iterations = 0

    # -- inputs -------------------------------------------------------------------------
    def check_inputs(self, position, quaternion, velocity, omega):
        """Validated rim inputs (the quaternion normalised); ModelError names a bad value."""
        out = []
        for name, v, n in (("rim position", position, 3), ("rim quaternion", quaternion, 4),
                           ("rim linear velocity", velocity, 3), ("rim angular velocity", omega, 3)):
            a = np.asarray(v, float).ravel()
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ModelError(f"{name} {np.asarray(v).tolist()} must be {n} finite numbers")
            out.append(a.copy())
        q = out[1]
        nq = float(np.linalg.norm(q))
        if abs(nq - 1.0) > QUATERNION_TOLERANCE:
            raise ModelError(f"rim quaternion {q.tolist()} has length {nq:.9g}; a unit quaternion (e0, e1, e2, e3) "
                             f"is needed, |q| - 1 within {QUATERNION_TOLERANCE:g}")
        out[1] = q / nq
        c = out[0]
        height = float(c[2] - self.road.height(c[0], c[1]))
        if height < self.rim_radius:
            raise ModelError(f"rim centre at z = {c[2]:.6g} m is {height:.6g} m above the road at x = {c[0]:.6g} m, "
                             f"y = {c[1]:.6g} m: below the rim radius {self.rim_radius:.4g} m the rim itself "
                             f"would be in the road")
        return out

    # -- set-up ---------------------------------------------------------------------------
    def initialize(self, position=(0.0, 0.0, 0.3), quaternion=(1.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                   omega=(0.0, 0.0, 0.0), t=0.0, vertical_load=None, progress=None):
        """Inflate, place at the rim pose, press statically onto the road where the tire
        reaches into it, and start with the rigid velocity field of the rim.

        ``vertical_load`` [N], if given, replaces the height of ``position``: the rim is
        lowered from first contact until the static rim force Z equals it (secant
        iteration on the rim travel, to 1e-4 relative), and the height found is
        ``self.initial_position[2]``.
        """
        c, q, v, w = self.check_inputs(position, quaternion, velocity, omega)
        if vertical_load is not None and (not np.isfinite(vertical_load) or vertical_load <= 0):
            raise ModelError(f"initial vertical load {vertical_load!r} must be finite and > 0 [N]")
        m, tire = self.model, self.tire
        inf = inflate(tire, self.pressure_value)
        if not inf.converged:
            raise ConvergenceError(f"inflation to {self.pressure_value:g} Pa failed: {inf.message}")
        hn = m.thickness_at_nodes()[:, None]
        chi = inf.state.X + 0.5 * hn * inf.state.D
        self.unloaded_radius = float(np.hypot(chi[:, 0], chi[:, 2]).max())
        R = quat_to_matrix(q)
        Xi = inf.state.X @ R.T + c
        Di = inf.state.D @ R.T
        chi = Xi + 0.5 * hn * Di
        gap = chi[:, 2] - self.road.height(chi[:, 0], chi[:, 1])
        first_contact = float(c[2] - gap.min())          # rim height at first contact
        self.static_iterations = 0
        load, fc, npts = (np.zeros(3), np.zeros(3)), np.zeros(3), 0
        if vertical_load is None and c[2] >= first_contact:
            # in the air: stays where it is
            state, travel = State(Xi, Di, nodal_bases(Di)), first_contact - c[2]
            targets = iter([])
        else:
            state, travel = State(Xi + [0.0, 0.0, first_contact - c[2]], Di, nodal_bases(Di)), 0.0
        if vertical_load is None:
            targets = iter([first_contact - c[2]] if c[2] < first_contact else [])
        else:
            targets = None
            # secant on the rim travel, from a stiffness estimate of 250 N/mm (the
            # default tire at 2.5 bar, tests/test_tire.py)
            history = [(0.0, 0.0)]
            # the deepest press-down tried: half the section height (a real tire bottoms
            # out on its rim at 35-40 % of it)
            cap = MAX_PRESS_DOWN * (self.unloaded_radius - self.rim_radius)
            nxt = min(vertical_load / 2.5e5, cap)
        for it in range(12):
            if targets is not None:
                nxt = next(targets, None)
                if nxt is None:
                    break
            elif it > 0:
                (d0, f0), (d1, f1) = history[-2], history[-1]
                if abs(f1 - vertical_load) <= 1e-4 * vertical_load:
                    break
                if d1 >= cap and f1 < vertical_load:
                    raise ModelError(f"initial vertical load {vertical_load:g} N cannot be reached: pressed "
                                     f"{d1 * 1e3:.1f} mm, {MAX_PRESS_DOWN:.0%} of the section height, the tire "
                                     f"carries {f1:.0f} N (init.vertical_load must be below that)")
                nxt = d1 + (vertical_load - f1) * (d1 - d0) / (f1 - f0) if f1 != f0 else 1.5 * d1
                nxt = float(min(np.clip(nxt, 0.25 * d1, 2.0 * d1 + 1e-3), cap))
            state, load, fc, npts = self._press(state, c, first_contact, travel, nxt, progress)
            travel = nxt
            if targets is None:
                history.append((travel, float(load[0][2])))
        else:
            raise ConvergenceError(f"no rim height found at which the static vertical force is {vertical_load:g} N "
                                   f"(last: {history[-1][1]:.1f} N at {history[-1][0] * 1e3:.2f} mm travel)")
        c = c.copy()
        c[2] = first_contact - travel
        self.initial_position = c
        self.rim.set(t, c, q, v, w)
        self.state = DynamicState.rigid(m, v, w, about=c, X=state.X, D=state.D, t=float(t))
        self.outputs = self._outputs(self.state, load, 0, fc, npts)
        return self

    def _press(self, state, c, first_contact, travel, target, progress):
        """Static press-down at constant pressure (and gravity) from ``travel`` below
        first contact to ``target``; the state, rim load, contact force and points."""
        m, tire = self.model, self.tire
        step = target - travel
        cons = Constraints(m.n_nodes).fix(tire.bead, "xy").clamp_director(tire.bead)
        for n in tire.bead:
            cons.prescribe(n, "z", -step)
        loads = Loads(m).add(Pressure(m, self.pressure_value, follow_load_factor=False))
        loads.dead[:] = self.loads.dead
        contact = Contact(m, self.road, self.contact.penalty, elements=tire.contact_elements, points=self.contact.points)
        loads.add(contact)
        res = solve_static(m, loads, cons, steps=max(2, int(np.ceil(abs(step) / 0.005))), state=state,
                           progress=progress)
        if not res.converged:
            raise ConvergenceError(f"static press-down to {target * 1e3:.1f} mm below first contact at the initial "
                                   f"rim pose failed: {res.message}")
        self.static_iterations += int(sum(s.iterations for s in res.steps))
        last = res.steps[-1]
        centre = np.array([c[0], c[1], first_contact - target])
        load = tire.rim_load(last.X, last.D, np.hstack([last.reactions, last.director_reactions]), centre=centre)
        contact.force(m, last.X, last.D, 1.0)
        fc = np.array([0.0, 0.0, contact.normal_force])
        return res.state, load, fc, contact.active_points

    # -- stepping -------------------------------------------------------------------------
    def advance(self, h, position, quaternion, velocity, omega):
        """One communication step of length ``h`` [s] from the current time with the rim
        inputs at its start.  Returns the outputs at its end (see :meth:`outputs`)."""
        if self.state is None:
            raise ModelError("the force element is not initialized: call initialize() first")
        if not np.isfinite(h) or h <= 0:
            raise ModelError(f"communication step {h!r} must be finite and > 0 [s]")
        c, q, v, w = self.check_inputs(position, quaternion, velocity, omega)
        saved = self.get_state()
        t0 = self.state.t
        n = max(1, int(np.ceil(h / self.dt * (1.0 - 1e-12))))
        jump, turn, dv, dw = self.rim.blend(t0, h, c, q, v, w)
        # the blend absorbs the inputs' mismatch with the last extrapolation within the
        # step; a mismatch that would take more than the plausible accelerations to
        # absorb is not a motion but an inconsistent input
        acc = max(2.0 * jump / h ** 2, dv / h)
        alpha = max(2.0 * turn / h ** 2, dw / h)
        if acc > self.max_rim_acceleration or alpha > self.max_rim_angular_acceleration:
            expected, ve, we = self.rim.a[0], self.rim.a[2], self.rim.a[3]
            self.set_state(saved)
            raise ModelError(
                f"rim input at t = {t0:.6g} s does not continue the motion of the previous inputs: it is "
                f"{jump * 1e3:.4g} mm and {np.degrees(turn):.4g} deg off the pose they extrapolate to (centre "
                f"{np.round(expected, 6).tolist()} m), its velocity {dv:.4g} m/s and angular velocity {dw:.4g} rad/s "
                f"off theirs ({np.round(ve, 4).tolist()} m/s, {np.round(we, 4).tolist()} rad/s). Over the step of "
                f"{h:.3g} s that needs {acc:.3g} m/s^2 and {alpha:.3g} rad/s^2, beyond the plausible "
                f"{self.max_rim_acceleration:g} m/s^2 and {self.max_rim_angular_acceleration:g} rad/s^2 "
                f"(max_rim_acceleration, max_rim_angular_acceleration). The inputs must be the rim's state at the "
                f"communication point, with the velocities (rim.lin_vel, rim.ang_vel) that carry it to the next")
        self.integrator._lu = None
        # the bead nodes start the step with the velocity of the rim motion (that of the
        # blend at t0, the last step's end velocity).  Left to the midpoint recursion
        # (V1 = 2 dX/dt - V0) they would ring, and the ringing would enter the rim
        # reaction as a spurious inertia force (it turned a vehicle's wheel spin
        # unstable).  Within the step the recursion is kept, so the discrete momentum
        # balance of the step holds exactly.
        st = self.state.copy()
        b = self.tire.bead
        st.V[b], st.W[b] = self.rim.velocity(t0)
        F = M = None
        iters = 0
        try:
            for k in range(n):
                target = t0 + h * (k + 1) / n
                new, info = advance(self.integrator, st, target - st.t, self.max_halvings)
                new.t = target
                iters += info.iterations
                F, M = self._rim_load(st, new, info)
                st = new
        except ConvergenceError as exc:
            self.set_state(saved)
            raise ConvergenceError(f"communication step from t = {t0:.6g} s by {h:.3g} s failed in substep "
                                   f"{k + 1} of {n}: {exc}") from None
        self.state = st
        self.outputs = self._outputs(st, (F, M), iters)
        return self.outputs

    def _rim_load(self, before, after, info):
        return rim_load(self.tire, self.rim, before, after, info)

    def _outputs(self, st, load, iterations, contact_force=None, contact_points=None):
        c = self.rim.centre(st.t)
        T, W = self.integrator.energy(st)
        F, M = load
        if contact_force is None:
            contact_force = self.contact.friction_force + [0.0, 0.0, self.contact.normal_force]
            contact_points = self.contact.active_points
        return {"force": np.asarray(F, float), "moment": np.asarray(M, float),
                "contact_force": np.asarray(contact_force, float),
                "deflection": self._deflection(st, c),
                "contact_points": int(contact_points), "iterations": int(iterations), "kinetic": float(T),
                "strain": float(W),
                "pressure_potential": float(self.pressure.potential(st.X, 1.0)), "time": float(st.t)}

    def _deflection(self, st, c):
        """Tire deflection [m]: unloaded radius minus the height of the rim centre above
        the lowest point of the outer surface (so a cleat under the centre, which the
        tread wraps, does not count; 0 in the air up to the spin's growth).  It is the
        rim travel less the contact penetration (about 0.4 mm at the rated load)."""
        chi_z = st.X[:, 2] + self._half_thickness * st.D[:, 2]
        return float(self.unloaded_radius - (c[2] - chi_z.min()))

    # -- state ------------------------------------------------------------------------------
    def get_state(self):
        """A deep copy of the solver state."""
        return ForceElementState(self.state.copy(), self.rim.get_state(), _copy_outputs(self.outputs),
                                 self.fingerprint)

    def set_state(self, s):
        """Restore a state from :meth:`get_state` or :func:`state_from_bytes`."""
        if not isinstance(s, ForceElementState):
            raise ModelError(f"a ForceElementState is needed, not {type(s).__name__}")
        if s.fingerprint != self.fingerprint:
            raise ModelError(f"the state is of another model or set-up (fingerprint {s.fingerprint!r}, this one "
                             f"{self.fingerprint!r}): mesh, tire and parameters must be the same")
        self.rim.set_state(s.rim)
        self.state = s.dynamic.copy()
        self.outputs = _copy_outputs(s.outputs)
        self.integrator._lu = None


def _copy_outputs(o):
    return None if o is None else {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in o.items()}
