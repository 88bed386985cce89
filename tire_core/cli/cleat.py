"""The fixed-axle cleat test, the standard lab test, from the command line.

``python -m tire_core.cli.cleat --out results/cleat`` rolls the default tire (2.5 bar, axle
held 20 mm below first contact) at constant speed over the 10 x 20 mm cleat, at 20 and
40 km/h, on two rigs: the rim spinning at the free-rolling rate (prescribed spin) and the
wheel free on its bearing with the rim's inertia (free spin, as on a drum or a flat-plank
rig).  It writes for each speed and rig a CSV of the rim force, moment and spin rate time
histories (``cleat_20kmh_prescribed.csv``, ``cleat_20kmh_free.csv``, ...), and one PNG of
Fx, Fz and the spin rate against the distance travelled.
"""
import argparse
import csv
import os
import sys

import numpy as np

from ..settings import for_tire
from ..rolling import (DEFAULT_DAMPING, DEFAULT_FRICTION, ROLLING_SETTINGS, SPIN_INERTIA, SPINS, cleat_setup,
                       free_rolling_slip, run)
from ..tire import build_tire

#: what the rigs are called in the output
RIG_LABELS = {"prescribed": "prescribed spin", "free": "free spin"}


def cleat_run(tire, speed_kmh, distance=0.35, cleat_x=None, dt=1e-4, deflection=0.02, settings=ROLLING_SETTINGS,
              progress=None, calibrate=True, spin="prescribed", spin_inertia=SPIN_INERTIA, slip=None, frames=None):
    """Fixed-axle cleat run; returns the :class:`~tire_core.rolling.RollingRun`.

    The axle starts ``cleat_x`` before the cleat (default: 10 mm more than the distance
    at which the cleat would touch the pressed tire, :func:`~tire_core.rolling.cleat_clearance`;
    0.153 m for the default tire) and travels ``distance`` [m].  ``spin`` is the rig
    (:data:`~tire_core.rolling.SPINS`): "prescribed" spins the rim at a fixed rate,
    "free" lets the wheel spin on its bearing with the inertia ``spin_inertia``
    [kg m^2] of rim, hub and brake.  The spin is (or starts at) ``slip`` relative to
    speed / (R0 - deflection/3); by default, with ``calibrate``, the free-rolling slip
    found by :func:`~tire_core.rolling.free_rolling_slip` (two short runs on flat ground
    first), else 0.  ``frames(setup, state)``, if given, is called after every step (the
    VTK series of ``--vtk``).
    """
    v = speed_kmh / 3.6
    if slip is None:
        slip = free_rolling_slip(tire, v, deflection, settings=settings) if calibrate else 0.0
    s = cleat_setup(tire, v, deflection, cleat_x=cleat_x, slip=slip, settings=settings, spin=spin,
                    spin_inertia=spin_inertia)
    t_end = dt * max(1, int(round(distance / v / dt)))
    r = run(s, t_end, dt=dt, progress=progress,
            callback=None if frames is None else (lambda st, info: frames(s, st)))
    r.cleat_x = s.cleat_x
    return r


def _vtk_frames(folder, name, every):
    """A ``frames(setup, state)`` callback writing every ``every``-th step to a
    :class:`~tire_core.cli.vtk.VtkSeries` (the first step included)."""
    from .vtk import VtkSeries, frame_fields
    series = VtkSeries(folder, name)
    count = [0]

    def frames(setup, state):
        if count[0] % every == 0:
            series.add(state.t, setup.model, state.X, state.D, frame_fields(setup, state))
        count[0] += 1
    return frames


def _animation_frames(every):
    """The frame collector of ``--animate`` (None without matplotlib, said once)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("matplotlib not installed: no animation", file=sys.stderr)
        return None
    from .animate import Frames
    return Frames(every)


def _write_animation(frames, path, title):
    from .animate import write_gif
    write_gif(frames, path, title)
    print(f"wrote {path} ({len(frames.t)} frames)")


def csv_name(speed_kmh, spin):
    """File name of a run's time histories: the speed and the rig."""
    return f"cleat_{speed_kmh:g}kmh_{spin}.csv"


