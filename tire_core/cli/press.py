"""Command line for the paper's static experiments on the default (or any) tire.

``python -m tire_core.cli.press --out results/press`` runs

* the press-down at 2.5 bar onto flat ground and onto the 10 x 20 mm cleat, 35 mm of rim
  travel from first contact (paper Fig. 4-5): ``force_deflection.csv`` and ``.png``;
* the footprint at 35 mm for 0 bar and 2 bar (paper Fig. 2): ``patch.png`` and
  ``patch_0bar.csv``, ``patch_2bar.csv``;
* VTK files of the deformed tires for ParaView (``*.vtu``, needs meshio).

Plots need matplotlib, the progress bar tqdm; both are optional.
"""
import argparse
import csv
import os
import sys
import time

import numpy as np

from ..contact import Contact
from ..experiments import DEFAULT_CONTACT_POINTS, DEFAULT_PENALTY, inflate, press
from ..tire import build_tire


def _bar(total, desc):
    """A progress callback ``f(fraction)`` and a closer; tqdm if installed, else a line per 10 %."""
    try:
        from tqdm import tqdm
    except ImportError:
        state = {"next": 0.1}

        def cb(frac):
            if frac >= state["next"] - 1e-9:
                print(f"  {desc}: {frac:4.0%}", flush=True)
                state["next"] = np.floor(frac * 10 + 1e-9) / 10 + 0.1
        return cb, lambda: None
    bar = tqdm(total=total, desc=desc, unit="%", bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} [{elapsed}]")

    def cb(frac):
        bar.n = 100 * frac
        bar.refresh()
    return cb, bar.close


