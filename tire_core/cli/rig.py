"""The virtual test rig from the command line (``python -m tire_core.rig``, or
``python -m tire_core.cli.rig``): the measurements of :mod:`tire_core.rig` on the bundled
tire or on ``--tire PATH``, written to ``--out``: ``rig.json`` (every number with its
unit, the tire, mesh and settings, and the cost), one CSV per curve and PNG plots.

Plots need matplotlib, the progress bar tqdm; both are optional.

Two subcommands (:mod:`tire_core.cli.flattrack`): ``python -m tire_core.rig flat-track``
(the steady-state kappa, alpha, camber and load sweeps) and ``python -m tire_core.rig
mf-fit`` (the Magic Formula 6.1 fit and its .tir file); without one, the options above
run the measurements as before.
"""
import argparse
import os
import sys

import numpy as np

from .. import rig as R
from ..rig.context import RIG_DT, RIG_MESH, Rig, RigSettings
from ..settings import mesh_argument
from ..errors import ModelError
from ..tire import build_tire
from .press import _bar


def _floats(text):
    return [float(x) for x in text.split(",") if x.strip()]


def _changes(text):
    """``name=value,...`` of dotted settings (:meth:`tire_core.settings.Settings.with_`),
    each value of the type of the setting's default."""
    from ..rolling import ROLLING_SETTINGS
    out = {}
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        name, eq, value = (x.strip() for x in item.partition("="))
        if not eq or not name:
            raise argparse.ArgumentTypeError(f"setting {item!r} is not name=value, e.g. viscoelastic.loss_factor=0.15")
        obj = ROLLING_SETTINGS
        try:
            for part in name.split("."):
                obj = getattr(obj, part)
        except AttributeError:
            obj = None
        kind = str if isinstance(obj, str) else int if isinstance(obj, int) else float
        try:
            out[name] = kind(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"setting {name} = {value!r} is not a {kind.__name__}") from None
        try:
            ROLLING_SETTINGS.with_(**{name: out[name]})
        except ModelError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return out


def parser():
    ap = argparse.ArgumentParser(prog="python -m tire_core.rig", description=__doc__.split("\n\n")[0].replace("\n", " ").replace("``", "'"),
                                 epilog="subcommands: flat-track (steady-state slip, slip angle, camber and load "
                                        "sweeps), mf-fit (the Magic Formula 6.1 .tir file from them); "
                                        "python -m tire_core.rig flat-track --help")
    ap.add_argument("--tire", default=None,
                    help="tire definition TOML, or a bundled tire by name: calibrated (the default), paper, layered")
    ap.add_argument("--size", default=None, help="size string overriding the file's, e.g. '205/55 R16'")
    ap.add_argument("--mesh", type=mesh_argument, default=RIG_MESH,
                    help=f"elements around x across (default {RIG_MESH[0]}x{RIG_MESH[1]})")
    ap.add_argument("--only", default=",".join(R.MEASUREMENTS),
                    help=f"measurements, comma-separated (default all: {','.join(R.MEASUREMENTS)})")
    ap.add_argument("--pressure", type=float, default=2.5e5,
                    help="inflation of the modes, Kx, rolling and cleat tests [Pa] (default 2.5e5)")
    ap.add_argument("--radius-pressures", type=_floats, default=list(R.static_tests.RADIUS_PRESSURES),
                    help="pressures of the radius growth [Pa], comma-separated")
    ap.add_argument("--stiffness-pressures", type=_floats, default=list(R.static_tests.STIFFNESS_PRESSURES),
                    help="pressures of the load-deflection curves [Pa], comma-separated")
    ap.add_argument("--footprint-loads", type=_floats, default=list(R.static_tests.FOOTPRINT_LOADS),
                    help="footprint loads [N], comma-separated (default 2000,4000,6000)")
    ap.add_argument("--footprint-pressure", type=float, default=R.static_tests.FOOTPRINT_PRESSURE,
                    help="footprint pressure [Pa] (default 2.2e5, real_tires.md)")
    ap.add_argument("--load", type=float, default=R.rolling_tests.ROLLING_LOAD,
                    help="vertical load of the Kx, rolling and cleat tests [N] (default 4000)")
    ap.add_argument("--speed", type=float, default=R.rolling_tests.ROLLING_SPEED,
                    help="speed of the Kx and rolling tests [m/s] (default 10)")
    ap.add_argument("--rolling-distance", type=float, default=R.rolling_tests.RR_DISTANCE,
                    help="distance of the rolling resistance run [m] (default 3)")
    ap.add_argument("--kx-distance", type=float, default=R.rolling_tests.KX_DISTANCE,
                    help="distance of each Kx run [m] (default 1)")
    ap.add_argument("--cleat-speed", type=float, default=R.rolling_tests.CLEAT_SPEED_KMH,
                    help="cleat speed [km/h] (default 20)")
    ap.add_argument("--modes", type=int, default=R.modal.N_MODES, help="modes computed (default 24)")
    ap.add_argument("--dt", type=float, default=RIG_DT, help=f"time step of the rolling runs [s] (default {RIG_DT:g})")
    ap.add_argument("--settings", type=_changes, default={}, metavar="NAME=VALUE,...",
                    help="dotted settings of the rolling runs, e.g. 'viscoelastic.loss_factor=0.15,damping=0' "
                         "(tire_core.settings; default tire_core.rolling.ROLLING_SETTINGS)")
    ap.add_argument("--loss-factor", type=float, default=None,
                    help="the viscoelastic rubber law's loss factor (setting viscoelastic.loss_factor; default 0, "
                         "off); it adds to the Kelvin-Voigt damping unless --settings damping=0 too")
    ap.add_argument("--no-plots", action="store_true", help="JSON and CSV only")
    ap.add_argument("--out", default="results/rig", help="output folder (default results/rig)")
    return ap


