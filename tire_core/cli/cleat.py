"""The fixed-axle cleat test, the standard lab test, from the command line.

``python -m tire_core.cli.cleat --out results/cleat`` rolls the default tire (2.5 bar, axle
held 20 mm below first contact) at constant speed and spinning at the rolling speed over
the 10 x 20 mm cleat, at 20 and 40 km/h, and writes for each speed a CSV of the rim force
and moment time histories, and one PNG of Fx and Fz against the distance travelled.
"""
import argparse
import csv
import os
import sys

import numpy as np

from ..rolling import DEFAULT_DAMPING, DEFAULT_FRICTION, ROLLING_SETTINGS, cleat_setup, free_rolling_slip, run
from ..tire import build_tire


def cleat_run(tire, speed_kmh, distance=0.35, cleat_x=None, dt=1e-4, deflection=0.02, settings=ROLLING_SETTINGS,
              progress=None, calibrate=True):
    """Fixed-axle cleat run; returns the :class:`~tire_core.rolling.RollingRun`.

    The axle starts ``cleat_x`` before the cleat (default: 10 mm more than the distance
    at which the cleat would touch the pressed tire, :func:`~tire_core.rolling.cleat_clearance`;
    0.153 m for the default tire) and travels ``distance`` [m].  With
    ``calibrate`` the rim spins at the free-rolling speed found by
    :func:`~tire_core.rolling.free_rolling_slip` (two short runs on flat ground first).
    """
    v = speed_kmh / 3.6
    slip = free_rolling_slip(tire, v, deflection, settings=settings) if calibrate else 0.0
    s = cleat_setup(tire, v, deflection, cleat_x=cleat_x, slip=slip, settings=settings)
    t_end = dt * max(1, int(round(distance / v / dt)))
    r = run(s, t_end, dt=dt, progress=progress)
    r.cleat_x = s.cleat_x
    return r


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tire_core.cli.cleat", description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, nargs="+", default=[20.0, 40.0], help="speeds [km/h] (default 20 40)")
    ap.add_argument("--tire", default=None, help="tire definition TOML (default: bundled 225/45 R17)")
    ap.add_argument("--around", type=int, default=96)
    ap.add_argument("--across", type=int, default=20)
    ap.add_argument("--dt", type=float, default=1e-4, help="time step [s]")
    ap.add_argument("--distance", type=float, default=0.35, help="axle travel [m]")
    ap.add_argument("--friction", type=float, default=DEFAULT_FRICTION)
    ap.add_argument("--damping", type=float, default=DEFAULT_DAMPING, help="Kelvin-Voigt damping time [s]")
    ap.add_argument("--no-calibrate", action="store_true", help="spin at speed / (R0 - deflection/3) as it is")
    ap.add_argument("--out", default="results/cleat")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    tire = build_tire(a.tire, None, a.around, a.across)
    runs = {}
    for v in a.speed:
        try:
            from tqdm import tqdm
            bar = tqdm(total=100, desc=f"cleat at {v:g} km/h", unit="%")

            def progress(f, bar=bar):
                bar.n = round(100 * f)
                bar.refresh()
        except ImportError:
            bar, progress = None, None
        settings = ROLLING_SETTINGS.with_(**{"contact.friction.coefficient": a.friction, "damping": a.damping})
        r = cleat_run(tire, v, distance=a.distance, dt=a.dt, settings=settings, progress=progress,
                      calibrate=not a.no_calibrate)
        if bar is not None:
            bar.close()
        runs[v] = r
        path = os.path.join(a.out, f"cleat_{v:g}kmh.csv")
        cols = r.as_columns()
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            w.writerows(np.column_stack(list(cols.values())).tolist())
        rtf = r.wall / r.t[-1]
        print(f"{v:g} km/h: {len(r.t)} steps, Fz {r.force[:, 2].min():.0f}..{r.force[:, 2].max():.0f} N, "
              f"Fx {r.force[:, 0].min():.0f}..{r.force[:, 0].max():.0f} N, {r.iterations.mean():.1f} Newton "
              f"iterations per step, wall {r.wall:.1f} s, real-time factor {rtf:.0f}")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: CSV only", file=sys.stderr)
        return 0
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for v, r in runs.items():
        ax[0].plot(r.x, r.force[:, 2] / 1e3, label=f"{v:g} km/h")
        ax[1].plot(r.x, r.force[:, 0] / 1e3, label=f"{v:g} km/h")
    ax[0].set(ylabel="Fz on the rim [kN]", title=f"Fixed-axle cleat test, 10 x 20 mm cleat at x = {r.cleat_x:.3f} m")
    ax[1].set(ylabel="Fx on the rim [kN]", xlabel="axle position x [m]")
    for x in ax:
        x.grid(alpha=0.3)
        x.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "cleat.png"), dpi=120)
    print(f"wrote {a.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
