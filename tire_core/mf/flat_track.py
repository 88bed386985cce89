"""From the flat track to the property file: fit a flat-track result (its ``to_dict()``,
or the ``results.flat_track`` of the rig.json it wrote) and write the ``.tir`` with its
source in the header."""
import numpy as np

from .fit import fit, from_flat_track, residuals
from .tir import source_header, write_tir


def fit_flat_track(doc, fnomin=None, settled_only=True):
    """:class:`~tire_core.mf.fit.MFFit` of a flat-track result dict ``doc`` at the nominal
    load ``fnomin`` [N] (default: the load of its sweeps nearest 4.5 kN, issue 17's)."""
    data = from_flat_track(doc["points"], settled_only=settled_only)
    if fnomin is None:
        loads = doc["loads [N]"]
        fnomin = float(min(loads, key=lambda f: abs(f - 4500.0)))
    mu = doc.get("settings", {}).get("friction coefficient", 1.0)
    tire = doc.get("tire", {})
    radius = tire.get("unloaded radius [m]", doc.get("unloaded radius [m]"))
    return fit(data, fnomin, radius, doc["pressure [Pa]"], doc["speed [m/s]"], mu=mu), data


def write_flat_track_tir(path, doc, mf, extra_header=()):
    """Write ``mf`` (:class:`~tire_core.mf.fit.MFFit`) as a .tir with the flat track's
    tire, mesh, settings, the fit's ranges and residuals in its header."""
    tire = doc.get("tire", {})
    settings = {"flat track": f"{doc['pressure [Pa]'] / 1e5:g} bar, {doc['speed [m/s]']:g} m/s, loads "
                              f"{', '.join(f'{f:g}' for f in doc['loads [N]'])} N, time step "
                              f"{doc['rolling time step [s]']:g} s, fixed axle, prescribed spin",
                "flat-track settings": ", ".join(f"{k} {v}" for k, v in doc.get("settings", {}).items())}
    fitted = "; ".join(f"{ch}: {' '.join(n)}" for ch, n in mf.fitted.items())
    def per_load(loads):
        return ", ".join(f"{load:g} N rms {v['rms [% of peak]']:.2f} % max {v['max [% of peak]']:.2f} %"
                         for load, v in loads.items())
    resid = "; ".join(f"{ch} {per_load(loads)}" for ch, loads in mf.report.items())
    extra = [f"fitted coefficients (the others 0, the scalings 1): {fitted}",
             f"residuals of the fit (% of each load's peak): {resid}",
             _combined_note(mf),
             *extra_header]
    header = source_header(None, tire.get("mesh [around x across]", doc.get("mesh [around x across]")), settings,
                           extra)
    if tire:
        header.insert(1, f"tire: {tire.get('name')} ({tire.get('size')}), definition {tire.get('source')}")
    dim = {}
    for key, name in (("width [m]", "WIDTH"), ("aspect ratio", "ASPECT_RATIO"), ("rim radius [m]", "RIM_RADIUS"),
                      ("rim width [m]", "RIM_WIDTH")):
        if key in tire:
            dim[name] = tire[key]
    vertical = {}
    kz = tire.get("vertical stiffness [N/m]")
    if kz is not None and np.isfinite(kz):
        vertical["VERTICAL_STIFFNESS"] = kz
    inertia = {"MASS": tire["mass [kg]"]} if "mass [kg]" in tire else None
    comments = {n: "fitted" for names in mf.fitted.values() for n in names}
    return write_tir(path, mf.params, header, dim, mf.ranges, vertical, inertia, comments=comments)


def _combined_note(mf):
    names = mf.fitted.get("Fx combined", []) + mf.fitted.get("Fy combined", []) + mf.fitted.get("Mz combined", [])
    if not names:
        return "pure slip only: the combined-slip, overturning and rolling coefficients are not fitted (0)"
    return (f"combined slip: {' '.join(names)} fitted to kappa sweeps at fixed slip angles (Fx, Fy, Mz); the other "
            f"combined-slip coefficients (the kappa-induced side force RVY*, the camber terms), the overturning and "
            f"rolling coefficients are not fitted (0)")


__all__ = ["fit_flat_track", "write_flat_track_tir", "residuals"]
