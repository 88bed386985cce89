"""The fit of the MF 6.1 pure-slip coefficients to steady-state sweeps, with
``scipy.optimize.least_squares`` (trust-region reflective, bounded).

Data (:class:`SlipData`): the longitudinal points (kappa, Fz, gamma, Fx) and the
cornering and camber points (alpha, Fz, gamma, Fy, Mz), alpha in the ISO convention of
MF-Tyre (:func:`from_flat_track` converts the flat track's, ``alpha_ISO = -alpha``).  The
loads are the measured Fz of each point.

Three fits, one per channel, each on the residuals ``(model - data) / peak`` with the
peak ``max |data|`` of the channel at that load (so every load weighs alike and the
residuals read as shares of the peak):

1. Fx0: PCX1, PDX1, PEX1, PEX4, PKX1, PHX1, PVX1; with 2 loads or more PDX2, PEX2, PKX2,
   PHX2, PVX2; with 3 or more PKX3;
2. Fy0: PCY1, PDY1, PEY1, PKY1, PHY1, PVY1; with 2 loads PDY2, PEY2, PKY2, PHY2, PVY2;
   with 3 PKY4 (else 2, MF 5.2's value); with camber points PKY6 (and PKY7 with 2 loads);
3. Mz0 (on the fitted Fy0): QBZ1, QCZ1, QDZ1, QEZ1, QHZ1, QDZ6; with 2 loads QBZ2, QDZ2,
   QEZ2, QHZ2, QDZ7; with camber points QDZ8 (and QDZ9), with two cambers or more QDZ10
   (and QDZ11: the residual moment's |gamma| gamma term, 4.E47).

A channel with few points fits at most (points - 2) of its candidates, chosen in the
order of :data:`PRIORITY` (the slip stiffness, the peak, the shape, the load dependence
of the stiffness and the peak, then the shifts and the rest); the fit says which
(``MFFit.fitted``).

4. with combined-slip points (kappa at a fixed alpha), on the fitted pure slip: the
   weighting Gxa of Fx (RBX1, RCX1, RBX2, REX1; RHX1 with slip angles of both signs) and
   Gyk of Fy (RBY1, RCY1, RBY2, REY1, RHY1; RBY3 with both signs) with the kappa-induced
   side force's size RVY1 (4.E66-4.E67; RVY5 1.9 and RVY6 10 held, the TNO sample file's),
   with more than one load also RVY2 and RHY2, 4.E50-4.E67; then
   the lever of Fx in Mz, SSZ1-2 (4.E76), Mz at the equivalent slip angles (4.E71-4.E78).

Not fitted (0): the camber terms that need cornering and camber together (PDY3, PEY3-5,
PKY3, PKY5, PVY3-4, QBZ5-6, QDZ3-4, QEZ3-5, QHZ3-4), PDX3, PEX3, QBZ3, QBZ9-10
(with Br = 0 the residual moment is Dr, constant in alpha: the default tire's is
about zero), the pressure terms (one pressure: INFLPRES = NOMPRES); of combined slip
RBX3, REX2, RBY4, REY2, RVY3-4 (camber, and the fall with alpha, which needs more than
one slip angle) and the camber terms SSZ3-4.
At alpha = 0 the camber thrust of MF 6.1 is ``Kyg0 gamma`` to first order whatever
PVY3 is (4.E27-4.E29), so PVY3 is left at 0 and PKY6 carries it.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from . import equations as E

#: (initial value or None for an estimate from the data, lower, upper) of each fitted coefficient
BOUNDS = {
    "PCX1": (1.6, 1.0, 2.5), "PDX1": (None, 0.2, 3.0), "PEX1": (0.0, -20.0, 1.0), "PEX4": (0.0, -1.0, 1.0),
    "PKX1": (None, 0.5, 300.0), "PHX1": (0.0, -0.05, 0.05), "PVX1": (0.0, -0.3, 0.3), "PDX2": (0.0, -1.0, 1.0),
    "PEX2": (0.0, -20.0, 20.0), "PKX2": (0.0, -100.0, 100.0), "PHX2": (0.0, -0.05, 0.05), "PVX2": (0.0, -0.3, 0.3),
    "PKX3": (0.0, -5.0, 5.0),
    "PCY1": (1.3, 1.0, 2.5), "PDY1": (None, 0.2, 3.0), "PEY1": (0.0, -20.0, 1.0), "PKY1": (None, -300.0, -0.05),
    "PHY1": (0.0, -0.05, 0.05), "PVY1": (0.0, -0.3, 0.3), "PDY2": (0.0, -1.0, 1.0), "PEY2": (0.0, -20.0, 20.0),
    "PKY2": (1.5, 0.2, 20.0), "PHY2": (0.0, -0.05, 0.05), "PVY2": (0.0, -0.3, 0.3), "PKY4": (2.0, 1.0, 3.0),
    "PKY6": (None, -50.0, 50.0), "PKY7": (0.0, -50.0, 50.0),
    "QBZ1": (10.0, 0.5, 60.0), "QCZ1": (1.2, 0.5, 2.5), "QDZ1": (None, 1e-4, 0.5), "QEZ1": (0.0, -20.0, 1.0),
    "QHZ1": (0.0, -0.05, 0.05), "QDZ6": (0.0, -0.1, 0.1), "QBZ2": (0.0, -40.0, 40.0), "QDZ2": (0.0, -0.5, 0.5),
    "QEZ2": (0.0, -20.0, 20.0), "QHZ2": (0.0, -0.05, 0.05), "QDZ7": (0.0, -0.1, 0.1),
    "QDZ8": (0.0, -5.0, 5.0), "QDZ9": (0.0, -5.0, 5.0), "QDZ10": (0.0, -20.0, 20.0), "QDZ11": (0.0, -20.0, 20.0),
    # combined slip (4.E50-4.E65), started at the TNO 205/60 R15 sample file's magnitudes (RBX1 13, RBX2 9.7,
    # RCX1 1.0, RBY1 10.6, RBY2 7.9, RCY1 1.05; the file real_tires.md names as a source)
    "RBX1": (13.0, 0.0, 100.0), "RBX2": (9.7, -50.0, 50.0), "RCX1": (1.0, 0.3, 2.0), "REX1": (0.0, -10.0, 1.0),
    "RHX1": (0.0, -0.05, 0.05),
    "RBY1": (10.6, 0.0, 100.0), "RBY2": (7.9, -50.0, 50.0), "RBY3": (0.0, -0.2, 0.2), "RCY1": (1.05, 0.3, 2.0),
    "REY1": (0.0, -10.0, 1.0), "RHY1": (0.0, -0.05, 0.05), "RHY2": (0.0, -0.05, 0.05),
    # the kappa-induced side force (4.E66-4.E67): its size and load dependence fitted, its
    # shape in kappa held at the sample file's RVY5 1.9, RVY6 10 (fitting them from four
    # slips would take the shape of the round-off); RVY4 (its fall with alpha) needs
    # more than one slip angle and stays 0
    "RVY1": (0.0, -0.5, 0.5), "RVY2": (0.0, -0.5, 0.5), "RVY5": (1.9, 1.9, 1.9), "RVY6": (10.0, 10.0, 10.0),
    "SSZ1": (0.0, -0.2, 0.2), "SSZ2": (0.0, -0.5, 0.5),
}


#: the combined-slip coefficients the fit can take (absent, i.e. 0, without combined-slip points)
COMBINED = ("RBX1", "RBX2", "RCX1", "REX1", "RHX1", "RBY1", "RBY2", "RBY3", "RCY1", "REY1", "RHY1", "RHY2", "RVY1",
            "RVY2", "RVY5", "RVY6", "SSZ1", "SSZ2")


@dataclass
class SlipData:
    """Steady-state points for the fit (SI units, the ISO convention of MF-Tyre)."""
    kappa: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fz_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gamma_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fx: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros(0))      # alpha_ISO [rad]
    fz_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gamma_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    load_x: np.ndarray = field(default_factory=lambda: np.zeros(0))      # target load of each point (its group) [N]
    load_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # combined slip: kappa != 0 at alpha != 0 (Fx, Fy and Mz of each point)
    kappa_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha_c: np.ndarray = field(default_factory=lambda: np.zeros(0))    # alpha_ISO [rad]
    fz_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gamma_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fx_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fy_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mz_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    load_c: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self):
        for k in self.__dataclass_fields__:
            setattr(self, k, np.asarray(getattr(self, k), float))
        if self.load_x.size != self.kappa.size:
            self.load_x = self.fz_x.copy()
        if self.load_y.size != self.alpha.size:
            self.load_y = self.fz_y.copy()
        if self.load_c.size != self.kappa_c.size:
            self.load_c = self.fz_c.copy()
        if self.gamma_c.size != self.kappa_c.size:
            self.gamma_c = np.zeros(self.kappa_c.size)
        for name, cols in (("longitudinal", ("kappa", "fz_x", "gamma_x", "fx")),
                           ("lateral", ("alpha", "fz_y", "gamma_y", "fy", "mz")),
                           ("combined", ("kappa_c", "alpha_c", "fz_c", "gamma_c", "fx_c", "fy_c", "mz_c"))):
            n = {getattr(self, c).size for c in cols}
            if len(n) != 1:
                raise E.MFError(f"the {name} columns {cols} differ in length: {[getattr(self, c).size for c in cols]}")
            for c in cols:
                if not np.all(np.isfinite(getattr(self, c))):
                    raise E.MFError(f"the {name} column {c} has values that are not finite")
        if np.any(self.fz_x <= 0) or np.any(self.fz_y <= 0) or np.any(self.fz_c <= 0):
            raise E.MFError("every point needs a load Fz > 0")


def from_flat_track(rows, settled_only=True):
    """SlipData from the flat track's point rows (:meth:`FlatPoint.row
    <tire_core.rig.flattrack.FlatPoint.row>`, or the ``points`` of its JSON): the kappa
    sweep's points (alpha = 0) for Fx, the alpha and gamma sweeps' (kappa = 0) for Fy and
    Mz, the combined-slip points (kappa != 0 at alpha != 0) for the combined fit, alpha
    turned into the ISO convention.  Points that did not settle are left out unless
    ``settled_only`` is False; points that failed (their ``error``) always."""
    x, y, c = [], [], []
    for r in rows:
        if r.get("error") or (settled_only and not r["settled"]):
            continue
        a, g = np.radians(r["alpha [deg]"]), np.radians(r["gamma [deg]"])
        if a == 0 and g == 0:
            x.append((r["kappa"], r["Fz [N]"], g, r["Fx [N]"], r["Fz target [N]"]))
        if r["kappa"] == 0:
            a_iso, fy, mz = E.from_lateral(a, r["Fy [N]"], r["Mz [N m]"])
            y.append((float(a_iso), r["Fz [N]"], g, float(fy), float(mz), r["Fz target [N]"]))
        if r["kappa"] != 0 and a != 0:
            a_iso, fy, mz = E.from_lateral(a, r["Fy [N]"], r["Mz [N m]"])
            c.append((r["kappa"], float(a_iso), r["Fz [N]"], g, r["Fx [N]"], float(fy), float(mz), r["Fz target [N]"]))
    x, y, c = np.array(x, float).reshape(-1, 5), np.array(y, float).reshape(-1, 6), np.array(c, float).reshape(-1, 8)
    return SlipData(x[:, 0], x[:, 1], x[:, 2], x[:, 3], y[:, 0], y[:, 1], y[:, 2], y[:, 3], y[:, 4], x[:, 4], y[:, 5],
                    *c.T)


@dataclass
class MFFit:
    params: dict                # every coefficient of the file (the fitted ones and the fixed)
    fitted: dict                # channel -> names fitted
    report: dict                # channel -> load -> {"rms [% of peak]", "max [% of peak]", "peak"}
    ranges: dict                # KPUMIN ... FZMAX of the data (ISO)
    cost: dict = field(default_factory=dict)      # channel -> least_squares cost, evaluations, the
                                                  # coefficients ending at a bound of BOUNDS

    def worst(self):
        """The largest residual over channels and loads [% of peak]."""
        return max(v["max [% of peak]"] for ch in self.report.values() for v in ch.values())


def _groups(load):
    return [np.flatnonzero(load == L) for L in np.unique(load)]


def _scale(values, load):
    """The peak |value| of each point's load group (at least 1e-9 of the largest)."""
    s = np.empty_like(values)
    big = max(np.abs(values).max(initial=0.0), 1e-9)
    for idx in _groups(load):
        s[idx] = max(np.abs(values[idx]).max(), 1e-3 * big)
    return s


#: the order in which coefficients are given up when a channel has few points: a fit
#: takes at most (points - 2) of its candidates, the first ones of this order
PRIORITY = ("PKX1", "PDX1", "PCX1", "PEX1", "PKX2", "PDX2", "PVX1", "PHX1", "PEX2", "PEX4", "PVX2", "PHX2", "PKX3",
            "PKY1", "PDY1", "PCY1", "PEY1", "PKY6", "PKY2", "PDY2", "PVY1", "PHY1", "PEY2", "PKY7", "PVY2", "PHY2",
            "PKY4",
            "QDZ1", "QBZ1", "QCZ1", "QEZ1", "QDZ8", "QDZ2", "QBZ2", "QHZ1", "QDZ6", "QEZ2", "QDZ9", "QDZ10", "QHZ2",
            "QDZ7", "QDZ11",
            "RBX1", "RCX1", "RBX2", "REX1", "RHX1", "RBY1", "RCY1", "RBY2", "REY1", "RHY1", "RBY3", "RVY1", "RVY2", "RHY2",
            "SSZ1", "SSZ2")


def _select(names, n_points, fix):
    """The candidates not held by ``fix``, at most ``n_points - 2`` of them by :data:`PRIORITY`."""
    names = sorted((n for n in names if n not in fix), key=PRIORITY.index)
    return names[:max(1, n_points - 2)]


def _fit_channel(channel, model, names, params, fix, target, loads, fitted, cost, report):
    """Fit ``names`` of ``params`` (the fixed ones ``fix`` put in first) so that
    ``model(params)`` meets ``target``, and record the channel's fitted names, cost and
    report."""
    params.update(fix)
    sol = _fit(model, names, params, target, _scale(target, loads))
    fitted[channel] = names
    cost[channel] = {"cost": float(sol.cost), "evaluations": int(sol.nfev), "at bound": sol.at_bound}
    report[channel] = _report(model, params, target, loads)


def _fit(model, names, params, target, scale):
    x0 = np.array([params[n] for n in names], float)
    lo = np.array([BOUNDS[n][1] for n in names])
    hi = np.array([BOUNDS[n][2] for n in names])
    x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))

    def resid(x):
        p = dict(params)
        p.update(zip(names, x))
        return (model(p) - target) / scale

    sol = least_squares(resid, x0, bounds=(lo, hi), x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                        max_nfev=4000)
    params.update(zip(names, (float(v) for v in sol.x)))
    share = (sol.x - lo) / (hi - lo)
    sol.at_bound = [n for n, z in zip(names, share) if z < 1e-3 or z > 1 - 1e-3]
    return sol


def _report(model, params, target, load):
    res = model(params) - target
    out = {}
    for idx in _groups(load):
        peak = float(np.abs(target[idx]).max())
        r = res[idx] / peak * 100.0 if peak > 0 else res[idx] * 0.0
        out[float(load[idx[0]])] = {"rms [% of peak]": float(np.sqrt(np.mean(r ** 2))),
                                    "max [% of peak]": float(np.abs(r).max()), "peak": peak,
                                    "points": int(idx.size)}
    return out


def fit(data, fnomin, unloaded_radius, pressure, speed=10.0, mu=1.0, fix=None):
    """Fit the pure-slip coefficients (the module docstring) to ``data``
    (:class:`SlipData`) at the nominal load ``fnomin`` [N]; ``unloaded_radius`` [m],
    ``pressure`` [Pa] (INFLPRES = NOMPRES), ``speed`` [m/s] (LONGVL) go into the file;
    ``mu`` starts PDX1 and PDY1 (the brush law's friction coefficient).  ``fix``: a dict
    of coefficients held at given values instead of fitted.  Returns :class:`MFFit`."""
    if not (np.isfinite(fnomin) and fnomin > 0):
        raise E.MFError(f"FNOMIN = {fnomin!r} must be > 0 [N]")
    fix = dict(fix or {})
    params = {"FNOMIN": float(fnomin), "UNLOADED_RADIUS": float(unloaded_radius), "INFLPRES": float(pressure),
              "NOMPRES": float(pressure), "LONGVL": float(speed)}
    for n, (v, _, _) in BOUNDS.items():
        if n not in COMBINED:           # those stay absent (0: no weighting) without combined-slip points
            params[n] = 0.0 if v is None else v
    fitted, report, cost = {}, {}, {}
    d = data
    if d.kappa.size:
        nl = np.unique(d.load_x).size
        names = ["PCX1", "PDX1", "PEX1", "PEX4", "PKX1", "PHX1", "PVX1"]
        if nl >= 2:
            names += ["PDX2", "PEX2", "PKX2", "PHX2", "PVX2"]
        if nl >= 3:
            names += ["PKX3"]
        lin = np.abs(d.kappa) <= max(0.02, np.sort(np.abs(d.kappa))[min(2, d.kappa.size - 1)])
        if lin.sum() >= 2 and np.ptp(d.kappa[lin]) > 0:
            k_fz = np.polyfit(d.kappa[lin], d.fx[lin] / d.fz_x[lin], 1)[0]
        else:
            k_fz = 20.0
        params["PKX1"] = float(np.clip(k_fz, 1.0, 200.0))
        params["PDX1"] = float(max(mu, 1.05 * np.max(np.abs(d.fx) / d.fz_x)))
        params["PVX1"] = float(np.clip(np.interp(0.0, np.sort(d.kappa), (d.fx / d.fz_x)[np.argsort(d.kappa)]), -0.2,
                                       0.2)) if d.kappa.size > 1 else 0.0
        _fit_channel("Fx", lambda p: E.fx0(p, d.kappa, d.fz_x, d.gamma_x),
                     _select(names, d.kappa.size, fix), params, fix, d.fx, d.load_x, fitted, cost, report)
    if d.alpha.size:
        nl = np.unique(d.load_y).size
        cam = np.any(d.gamma_y != 0)
        names = ["PCY1", "PDY1", "PEY1", "PKY1", "PHY1", "PVY1"]
        if nl >= 2:
            names += ["PDY2", "PEY2", "PKY2", "PHY2", "PVY2"]
        if nl >= 3:
            names += ["PKY4"]
        if cam:
            names += ["PKY6"] + (["PKY7"] if nl >= 2 else [])
        up = d.gamma_y == 0
        lin = up & (np.abs(d.alpha) <= np.radians(2.01))
        if lin.sum() >= 2 and np.ptp(d.alpha[lin]) > 0:
            ky_fz = np.polyfit(d.alpha[lin], d.fy[lin] / d.fz_y[lin], 1)[0]
        else:
            ky_fz = -10.0
        fz0 = float(fnomin)
        params["PKY1"] = float(np.clip(ky_fz / np.sin(2.0 * np.arctan(1.0 / 1.5)), -200.0, -0.1))
        params["PDY1"] = float(max(mu, 1.05 * np.max(np.abs(d.fy) / d.fz_y)))
        cg = (~up) & (d.alpha == 0)
        if cg.sum() >= 1:
            params["PKY6"] = float(np.clip(np.mean(d.fy[cg] / d.fz_y[cg] / np.sin(d.gamma_y[cg])), -40.0, 40.0))
        _fit_channel("Fy", lambda p: E.fy0(p, d.alpha, d.fz_y, d.gamma_y),
                     _select(names, d.alpha.size, fix), params, fix, d.fy, d.load_y, fitted, cost, report)
        # the aligning moment on the fitted lateral force
        names = ["QBZ1", "QCZ1", "QDZ1", "QEZ1", "QHZ1", "QDZ6"]
        if nl >= 2:
            names += ["QBZ2", "QDZ2", "QEZ2", "QHZ2", "QDZ7"]
        if cam:
            names += ["QDZ8"] + (["QDZ9"] if nl >= 2 else [])
            if np.unique(np.abs(d.gamma_y[d.gamma_y != 0])).size >= 2:      # the |gamma| gamma term's shape
                names += ["QDZ10"] + (["QDZ11"] if nl >= 2 else [])
        small = up & (d.alpha != 0) & (np.abs(d.alpha) <= np.radians(2.01))
        t0 = float(np.median(-d.mz[small] / d.fy[small])) if small.any() else 0.02
        params["QDZ1"] = float(np.clip(t0 / unloaded_radius * d.fz_y[small].mean() / fz0 if small.any() else 0.06,
                                       1e-3, 0.4))
        _fit_channel("Mz", lambda p: E.mz0(p, d.alpha, d.fz_y, d.gamma_y),
                     _select(names, d.alpha.size, fix), params, fix, d.mz, d.load_y, fitted, cost, report)
    if d.kappa_c.size:
        _fit_combined(d, params, fix, fitted, cost, report)
    ranges = {}
    if d.kappa.size:
        ranges.update(KPUMIN=float(d.kappa.min()), KPUMAX=float(d.kappa.max()))
    if d.alpha.size:
        ranges.update(ALPMIN=float(d.alpha.min()), ALPMAX=float(d.alpha.max()),
                      CAMMIN=float(d.gamma_y.min()), CAMMAX=float(d.gamma_y.max()))
    fzs = np.concatenate([d.fz_x, d.fz_y, d.fz_c])
    if fzs.size:
        ranges.update(FZMIN=float(fzs.min()), FZMAX=float(fzs.max()))
    return MFFit(params, fitted, report, ranges, cost)


def _fit_combined(d, params, fix, fitted, cost, report):
    """The combined-slip weightings on the fitted pure slip (4.E50-4.E65): Gxa (RBX1,
    RCX1, RBX2, REX1; RHX1 with slip angles of both signs) to Fx and Gyk (RBY1, RCY1,
    RBY2, REY1, RHY1; RBY3 with both signs) to Fy of the combined points; then the lever
    of Fx in the aligning moment (SSZ1, SSZ2, 4.E76) to their Mz."""
    for n in COMBINED:
        if n not in params:
            params[n] = BOUNDS[n][0]
    both = np.unique(np.sign(d.alpha_c)).size > 1
    names = ["RBX1", "RCX1", "RBX2", "REX1"] + (["RHX1"] if both else [])
    _fit_channel("Fx combined", lambda p: E.fx(p, d.kappa_c, d.alpha_c, d.fz_c, d.gamma_c),
                 _select(names, d.kappa_c.size, fix), params, fix, d.fx_c, d.load_c, fitted, cost, report)
    names = ["RBY1", "RCY1", "RBY2", "REY1", "RHY1", "RVY1"] + (["RBY3"] if both else [])
    if np.unique(d.load_c).size > 1:
        names += ["RVY2", "RHY2"]       # their load dependence
    _fit_channel("Fy combined", lambda p: E.fy(p, d.kappa_c, d.alpha_c, d.fz_c, d.gamma_c),
                 _select(names, d.kappa_c.size, fix), params, fix, d.fy_c, d.load_c, fitted, cost, report)
    _fit_channel("Mz combined", lambda p: E.mz(p, d.kappa_c, d.alpha_c, d.fz_c, d.gamma_c),
                 _select(["SSZ1", "SSZ2"], d.kappa_c.size, fix), params, fix, d.mz_c, d.load_c, fitted, cost, report)


def residuals(params, data):
    """Per channel and load: the RMS and largest |model - data| as % of the peak |data|
    (:class:`MagicFormula <tire_core.mf.tir.MagicFormula>` parameters or a dict)."""
    p = getattr(params, "params", params)
    d = data
    out = {}
    if d.kappa.size:
        out["Fx"] = _report(lambda q: E.fx0(q, d.kappa, d.fz_x, d.gamma_x), p, d.fx, d.load_x)
    if d.alpha.size:
        out["Fy"] = _report(lambda q: E.fy0(q, d.alpha, d.fz_y, d.gamma_y), p, d.fy, d.load_y)
        out["Mz"] = _report(lambda q: E.mz0(q, d.alpha, d.fz_y, d.gamma_y), p, d.mz, d.load_y)
    if d.kappa_c.size:
        out["Fx combined"] = _report(lambda q: E.fx(q, d.kappa_c, d.alpha_c, d.fz_c, d.gamma_c), p, d.fx_c, d.load_c)
        out["Fy combined"] = _report(lambda q: E.fy(q, d.kappa_c, d.alpha_c, d.fz_c, d.gamma_c), p, d.fy_c, d.load_c)
        out["Mz combined"] = _report(lambda q: E.mz(q, d.kappa_c, d.alpha_c, d.fz_c, d.gamma_c), p, d.mz_c, d.load_c)
    return out