def run_press(tire, pressure, road, deflection, steps, penalty, points):
    cb, close = _bar(100, f"{road} at {pressure / 1e5:g} bar")
    t = time.perf_counter()
    inf = inflate(tire, pressure)
    res = press(tire, pressure, road, deflection, steps=steps, penalty=penalty, contact_points=points,
                inflated=inf, progress=cb, keep_states=True)
    close()
    if not res.converged:
        print(f"warning: {road} at {pressure:g} Pa: {res.message}", file=sys.stderr)
    return res, time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tire_core.cli.press", description=__doc__.splitlines()[0])
    ap.add_argument("--tire", default=None,
                    help="tire definition TOML, or a bundled tire by name: calibrated (the default), paper, layered")
    ap.add_argument("--size", default=None, help="size string overriding the file's, e.g. '205/55 R16'")
    ap.add_argument("--around", type=int, default=96, help="elements around (default 96)")
    ap.add_argument("--across", type=int, default=20, help="elements across the section (default 20)")
    ap.add_argument("--pressure", type=float, default=2.5e5, help="inflation for the press-down [Pa] (default 2.5e5)")
    ap.add_argument("--deflection", type=float, default=0.035, help="rim travel [m] (default 0.035)")
    ap.add_argument("--steps", type=int, default=14, help="output points of the curves (default 14)")
    ap.add_argument("--points", type=int, default=DEFAULT_CONTACT_POINTS, help="contact points per element edge")
    ap.add_argument("--penalty", type=float, default=DEFAULT_PENALTY, help="contact penalty [N/m^3]")
    ap.add_argument("--no-patch", action="store_true", help="skip the 0 bar / 2 bar footprints")
    ap.add_argument("--out", default="results/press", help="output folder")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    tire = build_tire(a.tire, a.size, a.around, a.across)
    print(f"tire {tire.definition.name} ({tire.definition.size}, {tire.definition.source})"
          f": {tire.model.n_elements} elements, "
          f"{tire.model.n_dof} unknowns, mass {tire.mass():.2f} kg, outer radius {tire.outer_radius * 1e3:.1f} mm")

    curves = {}
    for road in ("flat", "cleat"):
        res, dt = run_press(tire, a.pressure, road, a.deflection, a.steps, a.penalty, a.points)
        curves[road] = res
        print(f"  {road:5s}: Fz = {res.force[-1, 2]:8.1f} N at {res.deflection[-1] * 1e3:.1f} mm, "
              f"{res.iterations.sum()} Newton iterations, {dt:.1f} s, max penetration {res.penetration.max() * 1e3:.2f} mm")
        _vtk(os.path.join(a.out, f"tire_{road}_{a.deflection * 1e3:.0f}mm.vtu"), tire, res)
    with open(os.path.join(a.out, "force_deflection.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["road", "deflection [m]", "Fz [N]", "contact force [N]", "max penetration [m]"])
        for road, res in curves.items():
            for d, F, c, p in zip(res.deflection, res.force[:, 2], res.contact_force, res.penetration):
                w.writerow([road, f"{d:.6g}", f"{F:.6g}", f"{c:.6g}", f"{p:.6g}"])
    k = curves["flat"].stiffness()
    print(f"  secant vertical stiffness on flat ground at {a.deflection * 1e3:.0f} mm: {k / 1e3:.1f} N/mm")

    patches = {}
    if not a.no_patch:
        for p in (0.0, 2.0e5):
            res, dt = run_press(tire, p, "flat", a.deflection, a.steps, a.penalty, a.points)
            st = res.states[-1]
            c = Contact(tire.model, res.road, a.penalty, elements=tire.contact_elements, points=a.points)
            pts = c.patch(st.X, st.D)
            patches[p] = pts
            name = f"patch_{p / 1e5:g}bar"
            with open(os.path.join(a.out, name + ".csv"), "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["x [m]", "y [m]", "contact pressure [Pa]", "gap [m]"])
                w.writerows(pts[pts[:, 2] > 0].tolist())
            _vtk(os.path.join(a.out, f"tire_{p / 1e5:g}bar_{a.deflection * 1e3:.0f}mm.vtu"), tire, res)
            inside = np.hypot(pts[:, 0], pts[:, 1]) < 0.02
            print(f"  footprint at {p / 1e5:g} bar: {int((pts[:, 2] > 0).sum())} points in contact, "
                  f"centre {'in' if (pts[inside, 2] > 0).any() else 'out of'} contact, Fz = {res.force[-1, 2]:.0f} N")
    _plots(a.out, curves, patches, a.pressure, a.deflection)
    print(f"wrote {a.out}/")
    return 0


def _vtk(path, tire, res):
    try:
        from .vtk import write_vtk
        st = res.states[-1]
        write_vtk(path, tire.model, st.X, st.D)
    except ImportError as exc:
        print(f"  (no VTK: {exc})", file=sys.stderr)


def _plots(out, curves, patches, pressure, deflection):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: CSV only (pip install 'shelltire[plot]')", file=sys.stderr)
        return
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for road, res in curves.items():
        lab = "flat ground" if road == "flat" else "cleat 10 x 20 mm"
        ax.plot(res.deflection * 1e3, res.force[:, 2] / 1e3, "o-", ms=3, label=lab)
    ax.set(xlabel="deflection since first contact [mm]", ylabel="vertical force on the rim [kN]",
           title=f"Press-down at {pressure / 1e5:g} bar (paper Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "force_deflection.png"), dpi=120)
    plt.close(fig)
    if patches:
        fig, axes = plt.subplots(1, len(patches), figsize=(5 * len(patches), 4.2), sharey=True)
        vmax = max(p[:, 2].max() for p in patches.values()) / 1e6
        for ax, (p, pts) in zip(np.atleast_1d(axes), patches.items()):
            near = np.abs(pts[:, 0]) < 0.2
            ax.plot(pts[near, 0] * 1e3, pts[near, 1] * 1e3, ".", color="0.85", ms=2)
            on = pts[:, 2] > 0
            sc = ax.scatter(pts[on, 0] * 1e3, pts[on, 1] * 1e3, c=pts[on, 2] / 1e6, s=6, cmap="viridis",
                            vmin=0, vmax=vmax)
            ax.set(xlabel="x [mm]", title=f"{p / 1e5:g} bar, {deflection * 1e3:.0f} mm", aspect="equal")
        np.atleast_1d(axes)[0].set_ylabel("y [mm]")
        fig.colorbar(sc, ax=axes, label="contact pressure [MPa]")
        fig.suptitle("Footprint on flat ground (paper Fig. 2)")
        fig.savefig(os.path.join(out, "patch.png"), dpi=120)
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
