"""The rig's rolling measurements on the fixed axle (:mod:`tire_core.rolling`): the
longitudinal slip stiffness Kx, the rolling resistance coefficient two ways (the
zero-torque Fx and the power balance), and the response to the cleat.

The power balance of a rolling run (:class:`EnergyLedger`).  Over a midpoint step the
residual r6 = inertia + f_int - f_ext satisfies, exactly (the strains are quadratic,
the inertia term is the midpoint rule's, the pressure's force is a discrete gradient
of -p V, :mod:`tire_core.pressure`)::

    sum_nodes r6 . dq = dKE + dW_strain + dV_pressure + D_damping - W_contact

with ``D_damping >= 0`` the material damping's dissipation over the step, as the
integrator accounts it (:attr:`~tire_core.dynamics.StepInfo.dissipation`): the
Kelvin-Voigt ``beta/dt dE . C . dE`` and the viscoelastic branches'
``sum_k g_k dt/tau_k zm_k . C . zm_k`` (:mod:`tire_core.viscoelastic`), whose springs'
energy ``sum_k g_k 1/2 z_k . C . z_k`` is stored energy of the tire like the strain
energy (:meth:`~tire_core.dynamics.MidpointIntegrator.total_energy`); and W_contact the
work of the road's penalty and friction forces on the tire.  The bead rows of r6 are the rim's force on
the tire, so their work is the rim's work W_rim (with the free-spin rig's corrector,
which resets the bead velocities to the rim's spin, adding its jump of kinetic
energy); the free rows are zero to the Newton tolerance, and their work is reported as
the Newton error.  The road is fixed, so ``-W_contact`` is what the contact takes out of
the tire: the brush law's slip dissipation, the energy of the tread springs released
where points leave the road, and the change of the energy stored in the tread springs
(``1/2 kt w |u|^2``) and the normal penalty (``1/2 eps w g^2``).  In steady rolling the
stored energies do not change on average, and the rim power equals the dissipation::

    P_rim = -(F . v + M . omega) = D_damping/t + D_contact/t  (> 0),

while at zero drive torque (free spin) ``M_y`` averages to zero and ``-Fx v`` alone is
the rim power: the rolling resistance coefficient ``-Fx/Fz`` and the dissipation over
``v Fz`` must agree.
"""
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from ..rolling import RollingSetup, cleat_setup, free_rolling_slip, run
from .context import as_rig
from .static_tests import contact_grid

#: the rolling tests' load [N], speed [m/s] and pressure [Pa] (real_tires.md: Kx at 4 kN)
ROLLING_LOAD = 4000.0
ROLLING_SPEED = 10.0
ROLLING_PRESSURE = 2.5e5
#: slips of the Kx runs, relative to free rolling
KX_SLIPS = (-0.01, 0.01)
#: distance rolled in each Kx run [m]
KX_DISTANCE = 1.0
#: distance of the rolling resistance run [m] (issue 16: 0.6 m at 10 m/s gave either sign)
RR_DISTANCE = 3.0
#: share of a run at its end over which the means are taken
TAIL = 0.5
#: a run is settled when the mean of the tail's second half differs from its first
#: half's by at most this share of the quantity's scale (Fz for the forces)
SETTLED = 0.002
#: the free spin is settled when its rate drifts by at most this share over the tail (a
#: slip change of 1e-3: Kx/Fz of 10-30 turns it into 1-3 % of Fz in Fx)
SPIN_SETTLED = 1e-3
#: the cleat test's speed [km/h]
CLEAT_SPEED_KMH = 20.0
#: distance of the cleat run [m] (tire_core.cli.cleat's)
CLEAT_DISTANCE = 0.35


@dataclass
class Settling:
    """The settling of a time history over the tail of a run."""
    mean: float         # mean over the tail
    drift: float        # mean of the tail's second half less that of its first
    scale: float        # the scale the drift is judged against
    settled: bool

    def to_dict(self, unit):
        return {f"mean [{unit}]": self.mean, f"drift over the tail [{unit}]": self.drift,
                f"judged against [{unit}]": self.scale, "settled": self.settled}


def settling(y, scale, tail=TAIL, tol=SETTLED):
    """:class:`Settling` of the samples ``y`` (equal steps) over their last ``tail`` share:
    settled when the drift is at most ``tol * scale``."""
    y = np.asarray(y, float)
    n = max(2, int(round(tail * y.size)))
    t = y[-n:]
    h = n // 2
    drift = float(t[h:].mean() - t[:h].mean())
    return Settling(float(t.mean()), drift, float(scale), bool(abs(drift) <= tol * abs(scale)))


