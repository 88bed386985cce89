"""Study: the footprint length's convergence with the mesh (issue 16.4, point 1).

Runs the rig's footprint (:func:`tire_core.rig.footprint`, 2.2 bar) of a tire on several
meshes and prints, per mesh and load, the contact length 2a on the centre line: where
the smooth free surface beyond the patch meets the road (``length``, the rig's figure),
and the facet-linear zero crossing of the contact points (``length_facets``, quantized
by the facets), with the wall time of each mesh.  Default: the calibrated 225/45 R17 (on the
settings it is calibrated with, its [settings]), at 3/4/5 kN on 96x20, 144x20 and 192x20 (several
minutes on one core).  Set the threads to one:

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \\
        python bench/bench_footprint.py [--meshes 96x20,144x20] [--loads 3000,4000,5000]
        [--tire PATH] [--settings NAME=VALUE,...]
"""
import argparse
import time

from tire_core.cli.rig import _changes
from tire_core.rig import Rig, RigSettings, footprint
from tire_core.settings import mesh_argument

CALIBRATED = "tire_core/data/225_45R17.toml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tire", default=CALIBRATED, help=f"tire definition TOML (default {CALIBRATED})")
    ap.add_argument("--meshes", default="96x20,144x20,192x20", help="meshes AROUNDxACROSS, comma-separated")
    ap.add_argument("--loads", default="3000,4000,5000", help="loads [N], comma-separated")
    ap.add_argument("--pressure", type=float, default=2.2e5, help="inflation pressure [Pa] (default 2.2e5)")
    ap.add_argument("--settings", type=_changes, default={}, metavar="NAME=VALUE,...",
                    help="dotted settings over the tire's own (its [settings])")
    a = ap.parse_args(argv)
    loads = [float(x) for x in a.loads.split(",")]
    rows = []
    for text in a.meshes.split(","):
        mesh = mesh_argument(text)
        t0 = time.perf_counter()
        rig = Rig(a.tire, mesh, settings=RigSettings.with_settings(a.settings))
        f = footprint(rig, loads, a.pressure)
        wall = time.perf_counter() - t0
        rows.append((mesh, f, wall))
        print(f"{mesh[0]}x{mesh[1]}: {wall:.0f} s wall, " + ", ".join(
            f"{fp.load / 1e3:.2f} kN {fp.length * 1e3:.1f} mm (facets {fp.length_facets * 1e3:.1f})"
            for fp in f.prints), flush=True)
    print("\nlength 2a at the centre line [mm] (facet-linear in brackets)")
    print("mesh      " + "".join(f"{L / 1e3:>16.1f} kN" for L in loads))
    for mesh, f, _ in rows:
        print(f"{mesh[0]:>4d}x{mesh[1]:<4d} " + "".join(
            f"{fp.length * 1e3:>10.1f} ({fp.length_facets * 1e3:5.1f})" for fp in f.prints))


if __name__ == "__main__":
    main()
