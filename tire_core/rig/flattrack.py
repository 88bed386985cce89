"""The virtual flat-track rig (issue 17 point 2): steady-state sweeps of the slip ratio
kappa, the slip angle alpha, the camber gamma and the load Fz, each point rolled until its
forces settle, with the settling checked and reported per point; the characteristic
numbers (Kx, Ky, the pneumatic trail, the camber stiffness, the lateral relaxation length
of the step in alpha that every cornering point starts with).

Each point is a fixed-axle run of :class:`~tire_core.rolling.RollingSetup` on flat ground
(prescribed spin, the rim yawed by alpha and cambered by gamma), in the conventions of
:mod:`tire_core.lateral`: ISO 8855 W axes (x the heading on the road, y left, z up),
moments about the contact centre; alpha > 0 the heading turned counter-clockwise seen
from above, left of the travel (Pacejka 2012 sec. 1.2: ``Ky = dFy/dalpha > 0``, the strict
ISO 8855 slip angle is -alpha; :mod:`tire_core.mf` converts to MF-Tyre's ISO convention);
gamma > 0 the wheel's top to the right (camber thrust to the right, ``dFy/dgamma < 0``);
kappa > 0 driving, the spin relative to free rolling: ``(1 + s0)(1 + kappa) - 1`` of the
rig's spin slip, ``s0`` that of free rolling at the load
(:func:`~tire_core.rolling.free_rolling_slip`, as the rig's Kx test).

Load control (:func:`load_control`): the axle is held at the static deflection of the
target load: first from the press-down curve onto flat ground (:meth:`Rig.deflection_at
<tire_core.rig.context.Rig.deflection_at>` upright; the same curve of the cambered tire,
pressed from its own first contact, for gamma != 0), then corrected by secant steps on
the static press the point rolls from until it carries the target within
:data:`LOAD_TOL`.  The rolling tire carries more than that (12-17 % on the calibrated
tire, 48 x 10), so by default (:func:`flat_track` ``load_control="rolling"``) a
calibration roll per load and camber at that deflection measures the free-rolling Fz,
and the points roll at the deflection one Newton step on it gives
(:func:`rolling_deflection`).  The rolling Fz is measured and reported per point.

Reuse between points: every point starts from the inflated tire of the rig (one static
inflation per pressure) and from its static press-down to the deflection (one per
pressure, camber and deflection: the press is frictionless and the pressed state of a
yawed rim is the upright one turned about the vertical, as RollingSetup builds it), so
the press is not repeated for each slip.  Each roll itself starts with the tread
undeflected (RollingSetup has no way to start from another run's rolling state): it
rolls ``distance`` and then on in windows until the forces settle or ``max_distance``.

The points are independent runs: :func:`flat_track` runs them serially, or in parallel
on Dask distributed (``workers`` > 1 or a ``scheduler``: :mod:`tire_core.rig.parallel`,
each worker process keeping its own rig, so the reuse above holds per process), with the
same result per point either way.  A point that fails is recorded with its error
(:func:`run_entry`), and the sweep goes on.  Besides the pure-slip sweeps a run can hold
combined slip: the kappa sweep at fixed slip angles (``combined_alphas_deg``).

Settling: the means over the last window and the window before (each a whole number of
element passings, :func:`tire_core.lateral.steady_point`'s windows) differ by at most
``tol |F| + floor`` in each of Fx and Fy (``floor`` = ``floor_share`` Fz), and in Mz by
at most ``tol |Mz| + (floor + tol |Fy|) t`` with the lever ``t`` = :data:`TRAIL_SCALE`
(the force tolerance at a typical pneumatic trail: Mz is the small difference of the
patch's moments, and on a coarse mesh it swings with the carcass).
"""
import copy
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from ..experiments import lowest_point
from ..lateral import rise_distance, patch
from ..road import Flat
from ..rolling import RollingRun, RollingSetup, run
from ..rotation import quat_from_rotvec, quat_to_matrix
from ..static import State
from ..director import nodal_bases
from ..tire_on_rim import TireOnRim, press_steps
from .context import as_rig
from .rolling_tests import _free_slip