def options_from(a):
    """The keyword options of each measurement from the parsed arguments."""
    p = a.pressure
    return {"radius": {"pressures": a.radius_pressures}, "stiffness": {"pressures": a.stiffness_pressures},
            "footprint": {"loads": a.footprint_loads, "pressure": a.footprint_pressure},
            "modes": {"pressure": p, "n_modes": a.modes},
            "kx": {"load": a.load, "speed": a.speed, "pressure": p, "distance": a.kx_distance},
            "rolling": {"load": a.load, "speed": a.speed, "pressure": p, "distance": a.rolling_distance},
            "cleat": {"speed_kmh": a.cleat_speed, "load": a.load, "pressure": p}}


def main(argv=None):
    from .flattrack import SUBCOMMANDS
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in SUBCOMMANDS:
        from .flattrack import main as subcommand
        return subcommand(argv)
    a = parser().parse_args(argv)
    only = [x.strip() for x in a.only.split(",") if x.strip()]
    bad = [x for x in only if x not in R.MEASUREMENTS]
    if bad:
        print(f"unknown measurements {bad}: choose from {', '.join(R.MEASUREMENTS)}", file=sys.stderr)
        return 2
    changes = dict(a.settings)
    if a.loss_factor is not None:
        changes["viscoelastic.loss_factor"] = a.loss_factor
    try:
        config = RigSettings.with_settings(changes, dt=a.dt)
    except ModelError as exc:
        print(f"settings: {exc}", file=sys.stderr)
        return 2
    tire = build_tire(a.tire, a.size, *a.mesh)
    rig = Rig(tire, settings=config)
    print(f"tire {tire.definition.name} ({tire.definition.size}, {tire.definition.source})"
          f", mesh {a.mesh[0]} x {a.mesh[1]}: "
          f"{tire.model.n_dof} unknowns, mass {tire.mass():.2f} kg")
    law = R.rolling_tests.damping_law(rig.config.base)   # (with the tire's own settings under the user's)
    print(f"material damping: Kelvin-Voigt {law['Kelvin-Voigt damping time [s]']:g} s, viscoelastic loss factor "
          f"{law['viscoelastic loss factor']:g}" + (f" ({law['viscoelastic branches']} branches over "
                                                   f"{law['viscoelastic band [Hz]'][0]:g}-"
                                                   f"{law['viscoelastic band [Hz]'][1]:g} Hz)"
                                                   if "viscoelastic branches" in law else ""))
    results, cost = R.run_rig(rig, only, options_from(a), progress=lambda name: _bar(100, name), out=a.out)
    for line in R.summary(results):
        print("  " + line)
    for name, (w, c) in cost.items():
        print(f"  {name:10s} {w:7.1f} s wall {c:7.1f} s cpu")
    if not a.no_plots:
        plots(a.out, results)
    print(f"wrote {a.out}/")
    return 0


