"""Rolling tire on a road with the rim as a moving boundary: the fixed-axle cleat test and
the rolling and braking checks (paper section 4.4; DESIGN.md points 5-7).

:class:`RollingSetup` inflates the tire, presses it statically onto flat ground to the
axle height, and gives it the rigid velocity field of the rim (translation + spin);
:func:`run` integrates with the modified midpoint rule and records the force and moment
that the tire puts on the rim, the spin rate and the contact forces.

Two rigs hold the axle (``spin``): "prescribed" spins the rim at a fixed rate, so every
change of the rolling radius is a change of slip; "free" lets the wheel spin on its
bearing with the inertia of rim, hub and brake (:data:`SPIN_INERTIA`), driven by the
tire and by an optional drive or brake torque, as on a real drum or flat-plank rig.
"""
import numbers
from dataclasses import dataclass, field

import numpy as np

from .errors import ConvergenceError, ModelError
from .experiments import lowest_point
from .director import nodal_bases
from .road import CLEAT_EDGE, Cleat, Flat
from .rotation import quat_from_rotvec, quat_multiply, quat_to_matrix
from .static import State
from .settings import (SPIN_INERTIA, ContactSettings, FrictionSettings, PressureSettings, Settings,  # noqa: F401
                       SolverSettings, for_tire)
from .tire_on_rim import TireOnRim, press_steps

#: default friction coefficient (:class:`~tire_core.settings.FrictionSettings`)
DEFAULT_FRICTION = FrictionSettings().coefficient
#: default Kelvin-Voigt damping time [s] (:class:`~tire_core.settings.Settings`)
DEFAULT_DAMPING = Settings().damping
#: contact points per element edge in dynamics (:class:`~tire_core.settings.ContactSettings`)
DEFAULT_DYNAMIC_CONTACT_POINTS = ContactSettings().points_per_edge
#: default Newton tolerance of rolling and co-simulation steps, relative to the force
#: scale (:class:`~tire_core.settings.SolverSettings`)
DEFAULT_RTOL = SolverSettings().rtol
#: default inflation pressure [Pa] (:class:`~tire_core.settings.PressureSettings`)
DEFAULT_PRESSURE = PressureSettings().inflation
#: halvings of a failing step of :func:`run` (that of :func:`tire_core.dynamics.advance`)
ROLLING_HALVINGS = 6
#: the settings of a rolling run: the defaults (:mod:`tire_core.settings`) without
#: gravity (the fixed axle carries the tire), a failing step halved up to
#: :data:`ROLLING_HALVINGS` times
ROLLING_SETTINGS = Settings().with_(**{"gravity": 0.0, "solver.max_halvings": ROLLING_HALVINGS})
#: the fixed-axle rigs (:class:`RollingSetup` ``spin``): the spin rate prescribed, or the
#: wheel free on its bearing
SPINS = ("prescribed", "free")


@dataclass
class RollingRun:
    """Time histories of a rolling run (global frame, SI units)."""
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))          # rim centre x [m]
    force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))   # tire on rim [N]
    moment: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # about the rim centre [N m]
    contact: np.ndarray = field(default_factory=lambda: np.zeros(0))      # vertical contact force [N]
    friction: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    wall: float = 0.0
    cleat_x: float = float("nan")                                          # cleat centre [m], cleat runs
    omega: np.ndarray = field(default_factory=lambda: np.zeros(0))        # rim spin rate about its axle [rad/s]
    spin: str = "prescribed"                                               # the rig (RollingSetup.spin)
    centre: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # rim centre at each step's middle [m]

    def as_columns(self):
        return {"t [s]": self.t, "x [m]": self.x, "Fx [N]": self.force[:, 0], "Fy [N]": self.force[:, 1],
                "Fz [N]": self.force[:, 2], "Mx [N m]": self.moment[:, 0], "My [N m]": self.moment[:, 1],
                "Mz [N m]": self.moment[:, 2], "omega [rad/s]": self.omega, "contact Fz [N]": self.contact,
                "friction Fx [N]": self.friction[:, 0], "Newton iterations": self.iterations}


