"""Rolling tire on a road with the rim as a moving boundary: the fixed-axle cleat test and
the rolling and braking checks (paper section 4.4; DESIGN.md points 5-7).

:func:`rolling_start` inflates the tire, presses it statically onto flat ground to the
axle height, and gives it the rigid velocity field of the rim (translation + spin);
:func:`run` integrates with the modified midpoint rule and records the force and moment
that the tire puts on the rim, and the contact forces.
"""
from dataclasses import dataclass, field

import numpy as np

from .contact import DEFAULT_TREAD_STIFFNESS, Contact
from .dynamics import DynamicState, MidpointIntegrator, advance
from .errors import ConvergenceError, ModelError
from .experiments import DEFAULT_PENALTY, inflate, lowest_point, press
from .loads import Loads
from .pressure import Pressure
from .rim import RimMotion, rim_load
from .road import CLEAT_EDGE, Cleat, Flat

#: default friction coefficient, dry asphalt (Pacejka 2012, ch. 1: 0.8-1.2)
DEFAULT_FRICTION = 1.0
#: default Kelvin-Voigt damping time [s].  Rubber compounds have loss factors of about
#: 0.1-0.2; beta = 1.5e-4 s gives a damping ratio beta*omega/2 of 0.05 at 100 Hz, the range
#: of the tire's first belt modes, so the ringing after a cleat decays in a few periods.
DEFAULT_DAMPING = 1.5e-4
#: contact points per element edge in dynamics (in-element points, DESIGN.md point 5):
#: on the default 96 x 20 mesh 3 per edge (10.5 mm apart) put a -1000 N excursion into
#: the 20 km/h cleat's Fx that 4 (7 mm) and the 128 x 26 mesh do not show
DEFAULT_DYNAMIC_CONTACT_POINTS = 4
#: default Newton tolerance of rolling and co-simulation steps, relative to the force scale
#: (about 6.6 kN for the default tire at 2.5 bar, so 1e-3 leaves 6.6 N of imbalance over
#: all unknowns).  In the 20 km/h cleat run (96 x 20, dt = 1e-4 s, bench/study_cleat.py)
#: it moves the Fx and Fz histories by 0.08 % and 0.07 % of their range against 1e-6,
#: under half the time-step error of that run (0.18 %, 0.17 %), with no growth over
#: 150 ms (at most 6 N, 1.6 N m), in 1.5 instead of 5.8 Newton iterations per step.
DEFAULT_RTOL = 1e-3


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