def plots(out, results):
    """PNG plots of the results into ``out`` (needs matplotlib; skipped without it)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: JSON and CSV only (pip install 'shelltire[plot]')", file=sys.stderr)
        return
    os.makedirs(out, exist_ok=True)

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(os.path.join(out, name), dpi=110)
        plt.close(fig)

    r = results.get("radius")
    if r is not None:
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        ax[0].plot(r.pressure / 1e5, (r.radius - r.radius[0]) * 1e3, "o-", label="unloaded radius")
        ax[0].plot(r.pressure / 1e5, (r.width - r.width[0]) * 1e3, "s-", label="section width")
        ax[0].plot([0, r.pressure[-1] / 1e5], [0, 2.0 * r.pressure[-1] / 1e5], "k--", lw=1,
                   label="2 mm/bar (real_tires.md)")
        ax[0].set(xlabel="pressure [bar]", ylabel="change [mm]", title="Inflation growth")
        ax[0].legend()
        for p, (y, rr) in r.profiles.items():
            ax[1].plot(y * 1e3, rr * 1e3, label=f"{p / 1e5:g} bar")
        ax[1].set(xlabel="y [mm]", ylabel="outer radius [mm]", title="Outer profile")
        ax[1].legend(fontsize=8)
        save(fig, "radius.png")
    k = results.get("stiffness")
    if k is not None:
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for p, d, f in zip(k.pressure, k.deflection, k.force):
            ax.plot(d * 1e3, f / 1e3, "o-", ms=3, label=f"{p / 1e5:g} bar")
        ref = np.array([5, 10, 15, 20, 25, 30, 35.0])
        ax.plot(ref, [1.258, 2.533, 3.825, 5.135, 6.463, 7.808, 9.171], "k--", label="Continental 225/50 R18, MF 6.2")
        ax.plot(ref, [1.027, 2.089, 3.185, 4.315, 5.480, 6.679, 7.912], "k:", label="TNO 205/60 R15, MF 6.2")
        ax.set(xlabel="deflection from first contact [mm]", ylabel="Fz [kN]", title="Load-deflection, flat ground")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "load_deflection.png")
    f = results.get("footprint")
    if f is not None:
        n = len(f.prints)
        fig, axes = plt.subplots(1, n, figsize=(4 * n, 4), sharey=True, squeeze=False)
        vmax = max(fp.points[:, 2].max() for fp in f.prints) / 1e6
        sc = None
        for ax, fp in zip(axes[0], f.prints):
            near = np.abs(fp.points[:, 0]) < 0.15
            ax.plot(fp.points[near, 0] * 1e3, fp.points[near, 1] * 1e3, ".", color="0.85", ms=2)
            on = fp.points[:, 2] > 0
            sc = ax.scatter(fp.points[on, 0] * 1e3, fp.points[on, 1] * 1e3, c=fp.points[on, 2] / 1e6, s=8,
                            cmap="viridis", vmin=0, vmax=vmax)
            ax.set(xlabel="x [mm]", title=f"{fp.load / 1e3:.1f} kN: {fp.length * 1e3:.0f} x {fp.width * 1e3:.0f} mm",
                   aspect="equal")
        axes[0][0].set_ylabel("y [mm]")
        if sc is not None:
            fig.colorbar(sc, ax=axes[0].tolist(), label="contact pressure [MPa]")
        fig.suptitle(f"Footprint at {f.pressure / 1e5:g} bar")
        fig.savefig(os.path.join(out, "footprint.png"), dpi=110)
        plt.close(fig)
    m = results.get("modes")
    if m is not None and m.shapes is not None:
        show = [i for i, md in enumerate(m.modes) if md.frequency > 0][:8]
        fig, axes = plt.subplots(2, 4, figsize=(13, 6.5), subplot_kw={"aspect": "equal"})
        th = np.r_[m.angle, m.angle[:1]]
        for ax, i in zip(axes.ravel(), show):
            s = np.vstack([m.shapes[i], m.shapes[i][:1]])
            R0, a = 1.0, 0.25
            ax.plot(R0 * np.sin(th), R0 * np.cos(th), color="0.8")
            x = (R0 + a * s[:, 0]) * np.sin(th) + a * s[:, 1] * np.cos(th)
            z = (R0 + a * s[:, 0]) * np.cos(th) - a * s[:, 1] * np.sin(th)
            ax.plot(x, z, "b-", label="in-plane")
            ax.plot(R0 * np.sin(th), R0 * np.cos(th) + 0 * th, alpha=0)
            ax.scatter(R0 * np.sin(th), R0 * np.cos(th), c=s[:, 2], cmap="coolwarm", vmin=-1, vmax=1, s=10)
            ax.set_title(f"{m.modes[i].frequency:.1f} Hz\n{m.modes[i].label}", fontsize=9)
            ax.axis("off")
        fig.suptitle(f"Modes, rim clamped, {m.pressure / 1e5:g} bar: tread centre line (side view; colour: axial)")
        save(fig, "modes.png")
    x = results.get("kx")
    if x is not None:
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for kap, (d, fx, _) in zip(x.slips, x.histories):
            ax[0].plot(d, fx, label=f"kappa = {kap:+g}")
        ax[0].set(xlabel="distance [m]", ylabel="Fx [N]", title="Kx runs (prescribed spin)")
        ax[0].legend()
        ax[1].plot(x.slips, x.fx, "o-")
        ax[1].set(xlabel="kappa", ylabel="mean Fx [N]", title=f"Kx = {x.kx / 1e3:.1f} kN, Kx/Fz = {x.kx / x.fz.mean():.1f}")
        save(fig, "kx.png")
    rr = results.get("rolling")
    if rr is not None:
        h = rr.history
        fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        ax[0].plot(h["x [m]"], h["Fx [N]"])
        ax[0].axhline(rr.fx, color="k", ls="--", lw=1)
        ax[0].set(ylabel="Fx [N]", title=f"Free spin at zero torque: -Fx/Fz = {rr.rrc_force:.4f}, "
                                        f"power balance {rr.rrc_power:.4f}")
        ax[1].plot(h["x [m]"], h["rim power on the tire [W]"], lw=0.8, label="rim power")
        ax[1].plot(h["x [m]"], h["damping dissipation [W]"], lw=0.8, label="damping dissipation")
        ax[1].plot(h["x [m]"], -h["contact power on the tire [W]"], lw=0.8, label="contact power out of the tire")
        ax[1].set(xlabel="distance [m]", ylabel="[W]")
        ax[1].legend(fontsize=8)
        save(fig, "rolling_resistance.png")
    c = results.get("cleat")
    if c is not None:
        h = c.history
        fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        ax[0].plot(h["x [m]"], h["Fz [N]"])
        ax[0].set(ylabel="Fz [N]", title=f"Cleat 10 x 20 mm at {c.speed * 3.6:g} km/h ({c.spin} spin)")
        ax[1].plot(h["x [m]"], h["Fx [N]"])
        ax[1].set(xlabel="axle travel [m]", ylabel="Fx [N]")
        save(fig, "cleat.png")
