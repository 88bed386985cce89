"""The rig's files: ``rig.json`` (every number with its unit, the tire, mesh, settings and
the cost of each measurement) and one CSV per curve (the column names carry the units)."""
import csv
import json
import os
import platform
from dataclasses import fields, is_dataclass

import numpy as np

from .rolling_tests import damping_law


def _plain(v):
    """JSON-able: numpy scalars and arrays to floats and lists, NaN to None."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (np.floating, float)):
        return None if not np.isfinite(v) else float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def _settings(obj, prefix=""):
    out = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if is_dataclass(v):
            out.update(_settings(v, name + "."))
        else:
            unit = f.metadata.get("unit", "")
            out[f"{name} [{unit}]" if unit and unit != "-" else name] = v
    return out


def write_json(out, rig, results, cost=None, options=None):
    """``out/rig.json``: the tire, the settings, and each measurement's numbers and cost."""
    os.makedirs(out, exist_ok=True)
    cfg = rig.config
    doc = {"tire": rig.describe(),
           "rig settings": {"rolling time step [s]": cfg.dt, "inflation load steps": cfg.inflation_steps,
                            "press-down depth [m]": cfg.press_depth, "press-down output points": cfg.press_steps,
                            "settings changed from the rolling defaults": dict(getattr(cfg, "changes", {}))},
           "material damping": damping_law(cfg.base),
           "solver settings (rolling and contact)": _settings(cfg.base),
           "options": options or {},
           "units": "SI (m, N, Pa, kg, s, Hz); axes ISO 8855 (x forward, y left, z up)",
           "python": platform.python_version(),
           "results": {k: v.to_dict() for k, v in results.items()}}
    if cost:
        doc["cost [s]"] = {k: {"wall": w, "cpu": c} for k, (w, c) in cost.items()}
    path = os.path.join(out, "rig.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(_plain(doc), fh, indent=1)
    return path


def write_csv(out, result):
    """One CSV per curve of ``result.curves()``: ``out/<curve>.csv``; returns the paths."""
    os.makedirs(out, exist_ok=True)
    curves = result.curves()
    labels = curves.pop("_labels", {})
    paths = []
    for name, cols in curves.items():
        cols = dict(cols)
        cols.update(labels.get(name, {}))
        keys = list(cols)
        n = len(cols[keys[0]]) if keys else 0
        path = os.path.join(out, f"{name}.csv")
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(keys)
            for i in range(n):
                w.writerow([_cell(cols[k][i]) for k in keys])
        paths.append(path)
    return paths


def _cell(v):
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.9g}"
    return v