class RollingSetup:
    """A tire on its rim, pressed onto a road, ready to roll.

    Parameters
    ----------
    tire : Tire
    pressure : float [Pa]
    deflection : float
        Static rim travel below first contact with flat ground [m]; the axle then stays
        at that height (fixed-axle test).
    road : Road, optional
        Road for the run (default flat at the ground height).  Its ground must be at the
        height of the static press-down ground, ``self.ground``.
    speed : float [m/s]
    slip : float
        Longitudinal slip of the rim spin: omega = (1 + slip) speed / R_e, with the
        effective rolling radius R_e = R_0 - deflection/3 (a common approximation for
        radial tires).  slip < 0 brakes, > 0 drives.
    rtol : float
        Newton tolerance of the time steps, relative to the force scale (default
        ``DEFAULT_RTOL`` = 1e-3).
    """

    def __init__(self, tire, pressure=2.5e5, deflection=0.02, road=None, speed=5.0, slip=0.0,
                 friction=DEFAULT_FRICTION, damping=DEFAULT_DAMPING, penalty=DEFAULT_PENALTY,
                 points=DEFAULT_DYNAMIC_CONTACT_POINTS, v_reg=0.05, rtol=DEFAULT_RTOL, friction_model="brush",
                 tread_stiffness=DEFAULT_TREAD_STIFFNESS):
        if not np.isfinite(speed) or speed < 0:
            raise ModelError(f"speed {speed!r} must be finite and >= 0 [m/s]")
        m = tire.model
        self.tire = tire
        inf = inflate(tire, pressure)
        if not inf.converged:
            raise ConvergenceError(f"inflation failed: {inf.message}")
        self.ground = float(lowest_point(tire, inf.state)[2])
        pr = press(tire, pressure, Flat(self.ground), deflection, steps=4, penalty=penalty, contact_points=points,
                   inflated=inf, keep_states=True)
        if not pr.converged:
            raise ConvergenceError(f"static press-down failed: {pr.message}")
        st = pr.states[-1]
        self.static_force = pr.force[-1]
        self.road = Flat(self.ground) if road is None else road
        self.contact = Contact(m, self.road, penalty, elements=tire.contact_elements, points=points,
                               friction=friction, v_reg=v_reg, friction_model=friction_model,
                               tread_stiffness=tread_stiffness)
        self.pressure = Pressure(m, pressure, closure=tire.rim_band(), follow_load_factor=False)
        self.loads = Loads(m).add(self.pressure).add(self.contact)
        self.rim = RimMotion(tire)
        # unloaded radius of the inflated tire's outer surface
        chi = inf.state.X + 0.5 * m.thickness_at_nodes()[:, None] * inf.state.D
        R0 = float(np.max(np.hypot(chi[:, 0], chi[:, 2])))
        self.unloaded_radius = R0
        self.effective_radius = R0 - deflection / 3.0
        self.omega = (1.0 + slip) * speed / self.effective_radius
        self.speed = speed
        self.centre0 = np.array([0.0, 0.0, -deflection])
        self.rim.set(0.0, self.centre0, [1.0, 0.0, 0.0, 0.0], [speed, 0.0, 0.0], [0.0, self.omega, 0.0])
        # the bead nodes are on the rim: their reference positions are rim coordinates
        self.integrator = MidpointIntegrator(m, loads=self.loads, motion=self.rim, damping=damping, rtol=rtol)
        self.state = DynamicState.rigid(m, [speed, 0.0, 0.0], [0.0, self.omega, 0.0], about=self.centre0,
                                        X=st.X, D=st.D)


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
        new, info = advance(setup.integrator, st, target - st.t)
        new.t = target
        F, M = rim_load(setup.tire, setup.rim, st, new, info)
        out["t"].append(new.t)
        out["x"].append(setup.rim.centre(new.t)[0])
        out["F"].append(F)
        out["M"].append(M)
        out["c"].append(setup.contact.normal_force)
        out["fr"].append(setup.contact.friction_force)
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


def free_rolling_slip(tire, speed, pressure=2.5e5, deflection=0.02, window=None, dt=2e-4, trial=(0.0, 0.03), **kw):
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
        s = RollingSetup(tire, pressure, deflection, None, speed, slip=slip, **kw)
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
    m = setup.tire.model
    st = setup.state
    chi = st.X + 0.5 * m.thickness_at_nodes()[:, None] * st.D
    low = chi[:, 2] < setup.ground + height
    front = float(np.max(chi[low, 0])) - float(setup.centre0[0])
    element = 2.0 * np.pi * setup.unloaded_radius / setup.tire.n_around
    return front + element + 0.5 * width + 3.0 * edge


def cleat_setup(tire, speed, pressure=2.5e5, deflection=0.02, cleat_x=None, height=0.010, width=0.020,
                approach=0.010, **kw):
    """Fixed-axle cleat test: the cleat (default 10 x 20 mm) at ``cleat_x`` ahead of the
    axle on the ground of the static press-down (default: ``approach`` [m] beyond
    :func:`cleat_clearance`, so that the cleat meets the tread after the axle has
    travelled ``approach``).  Give ``slip=free_rolling_slip(...)`` to spin the rim at the
    free-rolling speed.

    Raises ModelError if the cleat would touch the statically pressed tire at the start
    (``cleat_x`` below :func:`cleat_clearance`): the run would start with the cleat
    inside the tread, an impact that is not the test's."""
    s = RollingSetup(tire, pressure, deflection, None, speed, **kw)
    clear = cleat_clearance(s, height, width)
    if cleat_x is None:
        cleat_x = clear + float(approach)
    cleat = Cleat(height, width, x=cleat_x, z0=s.ground)
    if cleat_x < clear:
        raise ModelError(f"cleat_x = {cleat_x!r} m puts the cleat into the pressed tire; it must be at least "
                         f"{clear:.4f} m ahead of the axle for this tire and deflection")
    s.road = cleat
    s.contact.road = cleat
    s.cleat_x = float(cleat_x)
    return s