#: the flat track's pressure [Pa], speed [m/s] and nominal load [N] (issue 17's targets:
#: the default tire at 2.5 bar and 4.5 kN, 10 m/s)
FLAT_PRESSURE = 2.5e5
FLAT_SPEED = 10.0
NOMINAL_LOAD = 4500.0
#: the default sweeps: loads [N], slip ratios, slip angles and cambers [deg]
LOADS = (3000.0, 4500.0, 6000.0)
KAPPAS = (-0.1, -0.05, -0.02, -0.01, 0.0, 0.01, 0.02, 0.05, 0.1)
ALPHAS_DEG = (-8.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 8.0)
GAMMAS_DEG = (-4.0, -2.0, 0.0, 2.0, 4.0)
#: distance rolled before the first settling check, and at most [m] (the lateral
#: relaxation length of the default tire is 0.31 m on 48 x 10, README)
DISTANCE = 1.5
MAX_DISTANCE = 3.0
#: averaging window [m] (rounded to whole element passings): long enough to average the
#: swing of the carcass on the fixed axle (on 24 x 6 at 3 deg, Fx swings by +-70 N and Mz by
#: +-2 N m with a period of about 0.4 m of rolling; the means of 0.2 m windows then differ
#: by more than the tolerance long after Fy has settled)
WINDOW = 0.4
#: settling: relative tolerance of the change between the last two windows, and its floor
#: as a share of Fz [N/N]; the moment's tolerance is the force tolerance times this lever [m]
TOL = 0.02
FLOOR_SHARE = 0.004
TRAIL_SCALE = 0.02
#: the linear range of the characteristic slopes: |kappa| <= 0.01, |alpha| <= 1 deg, |gamma| <= 2 deg
#: (or the smallest nonzero value swept, where none is that small)
KX_RANGE = 0.0101
KY_RANGE = np.radians(1.01)
CAMBER_RANGE = np.radians(2.01)
#: the sweeps a flat-track run can hold
SWEEPS = ("kappa", "alpha", "gamma", "combined")


class _FlatSetup(RollingSetup):
    """A RollingSetup that takes the rig's inflation and the kept static press instead of
    computing them again (the same computations: :meth:`Rig.inflated` and the
    frictionless press from the same start to the same deflection)."""

    def __init__(self, rig, pressure, *args, **kw):
        self._rig, self._pressure = rig, float(pressure)
        super().__init__(rig.tire, *args, **kw)

    def inflate(self, progress=None):
        if self.inflated is None:
            self.use_inflated(self._rig.inflated(self._pressure))
        return self.inflated

    def press(self, state, drop, steps, centre=None, keep_states=False, progress=None):
        cache = self._rig.__dict__.setdefault("_flat_press", {})
        key = (self._pressure, self.camber, float(drop), steps if isinstance(steps, int) else tuple(steps))
        if key not in cache:
            cache[key] = super().press(state, drop, steps, centre, keep_states=True, progress=progress)
        return copy.deepcopy(cache[key])


def cambered_start(rig, pressure, camber):
    """The inflated tire rolled by ``camber`` about the rim centre (RollingSetup's start)
    and the ground height at its first contact."""
    st = rig.inflated(pressure).state
    if camber != 0.0:
        Rc = quat_to_matrix(quat_from_rotvec([float(camber), 0.0, 0.0]))
        c = rig.tire.rim_centre
        X, D = (st.X - c) @ Rc.T + c, st.D @ Rc.T
        st = State(X, D, nodal_bases(D))
    return st, float(lowest_point(rig.tire, st)[2])


def press_curve(rig, pressure, camber=0.0):
    """The static press-down onto flat ground of the tire cambered by ``camber`` [rad]
    from its first contact (the rig's :meth:`~tire_core.rig.context.Rig.press_curve`
    upright), kept per pressure and camber."""
    if camber == 0.0:
        return rig.press_curve(pressure)
    cache = rig.__dict__.setdefault("_flat_curves", {})
    key = (float(pressure), float(camber))
    if key not in cache:
        st, ground = cambered_start(rig, pressure, camber)
        tor = TireOnRim(rig.tire, rig.config.settings(pressure))
        tor.use_inflated(rig.inflated(pressure))
        tor.set_road(Flat(ground))
        # a coarse mesh's press can stall deep down (as the upright one's, which the rig
        # keeps too): the points reached are used, and a load beyond them is refused
        cache[key] = tor.press(st, rig.config.press_depth, rig.config.press_steps)
    return cache[key]


def deflection_for(rig, pressure, load, camber=0.0):
    """Rim travel [m] from first contact at which the static Fz of the tire cambered by
    ``camber`` is ``load`` [N] (interpolated on :func:`press_curve`, its rising part)."""
    if camber == 0.0:
        return rig.deflection_at(pressure, load)
    res = press_curve(rig, pressure, camber)
    d, f = res.deflection, res.force[:, 2]
    # the curve from its last point without load: the first contact of the cambered tire's
    # lowest point (RollingSetup's ground) may be outside the contact elements (on 96 x 20
    # at 2 deg the tread takes load only after 3-6 mm of travel)
    on = np.flatnonzero(f > 0)
    if on.size == 0:
        raise ModelError(f"the press-down of the tire cambered by {np.degrees(camber):g} deg carries no load")
    i0 = max(0, int(on[0]) - 1)
    d, f = d[i0:], f[i0:]
    down = np.flatnonzero(np.diff(f) <= 0)
    if down.size:
        d, f = d[:down[0] + 1], f[:down[0] + 1]
    if not (0 < load <= f[-1]):
        raise ModelError(f"load {load:g} N is outside the press-down of the tire cambered by "
                         f"{np.degrees(camber):g} deg: 0-{f[-1]:.0f} N reached ({res.message or 'converged'})")
    return float(np.interp(load, f, d))


#: load control: the static press of a point is on its target load within this share
LOAD_TOL = 0.005
#: secant corrections of the deflection at most
LOAD_ITERATIONS = 4


