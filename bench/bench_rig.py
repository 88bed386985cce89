"""Benchmark: the cost of each measurement of the virtual test rig (issue 16.1).

Runs ``tire_core.rig`` on the bundled tire (or ``--tire``) on the chosen mesh and
prints, for each measurement, its wall and CPU seconds and its headline figures.  The
measurements share the rig's inflations and press-down curves, so a measurement's cost
depends on what ran before it: the order is that of ``tire_core.rig.MEASUREMENTS``
(radius, stiffness, footprint, modes, kx, rolling, cleat), and a first one pays for the
numba kernels' load (or compile).  Set the threads to one for comparable figures:

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \\
        python bench/bench_rig.py --mesh 48x10

Run: ``python bench/bench_rig.py [--mesh 96x20] [--only modes,rolling] [--tire PATH]
[--settings viscoelastic.loss_factor=0.15,damping=0]``
"""
import argparse
import time

from tire_core import rig as R
from tire_core.cli.rig import _changes, _mesh
from tire_core.tire import build_tire


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", type=_mesh, default=R.RIG_MESH, help="elements around x across")
    ap.add_argument("--tire", default=None, help="tire definition TOML (default: bundled)")
    ap.add_argument("--only", default=",".join(R.MEASUREMENTS), help="measurements, comma-separated")
    ap.add_argument("--out", default=None, help="also write the rig's JSON and CSV here")
    ap.add_argument("--settings", type=_changes, default={}, metavar="NAME=VALUE,...",
                    help="dotted settings of the rolling runs (as the rig's CLI)")
    a = ap.parse_args(argv)
    w0, c0 = time.perf_counter(), time.process_time()
    tire = build_tire(a.tire, None, *a.mesh)
    rig = R.Rig(tire, settings=R.RigSettings.with_settings(a.settings))
    print(f"mesh {a.mesh[0]} x {a.mesh[1]}: {tire.model.n_dof} unknowns; build {time.perf_counter() - w0:.2f} s wall")
    only = [x for x in a.only.split(",") if x]
    results, cost = R.run_rig(rig, only, out=a.out)
    print(f"{'measurement':12s} {'wall [s]':>9s} {'cpu [s]':>9s}")
    for name, (w, c) in cost.items():
        print(f"{name:12s} {w:9.2f} {c:9.2f}")
    print(f"{'total':12s} {time.perf_counter() - w0:9.2f} {time.process_time() - c0:9.2f}")
    for line in R.summary(results):
        print("  " + line)


if __name__ == "__main__":
    main()