def _progress_bar(desc):
    try:
        from tqdm import tqdm
    except ImportError:
        return None, None
    bar = tqdm(total=100, desc=desc, unit="%")

    def progress(f):
        bar.n = round(100 * f)
        bar.refresh()
    return bar, progress


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tire_core.cli.cleat", description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, nargs="+", default=[20.0, 40.0], help="speeds [km/h] (default 20 40)")
    ap.add_argument("--rig", nargs="+", choices=SPINS, default=list(SPINS),
                    help="the rigs: prescribed spin, free spin on the bearing (default both)")
    ap.add_argument("--spin-inertia", type=float, default=SPIN_INERTIA,
                    help=f"free spin: inertia of rim, hub and brake [kg m^2] (default {SPIN_INERTIA}, the quarter "
                         f"car's)")
    ap.add_argument("--tire", default=None,
                    help="tire definition TOML, or a bundled tire by name: calibrated (the default), paper, layered")
    ap.add_argument("--around", type=int, default=96)
    ap.add_argument("--across", type=int, default=20)
    ap.add_argument("--dt", type=float, default=1e-4, help="time step [s]")
    ap.add_argument("--distance", type=float, default=0.35, help="axle travel [m]")
    ap.add_argument("--friction", type=float, default=None,
                    help=f"friction coefficient (default: the tire's own, else {DEFAULT_FRICTION:g})")
    ap.add_argument("--damping", type=float, default=None,
                    help=f"Kelvin-Voigt damping time [s] (default: the tire's own, else {DEFAULT_DAMPING:g})")
    ap.add_argument("--no-calibrate", action="store_true", help="spin at (or start the free spin at) "
                                                                "speed / (R0 - deflection/3) as it is")
    ap.add_argument("--vtk", type=int, default=0, metavar="N",
                    help="write the deformed tire every N steps as a VTU time series with a .pvd index "
                         "(ParaView; meshio): displacement, contact pressure, tread deflection, membrane "
                         "strains; 0 = none (default)")
    ap.add_argument("--animate", type=int, default=0, metavar="N",
                    help="write a GIF of the deforming tire (side view and contact patch) from every N-th step "
                         "(matplotlib); 0 = none (default)")
    ap.add_argument("--out", default="results/cleat")
    a = ap.parse_args(argv)
    for flag, n in (("--vtk", a.vtk), ("--animate", a.animate)):
        if n < 0:
            ap.error(f"{flag} {n}: the interval must be a whole number of steps >= 0 (0 = none)")
    rigs = list(dict.fromkeys(a.rig))
    os.makedirs(a.out, exist_ok=True)
    tire = build_tire(a.tire, None, a.around, a.across)
    # the rolling defaults, the tire's own settings over them, what was asked for over those
    asked = {k: v for k, v in (("contact.friction.coefficient", a.friction), ("damping", a.damping)) if v is not None}
    settings = for_tire(tire, ROLLING_SETTINGS, asked)
    runs = {}
    for v in a.speed:
        # one free-rolling spin per speed: the prescribed rig spins at it, the free one starts there
        slip = free_rolling_slip(tire, v / 3.6, settings=settings) if not a.no_calibrate else 0.0
        for rig in rigs:
            bar, progress = _progress_bar(f"cleat at {v:g} km/h, {RIG_LABELS[rig]}")
            name = f"cleat_{v:g}kmh_{rig}"
            callbacks = [_vtk_frames(os.path.join(a.out, "vtk"), name, a.vtk)] if a.vtk else []
            anim = _animation_frames(a.animate) if a.animate else None
            if anim is not None:
                callbacks.append(anim)
            frames = (lambda setup, state: [f(setup, state) for f in callbacks]) if callbacks else None
            r = cleat_run(tire, v, distance=a.distance, dt=a.dt, settings=settings, progress=progress, spin=rig,
                          spin_inertia=a.spin_inertia, slip=slip, frames=frames)
            if anim is not None:
                _write_animation(anim, os.path.join(a.out, f"{name}.gif"),
                                 f"{v:g} km/h, {RIG_LABELS[rig]}, {a.around} x {a.across}")
            if bar is not None:
                bar.close()
            runs[v, rig] = r
            cols = r.as_columns()
            with open(os.path.join(a.out, csv_name(v, rig)), "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(list(cols))
                w.writerows(np.column_stack(list(cols.values())).tolist())
            rtf = r.wall / r.t[-1]
            F = r.force
            print(f"{v:g} km/h, {RIG_LABELS[rig]}: {len(r.t)} steps, Fz {F[:, 2].min():.0f}..{F[:, 2].max():.0f} N, "
                  f"Fx {F[:, 0].min():.0f}..{F[:, 0].max():.0f} N, spin {r.omega.min():.3f}..{r.omega.max():.3f} "
                  f"rad/s, {r.iterations.mean():.1f} Newton iterations per step, wall {r.wall:.1f} s, real-time "
                  f"factor {rtf:.0f}")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: CSV only", file=sys.stderr)
        return 0
    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (v, rig), r in runs.items():
        style = dict(color=colours[a.speed.index(v) % len(colours)], ls="-" if rig == "prescribed" else "--",
                     label=f"{v:g} km/h, {RIG_LABELS[rig]}")
        ax[0].plot(r.x, r.force[:, 2] / 1e3, **style)
        ax[1].plot(r.x, r.force[:, 0] / 1e3, **style)
        ax[2].plot(r.x, r.omega, **style)
    ax[0].set(ylabel="Fz on the rim [kN]", title=f"Fixed-axle cleat test, 10 x 20 mm cleat at x = {r.cleat_x:.3f} m")
    ax[1].set(ylabel="Fx on the rim [kN]")
    ax[2].set(ylabel="rim spin rate [rad/s]", xlabel="axle position x [m]")
    for x in ax:
        x.grid(alpha=0.3)
        x.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "cleat.png"), dpi=120)
    print(f"wrote {a.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