def _static_press(rig, pressure, camber, drop):
    """The static press of a point's RollingSetup to ``drop`` below the first contact of
    the (cambered) tire, in the load steps RollingSetup takes (at least 4, at most 2 mm
    each: :func:`~tire_core.tire_on_rim.press_steps`), as :class:`_FlatSetup` does it (and kept under the
    same key, so the setup takes it from the cache)."""
    cache = rig.__dict__.setdefault("_flat_press", {})
    steps = press_steps(drop, 4)
    key = (float(pressure), float(camber), float(drop), steps)
    if key not in cache:
        st, ground = cambered_start(rig, pressure, camber)
        tor = TireOnRim(rig.tire, rig.config.settings(pressure))
        tor.use_inflated(rig.inflated(pressure))
        tor.set_road(Flat(ground))
        cache[key] = tor.press(st, drop, steps=steps, keep_states=True)
    return cache[key]


def load_control(rig, pressure, load, camber=0.0, tol=LOAD_TOL, iterations=LOAD_ITERATIONS):
    """The deflection [m] whose static press (the one the point rolls from) carries
    ``load`` [N] within ``tol``: from the press-down curve (:func:`deflection_for`), then
    secant corrections on the press itself (the press-down curve's slope first).  Returns
    (deflection, static Fz).  On 96 x 20 at 2 deg camber the 4-step press to the curve's
    deflection carried 12 % more than the 15-step curve said; on 48 x 10 they agree to
    0.2 %."""
    d = deflection_for(rig, pressure, load, camber)
    res = press_curve(rig, pressure, camber)
    k = float(np.interp(d, res.deflection[1:], np.diff(res.force[:, 2]) / np.diff(res.deflection)))
    prev = None
    for _ in range(iterations + 1):
        pr = _static_press(rig, pressure, camber, d)
        if not pr.converged:
            raise ModelError(f"the static press to {d * 1e3:.2f} mm (camber {np.degrees(camber):g} deg) failed: "
                             f"{pr.message}")
        f = float(pr.force[-1][2])
        if abs(f - load) <= tol * load:
            return d, f
        if prev is not None and f != prev[1]:
            k = (f - prev[1]) / (d - prev[0])
        if not (np.isfinite(k) and k > 0):
            break
        prev = (d, f)
        d = d + (load - f) / k
    raise ModelError(f"load control: the static press carries {f:.0f} N at {d * 1e3:.2f} mm, not {load:g} N "
                     f"within {tol:.1%} (camber {np.degrees(camber):g} deg)")


@dataclass
class FlatPoint:
    """One steady-state point of the flat track (W axes, moments about the contact centre)."""
    sweep: str                  # "kappa", "alpha" or "gamma" (the first sweep that asked for it)
    load: float                 # target Fz [N]
    kappa: float                # slip ratio relative to free rolling
    alpha: float                # slip angle [rad] (tire_core.lateral's: > 0 heading left of the travel)
    gamma: float                # camber [rad] (> 0 the top to the right)
    deflection: float           # axle below first contact [m]
    static_fz: float            # Fz of the static press to the deflection [N]
    force: np.ndarray           # (3,) mean Fx, Fy, Fz over the last window [N]
    moment: np.ndarray          # (3,) mean Mx, My, Mz [N m]
    drift: np.ndarray           # (3,) change of Fx, Fy [N], Mz [N m] between the last two windows
    allowed: np.ndarray         # (3,) the tolerance each was judged against
    settled: bool
    distance: float             # rolled [m]
    steps: int
    wall: float                 # [s]
    cpu: float                  # [s]
    relaxation: float = float("nan")    # rolled distance to 63 % of the steady Fy (a step in alpha) [m]
    history: dict = field(default_factory=dict, repr=False)   # x [m], Fx, Fy, Fz [N], Mz [N m] per step
    error: str = ""             # why the point failed ("" when it ran; a failed point has NaN loads)

    @property
    def failed(self):
        return bool(self.error)

    def row(self):
        F, M = self.force, self.moment
        return {"sweep": self.sweep, "Fz target [N]": self.load, "kappa": self.kappa,
                "alpha [deg]": _deg(self.alpha), "gamma [deg]": _deg(self.gamma),
                "deflection [m]": self.deflection, "static Fz [N]": self.static_fz,
                "Fx [N]": F[0], "Fy [N]": F[1], "Fz [N]": F[2], "Mx [N m]": M[0], "My [N m]": M[1], "Mz [N m]": M[2],
                "drift Fx [N]": self.drift[0], "drift Fy [N]": self.drift[1], "drift Mz [N m]": self.drift[2],
                "settled": bool(self.settled), "distance [m]": self.distance, "steps": self.steps,
                "wall [s]": self.wall, "cpu [s]": self.cpu, "relaxation length [m]": self.relaxation,
                "error": self.error}


def failed_point(entry, exc, wall=0.0, cpu=0.0):
    """The record of a plan ``entry`` (sweep, load, kappa, alpha, gamma) whose run raised
    ``exc`` (an exception, or its message): NaN loads, not settled, the error kept."""
    sweep, load, k, a, g = entry[:5]
    nan3 = np.full(3, np.nan)
    msg = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
    return FlatPoint(sweep, float(load), float(k), float(a), float(g), float("nan"), float("nan"), nan3, nan3.copy(),
                     nan3.copy(), nan3.copy(), False, 0.0, 0, float(wall), float(cpu), error=msg or "failed")


