"""The rig's subcommands ``flat-track`` and ``mf-fit`` (``python -m tire_core.rig
flat-track|mf-fit [options]``; :mod:`tire_core.cli.rig` dispatches to them).

``flat-track`` runs the steady-state sweeps of :mod:`tire_core.rig.flattrack` (kappa,
alpha, gamma at several loads, each point rolled until it settles) and writes
``rig.json`` (every point, its settling and the characteristic numbers), one CSV per
sweep (``flat_track_kappa.csv``, ``flat_track_alpha.csv``, ``flat_track_gamma.csv``, the
transient of the step in alpha ``flat_track_alpha_step.csv``) and ``flat_track.png``:
Fx(kappa), Fy(alpha), Mz(alpha), Fy(gamma) at each load.

``mf-fit`` runs the same sweeps, or reads a flat-track folder (``--from DIR``), fits the
MF 6.1 pure-slip coefficients (:mod:`tire_core.mf`) and writes the ``.tir`` file, the
fit report ``mf_fit.json`` (the residuals per channel and load as % of the peak, the
file read back and evaluated at the rig's points) and ``mf_fit.png`` (the rig's points
and the file's curves).  Plots need matplotlib, the progress bar tqdm; both optional.
"""
import argparse
import json
import os
import sys

import numpy as np

from ..errors import ModelError
from ..rig import flattrack as FT
from ..rig.context import RIG_DT, RIG_MESH, Rig, RigSettings
from ..settings import mesh_argument
from .press import _bar

SUBCOMMANDS = ("flat-track", "mf-fit")


def _floats(text):
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not vals or not all(np.isfinite(vals)):
        raise argparse.ArgumentTypeError(f"{text!r}: give at least one finite number")
    return vals