def _free_slip(rig, pressure, load, speed):
    """The free-rolling spin slip of the rig's tire (kept per pressure, load, speed)."""
    cache = rig.__dict__.setdefault("_free_slip", {})
    key = (float(pressure), float(load), float(speed))
    if key not in cache:
        d = rig.deflection_at(pressure, load)
        cache[key] = free_rolling_slip(rig.tire, speed, d, dt=rig.config.dt, settings=rig.config.settings(pressure))
    return cache[key]


# -- 5. longitudinal slip stiffness -------------------------------------------------------
@dataclass
class KxResult:
    load: float
    speed: float
    pressure: float
    deflection: float
    free_slip: float            # the spin slip of free rolling relative to speed / (R0 - d/3)
    slips: np.ndarray           # longitudinal slips kappa of the runs, relative to free rolling
    fx: np.ndarray              # mean Fx over each run's tail [N]
    fz: np.ndarray              # mean Fz over each run's tail [N]
    kx: float                   # dFx/dkappa [N]
    settling: list              # Settling of Fx per run
    settled: bool
    histories: list = field(default_factory=list)   # per run (x [m], Fx [N], Fz [N])
    distance: float = KX_DISTANCE

    def to_dict(self):
        return {"Fz target [N]": self.load, "speed [m/s]": self.speed, "pressure [Pa]": self.pressure,
                "deflection [m]": self.deflection, "free-rolling spin slip": self.free_slip,
                "distance per run [m]": self.distance, "slips kappa": self.slips.tolist(),
                "mean Fx [N]": self.fx.tolist(), "mean Fz [N]": self.fz.tolist(), "Kx [N per unit slip]": self.kx,
                "Kx/Fz": self.kx / float(np.mean(self.fz)), "settled": self.settled,
                "Fx settling": [s.to_dict("N") for s in self.settling]}

    def curves(self):
        cols = {"kappa": [], "x [m]": [], "Fx [N]": [], "Fz [N]": []}
        for k, (x, fx, fz) in zip(self.slips, self.histories):
            cols["kappa"].extend([k] * len(x))
            cols["x [m]"].extend(x.tolist())
            cols["Fx [N]"].extend(fx.tolist())
            cols["Fz [N]"].extend(fz.tolist())
        return {"kx_runs": {k: np.asarray(v) for k, v in cols.items()}}


