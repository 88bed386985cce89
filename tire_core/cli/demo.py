"""Standalone static demo: the two Sze et al. (2004) cantilever benchmarks.

``python -m tire_core.cli.demo --out results`` writes, into the output folder,

* ``end_shear.csv`` and ``end_shear.png``: load factor, tip displacements, against the
  published table;
* ``roll_up.csv`` and ``roll_up.png``: the strip rolled into a circle by an end moment,
  deformed shapes and the tip path against the closed form.

Plots need matplotlib (the ``plot`` extra); without it only the CSV files are written.
"""
import argparse
import csv
import os
import sys

import numpy as np

from .. import Isotropic, Section, ShellModel
from ..constraints import Constraints
from ..loads import Loads
from ..meshes import rectangle
from ..static import require_converged, solve_static

# Sze, Liu & Lo (2004), Finite Elements in Analysis and Design 40, 1551-1569, table of
# section 3.1: P/Pmax, -U_tip, W_tip
SZE_END_SHEAR = np.array([
    [0.05, 0.026, 0.663], [0.10, 0.103, 1.309], [0.15, 0.224, 1.922], [0.20, 0.381, 2.493],
    [0.25, 0.563, 3.015], [0.30, 0.763, 3.488], [0.35, 0.971, 3.912], [0.40, 1.184, 4.292],
    [0.45, 1.396, 4.631], [0.50, 1.604, 4.933], [0.55, 1.807, 5.202], [0.60, 2.002, 5.444],
    [0.65, 2.190, 5.660], [0.70, 2.370, 5.855], [0.75, 2.541, 6.031], [0.80, 2.705, 6.190],
    [0.85, 2.861, 6.335], [0.90, 3.010, 6.467], [0.95, 3.151, 6.588], [1.00, 3.286, 6.698]])


def cantilever(L, n):
    """Strip of width 1, h = 0.1, E = 1.2e6, nu = 0, clamped at x = 0; (model, constraints, tip nodes)."""
    X, conn = rectangle(L, 1.0, n, 1)
    model = ShellModel(X, conn, Section(0.1, Isotropic(1.2e6, 0.0)))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    tip = np.flatnonzero(np.isclose(X[:, 0], L))
    return model, Constraints(model.n_nodes).fix(root).clamp_director(root), tip


def end_shear(n=16):
    """Sze et al. (2004) 3.1; returns rows (P, -U_tip, W_tip)."""
    model, cons, tip = cantilever(10.0, n)
    loads = Loads(model).nodal_force(tip, [0.0, 0.0, 4.0 / tip.size])
    res = require_converged(solve_static(model, loads, cons, steps=SZE_END_SHEAR[:, 0]))
    return np.array([[4.0 * s.load_factor, 10.0 - s.X[tip, 0].mean(), s.X[tip, 2].mean()] for s in res.steps])


def roll_up(n=48, steps=20):
    """Sze et al. (2004) 3.2; returns (rows (M, tip x, tip z, exact x, exact z), shapes)."""
    L, EI = 12.0, 1.2e6 * 0.1 ** 3 / 12
    Mmax = 2 * np.pi * EI / L
    model, cons, tip = cantilever(L, n)
    loads = Loads(model).nodal_moment(tip, [0.0, -Mmax / tip.size, 0.0])
    res = require_converged(solve_static(model, loads, cons, steps=np.linspace(1.0 / steps, 1.0, steps)))
    rows, shapes = [], []
    edge = np.flatnonzero(np.isclose(model.X0[:, 1], 0.0))
    for s in res.steps:
        M = s.load_factor * Mmax
        th, rho = M * L / EI, EI / M
        rows.append([M, s.X[tip, 0].mean(), s.X[tip, 2].mean(), rho * np.sin(th), rho * (1 - np.cos(th))])
        shapes.append(s.X[edge][:, [0, 2]])
    return np.array(rows), shapes


def _write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(np.asarray(rows).tolist())


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tire_core.cli.demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results", help="output folder (default: results)")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)

    shear = end_shear()
    _write_csv(os.path.join(a.out, "end_shear.csv"), ["P [N]", "-U_tip [m]", "W_tip [m]"], shear)
    err = np.abs(shear[:, 1:] - SZE_END_SHEAR[:, 1:]).max() / SZE_END_SHEAR[-1, 2]
    print(f"end shear: tip at P = 4: -U = {shear[-1, 1]:.4f}, W = {shear[-1, 2]:.4f} "
          f"(Sze et al. 2004: 3.286, 6.698); largest deviation {err:.2%} of W_max")
    rows, shapes = roll_up()
    _write_csv(os.path.join(a.out, "roll_up.csv"),
               ["M [N m]", "tip x [m]", "tip z [m]", "exact x [m]", "exact z [m]"], rows)
    dev = np.hypot(rows[:, 1] - rows[:, 3], rows[:, 2] - rows[:, 4]).max() / 12.0
    print(f"roll-up: tip path within {dev:.2%} of L from the closed-form arc")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: CSV only (pip install 'shelltire[plot]')", file=sys.stderr)
        return 0
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(shear[:, 1], shear[:, 0], "b-", label="-U tip, ShellTire 16x1")
    ax.plot(shear[:, 2], shear[:, 0], "r-", label="W tip, ShellTire 16x1")
    ax.plot(SZE_END_SHEAR[:, 1], 4 * SZE_END_SHEAR[:, 0], "bo", mfc="none", label="-U tip, Sze et al. 2004")
    ax.plot(SZE_END_SHEAR[:, 2], 4 * SZE_END_SHEAR[:, 0], "ro", mfc="none", label="W tip, Sze et al. 2004")
    ax.set(xlabel="tip displacement [m]", ylabel="end shear P [N]", title="Cantilever under end shear")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "end_shear.png"), dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k in range(3, len(shapes), 4):
        ax.plot(shapes[k][:, 0], shapes[k][:, 1], "-", lw=1.5, label=f"M = {rows[k, 0]:.1f} N m")
    ax.plot(rows[:, 3], rows[:, 4], "k--", lw=1, label="tip, closed form")
    ax.plot(rows[:, 1], rows[:, 2], "k.", label="tip, ShellTire 48x1")
    ax.set(xlabel="x [m]", ylabel="z [m]", title="Strip rolled up by an end moment", aspect="equal")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "roll_up.png"), dpi=120)
    plt.close(fig)
    print(f"wrote {a.out}/end_shear.csv, end_shear.png, roll_up.csv, roll_up.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
