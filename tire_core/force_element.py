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

The factorized Newton matrix is kept from step to step (refreshed where Newton's
iteration stops contracting fast); a saved state carries where it was formed
(:class:`~tire_core.dynamics.FactorRecipe`: the step start and iterate of its assembly),
and a restored state forms it there again, so the results of a step depend on the state
alone: restoring a state and stepping again gives bit-identical outputs.  (Until
2026-12-18 every communication step factorized anew for that; the recipe saves a
tangent assembly and a factorization per communication step, a fifth of the FMU's
cost on its defaults.)
"""
import hashlib
import json

import numpy as np

from .errors import ConvergenceError, ModelError
from .road import Cleat
from .rim import RimMotion
from .rotation import quat_conjugate, quat_from_rotvec, quat_multiply, quat_to_matrix
from .settings import (STANDARD_GRAVITY, VERTICAL_STIFFNESS_GUESS, Settings,  # noqa: F401 (re-exported)
                       SolverSettings)
from .static import State
from .director import nodal_bases
from .state_io import (FREE_SPIN_STATE_SIZE, ForceElementState, state_from_bytes,  # noqa: F401 (re-exported)
                       state_to_bytes)
from .tire_on_rim import SPIN_INERTIA, STATIC_PRESS_STEP, TireOnRim, press_steps  # noqa: F401 (re-exported)

#: largest |q| - 1 accepted for a rim quaternion before it is refused (it is normalised)
QUATERNION_TOLERANCE = 1e-6
#: plausibility limits of the rim inputs [m/s^2, rad/s^2] (:class:`~tire_core.settings.SolverSettings`)
MAX_RIM_ACCELERATION = SolverSettings().max_rim_acceleration
MAX_RIM_ANGULAR_ACCELERATION = SolverSettings().max_rim_angular_acceleration
#: deepest static press-down that an initialization at a vertical load tries, as a
#: fraction of the section height
MAX_PRESS_DOWN = 0.5
#: internal step of the dynamics [s] (:class:`~tire_core.settings.SolverSettings`)
DEFAULT_STEP = SolverSettings().dt
#: contact points per edge (:class:`~tire_core.settings.ContactSettings`), as the FMU reads it
DEFAULT_DYNAMIC_CONTACT_POINTS = Settings().contact.points_per_edge
#: the wheel's spin (:class:`TireForceElement` ``spin``): given by the rim inputs, or free on
#: its bearing, a state of the element
SPINS = ("input", "free")


def split_spin(quaternion, omega):
    """The rim's pose split into that of the wheel carrier and the spin about the rim's own
    axle (its y axis): ``q = q_c (x) exp(theta e_y)`` with q_c free of any turn about
    e_y (the swing-twist split), and ``omega = omega_c + rate a`` with ``a = R(q) e_y``
    the axle and omega_c normal to it.  Returns ``(q_c, omega_c, theta, rate)``.

    For ``q = q_c (x) t`` with ``q_c = (s0, s1, 0, s3)`` and ``t = (cos theta/2, 0,
    sin theta/2, 0)``, ``q0 = s0 cos theta/2`` and ``q2 = s0 sin theta/2``, so
    ``theta = 2 atan2(q2, q0)``.
    """
    q = np.asarray(quaternion, float)
    w = np.asarray(omega, float)
    theta = 2.0 * float(np.arctan2(q[2], q[0]))
    qc = quat_multiply(q, quat_conjugate(quat_from_rotvec([0.0, theta, 0.0])))
    axle = quat_to_matrix(q)[:, 1]
    rate = float(w @ axle)
    return qc / np.linalg.norm(qc), w - rate * axle, theta, rate


class TireForceElement(TireOnRim):
    """A tire on a rim driven by its pose, pressed on a road: a
    :class:`~tire_core.tire_on_rim.TireOnRim` stepped in communication steps.

    Parameters
    ----------
    tire : Tire
    settings : Settings, optional
        All settings (default ``Settings()``: :mod:`tire_core.settings` gives each
        default, its unit and its source).  Change single ones by dotted name,
        ``Settings().with_(**{"solver.dt": 5e-5, "gravity": 0.0})``; from FMU parameter
        names, ``Settings.from_fmu(...)``.  ``solver.rim_extrapolation`` ({"second",
        "end"}) says what the inputs of a step are (:class:`~tire_core.rim.RimMotion`).
        A mismatch of the inputs with the last step's extrapolation beyond
        ``solver.max_rim_acceleration`` or ``solver.max_rim_angular_acceleration`` is
        refused (:class:`~tire_core.errors.ModelError`), the element left as it was.
    road : Road, dict, or None
        The road in the global frame (default: flat at z = 0).
    spin : {"input", "free"}
        The wheel's spin about the rim's own axle (its y axis).  "input" (default): the
        rim inputs give it, as the rest of the pose.  "free": the wheel spins on its
        bearing, with the spin inertia ``spin_inertia`` of rim, hub and brake (the tire's
        own is in the shell), driven by the tire and by the ``drive_torque`` of
        :meth:`advance`: ``I_w d(omega)/dt = M_a + T``.  The element then owns the spin
        rate and angle; the inputs give the wheel carrier's motion, and their spin about
        the axle (the twist of the quaternion about the rim's y axis, the angular
        velocity's component along the axle) is set aside (:func:`split_spin`), except
        at :meth:`initialize`, where it starts the spin.  The spin is stepped with the
        tire, substep by substep, as :class:`~tire_core.rolling.RollingSetup`'s free
        spin: a predictor from the last moment, the tire's step, and a corrector in
        which rim and tire share the angular momentum about the axle
        (:meth:`~tire_core.tire_on_rim.TireOnRim.share_spin`).  A master that
        integrates the spin itself from the moment output, one communication step
        behind, is an explicit coupling of the rim's inertia with the tire's; with the
        calibrated tire, whose stiff bead region carries much of its inertia at high
        frequency, that diverged at 1 ms steps with I_w = 0.6 kg m^2 (the moment
        alternating in sign, growing by 1.3 per step), where the free spin here is
        stable (tests/test_force_element_spin.py).
    spin_inertia : float
        I_w [kg m^2], used with ``spin="free"`` (default :data:`SPIN_INERTIA`, the
        quarter car's).
    """

    def __init__(self, tire, settings=None, road=None, spin="input", spin_inertia=SPIN_INERTIA):
        if not isinstance(spin, str) or spin not in SPINS:
            raise ModelError(f"wheel spin (rim.spin) {spin!r} is not one of {', '.join(SPINS)} (input: the rim inputs give "
                             f"it; free: the wheel spins on its bearing with rim.spin_inertia)")
        if (isinstance(spin_inertia, bool) or not isinstance(spin_inertia, (int, float, np.floating))
                or not np.isfinite(spin_inertia) or spin_inertia <= 0):
            raise ModelError(f"spin inertia (rim.spin_inertia) {spin_inertia!r} must be a finite number > 0 "
                             f"[kg m^2] (rim, hub and brake about the axle; default {SPIN_INERTIA}, the quarter car's)")
        super().__init__(tire, settings, road)
        self.spin = spin
        self.spin_inertia = float(spin_inertia)
        #: with the free spin: the wheel carrier's motion (the inputs without their spin),
        #: the spin angle [rad] and rate [rad/s] about the axle, the last moment about it [N m]
        self.carrier = RimMotion(tire, self.config.solver.rim_extrapolation) if spin == "free" else None
        self.spin_angle = self.spin_rate = self.last_moment = 0.0
        s = self.config
        sv, c = s.solver, s.contact
        self.pressure_value = s.pressure.inflation
        self.dt = sv.dt
        self.gravity = s.gravity
        self.max_halvings = sv.max_halvings
        self.max_rim_acceleration = sv.max_rim_acceleration
        self.max_rim_angular_acceleration = sv.max_rim_angular_acceleration
        self._half_thickness = 0.5 * self.model.thickness_at_nodes()
        #: the set-up as it enters the state fingerprint and the FMU state (names kept
        #: from before the settings objects, so that states taken then still fit)
        self.settings = dict(pressure=self.pressure_value, road=repr(self.road), friction=c.friction.coefficient,
                             damping=s.damping, penalty=c.penalty, contact_points=c.points_per_edge,
                             dt=self.dt, gravity=self.gravity, v_reg=c.friction.v_reg, rtol=sv.rtol,
                             max_iter=sv.max_iterations, max_halvings=self.max_halvings,
                             friction_model=c.friction.model, tread_stiffness=c.friction.tread_stiffness,
                             rim_extrapolation=sv.rim_extrapolation)
        ve = s.viscoelastic
        if ve.loss_factor > 0:      # (only when on: the fingerprints of states without it stay as they were)
            self.settings["viscoelastic"] = [ve.loss_factor, ve.band_low, ve.band_high, ve.terms_per_decade]
        if spin == "free":
            self.settings["spin"] = ["free", self.spin_inertia]
        m = self.model
        h = hashlib.sha256()
        for a in (m.X0, m.D0, m.conn, m.thickness):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(json.dumps(self.settings, sort_keys=True).encode())
        self.fingerprint = h.hexdigest()[:32]
        # the FMU's steps need no energy ledger of the damping (a cost per step)
        self.integrator.track_dissipation = False
        self.state = None
        self.outputs = None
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
        inf = self.inflate()
        R = quat_to_matrix(q)
        Xi = inf.state.X @ R.T + c
        Di = inf.state.D @ R.T
        chi = self.tire.outer_surface(Xi, Di)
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
            # secant on the rim travel, from the stiffness guess of the settings
            history = [(0.0, 0.0)]
            # the deepest press-down tried: half the section height (a real tire bottoms
            # out on its rim at 35-40 % of it)
            cap = MAX_PRESS_DOWN * (self.unloaded_radius - self.rim_radius)
            nxt = min(vertical_load / VERTICAL_STIFFNESS_GUESS, cap)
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
        self.state = self.start(t, c, q, v, w, state.X, state.D)
        if self.spin == "free":
            qc, wc, self.spin_angle, self.spin_rate = split_spin(q, w)
            self.carrier.set(t, c, qc, v, wc)
            self.last_moment = 0.0
        self.outputs = self._outputs(self.state, load, 0, fc, npts)
        return self

    def _press(self, state, c, first_contact, travel, target, progress):
        """Static press-down (:meth:`TireOnRim.press`) from ``travel`` below first contact
        to ``target``; the state, rim load, contact force and points."""
        step = target - travel
        res = self.press(state, step, press_steps(step),
                         centre=[c[0], c[1], first_contact - travel], progress=progress)
        if not res.converged:
            raise ConvergenceError(f"static press-down to {target * 1e3:.1f} mm below first contact at the initial "
                                   f"rim pose failed: {res.message}")
        self.static_iterations += int(res.iterations.sum())
        fc = np.array([0.0, 0.0, res.contact_force[-1]])
        return res.state, (res.force[-1], res.moment[-1]), fc, int(res.contact_points[-1])

    # -- stepping -------------------------------------------------------------------------
    def advance(self, h, position, quaternion, velocity, omega, drive_torque=0.0):
        """One communication step of length ``h`` [s] from the current time with the rim
        inputs at its start.  ``drive_torque`` [N m] (> 0 drives, < 0 brakes) turns a
        free spin, held over the step; with the input spin it must be 0.  Returns the
        outputs at its end (see :meth:`outputs`)."""
        if self.state is None:
            raise ModelError("the force element is not initialized: call initialize() first")
        if not np.isfinite(h) or h <= 0:
            raise ModelError(f"communication step {h!r} must be finite and > 0 [s]")
        if isinstance(drive_torque, bool) or not isinstance(drive_torque, (int, float, np.floating)) \
                or not np.isfinite(drive_torque):
            raise ModelError(f"drive torque {drive_torque!r} must be a finite number [N m]")
        if drive_torque != 0.0 and self.spin != "free":
            raise ModelError(f"drive torque {drive_torque!r} N m needs the free spin (rim.spin = free): with the "
                             f"input spin the rim inputs give the spin, and the master applies its torques")
        c, q, v, w = self.check_inputs(position, quaternion, velocity, omega)
        saved = self.get_state()
        t0 = self.state.t
        n = max(1, int(np.ceil(h / self.dt * (1.0 - 1e-12))))
        if self.spin == "free":
            qc, wc, _, _ = split_spin(q, w)
            motion = self.carrier
            jump, turn, dv, dw = motion.blend(t0, h, c, qc, v, wc)
        else:
            motion = self.rim
            jump, turn, dv, dw = motion.blend(t0, h, c, q, v, w)
        # the blend absorbs the inputs' mismatch with the last extrapolation within the
        # step; a mismatch that would take more than the plausible accelerations to
        # absorb is not a motion but an inconsistent input
        acc = max(2.0 * jump / h ** 2, dv / h)
        alpha = max(2.0 * turn / h ** 2, dw / h)
        if acc > self.max_rim_acceleration or alpha > self.max_rim_angular_acceleration:
            expected, ve, we = motion.a[0], motion.a[2], motion.a[3]
            self.set_state(saved)
            spun = " (the wheel carrier's: the spin about the axle set aside)" if self.spin == "free" else ""
            raise ModelError(
                f"rim input at t = {t0:.6g} s does not continue the motion of the previous inputs{spun}: it is "
                f"{jump * 1e3:.4g} mm and {np.degrees(turn):.4g} deg off the pose they extrapolate to (centre "
                f"{np.round(expected, 6).tolist()} m), its velocity {dv:.4g} m/s and angular velocity {dw:.4g} rad/s "
                f"off theirs ({np.round(ve, 4).tolist()} m/s, {np.round(we, 4).tolist()} rad/s). Over the step of "
                f"{h:.3g} s that needs {acc:.3g} m/s^2 and {alpha:.3g} rad/s^2, beyond the plausible "
                f"{self.max_rim_acceleration:g} m/s^2 and {self.max_rim_angular_acceleration:g} rad/s^2 "
                f"(solver.max_rim_acceleration, solver.max_rim_angular_acceleration). The inputs must be the rim's "
                f"state at the communication point, with the velocities (rim.lin_vel, rim.ang_vel) that carry it "
                f"to the next communication point.")
        # the bead nodes start the step with the velocity of the rim motion (that of the
        # blend at t0, the last step's end velocity).  Left to the midpoint recursion
        # (V1 = 2 dX/dt - V0) they would ring, and the ringing would enter the rim
        # reaction as a spurious inertia force (it turned a vehicle's wheel spin
        # unstable).  Within the step the recursion is kept, so the discrete momentum
        # balance of the step holds exactly.  (The free spin's corrector has left them
        # with the rim's velocity field at the spin rate of the state already.)
        st = self.state.copy()
        b = self.tire.bead
        if self.spin != "free":
            st.V[b], st.W[b] = self.rim.velocity(t0)
        F = M = info = None
        iters = 0
        try:
            for k in range(n):
                t1 = t0 + h * (k + 1) / n
                if self.spin == "free":
                    new, info, F, M = self._free_step(st, t1, float(drive_torque))
                else:
                    new, info, F, M = self.step_to(st, t1)
                iters += info.iterations
                st = new
        except ConvergenceError as exc:
            self.set_state(saved)
            raise ConvergenceError(f"communication step from t = {t0:.6g} s by {h:.3g} s failed in substep "
                                   f"{k + 1} of {n}: {exc}") from None
        self.state = st
        cs = info.loads[self.contact.name]
        self.outputs = self._outputs(st, (F, M), iters, cs.friction_force + [0.0, 0.0, cs.normal_force], cs.points)
        return self.outputs

    def _free_step(self, state, t, torque):
        """One substep to time t with the free spin (class docstring): the predictor
        ``omega_p = omega_0 + h (M_a,prev + T) / I_w``, the tire's step with the rim on
        the carrier's motion turning about the axle at a constant angular acceleration
        from omega_0 to omega_p, then the corrector
        (:meth:`~tire_core.tire_on_rim.TireOnRim.share_spin`)."""
        h = t - float(state.t)
        w0 = self.spin_rate
        wp = w0 + h * (self.last_moment + torque) / self.spin_inertia
        self._spin_segment(float(state.t), t, w0, wp)
        new, info, F, M = self.step_to(state, t)
        car = self.carrier
        vb, wb = car.rim_velocity(t)
        axle = quat_to_matrix(car.quaternion(t))[:, 1]
        w1, F, M = self.share_spin(new, t, h, w0, F, M, torque, self.spin_inertia, axle, vb, wb)
        self.spin_angle += 0.5 * h * (w0 + wp)
        self.spin_rate = w1
        self.last_moment = float(M @ axle)
        return new, info, F, M

    def _spin_segment(self, ts, te, w0, wp):
        """The rim over ``[ts, te]``: the carrier's motion, the rim turning on it about
        the axle from the spin angle of the state at a rate going from w0 to wp [rad/s]
        (the cubic Hermite blend of :class:`~tire_core.rim.RimMotion` between these ends)."""
        car = self.carrier
        h = te - ts
        ends = []
        for t, phi, rate in ((ts, self.spin_angle, w0), (te, self.spin_angle + 0.5 * h * (w0 + wp), wp)):
            qc = car.quaternion(t)
            v, wc = car.rim_velocity(t)
            q = quat_multiply(qc, quat_from_rotvec([0.0, phi, 0.0]))
            ends.append((car.centre(t), q / np.linalg.norm(q), v, wc + rate * quat_to_matrix(qc)[:, 1]))
        (ca, qa, va, wa), (cb, qb, vb, wb) = ends
        self.rim.set_state(np.concatenate([[ts, h], ca, qa, va, wa, cb, qb, vb, wb, [ts], va, wa]))

    def _outputs(self, st, load, iterations, contact_force, contact_points):
        c = self.rim.centre(st.t)
        T, W = self.integrator.energy(st)
        F, M = load
        if self.spin == "free":
            spin_angle, spin_rate = self.spin_angle, self.spin_rate
        else:
            _, _, spin_angle, spin_rate = split_spin(self.rim.quaternion(st.t), self.rim.rim_velocity(st.t)[1])
        return {"force": np.asarray(F, float), "moment": np.asarray(M, float),
                "contact_force": np.asarray(contact_force, float),
                "deflection": self._deflection(st, c),
                "contact_points": int(contact_points), "iterations": int(iterations), "kinetic": float(T),
                "spin_rate": float(spin_rate), "spin_angle": float(spin_angle),
                "strain": float(W),
                "pressure_potential": float(self.pressure.potential(st.X, 1.0)), "time": float(st.t)}

    def _deflection(self, st, c):
        """Tire deflection [m]: unloaded radius minus the height of the rim centre above
        the reference level, the lower of the lowest point of the outer surface and the
        road level there: on a cleat road the ground the cleat stands on, on any other
        road the road under that point.  In contact on a flat road it is the rim travel
        less the contact penetration (about 0.4 mm at the rated load).  A cleat, which
        the tread wraps or bridges, does not count: where the tread lifts off the ground
        beside it (the tire carried by the cleat), the level stays the ground, not the
        lifted tread or the cleat's top, so the deflection does not jump as the cleat
        passes under the centre.  In the air it is minus the clearance (up to the spin's
        growth)."""
        chi_z = st.X[:, 2] + self._half_thickness * st.D[:, 2]
        low = int(np.argmin(chi_z))
        if isinstance(self.road, Cleat):
            level = float(self.road.params[4])           # params (height, width, x, edge, z0): the ground
        else:
            chi = st.X[low] + self._half_thickness[low] * st.D[low]
            level = float(np.asarray(self.road.height(np.array([chi[0]]), np.array([chi[1]]))).ravel()[0])
        return float(self.unloaded_radius - (c[2] - min(float(chi_z[low]), level)))

    # -- state ------------------------------------------------------------------------------
    def get_state(self):
        """A deep copy of the solver state, with the recipe of the factorization in use
        (:class:`~tire_core.dynamics.FactorRecipe`, itself never changed, so shared)."""
        rim = self.rim.get_state()
        if self.spin == "free":
            rim = np.concatenate([rim, self.carrier.get_state(), [self.spin_angle, self.spin_rate, self.last_moment]])
        return ForceElementState(self.state.copy(), rim, _copy_outputs(self.outputs),
                                 self.fingerprint, self.integrator.factorization_recipe())

    def set_state(self, s):
        """Restore a state from :meth:`get_state` or :func:`state_from_bytes`."""
        if not isinstance(s, ForceElementState):
            raise ModelError(f"a ForceElementState is needed, not {type(s).__name__}")
        if s.fingerprint != self.fingerprint:
            raise ModelError(f"the state is of another model or set-up (fingerprint {s.fingerprint!r}, this one "
                             f"{self.fingerprint!r}): mesh, tire and parameters must be the same")
        n = RimMotion.STATE_SIZE
        if self.spin == "free":
            if np.shape(s.rim) != (FREE_SPIN_STATE_SIZE,):
                raise ModelError(f"a state of a free-spinning wheel has {FREE_SPIN_STATE_SIZE} rim numbers, this one "
                                 f"{np.shape(s.rim)}")
            self.carrier.set_state(s.rim[n:2 * n])
            self.spin_angle, self.spin_rate, self.last_moment = (float(x) for x in s.rim[2 * n:])
        self.rim.set_state(s.rim[:n])
        self.state = s.dynamic.copy()
        self.outputs = _copy_outputs(s.outputs)
        # the factorization the state was stepping with, formed again when needed
        self.integrator.restore_factorization(s.factor)


def _copy_outputs(o):
    return None if o is None else {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in o.items()}
