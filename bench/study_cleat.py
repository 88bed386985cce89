"""Study: how the fixed-axle cleat forces converge in the time step and the mesh, and
what each setting costs (issue 4).

The bench_cleat scenario (10 x 20 mm cleat at 20 km/h, free-rolling spin, cleat meeting
the tread after a 30 ms run-in, 50 ms window over its passage), run

* on the default 96 x 20 mesh at several time steps, against the smallest step;
* at dt = 1e-4 s on several meshes, against the finest mesh.

For each run it prints the real-time factor (wall time of the window / simulated time),
Newton iterations per step, the peak Fz and the Fx range, and the error of the Fx and Fz
histories against the reference: the RMS difference on the reference's time grid
relative to the reference's range of that component (a 1 % error is 1 % of the swing).

Run: ``python bench/study_cleat.py [--dts 5e-5 1e-4 2e-4 5e-4 1e-3] [--meshes 48x10 64x14 96x20 128x26]``
(about 15 minutes on one core with the defaults).  ``--save DIR`` writes each run's
histories as ``.npz``.
"""
import argparse
import os
import time

import numpy as np

from tire_core.rolling import cleat_setup, free_rolling_slip, run
from tire_core.tire import build_tire

SPEED = 20 / 3.6


def cleat_window(n_around, n_across, dt, run_in=0.03, window=0.05, slip=None):
    """One bench_cleat run; returns (RollingRun of the window, slip, wall time of the window)."""
    tire = build_tire(n_around=n_around, n_across=n_across)
    if slip is None:
        slip = free_rolling_slip(tire, SPEED)
    s = cleat_setup(tire, SPEED, approach=SPEED * run_in, slip=slip)
    run(s, run_in, dt=dt)
    t = time.perf_counter()
    r = run(s, window, dt=dt)
    return r, slip, time.perf_counter() - t


def error(r, ref, c):
    """RMS difference of force component c against ``ref`` on ref's time grid, relative
    to ref's range of that component."""
    y = np.interp(ref.t, r.t, r.force[:, c])
    yr = ref.force[:, c]
    return float(np.sqrt(np.mean((y - yr) ** 2)) / np.ptp(yr))


def table(title, rows, ref):
    print(title)
    print(f"  {'run':>10} {'RTF':>7} {'its/step':>8} {'peak Fz [N]':>11} {'Fx range [N]':>16} "
          f"{'Fx error':>9} {'Fz error':>9}")
    for name, (r, wall) in rows.items():
        rtf = wall / (r.t[-1] - r.t[0] + (r.t[1] - r.t[0]))
        ex, ez = ("reference",) * 2 if r is ref else (f"{error(r, ref, 0):.2%}", f"{error(r, ref, 2):.2%}")
        print(f"  {name:>10} {rtf:7.0f} {r.iterations.mean():8.2f} {r.force[:, 2].max():11.0f} "
              f"{r.force[:, 0].min():7.0f}..{r.force[:, 0].max():<7.0f} {ex:>9} {ez:>9}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--dts", type=float, nargs="*", default=[5e-5, 1e-4, 2e-4, 5e-4, 1e-3])
    ap.add_argument("--meshes", nargs="*", default=["48x10", "64x14", "96x20", "128x26"])
    ap.add_argument("--window", type=float, default=0.05)
    ap.add_argument("--save", default=None)
    a = ap.parse_args(argv)
    if a.save:
        os.makedirs(a.save, exist_ok=True)
    runs = {}

    def keep(key, r, wall):
        runs[key] = (r, wall)
        if a.save:
            np.savez(os.path.join(a.save, f"{key[0]}x{key[1]}_dt{key[2]:g}.npz"), t=r.t, force=r.force,
                     moment=r.moment, iterations=r.iterations, wall=wall)

    slip96 = None
    for dt in sorted(a.dts):
        r, slip96, wall = cleat_window(96, 20, dt, window=a.window, slip=slip96)
        keep((96, 20, dt), r, wall)
    if a.dts:
        rows = {f"{dt:g} s": runs[(96, 20, dt)] for dt in sorted(a.dts)}
        table(f"time step, 96 x 20 mesh (reference: dt = {min(a.dts):g} s)", rows, runs[(96, 20, min(a.dts))][0])
    meshes = sorted((tuple(int(n) for n in m.split("x")) for m in a.meshes), key=lambda m: m[0] * m[1])
    for na, nc in meshes:
        if (na, nc, 1e-4) not in runs:
            r, _, wall = cleat_window(na, nc, 1e-4, window=a.window, slip=slip96 if (na, nc) == (96, 20) else None)
            keep((na, nc, 1e-4), r, wall)
    if meshes:
        rows = {f"{na}x{nc}": runs[(na, nc, 1e-4)] for na, nc in meshes}
        fine = meshes[-1]
        table(f"mesh, dt = 1e-4 s (reference: {fine[0]} x {fine[1]})", rows, runs[(fine[0], fine[1], 1e-4)][0])


if __name__ == "__main__":
    main()
