"""One evaluation of an identification: a parameter vector -> the modified tire
definition -> the built tire on the rig -> the rig measurements that the targets need,
each run once -> the model's value of each target.

:func:`evaluate` is a plain top-level function of picklable arguments, so that the
points of a finite-difference Jacobian can run in worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`).
"""
import time

import numpy as np

from ..errors import ModelError, ShellError
from ..rig import MEASUREMENTS, Rig
from ..rig.static_tests import stiffness_between
from ..tire import build_tire, parse_definition
from .targets import MEASURES


def build(problem, values):
    """The :class:`~tire_core.rig.Rig` of the problem's tire at the parameter ``values``."""
    data = problem.definition_at(values)
    defn = parse_definition(data, problem.definition_source, problem.size)
    tire = build_tire(defn, None, *problem.mesh)
    return Rig(tire, settings=problem.rig_settings(values))


def calls(targets):
    """``{call key: keyword options}`` of the rig measurements the targets need, each once."""
    out = {}
    for t in targets:
        key = t.call_key()
        o = t.options
        name = key[0]
        if name == "radius":
            out[key] = {"pressures": list(key[1])}
        elif name == "stiffness":
            out[key] = {"pressures": (o["pressure"],)}
        elif name == "footprint":
            kw = out.setdefault(key, {"loads": [], "pressure": o["pressure"]})
            if o["load"] not in kw["loads"]:
                kw["loads"] = sorted(kw["loads"] + [o["load"]])
        elif name == "modes":
            out[key] = {"pressure": o["pressure"], "n_modes": o["n_modes"]}
        else:
            out[key] = {"load": o["load"], "speed": o["speed"], "pressure": o["pressure"], "distance": o["distance"]}
    return out


def extract(target, result):
    """The model's value of ``target`` [SI] from its measurement's ``result``, and a
    warning (or "")."""
    m, o = target.measure, target.options
    if m == "radius_growth":
        return result.growth, ""
    if m == "width_growth":
        return result.width_growth, ""
    if m == "load_deflection":
        d, f = result.deflection[0], result.force[0]
        down = np.flatnonzero(np.diff(f) <= 0)
        if down.size:
            d, f = d[:down[0] + 1], f[:down[0] + 1]
        if o["deflection"] > d[-1]:
            return float("nan"), f"the press-down reached {d[-1] * 1e3:.1f} mm only"
        return float(np.interp(o["deflection"], d, f)), ""
    if m == "vertical_stiffness":
        sec, tan = stiffness_between(result.deflection[0], result.force[0], *o["load_range"])
        return (sec if o["kind"] == "secant" else tan), ""
    if m in ("footprint_length", "footprint_width"):
        fp = min(result.prints, key=lambda p: abs(p.load - o["load"]))     # the achieved Fz is within 3 %
        return (fp.length if m == "footprint_length" else fp.width), ""
    if m == "mode_frequency":
        f = result.first.get(o["mode"])
        if f is None:
            return float("nan"), (f"no {o['mode']!r} mode among the {len(result.modes)} computed; found "
                                  f"{sorted(result.first)} (raise n_modes)")
        return float(f), ""
    if m in ("kx", "kx_fz"):
        v = result.kx if m == "kx" else result.kx / float(np.mean(result.fz))
        return float(v), "" if result.settled else "Kx runs not settled"
    if m == "rolling_resistance":
        v = result.rrc_power if o["by"] == "power" else result.rrc_force
        return float(v), "" if result.settled else "rolling run not settled"
    raise ModelError(f"unknown measure {m!r}")


def evaluate(problem, values, names=None):
    """The model's values of the targets ``names`` (default all) at the parameter
    ``values``: ``{"values": {name: value in the target's unit}, "warnings": {name:
    text}, "cost": {measurement: wall s}, "error": text or None}``.  A tire or rig
    failure (an invalid material, a press-down that does not converge) is returned as
    ``error``, not raised, so that a worker process always answers."""
    targets = [t for t in problem.targets if names is None or t.name in names]
    out = {"values": {}, "warnings": {}, "cost": {}, "error": None}
    t0 = time.perf_counter()
    try:
        rig = build(problem, values)
    except (ShellError, ValueError, ArithmeticError, RuntimeError) as exc:
        out["error"] = f"building the tire: {exc}"
        return out
    out["cost"]["build"] = time.perf_counter() - t0
    results = {}
    for key, kw in calls(targets).items():
        t1 = time.perf_counter()
        try:
            results[key] = MEASUREMENTS[key[0]](rig, **kw)
        except (ShellError, ValueError, ArithmeticError, RuntimeError) as exc:
            out["error"] = f"{key[0]} {kw}: {exc}"
            return out
        label = "/".join(str(x) for x in key)
        out["cost"][label] = time.perf_counter() - t1
    for t in targets:
        v, warn = extract(t, results[t.call_key()])
        out["values"][t.name] = v / MEASURES[t.measure].units[t.unit]
        if warn:
            out["warnings"][t.name] = warn
        if not np.isfinite(v):
            out["error"] = f"target {t.name!r}: the model gives no value ({warn or 'not finite'})"
    return out


def evaluate_many(problem, points, names, pool=None):
    """:func:`evaluate` at each of ``points``, in ``pool`` (an Executor) when given."""
    if pool is None:
        return [evaluate(problem, p, names) for p in points]
    futures = [pool.submit(evaluate, problem, p, names) for p in points]
    return [f.result() for f in futures]