def _deg(angle):
    """Degrees, rounded to 1e-9 deg (the swept values back, not 3.0000000000000004)."""
    return round(float(np.degrees(angle)), 9)


def settling(FW, MW, n, w, tol, floor_share, trail_scale=None):
    """The settling check of :func:`roll_point` on the first ``n`` samples of the wheel-frame
    loads FW, MW (n, 3), windows of ``w`` samples: the means of the last window, the
    change of Fx, Fy and Mz from the window before, what is allowed (``tol`` of each plus
    ``floor_share`` of Fz; for Mz that floor and ``tol`` of Fy at a lever of
    ``trail_scale``, default :data:`TRAIL_SCALE`), and whether all three are within it.
    Returns (F, M, drift, allowed, settled)."""
    trail_scale = TRAIL_SCALE if trail_scale is None else trail_scale
    last, prev = slice(n - w, n), slice(n - 2 * w, n - w)
    F, M = FW[last].mean(axis=0), MW[last].mean(axis=0)
    ch = np.array([F[0], F[1], M[2]])
    before = np.array([FW[prev, 0].mean(), FW[prev, 1].mean(), MW[prev, 2].mean()])
    drift = np.abs(ch - before)
    floor = floor_share * abs(F[2])
    allowed = tol * np.abs(ch) + floor
    allowed[2] = tol * abs(ch[2]) + (floor + tol * abs(ch[1])) * trail_scale
    return F, M, drift, allowed, bool(np.all(drift <= allowed))


def roll_point(setup, distance=DISTANCE, max_distance=MAX_DISTANCE, dt=2e-4, window=WINDOW, tol=TOL,
               floor_share=FLOOR_SHARE, progress=None):
    """Roll ``setup`` ``distance`` [m], then on a window at a time up to ``max_distance``
    until Fx, Fy and Mz settle (the module docstring); returns the run (all of it), the
    mean loads over the last window (W axes), the drifts, their tolerances and whether
    they settled."""
    v = float(setup.speed)
    if v <= 0:
        raise ModelError(f"the flat track rolls at a speed > 0, got {v!r} m/s")
    passing = 2.0 * np.pi * setup.unloaded_radius / setup.tire.n_around / v
    w = max(2, int(round(max(1, round(window / v / passing)) * passing / dt)))
    n_first = max(2 * w, int(round(distance / v / dt)))
    n_max = max(n_first, int(round(max_distance / v / dt)))
    runs = []
    n = 0
    while True:
        todo = n_first if n == 0 else min(w, n_max - n)
        cb = None if progress is None else (lambda f, n=n, todo=todo: progress(min(1.0, (n + f * todo) / n_first)))
        runs.append(run(setup, todo * dt, dt=dt, progress=cb))
        n += todo
        r = _join(runs)
        FW, MW = setup.wheel_loads(r.force, r.moment)
        F, M, drift, allowed, settled = settling(FW, MW, n, w, tol, floor_share)
        if settled or n >= n_max:
            return r, FW, MW, F, M, drift, allowed, settled


def _join(runs):
    if len(runs) == 1:
        return runs[0]
    cat = lambda name: np.concatenate([getattr(r, name) for r in runs])     # noqa: E731
    return RollingRun(cat("t"), cat("x"), cat("force"), cat("moment"), cat("contact"), cat("friction"),
                      cat("iterations"), sum(r.wall for r in runs), omega=cat("omega"), spin=runs[0].spin,
                      centre=cat("centre"))


def check_point(load, kappa=0.0, alpha=0.0, gamma=0.0):
    """Refuse a point the flat track does not sweep (a ModelError naming the value)."""
    for name, a in (("alpha", alpha), ("gamma", gamma)):
        if not np.isfinite(a) or abs(a) >= np.radians(30.0):
            raise ModelError(f"{name} = {a!r} rad: the flat track sweeps |{name}| < 30 deg (0.52 rad)")
    if not np.isfinite(kappa) or abs(kappa) >= 0.5:
        raise ModelError(f"kappa = {kappa!r}: the flat track sweeps |kappa| < 0.5")
    if not np.isfinite(load) or load <= 0:
        raise ModelError(f"load = {load!r} N must be > 0")