class RollingSetup(TireOnRim):
    """A tire on its rim, pressed onto a road, ready to roll: a
    :class:`~tire_core.tire_on_rim.TireOnRim` with the rim at a fixed axle height.

    Parameters
    ----------
    tire : Tire
    deflection : float
        Static rim travel below first contact with flat ground [m]; the axle then stays
        at that height (fixed-axle test).
    speed : float [m/s]
    slip : float
        Longitudinal slip of the rim spin: omega = (1 + slip) speed / R_e, with the
        effective rolling radius R_e = R_0 - deflection/3 (a common approximation for
        radial tires).  slip < 0 brakes, > 0 drives.  With ``spin="free"`` it is the
        start of the spin only: ``slip=free_rolling_slip(...)`` starts the wheel at free
        rolling (as the cleat CLI does); from the R_e estimate (slip 0) it settles there
        by itself, in about 60 ms at 5 m/s on 32 x 8 (tests/test_free_spin.py).
    road : Road, optional
        Road for the run (default flat at the ground height).  Its ground must be at the
        height of the static press-down ground, ``self.ground``.
    settings : Settings, optional
        Pressure, contact, friction, damping, solver (default :data:`ROLLING_SETTINGS`
        with the tire's own settings over it, ``for_tire(tire, ROLLING_SETTINGS)``;
        change single ones by dotted name, ``for_tire(tire, ROLLING_SETTINGS,
        {"pressure.inflation": 2.0e5})``).  Given, it is used as it is.
    spin : {"prescribed", "free"}
        The rig (:data:`SPINS`).  "prescribed" (default): the rim spins at the constant
        rate above, whatever the tire does, and any change of the rolling radius is a
        change of slip.  "free": the wheel spins on its bearing, its spin rate omega a
        state of the rig, ``spin_inertia d(omega)/dt = M_y + T`` with M_y the moment of
        the tire on the rim about the axle (:attr:`axle`, +Y upright) and T the drive torque; the tire drives
        it, as on a drum or a flat-plank rig.
    spin_inertia : float
        I_w [kg m^2] of what spins with the rim besides the tire (rim, hub, brake disc;
        the tire's inertia is in the shell model); default :data:`SPIN_INERTIA`, the
        quarter car's.  Used with ``spin="free"`` only.
    drive_torque : float or callable
        T [N m] on the spin about the axle, a number or a function of time: > 0 drives,
        < 0 brakes.  Used with ``spin="free"`` only (default 0: free rolling).
    slip_angle : float
        alpha [rad] (default 0): the rim yawed about the vertical by alpha relative to its
        travel, which stays along global +X.  alpha > 0: the wheel heading is turned
        counter-clockwise seen from above (left of the travel), the convention of
        Pacejka 2012 sec. 1.2 (tan alpha = -V_cy / V_cx in the wheel frame), in which
        Fy > 0 and Mz < 0 (restoring) for alpha > 0.  The slip angle of ISO 8855 itself
        (from the wheel's x axis to the velocity, counter-clockwise positive) is -alpha.
    camber : float
        gamma [rad] (default 0): the rim rolled about its heading by gamma, right-handed
        about the ISO 8855 x axis (forward), so gamma > 0 tilts the top of the wheel to
        the right (-y) seen from behind.  Camber thrust points to the side the wheel
        leans to: Fy < 0 for gamma > 0.

    The rim's orientation is ``q(t) = yaw(alpha) * camber(gamma) * spin(omega t)``
    (rotations about global Z, then the heading X, then the rim's own axle Y, scalar-first
    quaternions, rim to global), so the spin vector is ``omega * a`` with the axle
    ``a = R_z(alpha) R_x(gamma) e_y`` (:attr:`axle`), and the spin rate from the slip is
    ``omega = (1 + slip) V cos(alpha) / R_e``: the longitudinal slip of the wheel-frame
    velocity ``V cos(alpha)``.  The tire is inflated on the upright rim, rolled by gamma
    about the rim centre, pressed down statically to the deflection (below the first
    contact of the cambered tire; frictionless, so the press does not depend on the
    yaw), and the pressed state is yawed by alpha about the vertical through the rim
    centre, which flat ground leaves an equilibrium.  Over the run, the brush law's tread
    deflections build up from zero, so the lateral force rises over a rolled distance of
    the order of the patch length and the carcass's relaxation length
    (:mod:`tire_core.lateral` measures it).  :meth:`wheel_loads` gives the rim loads in
    the wheel frame (ISO 8855 W axes at the contact centre).

    The free spin is stepped with the tire, one rim step per step of :meth:`step_to`
    (each of :func:`run`), staggered, with h the step and M_y the moment of the tire on
    the rim over a step (:func:`~tire_core.rim.rim_load`, the mean over the step):

    1. predictor: ``omega_p = omega_0 + h (M_y,prev + T) / I_w`` with the moment of the
       last step (0 before the first: the start is meant to be free rolling) and the
       torque at the step's middle;
    2. the tire's midpoint step, the rim turning at a constant angular acceleration from
       omega_0 to omega_p, by ``h (omega_0 + omega_p) / 2``;
    3. corrector: the bead nodes end the midpoint step as its recursion
       ``V_1 = 2 (X_1 - X_0) / h - V_0`` leaves them, turning at about omega_p; the rim
       brings them to its own new spin omega_1, an impulse (dP, dL) on the tire that is
       affine in omega_1, and rim and tire share the step's angular momentum::

           I_w (omega_1 - omega_0) = h (M_y + T) - dL_y(omega_1)

       solved for omega_1.  The step's recorded force and moment on the rim are those
       of the bead reactions less that impulse over h, so the corrector reads
       ``I_w (omega_1 - omega_0) = h (M_y + T)`` in the recorded M_y.

    Hence, over a run, ``I_w (omega_end - omega_start) = sum (M_y + T) h`` holds to
    round-off (the midpoint quadrature of ``I_w d(omega)/dt = M_y + T``), and so does the
    angular momentum about the axle of rim and tire together, ``L_tire + I_w omega``,
    which changes by the impulse of the torque and the road only (to the Newton
    tolerance).  The corrector is the update of a rigid body of rim and bead rows, so
    the bead nodes' inertia, which is in the reactions, does not feed the predictor's
    error back (no added-mass instability: stable down to I_w = 0.003 kg m^2, a
    sixteenth of the bead rows' inertia, on 24 x 6).  The turn that the tire sees differs
    from that of the implicit midpoint rule for rim and tire together by ``h (omega_p -
    omega_1) / 2``, which is O(h^3) per step: the scheme is of second order, as the
    tire's step (the spin of a wheel in the air spun up by a smooth torque pulse changes
    by 4.8 and 9.5 times less per halving of the step from 4e-4 s to 5e-5 s; below
    that, changes of 5e-5 of it per halving remain, with or without damping).
    ``solver.rim_extrapolation`` does not apply: the rig, not a master, gives the rim's
    motion.
    """

    def __init__(self, tire, deflection=0.02, speed=5.0, slip=0.0, road=None, settings=None,
                 spin="prescribed", spin_inertia=SPIN_INERTIA, drive_torque=0.0, slip_angle=0.0, camber=0.0):
        if not np.isfinite(speed) or speed < 0:
            raise ModelError(f"speed {speed!r} must be finite and >= 0 [m/s]")
        if not isinstance(spin, str) or spin not in SPINS:
            raise ModelError(f"rig spin {spin!r} is not one of {', '.join(SPINS)}")
        if (isinstance(spin_inertia, bool) or not isinstance(spin_inertia, numbers.Real)
                or not np.isfinite(spin_inertia) or spin_inertia <= 0):
            raise ModelError(f"spin inertia {spin_inertia!r} must be a finite number > 0 [kg m^2] (rim, hub and "
                             f"brake; default {SPIN_INERTIA} from the quarter car)")
        if not callable(drive_torque) and (isinstance(drive_torque, bool) or not isinstance(drive_torque, numbers.Real)
                                           or not np.isfinite(drive_torque)):
            raise ModelError(f"drive torque {drive_torque!r} must be a finite number [N m] or a function of time")
        for name, a in (("slip angle", slip_angle), ("camber", camber)):
            if (isinstance(a, bool) or not isinstance(a, numbers.Real) or not np.isfinite(a)
                    or abs(a) >= 0.5 * np.pi):
                raise ModelError(f"{name} {a!r} must be a finite number of radians within (-pi/2, pi/2)")
        super().__init__(tire, for_tire(tire, ROLLING_SETTINGS) if settings is None else settings)
        self.slip_angle, self.camber = float(slip_angle), float(camber)
        q_yaw = quat_from_rotvec([0.0, 0.0, self.slip_angle])
        q_camber = quat_from_rotvec([self.camber, 0.0, 0.0])
        #: the rim's orientation at t = 0, yaw(alpha) * camber(gamma) (rim to global)
        self.quaternion0 = quat_multiply(q_yaw, q_camber)
        #: the rim's axle, the unit spin axis, in the global frame
        self.axle = quat_to_matrix(self.quaternion0)[:, 1].copy()
        inf = self.inflate()
        start = inf.state
        if self.camber != 0.0:
            Rc = quat_to_matrix(q_camber)
            c = tire.rim_centre
            X, D = (inf.state.X - c) @ Rc.T + c, inf.state.D @ Rc.T
            start = State(X, D, nodal_bases(D))
        self.ground = float(lowest_point(tire, start)[2])
        self.set_road(Flat(self.ground))
        pr = self.press(start, deflection, steps=press_steps(deflection, 4), keep_states=True)
        if not pr.converged:
            raise ConvergenceError(f"static press-down failed: {pr.message}")
        st = pr.states[-1]
        centre0 = tire.rim_centre + np.array([0.0, 0.0, -deflection])
        if self.slip_angle != 0.0:
            Ry = quat_to_matrix(q_yaw)
            X, D = (st.X - centre0) @ Ry.T + centre0, st.D @ Ry.T
            st = State(X, D, nodal_bases(D))
        self.static_force = pr.force[-1]
        if road is not None:
            self.set_road(road)
        R0 = self.unloaded_radius
        self.effective_radius = R0 - deflection / 3.0
        self.omega = (1.0 + slip) * speed * np.cos(self.slip_angle) / self.effective_radius
        self.speed = speed
        self.spin = spin
        self.spin_inertia = float(spin_inertia)
        self.drive_torque = drive_torque if callable(drive_torque) else float(drive_torque)
        self.last_moment = 0.0          # M_y of the last step [N m], the free spin's predictor
        self.centre0 = centre0
        # the bead nodes are on the rim: their reference positions are rim coordinates
        self.state = self.start(0.0, self.centre0, self.quaternion0, [speed, 0.0, 0.0], self.omega * self.axle,
                                st.X, st.D)

    def torque(self, t):
        """The drive (> 0) or brake (< 0) torque on the spin at time t [N m]."""
        T = self.drive_torque(t) if callable(self.drive_torque) else self.drive_torque
        T = float(T)
        if not np.isfinite(T):
            raise ModelError(f"drive torque {T!r} at t = {t:.6g} s must be finite [N m]")
        return T

    def step_to(self, state, t, max_halvings=None):
        """One step to time ``t`` (:meth:`TireOnRim.step_to`); with the free spin, the
        rim's spin is stepped with it (the class docstring gives the scheme) and
        :attr:`omega` is its rate at ``t``."""
        if self.spin == "prescribed":
            return super().step_to(state, t, max_halvings)
        t0 = float(state.t)
        h = t - t0
        if not np.isfinite(h) or h <= 0:
            raise ModelError(f"step from t = {t0!r} to {t!r} must be forward in time [s]")
        T = self.torque(t0 + 0.5 * h)
        w0 = self.omega
        wp = w0 + h * (self.last_moment + T) / self.spin_inertia
        self._spin_segment(t0, h, w0, wp)
        halvings = self.config.solver.max_halvings if max_halvings is None else int(max_halvings)
        new, info, F, M = self._halving_step(state, h, halvings)
        new.t = t
        # the rim brings the bead nodes to its new spin omega_1, rim and tire sharing the
        # step's angular momentum (TireOnRim.share_spin)
        w1, F, M = self.share_spin(new, t, h, w0, F, M, T, self.spin_inertia, self.axle,
                                   [self.speed, 0.0, 0.0], np.zeros(3))
        self.omega = w1
        self.last_moment = float(M @ self.axle)
        return new, info, F, M

    def wheel_axes(self):
        """The wheel (ISO 8855 W / C) axes in the global frame, the rows of a (3, 3)
        array: x the rim's heading projected onto the road, z up, y = z x x (left)."""
        from .lateral import wheel_axes
        return wheel_axes(self.quaternion0)

    def contact_centre(self, centre):
        """The contact centre C, the origin of the W axes, for the rim centre at ``centre``
        (:func:`tire_core.lateral.contact_centre`)."""
        from .lateral import contact_centre
        return contact_centre(centre, self.quaternion0, self.ground)

    def wheel_loads(self, force, moment):
        """Force and moment of the tire on the rim (global frame, about the rim centre, as
        :meth:`step_to` and :func:`run` give them: (3,) or (n, 3)) in the W axes, the
        moment about the contact centre C: ``(F_W, M_W)``, Fx along the heading, Fy to
        the left, Fz up, Mx the overturning, My the rolling resistance and Mz the
        aligning moment (:func:`tire_core.lateral.wheel_loads`)."""
        from .lateral import wheel_loads
        return wheel_loads(force, moment, self.quaternion0, self.rim_offset())

    def rim_offset(self):
        """The rim centre less the contact centre, c - C [m] (constant over a run on flat
        ground: the axle height is fixed)."""
        return self.centre0 - self.contact_centre(self.centre0)

    def _spin_segment(self, t0, h, w0, w1):
        """The rim over ``[t0, t0 + h]``: from its pose at t0, the axle moving on at the
        speed, turning about the axle at a constant angular acceleration from ``w0`` to ``w1``
        [rad/s] (the cubic Hermite blend of :class:`~tire_core.rim.RimMotion` with these
        ends is that motion: its rotation vector stays on the axis)."""
        rim = self.rim
        ca, qa = rim.centre(t0), rim.quaternion(t0)
        v = np.array([self.speed, 0.0, 0.0])
        wa, wb = w0 * self.axle, w1 * self.axle
        qb = quat_multiply(quat_from_rotvec(0.5 * h * (wa + wb)), qa)
        rim.set_state(np.concatenate([[t0, h], ca, qa / np.linalg.norm(qa), v, wa, ca + h * v,
                                      qb / np.linalg.norm(qb), v, wb, [t0], v, wa]))


