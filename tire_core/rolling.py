"""Rolling tire on a road with the rim as a moving boundary: the fixed-axle cleat test and
the rolling and braking checks (paper section 4.4; DESIGN.md points 5-7).

:class:`RollingSetup` inflates the tire, presses it statically onto flat ground to the
axle height, and gives it the rigid velocity field of the rim (translation + spin);
:func:`run` integrates with the modified midpoint rule and records the force and moment
that the tire puts on the rim, and the contact forces.
"""
from dataclasses import dataclass, field

import numpy as np

from .errors import ConvergenceError, ModelError
from .experiments import lowest_point
from .road import CLEAT_EDGE, Cleat, Flat
from .settings import ContactSettings, FrictionSettings, PressureSettings, Settings, SolverSettings
from .tire_on_rim import TireOnRim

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

    def as_columns(self):
        return {"t [s]": self.t, "x [m]": self.x, "Fx [N]": self.force[:, 0], "Fy [N]": self.force[:, 1],
                "Fz [N]": self.force[:, 2], "Mx [N m]": self.moment[:, 0], "My [N m]": self.moment[:, 1],
                "Mz [N m]": self.moment[:, 2], "contact Fz [N]": self.contact,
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
        radial tires).  slip < 0 brakes, > 0 drives.
    road : Road, optional
        Road for the run (default flat at the ground height).  Its ground must be at the
        height of the static press-down ground, ``self.ground``.
    settings : Settings, optional
        Pressure, contact, friction, damping, solver (default :data:`ROLLING_SETTINGS`;
        change single ones by dotted name, ``ROLLING_SETTINGS.with_(**{"pressure.inflation":
        2.0e5})``).
    """

    def __init__(self, tire, deflection=0.02, speed=5.0, slip=0.0, road=None, settings=ROLLING_SETTINGS):
        if not np.isfinite(speed) or speed < 0:
            raise ModelError(f"speed {speed!r} must be finite and >= 0 [m/s]")
        super().__init__(tire, settings)
        inf = self.inflate()
        self.ground = float(lowest_point(tire, inf.state)[2])
        self.set_road(Flat(self.ground))
        pr = self.press(inf.state, deflection, steps=4, keep_states=True)
        if not pr.converged:
            raise ConvergenceError(f"static press-down failed: {pr.message}")
        st = pr.states[-1]
        self.static_force = pr.force[-1]
        if road is not None:
            self.set_road(road)
        R0 = self.unloaded_radius
        self.effective_radius = R0 - deflection / 3.0
        self.omega = (1.0 + slip) * speed / self.effective_radius
        self.speed = speed
        self.centre0 = np.array([0.0, 0.0, -deflection])
        # the bead nodes are on the rim: their reference positions are rim coordinates
        self.state = self.start(0.0, self.centre0, [1.0, 0.0, 0.0, 0.0], [speed, 0.0, 0.0], [0.0, self.omega, 0.0],
                                st.X, st.D)


def run(setup, t_end, dt=1e-4, callback=None, progress=None):
    """Integrate a :class:`RollingSetup` to ``t_end``, recording the rim loads per step.

    Communication times are ``k dt`` from an integer counter.  Raises ConvergenceError
    with the time and the reason when a step fails even after halving.
    """
    import time
    n = int(round(t_end / dt))
    if n < 1:
        raise ModelError(f"t_end = {t_end!r} must be at least one step dt = {dt!r}")
    out = {k: [] for k in ("t", "x", "F", "M", "c", "fr", "it")}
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
        st = new
        if callback is not None:
            callback(st, info)
        if progress is not None:
            progress((k + 1) / n)
    setup.state = st
    return RollingRun(np.array(out["t"]), np.array(out["x"]), np.array(out["F"]), np.array(out["M"]),
                      np.array(out["c"]), np.array(out["fr"]), np.array(out["it"]), time.perf_counter() - t0)


#: distance rolled in each run of :func:`free_rolling_slip` [m]
FREE_ROLLING_DISTANCE = 0.25


def free_rolling_slip(tire, speed, deflection=0.02, window=None, dt=2e-4, trial=(0.0, 0.03),
                      settings=ROLLING_SETTINGS):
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
                settings=ROLLING_SETTINGS):
    """Fixed-axle cleat test: the cleat (default 10 x 20 mm) at ``cleat_x`` ahead of the
    axle on the ground of the static press-down (default: ``approach`` [m] beyond
    :func:`cleat_clearance`, so that the cleat meets the tread after the axle has
    travelled ``approach``).  Give ``slip=free_rolling_slip(...)`` to spin the rim at the
    free-rolling speed.

    Raises ModelError if the cleat would touch the statically pressed tire at the start
    (``cleat_x`` below :func:`cleat_clearance`): the run would start with the cleat
    inside the tread, an impact that is not the test's."""
    s = RollingSetup(tire, deflection, speed, slip, settings=settings)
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