def kx(rig, load=ROLLING_LOAD, speed=ROLLING_SPEED, pressure=ROLLING_PRESSURE, slips=KX_SLIPS,
       distance=KX_DISTANCE, progress=None):
    """Longitudinal slip stiffness Kx = dFx/dkappa at kappa = 0 [N per unit slip].

    The axle is held at the static deflection of ``load`` [N] (:meth:`Rig.deflection_at`)
    and the rim spun at the slips ``kappa`` relative to free rolling (its spin slip from
    :func:`~tire_core.rolling.free_rolling_slip`; prescribed-spin rig,
    :class:`~tire_core.rolling.RollingSetup`), each for ``distance`` [m].  Kx is the
    least-squares slope of the mean Fx over the runs' tails against kappa.  Each run's Fx
    must settle (:func:`settling`, judged against Kx |kappa|).
    """
    rig = as_rig(rig)
    slips = np.asarray(sorted(float(s) for s in slips))
    if slips.size < 2:
        raise ModelError(f"Kx needs at least two slips, got {slips.tolist()}")
    d = rig.deflection_at(pressure, load)
    s0 = _free_slip(rig, pressure, load, speed)
    settings = rig.config.settings(pressure)
    dt = rig.config.dt
    t_end = dt * max(1, int(round(distance / speed / dt)))
    fx, fz, hist, runs = [], [], [], []
    for k, kap in enumerate(slips):
        spin = (1.0 + s0) * (1.0 + kap) - 1.0
        s = RollingSetup(rig.tire, d, speed, spin, settings=settings)
        cb = None if progress is None else (lambda f, k=k: progress((k + f) / slips.size))
        r = run(s, t_end, dt=dt, progress=cb)
        runs.append(r)
        hist.append((r.x - r.x[0], r.force[:, 0], r.force[:, 2]))
        fz.append(float(r.force[len(r.t) // 2:, 2].mean()))
    fz = np.array(fz)
    means = np.array([r.force[-max(2, int(round(TAIL * len(r.t)))):, 0].mean() for r in runs])
    K = float(np.polyfit(slips, means, 1)[0])
    sett = [settling(r.force[:, 0], scale=max(abs(K * kap), 0.05 * np.mean(fz)), tol=0.05) for r, kap in
            zip(runs, slips)]
    return KxResult(float(load), float(speed), float(pressure), d, s0, slips, means, fz, K, sett,
                    all(s.settled for s in sett), hist, float(distance))


# -- 6. rolling resistance, two ways ----------------------------------------------------
class EnergyLedger:
    """The energy bookkeeping of a rolling run, step by step: a ``callback(state, info)``
    of :func:`tire_core.rolling.run` (the module docstring gives the balance).

    Per step (lists): ``t``, the rim's work on the tire ``w_rim`` (bead reactions, plus
    the free-spin corrector's jump of kinetic energy), the material damping's
    dissipation ``d_damp``, the contact's work on the tire ``w_contact`` and the Newton
    error ``w_error`` (the free rows' residual times the step), all [J]; ``substeps``,
    the integrator steps each took (more than 1 where a step was halved).  :meth:`stored`
    gives the tire's mechanical energy (kinetic, strain, -p V, the viscoelastic
    branches' springs) and the contact's stored energies at a state.

    The damping's dissipation is the integrator's own account of it,
    :attr:`~tire_core.dynamics.StepInfo.dissipation` (Kelvin-Voigt and the viscoelastic
    branches, :mod:`tire_core.viscoelastic`, exact for either law), so the ledger turns
    the integrator's ``track_dissipation`` on.  A step that :func:`~tire_core.rolling.run`
    hands to the callback may have been halved (:meth:`RollingSetup.step_to
    <tire_core.rolling.RollingSetup.step_to>`), and then its ``info`` is that of the last
    substep only: the ledger therefore records every converged integrator step itself
    (it wraps ``setup.integrator.step``) and books each substep with its own reactions,
    dissipation and contact force.
    """

    def __init__(self, setup):
        self.s = setup
        integ = setup.integrator
        integ.track_dissipation = True
        self.prev = setup.state
        self.bead = np.zeros(setup.model.n_nodes, bool)
        self.bead[setup.tire.bead] = True
        self.ground = float(setup.ground)
        self.t, self.w_rim, self.d_damp, self.w_contact, self.w_error, self.substeps = [], [], [], [], [], []
        self.marks = {}
        self._pending = []
        inner = integ.step

        def step(state, dt):
            new, info = inner(state, dt)
            if new is not None:
                self._pending.append((state, new, info))
            return new, info

        integ.step = step
        self._inner = inner

    def detach(self):
        """Stop recording the integrator's steps (restore its ``step``)."""
        self.s.integrator.step = self._inner

    def stored(self, state):
        """Energies at a state [J]: (tire: kinetic + strain + pressure potential + the
        viscoelastic branches, tread springs, normal penalty, the branches alone)."""
        s = self.s
        e_tire = s.integrator.total_energy(state)
        c = s.contact
        u_brush = 0.0
        if c.history_size and state.H is not None:
            u_brush = 0.5 * c.tread_stiffness * float(np.sum(c.cpw.reshape(-1) * np.sum(state.H ** 2, axis=1)))
        *_, g_el, w = contact_grid(s.tire, c, state.X, state.D, self.ground)
        on = g_el < 0
        u_pen = 0.5 * c.penalty * float(np.sum(w[on] * g_el[on] ** 2))
        return e_tire, u_brush, u_pen, s.integrator.branch_energy(state)

    def mark(self, name, state):
        """Keep the stored energies at ``state`` under ``name`` (a window's ends)."""
        self.marks[name] = (float(state.t),) + self.stored(state)

    def _work(self, a, b, r6):
        dX, dD = b.X - a.X, b.D - a.D
        work = np.sum(r6[:, :3] * dX, axis=1) + np.sum(r6[:, 3:] * dD, axis=1)
        fc = self.s.contact.force_step(self.s.model, a.X, a.D, b.X, b.D, 1.0, b.t - a.t, H0=a.H)
        return float(work[self.bead].sum()), float(work[~self.bead].sum()), \
            float(np.sum(fc[:, :3] * dX) + np.sum(fc[:, 3:] * dD))

    def __call__(self, st, info):
        p = self.prev
        subs, self._pending = self._pending, []
        if not subs or subs[-1][1] is not st:       # not recorded (the step was not the integrator's)
            subs = [(p, st, info)]
        w_rim = w_err = w_c = d_damp = 0.0
        for a, b, inf in subs:
            wr, we, wc = self._work(a, b, inf.reaction)
            w_rim += wr
            w_err += we
            w_c += wc
            d_damp += float(inf.dissipation)
        # the free-spin corrector sets the bead velocities to the rim's spin after the
        # (last sub)step: its jump of kinetic energy is the rim's work too
        a = subs[-1][0]
        h = st.t - a.t
        bd = self.bead
        V_pre, W_pre = st.V.copy(), st.W.copy()
        V_pre[bd] = 2.0 * (st.X[bd] - a.X[bd]) / h - a.V[bd]
        W_pre[bd] = 2.0 * (st.D[bd] - a.D[bd]) / h - a.W[bd]
        mass = self.s.mass
        w_rim += mass.kinetic_energy(st.V, st.W) - mass.kinetic_energy(V_pre, W_pre)
        self.t.append(float(st.t))
        self.w_rim.append(w_rim)
        self.d_damp.append(d_damp)
        self.w_contact.append(w_c)
        self.w_error.append(w_err)
        self.substeps.append(len(subs))
        self.prev = st


@dataclass
class RollingResistanceResult:
    load: float
    speed: float
    pressure: float
    deflection: float
    distance: float
    window: tuple                   # (t0, t1) [s] of the averaging window (the run's tail)
    fx: float                       # mean Fx over the window [N]
    fz: float                       # mean Fz [N]
    my: float                       # mean My [N m]
    rrc_force: float                # -Fx/Fz
    rrc_power: float                # (D_damping + D_contact) / (v Fz t)
    p_rim: float                    # mean -(F.v + M.omega) from the recorded rim loads [W]
    p_rim_fx: float                 # mean -Fx v [W]
    w_rim: float                    # the rim's work on the tire over the window (reactions) [J]
    d_damping: float                # material damping (Kelvin-Voigt and viscoelastic branches) [J]
    d_contact: float                # -W_contact less the change of the contact's stored energy [J]
    stored_change: float            # change of the tire's mechanical energy over the window [J]
                                    # (with the viscoelastic branches' springs)
    contact_stored_change: float    # change of the tread springs' and the penalty's energy [J]
    newton_error: float             # work of the free rows' residual over the window [J]
    closure: float                  # w_rim + newton_error - (stored + d_damping + d_contact + contact stored) [J]
    fx_settling: Settling = None
    omega_settling: Settling = None
    settled: bool = False
    history: dict = field(default_factory=dict)
    branch_change: float = 0.0      # change of the viscoelastic branches' stored energy (in stored_change) [J]
    damping_law: dict = field(default_factory=dict)   # the material damping of the run
    swing: dict = field(default_factory=dict)         # Fx, Fz, My over the window: peak to peak and RMS about the mean
    halved_steps: int = 0           # steps of the window that the integrator halved
    fz_settling: Settling = None    # Fz's drift over the tail (reported; not part of ``settled``)

    @property
    def agreement(self):
        """|rrc_force - rrc_power| / |rrc_power|."""
        return abs(self.rrc_force - self.rrc_power) / abs(self.rrc_power)

    def to_dict(self):
        T = self.window[1] - self.window[0]
        return {"Fz target [N]": self.load, "speed [m/s]": self.speed, "pressure [Pa]": self.pressure,
                "deflection [m]": self.deflection, "distance [m]": self.distance,
                "rig": "free spin on the bearing, zero drive torque", "window [s]": list(self.window),
                "mean Fx [N]": self.fx, "mean Fz [N]": self.fz, "mean My [N m]": self.my,
                "rolling resistance -Fx/Fz": self.rrc_force,
                "rolling resistance (damping + contact dissipation)/(v Fz)": self.rrc_power,
                "agreement |force - power| / power": self.agreement,
                "damping dissipation [W]": self.d_damping / T, "contact dissipation [W]": self.d_contact / T,
                "rim power -(F.v + M.omega) [W]": self.p_rim, "rim power -Fx v [W]": self.p_rim_fx,
                "rim work on the tire (bead reactions) [J]": self.w_rim,
                "material damping": self.damping_law,
                "change of the tire's energy [J]": self.stored_change,
                "of which the viscoelastic branches' springs [J]": self.branch_change,
                "change of the contact's stored energy [J]": self.contact_stored_change,
                "Newton error work [J]": self.newton_error, "balance closure [J]": self.closure,
                "halved steps in the window": self.halved_steps,
                "swing over the window (peak to peak, RMS about the mean)": self.swing,
                "Fx settling": self.fx_settling.to_dict("N"), "spin settling": self.omega_settling.to_dict("rad/s"),
                "Fz settling (not part of settled)": None if self.fz_settling is None else self.fz_settling.to_dict("N"),
                "settled": self.settled}

    def curves(self):
        return {"rolling_resistance_run": self.history}


def rolling_resistance(rig, load=ROLLING_LOAD, speed=ROLLING_SPEED, pressure=ROLLING_PRESSURE, distance=RR_DISTANCE,
                       tail=TAIL, progress=None):
    """The rolling resistance coefficient at ``load`` [N], ``speed`` [m/s] and ``pressure``
    [Pa], two ways that must agree: ``-Fx/Fz`` at zero rim torque, and the dissipation
    (damping and contact) over ``v Fz`` (the module docstring).

    The wheel spins free on its bearing (:class:`~tire_core.rolling.RollingSetup`
    ``spin="free"``, zero drive torque), started at free rolling
    (:func:`~tire_core.rolling.free_rolling_slip`), the axle at the static deflection of
    ``load``, for ``distance`` [m]; the means are over the last ``tail`` share.  Settled
    when Fx drifts by at most :data:`SETTLED` Fz and the spin by at most
    :data:`SPIN_SETTLED` of itself.
    """
    rig = as_rig(rig)
    d = rig.deflection_at(pressure, load)
    s0 = _free_slip(rig, pressure, load, speed)
    setup = RollingSetup(rig.tire, d, speed, s0, settings=rig.config.settings(pressure), spin="free", drive_torque=0.0)
    dt = rig.config.dt
    n = max(4, int(round(distance / speed / dt)))
    n0 = n - max(2, int(round(tail * n)))
    ledger = EnergyLedger(setup)
    count = [0]

    def callback(st, info):
        ledger(st, info)
        count[0] += 1
        if count[0] == n0:
            ledger.mark("start", st)

    if n0 == 0:
        ledger.mark("start", setup.state)
    try:
        r = run(setup, n * dt, dt=dt, callback=callback, progress=progress)
    finally:
        ledger.detach()
    ledger.mark("end", setup.state)
    w = slice(n0, n)
    t0, e0, ub0, up0, zb0 = ledger.marks["start"]
    t1, e1, ub1, up1, zb1 = ledger.marks["end"]
    F, M = r.force[w], r.moment[w]
    fx, fz, my = float(F[:, 0].mean()), float(F[:, 2].mean()), float(M[:, 1].mean())
    om = r.omega[w]
    om_start = np.r_[setup.omega if n == 0 else r.omega[0], r.omega[:-1]]     # the spin at each step's start
    om_mid = 0.5 * (r.omega + om_start)[w]
    p_rim = float(np.mean(-(F[:, 0] * speed + M[:, 1] * om_mid)))
    w_rim = float(np.sum(ledger.w_rim[n0:]))
    dd = float(np.sum(ledger.d_damp[n0:]))
    wc = float(np.sum(ledger.w_contact[n0:]))
    werr = float(np.sum(ledger.w_error[n0:]))
    dstore_c = (ub1 + up1) - (ub0 + up0)
    dc = -wc - dstore_c
    T = t1 - t0
    closure = w_rim + werr - ((e1 - e0) + dd + dc + dstore_c)
    rrc_force = -fx / fz
    rrc_power = (dd + dc) / (speed * fz * T)
    fs = settling(r.force[:, 0], scale=fz, tail=tail)
    ws = settling(r.omega, scale=float(np.mean(om)), tail=tail, tol=SPIN_SETTLED)
    hist = {"t [s]": r.t, "x [m]": r.x - r.x[0], "Fx [N]": r.force[:, 0], "Fz [N]": r.force[:, 2],
            "My [N m]": r.moment[:, 1], "omega [rad/s]": r.omega,
            "damping dissipation [W]": np.array(ledger.d_damp) / dt,
            "contact power on the tire [W]": np.array(ledger.w_contact) / dt,
            "rim power on the tire [W]": np.array(ledger.w_rim) / dt}
    return RollingResistanceResult(float(load), float(speed), float(pressure), d, float(distance), (t0, t1), fx, fz,
                                   my, rrc_force, rrc_power, p_rim, float(np.mean(-F[:, 0] * speed)), w_rim, dd, dc,
                                   e1 - e0, dstore_c, werr, closure, fs, ws, fs.settled and ws.settled, hist,
                                   zb1 - zb0, damping_law(setup.config), _swing(F, M),
                                   int(np.sum(np.asarray(ledger.substeps[n0:]) > 1)),
                                   settling(r.force[:, 2], scale=fz, tail=tail))


def damping_law(settings):
    """The material damping of ``settings`` (for the JSON): Kelvin-Voigt's time and the
    viscoelastic law's loss factor, band and branches."""
    v = settings.viscoelastic
    out = {"Kelvin-Voigt damping time [s]": float(settings.damping),
           "viscoelastic loss factor": float(v.loss_factor)}
    p = v.prony()
    if p is not None:
        out.update({"viscoelastic band [Hz]": [float(v.band_low), float(v.band_high)],
                    "viscoelastic branches": p.size, "branch moduli (share of the section stiffness)": list(p.moduli),
                    "branch relaxation times [s]": list(p.times),
                    "dynamic stiffening at the band's top": float(p.storage_ratio(v.band_high))})
    return out


def _swing(F, M):
    """Peak to peak and RMS about the mean of Fx, Fz [N] and My [N m] over a window."""
    out = {}
    for name, y in (("Fx [N]", F[:, 0]), ("Fz [N]", F[:, 2]), ("My [N m]", M[:, 1])):
        out[name] = {"peak to peak": float(np.ptp(y)), "RMS": float(np.std(y))}
    return out


# -- 7. cleat ------------------------------------------------------------------------------
@dataclass
class CleatResult:
    speed: float                    # [m/s]
    load: float
    pressure: float
    deflection: float
    spin: str
    cleat_x: float                  # cleat centre ahead of the axle's start [m]
    static_fz: float                # Fz of the static press-down before the run [N]
    fz_max: float
    fz_min: float
    fx_max: float
    fx_min: float
    x_fz_max: float                 # axle travel at the peak Fz [m]
    history: dict = field(default_factory=dict)

    def to_dict(self):
        return {"speed [m/s]": self.speed, "speed [km/h]": self.speed * 3.6, "Fz target [N]": self.load,
                "pressure [Pa]": self.pressure, "deflection [m]": self.deflection, "rig": self.spin,
                "cleat": "10 x 20 mm (height x width), rounded flanks", "cleat centre ahead of the start [m]": self.cleat_x,
                "static Fz [N]": self.static_fz, "peak Fz [N]": self.fz_max, "lowest Fz [N]": self.fz_min,
                "Fz range [N]": self.fz_max - self.fz_min, "peak Fx [N]": self.fx_max, "lowest Fx [N]": self.fx_min,
                "Fx range [N]": self.fx_max - self.fx_min, "axle travel at peak Fz [m]": self.x_fz_max}

    def curves(self):
        return {"cleat": self.history}


def cleat(rig, speed_kmh=CLEAT_SPEED_KMH, load=ROLLING_LOAD, pressure=ROLLING_PRESSURE, distance=CLEAT_DISTANCE,
          spin="free", progress=None):
    """The fixed-axle cleat test (:func:`~tire_core.rolling.cleat_setup`): the 10 x 20 mm
    cleat at ``speed_kmh``, the axle at the static deflection of ``load`` [N], the wheel
    started at free rolling (``spin="free"``: on its bearing, as on a drum; "prescribed":
    the spin held), over ``distance`` [m] of axle travel."""
    rig = as_rig(rig)
    v = float(speed_kmh) / 3.6
    d = rig.deflection_at(pressure, load)
    s0 = _free_slip(rig, pressure, load, v)
    s = cleat_setup(rig.tire, v, d, slip=s0, settings=rig.config.settings(pressure), spin=spin)
    dt = rig.config.dt
    r = run(s, dt * max(1, int(round(distance / v / dt))), dt=dt, progress=progress)
    x = r.x - r.x[0]
    fz0 = float(s.static_force[2])
    k = int(np.argmax(r.force[:, 2]))
    hist = {"t [s]": r.t, "x [m]": x, "Fx [N]": r.force[:, 0], "Fz [N]": r.force[:, 2], "My [N m]": r.moment[:, 1],
            "omega [rad/s]": r.omega}
    return CleatResult(v, float(load), float(pressure), d, spin, float(s.cleat_x), fz0, float(r.force[:, 2].max()),
                       float(r.force[:, 2].min()), float(r.force[:, 0].max()), float(r.force[:, 0].min()), float(x[k]),
                       hist)