def point(rig, load, kappa=0.0, alpha=0.0, gamma=0.0, pressure=FLAT_PRESSURE, speed=FLAT_SPEED, sweep="",
          distance=DISTANCE, max_distance=MAX_DISTANCE, window=WINDOW, tol=TOL, floor_share=FLOOR_SHARE,
          progress=None, keep_history=True, deflection=None):
    """One steady-state point: the axle at the static deflection of ``load`` [N] (of the
    cambered tire), or at ``deflection`` [m] below first contact if given (the rolling
    load control of :func:`flat_track`), the rim yawed by ``alpha`` and cambered by
    ``gamma`` [rad], spun at ``kappa`` relative to free rolling, rolled until it settles
    (:func:`roll_point`)."""
    rig = as_rig(rig)
    check_point(load, kappa, alpha, gamma)
    w0, c0 = time.perf_counter(), time.process_time()
    if deflection is None:
        d, _ = load_control(rig, pressure, load, gamma)
    else:
        d = float(deflection)
        if not (np.isfinite(d) and d > 0):
            raise ModelError(f"deflection = {deflection!r} m must be finite and > 0")
    s0 = _free_slip(rig, pressure, load, speed)
    spin = (1.0 + s0) * (1.0 + kappa) - 1.0
    setup = _FlatSetup(rig, pressure, d, speed, spin, settings=rig.config.settings(pressure), slip_angle=alpha,
                       camber=gamma)
    dt = rig.config.dt
    r, FW, MW, F, M, drift, allowed, settled = roll_point(setup, distance, max_distance, dt, window, tol,
                                                          floor_share, progress)
    rolled = r.x - setup.centre0[0]
    sigma = float("nan")
    if alpha != 0.0 and F[1] != 0.0:
        sigma = rise_distance(rolled, FW[:, 1], F[1])
    hist = {}
    if keep_history:
        hist = {"x [m]": rolled, "Fx [N]": FW[:, 0], "Fy [N]": FW[:, 1], "Fz [N]": FW[:, 2], "Mz [N m]": MW[:, 2]}
    return FlatPoint(sweep, float(load), float(kappa), float(alpha), float(gamma), d, float(setup.static_force[2]),
                     F, M, drift, allowed, settled, float(rolled[-1]), len(r.t), time.perf_counter() - w0,
                     time.process_time() - c0, sigma, hist)


@dataclass
class Characteristic:
    """The characteristic numbers at one load (tire_core.lateral's conventions)."""
    load: float                 # target Fz [N]
    fz: float                   # measured Fz at the free-rolling point [N]
    kx: float = float("nan")    # dFx/dkappa at kappa = 0 [N]
    ky: float = float("nan")    # dFy/dalpha at alpha = 0 [N/rad] (> 0)
    trail: float = float("nan")   # -dMz/dFy at the smallest |alpha| [m]
    camber_stiffness: float = float("nan")   # dFy/dgamma at gamma = 0 [N/rad] (< 0)
    relaxation: float = float("nan")          # lateral relaxation length at the smallest alpha > 0 [m]
    patch_length: float = float("nan")        # static contact patch length 2a [m]

    def to_dict(self):
        f = self.fz
        return {"Fz target [N]": self.load, "Fz measured [N]": f, "Kx [N per unit slip]": self.kx, "Kx/Fz": self.kx / f,
                "Ky [N/rad]": self.ky, "Ky/Fz [1/rad]": self.ky / f, "pneumatic trail [m]": self.trail,
                "camber stiffness dFy/dgamma [N/rad]": self.camber_stiffness,
                "camber stiffness / Fz [1/rad]": self.camber_stiffness / f,
                "lateral relaxation length [m]": self.relaxation, "patch length 2a [m]": self.patch_length}


@dataclass
class FlatTrackResult:
    pressure: float
    speed: float
    loads: list
    points: list                # FlatPoint, in the order run
    characteristic: list        # Characteristic per load
    unloaded_radius: float
    mesh: tuple
    dt: float
    settings: dict = field(default_factory=dict)
    tire: dict = field(default_factory=dict)        # the tire (Rig.describe) and its dimensions for the .tir
    runner: dict = field(default_factory=dict)      # how the points ran: workers, scheduler, dashboard, CPU

    @property
    def settled(self):
        return all(p.settled for p in self.points)

    @property
    def failed(self):
        """The points whose run failed (their error recorded)."""
        return [p for p in self.points if p.failed]

    def sweep(self, name, load=None):
        """The points of sweep ``name`` (at ``load``), with the shared free-rolling point,
        sorted by the swept variable.  "combined": every point at gamma = 0 whose alpha
        has a point with kappa != 0 (so each alpha's pure point too), sorted by load,
        alpha and kappa."""
        if name == "combined":
            at = [p for p in self.points if (load is None or p.load == load) and p.gamma == 0.0]
            alphas = {(p.load, p.alpha) for p in at if p.alpha != 0.0 and p.kappa != 0.0}
            return sorted((p for p in at if (p.load, p.alpha) in alphas), key=lambda p: (p.load, p.alpha, p.kappa))
        key = {"kappa": "kappa", "alpha": "alpha", "gamma": "gamma"}[name]
        others = [k for k in ("kappa", "alpha", "gamma") if k != key]
        pts = [p for p in self.points if (load is None or p.load == load) and
               all(getattr(p, o) == 0.0 for o in others)]
        return sorted(pts, key=lambda p: (p.load, getattr(p, key)))

    def to_dict(self):
        return {"pressure [Pa]": self.pressure, "speed [m/s]": self.speed, "loads [N]": list(self.loads),
                "unloaded radius [m]": self.unloaded_radius, "mesh [around x across]": list(self.mesh),
                "rolling time step [s]": self.dt, "settings": self.settings, "all settled": self.settled,
                "tire": self.tire, "runner": self.runner, "failed points": len(self.failed),
                "conventions": "tire_core.lateral: ISO 8855 W axes, moments about the contact centre; alpha > 0 "
                               "the heading left of the travel (Ky > 0; ISO 8855's slip angle is -alpha), gamma > 0 "
                               "the top to the right, kappa > 0 driving (relative to free rolling)",
                "characteristic": [c.to_dict() for c in self.characteristic],
                "points": [p.row() for p in self.points]}

    def curves(self):
        out = {}
        for name in SWEEPS:
            pts = self.sweep(name)
            if len(pts) > 1:
                rows = [p.row() for p in pts]
                out[f"flat_track_{name}"] = {k: [r[k] for r in rows] for k in rows[0]}
        step = [p for p in self.points if p.alpha > 0 and p.history and p.kappa == 0 and p.gamma == 0]
        if step:
            p = min(step, key=lambda p: (abs(p.load - self.nominal), p.alpha))
            out["flat_track_alpha_step"] = dict(p.history)
        return out

    @property
    def nominal(self):
        return float(min(self.loads, key=lambda f: abs(f - NOMINAL_LOAD)))