def _positive(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number > 0")
    return v


def _loads(text):
    vals = _floats(text)
    if any(v <= 0 for v in vals):
        raise argparse.ArgumentTypeError(f"loads {text!r} must be > 0 [N]")
    return vals


def _workers(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give 1 worker (serial) or more")
    return v


def _scheduler(text):
    from ..rig.parallel import ADDRESS
    if not ADDRESS.match(text.strip()):
        raise argparse.ArgumentTypeError(f"{text!r} is not a Dask scheduler address such as tcp://host:8786")
    return text.strip()


def _sweep_arguments(ap):
    from .rig import _changes
    ap.add_argument("--tire", default=None,
                    help="tire definition TOML, or a bundled tire by name: calibrated (the default), paper, layered")
    ap.add_argument("--size", default=None, help="size string overriding the file's, e.g. '205/55 R16'")
    ap.add_argument("--mesh", type=mesh_argument, default=RIG_MESH,
                    help=f"elements around x across (default {RIG_MESH[0]}x{RIG_MESH[1]})")
    ap.add_argument("--pressure", type=_positive, default=FT.FLAT_PRESSURE, help="inflation [Pa] (default 2.5e5)")
    ap.add_argument("--speed", type=_positive, default=FT.FLAT_SPEED, help="speed [m/s] (default 10)")
    ap.add_argument("--loads", type=_loads, default=list(FT.LOADS),
                    help="target loads [N], comma-separated (default 3000,4500,6000)")
    ap.add_argument("--kappas", type=_floats, default=list(FT.KAPPAS), help="slip ratios of the kappa sweep")
    ap.add_argument("--alphas", type=_floats, default=list(FT.ALPHAS_DEG),
                    help="slip angles of the alpha sweep [deg] (tire_core.lateral's: > 0 heading left of the travel)")
    ap.add_argument("--gammas", type=_floats, default=list(FT.GAMMAS_DEG),
                    help="cambers of the gamma sweep [deg] (> 0 the top to the right)")
    ap.add_argument("--distance", type=_positive, default=FT.DISTANCE,
                    help=f"distance rolled before the first settling check [m] (default {FT.DISTANCE:g})")
    ap.add_argument("--max-distance", type=_positive, default=FT.MAX_DISTANCE,
                    help=f"largest distance of a point [m] (default {FT.MAX_DISTANCE:g})")
    ap.add_argument("--window", type=_positive, default=FT.WINDOW,
                    help=f"averaging window of the settling check and the means [m] (default {FT.WINDOW:g})")
    ap.add_argument("--load-control", choices=FT.LOAD_CONTROLS, default="rolling",
                    help="rolling (default): a calibration roll per load and camber puts the free-rolling Fz on "
                         "the target, every point of it rolls at that deflection; static: at the static press's "
                         "deflection (rolling then carries more)")
    ap.add_argument("--tol", type=_positive, default=FT.TOL,
                    help=f"settling: largest relative change between the last two windows (default {FT.TOL:g})")
    ap.add_argument("--dt", type=_positive, default=RIG_DT, help=f"time step [s] (default {RIG_DT:g})")
    ap.add_argument("--settings", type=_changes, default={}, metavar="NAME=VALUE,...",
                    help="dotted settings of the rolling runs (as the rig's --settings)")
    ap.add_argument("--combined-alphas", type=_floats, default=[], metavar="DEG,...",
                    help="combined slip: the kappa sweep at each of these slip angles [deg] (default none)")
    ap.add_argument("--combined-kappas", type=_floats, default=None, metavar="KAPPA,...",
                    help="the slip ratios of the combined-slip sweeps (default --kappas)")
    ap.add_argument("--workers", type=_workers, default=None,
                    help="run the points in parallel on a local Dask cluster of N processes, one thread each "
                         "(default 1: serially; needs the sweep extra, pip install -e '.[sweep]')")
    ap.add_argument("--scheduler", type=_scheduler, default=None, metavar="tcp://HOST:PORT",
                    help="run the points on the Dask cluster at this scheduler (its workers need ShellTire)")
    ap.add_argument("--no-plots", action="store_true", help="JSON, CSV (and .tir) only")


def flat_track_parser():
    ap = argparse.ArgumentParser(prog="python -m tire_core.rig flat-track",
                                 description="The virtual flat-track rig: steady-state kappa, alpha, camber and load "
                                             "sweeps, each point rolled until its forces settle")
    _sweep_arguments(ap)
    ap.add_argument("--out", default="results/flat_track", help="output folder (default results/flat_track)")
    return ap


def mf_fit_parser():
    ap = argparse.ArgumentParser(prog="python -m tire_core.rig mf-fit",
                                 description="Fit the Magic Formula 6.1 pure-slip coefficients to the flat-track "
                                             "sweeps and write the .tir property file")
    _sweep_arguments(ap)
    ap.add_argument("--from", dest="source", default=None, metavar="DIR", action="append",
                    help="a flat-track output folder (its rig.json) instead of running the sweeps; repeat it to "
                         "fit the points of several runs of the same tire, mesh and conditions together (e.g. "
                         "the pure-slip sweeps and a combined-slip run)")
    ap.add_argument("--fnomin", type=_positive, default=None,
                    help="nominal load FNOMIN [N] (default: the sweeps' load nearest 4500)")
    ap.add_argument("--name", default=None, help="file name of the .tir (default <tire size>.tir)")
    ap.add_argument("--out", default="results/mf", help="output folder (default results/mf)")
    return ap


def _say():
    """Print a line above the progress bar (tqdm's write when the bar is tqdm's)."""
    try:
        from tqdm import tqdm
        return tqdm.write
    except ImportError:
        return print


def run_sweeps(a):
    """The flat track of the parsed arguments: (FlatTrackResult, Rig, cost)."""
    import time
    from ..tire import build_tire
    config = RigSettings.with_settings(dict(a.settings), dt=a.dt)
    tire = build_tire(a.tire, a.size, *a.mesh)
    rig = Rig(tire, settings=config)
    print(f"tire {tire.definition.name} ({tire.definition.size}, {tire.definition.source})"
          f", mesh {a.mesh[0]} x {a.mesh[1]}: "
          f"{tire.model.n_dof} unknowns; {a.pressure / 1e5:g} bar, {a.speed:g} m/s, dt {a.dt:g} s")
    bar, close = _bar(100, "flat track")
    shown = [-1]

    def cb(frac):                   # redraw at whole per cent only (a point calls back every step)
        pc = int(100 * frac)
        if pc != shown[0]:
            shown[0] = pc
            bar(pc / 100.0)
    w, c = time.perf_counter(), time.process_time()
    try:
        res = FT.flat_track(rig, a.loads, a.kappas, a.alphas, a.gammas, a.pressure, a.speed, a.distance,
                            a.max_distance, a.window, a.tol, progress=cb, combined_alphas_deg=a.combined_alphas,
                            combined_kappas=a.combined_kappas, workers=a.workers, scheduler=a.scheduler,
                            say=_say(), load_control=a.load_control)
    finally:
        close()
    return res, rig, (time.perf_counter() - w, time.process_time() - c)


def _write_flat_track(out, res, rig, cost, a):
    from ..rig.output import write_csv, write_json
    os.makedirs(out, exist_ok=True)
    write_csv(out, res)
    options = {"flat_track": {k: getattr(a, k) for k in ("loads", "kappas", "alphas", "gammas", "pressure", "speed",
                                                         "distance", "max_distance", "window", "tol", "dt",
                                                         "load_control", "combined_alphas", "combined_kappas",
                                                         "workers", "scheduler")}}
    write_json(out, rig, {"flat_track": res}, {"flat_track": cost}, options)


def _n(v, scale=1.0, digits=2):
    """A number for the summary (NaN and None, as the JSON keeps NaN, as 'n/a')."""
    if v is None or not np.isfinite(v):
        return "n/a"
    return f"{v * scale:.{digits}f}"


def summary(doc):
    """The characteristic numbers and the settling, one line each (from the result dict)."""
    lines = []
    st = doc.get("settings") or {}
    cal = st.get("load control calibration") or []
    if cal:
        lines.append("load control rolling: the free-rolling Fz at the static deflection " + ", ".join(
            f"{c['rolling Fz there [N]']:.0f} N for {c['Fz target [N]']:g} N"
            + (f" at {c['gamma [deg]']:g} deg" if c["gamma [deg]"] else "") for c in cal)
            + "; every point rolled at the deflection that corrects it")
    elif st.get("load control") == "static":
        lines.append("load control static: every point at the static press's deflection (the rolling Fz differs)")
    for c in doc["characteristic"]:
        lines.append(f"Fz {c['Fz target [N]']:.0f} N (measured {_n(c['Fz measured [N]'], digits=0)}): "
                     f"Kx/Fz {_n(c['Kx/Fz'])}, Ky {_n(c['Ky [N/rad]'], 1e-3, 1)} kN/rad, Ky/Fz "
                     f"{_n(c['Ky/Fz [1/rad]'])} /rad, trail {_n(c['pneumatic trail [m]'], 1e3, 1)} mm, dFy/dgamma "
                     f"{_n(c['camber stiffness dFy/dgamma [N/rad]'], 1e-3)} kN/rad, relaxation length "
                     f"{_n(c['lateral relaxation length [m]'], digits=3)} m")
    pts = doc["points"]
    name = lambda p: (f"{p['sweep']} (kappa {p['kappa']:g}, alpha {p['alpha [deg]']:g} deg, gamma "   # noqa: E731
                      f"{p['gamma [deg]']:g} deg, {p['Fz target [N]']:g} N)")
    failed = [p for p in pts if p.get("error")]
    bad = [p for p in pts if not p["settled"] and not p.get("error")]
    lines.append(f"{len(pts) - len(bad) - len(failed)} of {len(pts)} points settled" + (
        ": NOT settled " + ", ".join(name(p) for p in bad) if bad else ""))
    if failed:
        lines.append(f"{len(failed)} point(s) FAILED: " + "; ".join(f"{name(p)}: {p['error']}" for p in failed))
    r = doc.get("runner") or {}
    if r.get("workers", 1) != 1 or r.get("scheduler"):
        lines.append(f"ran on {r.get('scheduler')} Dask cluster, {r.get('workers')} worker(s), "
                     f"{r.get('worker processes used')} used; points' CPU {_n(r.get('points cpu [s]'), digits=0)} s")
    return lines


def _sweep_and_write(a):
    """Run the sweeps of the arguments ``a``, write them under ``a.out`` and print their
    summary; returns ``(result, cost, doc)``, or None after printing why it failed."""
    try:
        res, rig, cost = run_sweeps(a)
    except ModelError as exc:
        print(f"flat track: {exc}", file=sys.stderr)
        return None
    _write_flat_track(a.out, res, rig, cost, a)
    doc = res.to_dict()
    for line in summary(doc):
        print("  " + line)
    return res, cost, doc


def flat_track_main(argv):
    a = flat_track_parser().parse_args(argv)
    done = _sweep_and_write(a)
    if done is None:
        return 2
    res, cost, doc = done
    print(f"  cost {cost[0]:.1f} s wall, {cost[1]:.1f} s cpu, {len(res.points)} points")
    if not a.no_plots:
        plots(a.out, doc)
        plot_combined(a.out, doc)
    print(f"wrote {a.out}/")
    return 0


def mf_fit_main(argv):
    from ..mf.flat_track import fit_flat_track, write_flat_track_tir
    from ..mf.fit import residuals
    from ..mf.tir import MagicFormula
    a = mf_fit_parser().parse_args(argv)
    if a.source is not None:
        docs = []
        for src in a.source:
            path = os.path.join(src, "rig.json")
            try:
                with open(path, encoding="utf-8") as fh:
                    docs.append(json.load(fh)["results"]["flat_track"])
            except (OSError, KeyError, ValueError) as exc:
                print(f"--from {src}: no flat-track rig.json there ({exc})", file=sys.stderr)
                return 2
            print(f"flat track from {path}: {len(docs[-1]['points'])} points")
        try:
            doc = _merge(docs, a.source)
        except ValueError as exc:
            print(f"--from: {exc}", file=sys.stderr)
            return 2
    else:
        done = _sweep_and_write(a)
        if done is None:
            return 2
        doc = done[2]
    doc = json.loads(json.dumps(doc, default=_jsonable))       # the same plain form as read back with --from
    mf, data = fit_flat_track(doc, a.fnomin)
    os.makedirs(a.out, exist_ok=True)
    size = str(doc.get("tire", {}).get("size", "tire")).replace("/", "_").replace(" ", "")
    name = a.name or f"shelltire_{size}.tir"
    tir = os.path.join(a.out, name)
    write_flat_track_tir(tir, doc, mf, [f"flat-track source: {', '.join(a.source) if a.source else a.out}"])
    back = MagicFormula(tir)
    check = residuals(back.params, data)
    report = {"tir": tir, "FNOMIN [N]": mf.params["FNOMIN"], "convention": "ISO (MF-Tyre): alpha_ISO = -alpha of "
              "tire_core.lateral, Fy, Mz, gamma, kappa unchanged",
              "fitted": mf.fitted, "coefficients": {n: mf.params[n] for names in mf.fitted.values() for n in names},
              "residuals of the fit [% of peak]": mf.report,
              "the written file read back, at the rig's points [% of peak]": check,
              "ranges": mf.ranges, "cost": mf.cost, "points used": {"Fx": int(data.kappa.size),
                                                                   "Fy, Mz": int(data.alpha.size)}}
    with open(os.path.join(a.out, "mf_fit.json"), "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=1, default=_jsonable)
    print(f"  MF 6.1 fit at FNOMIN {mf.params['FNOMIN']:g} N, residuals of the written file at the rig's points:")
    for ch, loads in check.items():
        print(f"    {ch}: " + ", ".join(f"{load:g} N rms {v['rms [% of peak]']:.2f} % max {v['max [% of peak]']:.2f} %"
                                        for load, v in loads.items()))
    bound = {ch: c["at bound"] for ch, c in mf.cost.items() if c["at bound"]}
    if bound:
        print("    at a bound of tire_core.mf.fit.BOUNDS (the data do not pin them): "
              + "; ".join(f"{ch} {' '.join(n)}" for ch, n in bound.items()))
    if not a.no_plots:
        plots(a.out, doc, back.params, name="mf_fit.png")
        plot_combined(a.out, doc, back.params, name="mf_fit_combined.png")
    print(f"wrote {tir} and {a.out}/mf_fit.json")
    return 0


#: what the flat-track runs fitted together must share
SAME = ("pressure [Pa]", "speed [m/s]", "rolling time step [s]", "mesh [around x across]")


def _merge(docs, names):
    """One flat-track result dict of several runs (``--from`` repeated): the points of all
    (a point measured twice is taken from the first run), the loads of all; the runs must
    share pressure, speed, time step, mesh and tire (a ValueError naming what differs)."""
    first = docs[0]
    for d, n in zip(docs[1:], names[1:]):
        for k in SAME:
            if d.get(k) != first.get(k):
                raise ValueError(f"{n} differs from {names[0]} in {k}: {d.get(k)} against {first.get(k)}")
        for k in ("name", "size", "source"):
            if d.get("tire", {}).get(k) != first.get("tire", {}).get(k):
                raise ValueError(f"{n} differs from {names[0]} in the tire's {k}: {d.get('tire', {}).get(k)} "
                                 f"against {first.get('tire', {}).get(k)}")
    if len(docs) == 1:
        return first
    out = dict(first)
    seen, points = set(), []
    for d in docs:
        for p in d["points"]:
            key = (p["Fz target [N]"], p["kappa"], p["alpha [deg]"], p["gamma [deg]"])
            if key not in seen:
                seen.add(key)
                points.append(p)
    out["points"] = points
    out["loads [N]"] = sorted({float(f) for d in docs for f in d["loads [N]"]})
    return out


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(f"{type(v).__name__} is not JSON-able")


def plots(out, doc, params=None, name="flat_track.png"):
    """Fx(kappa), Fy(alpha), Mz(alpha), Fy(gamma) at each load (``doc``: a flat-track
    result dict), with the MF curves of ``params`` (ISO parameters, drawn in the flat
    track's convention) when given; needs matplotlib (skipped without it)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots (pip install 'shelltire[plot]')", file=sys.stderr)
        return None
    from ..mf import equations as E
    pts = doc["points"]
    loads = doc["loads [N]"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    panels = (("kappa", "kappa", 1.0, "Fx [N]", "slip ratio kappa", "Fx(kappa), alpha = gamma = 0"),
              ("alpha", "alpha [deg]", 1.0, "Fy [N]", "slip angle alpha [deg]", "Fy(alpha), kappa = gamma = 0"),
              ("alpha", "alpha [deg]", 1.0, "Mz [N m]", "slip angle alpha [deg]", "Mz(alpha), kappa = gamma = 0"),
              ("gamma", "gamma [deg]", 1.0, "Fy [N]", "camber gamma [deg]", "Fy(gamma), kappa = alpha = 0"))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (sweep, xkey, _, ykey, xlabel, title) in zip(axes.ravel(), panels):
        others = [k for k in ("kappa", "alpha [deg]", "gamma [deg]") if k != xkey]
        for i, L in enumerate(loads):
            sel = sorted((p for p in pts if p["Fz target [N]"] == L and all(p[o] == 0 for o in others)),
                         key=lambda p: p[xkey])
            if len(sel) < 2:
                continue
            col = colours[i % len(colours)]
            x = np.array([p[xkey] for p in sel])
            y = np.array([p[ykey] for p in sel])
            ok = np.array([p["settled"] for p in sel])
            ax.plot(x[ok], y[ok], "o", color=col, ms=5, label=f"rig {L:g} N")
            if (~ok).any():
                ax.plot(x[~ok], y[~ok], "o", mfc="none", color=col, ms=7, label="not settled")
            if params is not None:
                # the file at the rig's own loads: Fz of the points, interpolated along the sweep
                xs = np.linspace(x.min(), x.max(), 121)
                fz = np.interp(xs, x, [p["Fz [N]"] for p in sel])
                if sweep == "kappa":
                    ys = E.fx0(params, xs, fz)
                elif sweep == "alpha":
                    a_iso = -np.radians(xs)
                    ys = E.fy0(params, a_iso, fz) if ykey == "Fy [N]" else E.mz0(params, a_iso, fz)
                else:
                    ys = E.fy0(params, 0.0 * xs, fz, np.radians(xs))
                ax.plot(xs, ys, "-", color=col, lw=1.2, label=f"MF 6.1 file, {fz.min():.0f}-{fz.max():.0f} N")
            else:
                ax.plot(x, y, "-", color=col, lw=0.8)
        ax.set(xlabel=xlabel, ylabel=ykey, title=title)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, f"no {sweep} sweep in this run\n(fewer than two points at a load)", ha="center",
                    va="center", transform=ax.transAxes, fontsize=9, color="0.4")
    return _save(fig, plt, out, name, doc, "Flat track", f", dt {doc['rolling time step [s]']:g} s "
                 f"(tire_core.lateral's signs: alpha > 0 heading left)")


def _save(fig, plt, out, name, doc, what, rest):
    """Title ``what``, pressure, speed, mesh and ``rest``; write ``out/name``; its path."""
    mesh = doc.get("mesh [around x across]", ["?", "?"])
    fig.suptitle(f"{what}, {doc['pressure [Pa]'] / 1e5:g} bar, {doc['speed [m/s]']:g} m/s, mesh {mesh[0]} x "
                 f"{mesh[1]}{rest}", fontsize=9)
    fig.tight_layout()
    path = os.path.join(out, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_combined(out, doc, params=None, name="flat_track_combined.png"):
    """Combined slip: Fx, Fy, Mz and Mx against kappa at each fixed alpha of the
    combined-slip points, with the pure kappa sweep (alpha = 0) for Fx, at each load;
    with ``params`` (ISO) the file's combined-slip Fx and Fy.  None without combined
    points or matplotlib."""
    pts = [p for p in doc["points"] if p["gamma [deg]"] == 0 and not p.get("error")]
    combos = sorted({(p["Fz target [N]"], p["alpha [deg]"]) for p in pts if p["kappa"] != 0 and p["alpha [deg]"] != 0})
    if not combos:
        return None
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    from ..mf import equations as E
    curves = sorted({(L, 0.0) for L, _ in combos} | set(combos))
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (L, a) in enumerate(curves):
        sel = sorted((p for p in pts if p["Fz target [N]"] == L and p["alpha [deg]"] == a), key=lambda p: p["kappa"])
        if len(sel) < 2:
            continue
        col = colours[i % len(colours)]
        k = np.array([p["kappa"] for p in sel])
        ok = np.array([p["settled"] for p in sel])
        for ax, key in zip(axes.ravel(), ("Fx [N]", "Fy [N]", "Mz [N m]", "Mx [N m]")):
            y = np.array([p[key] for p in sel])
            ax.plot(k[ok], y[ok], "o-", color=col, ms=4, lw=0.8, label=f"rig {L:g} N, alpha {a:g} deg")
            if (~ok).any():
                ax.plot(k[~ok], y[~ok], "o", mfc="none", color=col, ms=7)
            if params is not None and key in ("Fx [N]", "Fy [N]") and a != 0:
                ks = np.linspace(k.min(), k.max(), 121)
                fz = np.interp(ks, k, [p["Fz [N]"] for p in sel])
                f = E.fx if key == "Fx [N]" else E.fy
                ax.plot(ks, f(params, ks, -np.radians(a), fz), "--", color=col, lw=1.0, label="MF 6.1 file")
    for ax, key in zip(axes.ravel(), ("Fx [N]", "Fy [N]", "Mz [N m]", "Mx [N m]")):
        ax.set(xlabel="slip ratio kappa", ylabel=key, title=f"{key.split()[0]}(kappa) at fixed alpha, gamma = 0")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, plt, out, name, doc, "Combined slip",
                 " (open markers: not settled; tire_core.lateral's alpha > 0 heading left)")


def main(argv):
    """Dispatch ``argv`` = [subcommand, options...]."""
    cmd, rest = argv[0], list(argv[1:])
    if cmd == "flat-track":
        return flat_track_main(rest)
    if cmd == "mf-fit":
        return mf_fit_main(rest)
    raise SystemExit(f"unknown subcommand {cmd!r}: choose from {', '.join(SUBCOMMANDS)}")