def run(setup, t_end, dt=1e-4, callback=None, progress=None):
    """Integrate a :class:`RollingSetup` to ``t_end``, recording the rim loads and the
    spin rate per step (``omega``: the prescribed one, or the free spin's state).

    Communication times are ``k dt`` from an integer counter.  Raises ConvergenceError
    with the time and the reason when a step fails even after halving.
    """
    import time
    n = int(round(t_end / dt))
    if n < 1:
        raise ModelError(f"t_end = {t_end!r} must be at least one step dt = {dt!r}")
    out = {k: [] for k in ("t", "x", "F", "M", "c", "fr", "it", "w", "cm")}
    st = setup.state
    t_start = st.t
    t0 = time.perf_counter()
    for k in range(n):
        target = t_start + (k + 1) * dt
        new, info, F, M = setup.step_to(st, target)
        out["t"].append(new.t)
        out["x"].append(setup.rim.centre(new.t)[0])
        out["F"].append(F)
        out["M"].append(M)
        cs = info.loads[setup.contact.name]
        out["c"].append(cs.normal_force)
        out["fr"].append(cs.friction_force)
        out["it"].append(info.iterations)
        out["w"].append(setup.omega)
        out["cm"].append(setup.rim.centre(0.5 * (st.t + new.t)))
        st = new
        if callback is not None:
            callback(st, info)
        if progress is not None:
            progress((k + 1) / n)
    setup.state = st
    return RollingRun(np.array(out["t"]), np.array(out["x"]), np.array(out["F"]), np.array(out["M"]),
                      np.array(out["c"]), np.array(out["fr"]), np.array(out["it"]), time.perf_counter() - t0,
                      omega=np.array(out["w"], float), spin=getattr(setup, "spin", "prescribed"),
                      centre=np.array(out["cm"], float).reshape(-1, 3))