def tire_info(rig, pressure, nominal):
    """The tire (:meth:`Rig.describe <tire_core.rig.context.Rig.describe>`) and what a
    .tir file's [DIMENSION], [VERTICAL] and [INERTIA] take: the unloaded radius at
    ``pressure``, the nominal section width and aspect ratio, the rim radius and width
    (the beads' axial spread), the vertical stiffness (secant over +-20 % about the
    ``nominal`` load on the static press-down), the mass."""
    from .static_tests import stiffness_between
    t = rig.tire
    size = t.definition.size
    res = rig.press_curve(pressure)
    kz, _ = stiffness_between(res.deflection, res.force[:, 2], 0.8 * nominal, 1.2 * nominal)
    bead = t.model.X0[t.bead]
    out = dict(rig.describe())
    out.update({"unloaded radius [m]": float(rig.on_rim(pressure).unloaded_radius), "width [m]": float(size.width),
                "aspect ratio": float(size.aspect), "rim radius [m]": float(size.rim_radius),
                "rim width [m]": float(np.ptp(bead[:, 1])), "vertical stiffness [N/m]": float(kz),
                "vertical stiffness load range [N]": [0.8 * nominal, 1.2 * nominal]})
    return out


def _slope(x, y, within):
    """Least-squares slope of y(x) over |x| <= ``within``, or over the smallest nonzero
    |x| and 0 where no other point is that near."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    nonzero = np.abs(x[x != 0])
    if nonzero.size:
        within = max(within, 1.0001 * nonzero.min())
    use = np.abs(x) <= within
    if use.sum() < 2:
        return float("nan")
    return float(np.polyfit(x[use], y[use], 1)[0])


def characteristic(result, rig=None):
    """The characteristic numbers per load from the points of ``result``."""
    out = []
    for load in result.loads:
        at = [p for p in result.points if p.load == load and not p.failed]
        free = [p for p in at if p.kappa == 0 and p.alpha == 0 and p.gamma == 0]
        fz = free[0].force[2] if free else (float(np.mean([p.force[2] for p in at])) if at else float("nan"))
        c = Characteristic(float(load), float(fz))
        ran = lambda pts: [p for p in pts if not p.failed]      # noqa: E731
        kp = ran(result.sweep("kappa", load))
        c.kx = _slope([p.kappa for p in kp], [p.force[0] for p in kp], KX_RANGE)
        ap = ran(result.sweep("alpha", load))
        c.ky = _slope([p.alpha for p in ap], [p.force[1] for p in ap], KY_RANGE)
        small = [p for p in ap if p.alpha != 0]
        if small:
            amin = min(abs(p.alpha) for p in small)
            pair = [p for p in small if abs(p.alpha) == amin]
            # -dMz/dFy between the +-alpha pair (the offsets cancel), or -Mz/Fy of one point
            fy = np.array([p.force[1] for p in pair])
            hi, lo = pair[int(np.argmax(fy))], pair[int(np.argmin(fy))]
            if hi is not lo:
                c.trail = float(-(hi.moment[2] - lo.moment[2]) / (hi.force[1] - lo.force[1]))
            else:
                c.trail = float(-hi.moment[2] / hi.force[1])
            pos = [p for p in small if p.alpha > 0 and np.isfinite(p.relaxation)]
            if pos:
                c.relaxation = min(pos, key=lambda p: p.alpha).relaxation
        gp = ran(result.sweep("gamma", load))
        c.camber_stiffness = _slope([p.gamma for p in gp], [p.force[1] for p in gp], CAMBER_RANGE)
        out.append(c)
    return out


def plan(loads=LOADS, kappas=KAPPAS, alphas_deg=ALPHAS_DEG, gammas_deg=GAMMAS_DEG, combined_alphas_deg=(),
         combined_kappas=None):
    """The points of a flat-track run in the order they are run: at each load the kappa
    sweep (alpha = gamma = 0), the alpha sweep (kappa = gamma = 0), the gamma sweep (kappa =
    alpha = 0), and the combined slip: each of ``combined_kappas`` (default ``kappas``) at
    each of ``combined_alphas_deg`` (gamma = 0).  Each point once, as ``(sweep, load [N],
    kappa, alpha [rad], gamma [rad])``, ``sweep`` the first sweep that asked for it
    ("combined" for kappa != 0 at alpha != 0).  Every point is checked first
    (:func:`check_point`), so a bad value fails before anything runs."""
    loads = [float(f) for f in loads]
    if not loads:
        raise ModelError("the flat track needs at least one load")
    combined_kappas = kappas if combined_kappas is None else combined_kappas
    for name, vals in (("kappas", kappas), ("alphas_deg", alphas_deg), ("gammas_deg", gammas_deg),
                       ("combined_alphas_deg", combined_alphas_deg), ("combined_kappas", combined_kappas)):
        if any(not np.isfinite(v) for v in vals):
            raise ModelError(f"{name} {list(vals)} must be finite")
    rad = lambda v: float(np.radians(v))        # noqa: E731
    out, seen = [], set()
    for load in loads:
        groups = (("kappa", [(float(v), 0.0, 0.0) for v in kappas]),
                  ("alpha", [(0.0, rad(v), 0.0) for v in alphas_deg]),
                  ("gamma", [(0.0, 0.0, rad(v)) for v in gammas_deg]),
                  ("combined", [(float(k), rad(a), 0.0) for a in combined_alphas_deg for k in combined_kappas]))
        for sweep, values in groups:
            for k, a, g in values:
                key = (load, k, a, g)
                if key in seen:
                    continue
                seen.add(key)
                check_point(load, k, a, g)
                label = sweep
                if sweep == "combined" and not (k != 0 and a != 0):
                    label = "alpha" if a != 0 else "kappa"
                out.append((label, load, k, a, g))
    return out


def run_entry(rig, entry, options, progress=None):
    """The plan ``entry`` (:func:`plan`) run by :func:`point` with the keyword ``options``;
    a point that raises is recorded (:func:`failed_point`: NaN loads, not settled, the
    error kept), not raised: the points are independent runs, and one that fails (a load
    the press-down cannot carry, a Newton failure) does not take the sweep down."""
    sweep, load, k, a, g = entry[:5]
    extra = {"deflection": entry[5]} if len(entry) > 5 and entry[5] is not None else {}
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        return point(rig, load, k, a, g, sweep=sweep, progress=progress, **options, **extra)
    except Exception as exc:        # noqa: BLE001 (any failure of one point is that point's record)
        return failed_point(entry, exc, time.perf_counter() - w0, time.process_time() - c0)


def _run_stage(rig, entries, options, n, scheduler, progress, say, dashboard_address):
    """The plan ``entries`` run serially (``n`` = 1, no scheduler) or on Dask
    (:func:`tire_core.rig.parallel.run_points`): (points, how they ran)."""
    from . import parallel as P
    if n == 1 and scheduler is None:
        w0 = time.perf_counter()
        points = []
        for i, e in enumerate(entries):
            cb = None if progress is None else (lambda f, i=i: progress((i + f) / len(entries)))
            points.append(run_entry(rig, e, options, cb))
        return points, {"workers": 1, "scheduler": None, "dashboard": None, "wall [s]": time.perf_counter() - w0}
    return P.run_points(rig, entries, options, workers=n, scheduler=scheduler, progress=progress, say=say,
                        dashboard_address=dashboard_address)


def rolling_deflection(rig, pressure, load, camber, calibration):
    """The deflection [m] at which the tire rolling free (kappa = alpha = 0, cambered by
    ``camber``) carries ``load`` [N]: from the ``calibration`` point (a
    :class:`FlatPoint` rolled at the static press's deflection), one Newton step on its
    measured rolling Fz with the slope of the static press-down curve there, ``d + (load
    - Fz) / (dFz/dd)``.  None if the calibration failed or the slope is not positive."""
    c = calibration
    if c.error or not np.all(np.isfinite(c.force)) or not np.isfinite(c.deflection):
        return None
    res = press_curve(rig, pressure, camber)
    d, f = res.deflection, res.force[:, 2]
    k = float(np.interp(c.deflection, 0.5 * (d[1:] + d[:-1]), np.diff(f) / np.diff(d)))
    if not (np.isfinite(k) and k > 0):
        return None
    d1 = c.deflection + (load - float(c.force[2])) / k
    return d1 if d1 > 0 else None


#: load control of the flat track (:func:`flat_track`): "rolling", the free-rolling Fz on
#: the target (a calibration roll per load and camber first); "static", the static press's
LOAD_CONTROLS = ("rolling", "static")


def flat_track(rig, loads=LOADS, kappas=KAPPAS, alphas_deg=ALPHAS_DEG, gammas_deg=GAMMAS_DEG,
               pressure=FLAT_PRESSURE, speed=FLAT_SPEED, distance=DISTANCE, max_distance=MAX_DISTANCE,
               window=WINDOW, tol=TOL, progress=None, keep_history=True, combined_alphas_deg=(),
               combined_kappas=None, workers=None, scheduler=None, say=print, dashboard_address=":8787",
               load_control="rolling"):
    """The flat-track sweeps at each load (:func:`plan`: kappa at alpha = gamma = 0, alpha
    at kappa = gamma = 0, gamma at kappa = alpha = 0, the free-rolling point shared, and
    the combined slip kappa at ``combined_alphas_deg``), each point rolled until it
    settles (:func:`point`); ``progress(fraction)`` as the points run.  A point that fails
    is recorded with its error (:func:`run_entry`) and the sweep goes on.

    ``workers`` > 1 runs the points in parallel on a Dask LocalCluster of that many
    processes, one thread each, and ``scheduler`` ("tcp://host:8786") on an existing Dask
    cluster (:mod:`tire_core.rig.parallel`; needs the ``sweep`` extra); serially (the
    default, and ``workers`` = 1) in this process.  Each point gives the same result
    either way.  ``say`` prints the runner's messages (the dashboard's address).

    ``load_control`` "rolling" (the default) holds the free-rolling tire on the target
    load, as a flat-track machine's load control does: for each load and camber a
    calibration point (kappa = alpha = 0) rolls first at the static press's deflection,
    and every point of that load and camber then rolls at the deflection that one Newton
    step on its rolling Fz gives (:func:`rolling_deflection`; the rolling Fz at the
    static deflection was 12-17 % above the target on the calibrated tire, 48 x 10).
    Under slip the deflection is held, so Fz moves with the slip as on a machine in
    position control.  "static": every point at the static press's deflection.
    Returns a :class:`FlatTrackResult` with the characteristic numbers."""
    from . import parallel as P
    rig = as_rig(rig)
    if load_control not in LOAD_CONTROLS:
        raise ModelError(f"load_control = {load_control!r} is not one of {', '.join(LOAD_CONTROLS)}")
    entries = plan(loads, kappas, alphas_deg, gammas_deg, combined_alphas_deg, combined_kappas)
    loads = [float(f) for f in loads]
    n = P.check_runner(workers, scheduler)
    options = {"pressure": pressure, "speed": speed, "distance": distance, "max_distance": max_distance,
               "window": window, "tol": tol, "keep_history": keep_history}
    calibration = []
    total = len(entries)
    if load_control == "rolling":
        pairs = sorted({(e[1], e[4]) for e in entries})
        cal_entries = [("calibration", load, 0.0, 0.0, g) for load, g in pairs]
        total += len(cal_entries)
        cb = None if progress is None else (lambda f: progress(f * len(cal_entries) / total))
        calibration, cal_run = _run_stage(rig, cal_entries, dict(options, keep_history=False), n, scheduler, cb,
                                          say, dashboard_address)
        defl = {(c.load, c.gamma): rolling_deflection(rig, pressure, c.load, c.gamma, c) for c in calibration}
        entries = [e + (defl.get((e[1], e[4])),) for e in entries]
    start = total - len(entries)
    cb = None if progress is None else (lambda f: progress((start + f * len(entries)) / total))
    points, runner = _run_stage(rig, entries, options, n, scheduler, cb, say, dashboard_address)
    if calibration:
        runner["wall [s]"] = runner.get("wall [s]", 0.0) + cal_run.get("wall [s]", 0.0)
        runner["calibration points"] = len(calibration)
    runner["points cpu [s]"] = float(sum(p.cpu for p in points) + sum(p.cpu for p in calibration))
    tor = rig.on_rim(pressure)
    cfg = rig.config.settings(pressure)
    settings = {"friction coefficient": cfg.contact.friction.coefficient,
                "tread stiffness [N/m^3]": cfg.contact.friction.tread_stiffness,
                "friction model": cfg.contact.friction.model, "damping [s]": cfg.damping,
                "settling tolerance": tol, "settling floor [share of Fz]": FLOOR_SHARE,
                "distance before the first check [m]": distance, "largest distance [m]": max_distance,
                "averaging window [m]": window}
    settings["load control"] = load_control
    if calibration:
        settings["load control calibration"] = [
            {"Fz target [N]": c.load, "gamma [deg]": _deg(c.gamma), "static deflection [m]": c.deflection,
             "static Fz [N]": c.static_fz, "rolling Fz there [N]": float(c.force[2]), "rolling deflection [m]": defl.get((c.load, c.gamma)),
             "error": c.error} for c in calibration]
    res = FlatTrackResult(float(pressure), float(speed), loads, points, [], float(tor.unloaded_radius), rig.mesh,
                          rig.config.dt, settings, runner=runner)
    res.characteristic = characteristic(res)
    res.tire = tire_info(rig, pressure, res.nominal)
    for c in res.characteristic:
        try:
            s = _FlatSetup(rig, pressure, deflection_for(rig, pressure, c.load), speed, 0.0,
                           settings=rig.config.settings(pressure))
            c.patch_length = patch(s).length
        except ModelError:
            pass
    return res