#: distance rolled in each run of :func:`free_rolling_slip` [m]
FREE_ROLLING_DISTANCE = 0.25


def free_rolling_slip(tire, speed, deflection=0.02, window=None, dt=2e-4, trial=(0.0, 0.03),
                      settings=None):
    """Spin slip at which the rim carries no torque (free rolling), relative to the
    estimate ``speed / R_e`` of :class:`RollingSetup`.

    Two runs on flat ground at the trial slips; the mean rim moment about the axle over
    the second half of each window is interpolated to zero (secant).  The estimate
    R_e = R_0 - deflection/3 of a stiff-belted tire is off by a few per cent for the
    default tire, whose belt stretches, and a few per cent of slip is a large
    longitudinal force.  The window (default: the time to roll
    :data:`FREE_ROLLING_DISTANCE`, at least 10 ms) lets the brush law's tread deflections
    settle: they start at zero and reach their rolling state once the tread has passed
    through the whole patch (84 mm for the default tire at 20 mm deflection), so the
    second half of the window begins after 1.5 passages.
    """
    if window is None:
        window = max(0.01, FREE_ROLLING_DISTANCE / abs(speed)) if speed else 0.01
    My = []
    for slip in trial:
        s = RollingSetup(tire, deflection, speed, slip, settings=settings)
        r = run(s, window, dt=dt)
        My.append(r.moment[len(r.t) // 2:, 1].mean())
    if My[0] == My[1]:
        return float(trial[0])
    return float(trial[0] - My[0] * (trial[1] - trial[0]) / (My[1] - My[0]))


def cleat_clearance(setup, height=0.010, width=0.020, edge=CLEAT_EDGE):
    """Smallest distance ahead of the axle [m] at which a cleat (centre) clears the tire
    of ``setup`` in its static state: the front-most node of the outer surface lower
    than ``height`` above the ground, plus one element length around (the surface
    between nodes), half the width, and three edge lengths of the tanh flank (where the
    flank is down to e^-6 of H)."""
    st = setup.state
    chi = setup.tire.outer_surface(st.X, st.D)
    low = chi[:, 2] < setup.ground + height
    front = float(np.max(chi[low, 0])) - float(setup.centre0[0])
    element = 2.0 * np.pi * setup.unloaded_radius / setup.tire.n_around
    return front + element + 0.5 * width + 3.0 * edge


def cleat_setup(tire, speed, deflection=0.02, cleat_x=None, height=0.010, width=0.020, approach=0.010, slip=0.0,
                settings=None, spin="prescribed", spin_inertia=SPIN_INERTIA, drive_torque=0.0):
    """Fixed-axle cleat test: the cleat (default 10 x 20 mm) at ``cleat_x`` ahead of the
    axle on the ground of the static press-down (default: ``approach`` [m] beyond
    :func:`cleat_clearance`, so that the cleat meets the tread after the axle has
    travelled ``approach``).  Give ``slip=free_rolling_slip(...)`` to spin the rim at the
    free-rolling speed (with ``spin="free"``: to start it there).  ``spin``,
    ``spin_inertia`` and ``drive_torque`` choose the rig (:class:`RollingSetup`).

    Raises ModelError if the cleat would touch the statically pressed tire at the start
    (``cleat_x`` below :func:`cleat_clearance`): the run would start with the cleat
    inside the tread, an impact that is not the test's."""
    s = RollingSetup(tire, deflection, speed, slip, settings=settings, spin=spin, spin_inertia=spin_inertia,
                     drive_torque=drive_torque)
    clear = cleat_clearance(s, height, width)
    if cleat_x is None:
        cleat_x = clear + float(approach)
    cleat = Cleat(height, width, x=cleat_x, z0=s.ground)
    if cleat_x < clear:
        raise ModelError(f"cleat_x = {cleat_x!r} m puts the cleat into the pressed tire; it must be at least "
                         f"{clear:.4f} m ahead of the axle for this tire and deflection")
    s.set_road(cleat)
    s.cleat_x = float(cleat_x)
    return s
