"""Command line: ``python -m cosim {cleat,drop,sine,random} [options]``, and
``python -m cosim sweep cleat --speed ... --height ... --pressure ...`` (:mod:`cosim.sweep`).

Builds the FMU (dist/ShellTire.fmu) unless ``--fmu`` names one, runs the scenario with
the quarter vehicle's defaults, and writes CSV, PNG and a summary to ``--out``.
"""
import argparse
import os
import sys

from tire_core.settings import mesh_argument

from . import scenarios as sc
from .roads import ISO8608_GD


#: argparse type of ``--mesh AROUNDxACROSS`` (bench/ imports it by this name)
parse_mesh = mesh_argument


def number(lo=0.0, strict=True, unit=""):
    """An argparse type: a finite float above ``lo`` (at least ``lo`` unless ``strict``)."""
    def parse(text):
        try:
            return sc.check_number("value", text, lo, strict, unit)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} must be a finite number {'>' if strict else '>='} {lo:g} "
                                             f"[{unit}]") from None
    return parse


def count(text):
    """An argparse type: an integer >= 0."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= 0")
    return n


def check(ap, a):
    """The checks that depend on the scenario or on two arguments, before any work."""
    if a.height is not None:
        if a.scenario == "cleat" and a.height <= 0:
            ap.error(f"argument --height: {a.height:g} must be > 0 [m] (the cleat's height)")
        if a.scenario == "drop" and a.height < 0:
            ap.error(f"argument --height: {a.height:g} must be >= 0 [m] (the tread's height above the road)")
    try:
        sc.frame_output(a.vtk, a.animate, out=a.out)
    except (ValueError, RuntimeError) as exc:
        ap.error(f"argument --vtk/--animate: {exc}")
    if a.duration is not None and a.duration < a.step:
        ap.error(f"argument --duration: {a.duration:g} s is shorter than one communication step (--step {a.step:g} s)")
    if a.tire is not None:
        from tire_core import ModelError
        from tire_core.tire import load_definition
        try:
            load_definition(a.tire)
        except ModelError as exc:
            ap.error(f"argument --tire: {exc}")


def sweep_main(argv):
    """``python -m cosim sweep cleat --speed ... --height ... --pressure ...``: the grid on
    Dask distributed (:mod:`cosim.sweep`)."""
    from . import sweep
    ap = argparse.ArgumentParser(prog="python -m cosim sweep",
                                 description="A grid of scenario cases on Dask distributed: every combination of "
                                             "the lists, each case written under OUT/cases/<hash>/ as it finishes "
                                             "(a rerun skips finished cases), the table OUT/sweep.csv and the plots "
                                             "OUT/sweep.png rebuilt from them. Needs pip install -e \".[sweep]\".")
    ap.add_argument("scenario", choices=sweep.SCENARIOS)
    ap.add_argument("--speed", type=number(unit="km/h"), nargs="+", default=[20.0, 40.0],
                    help="forward speeds [km/h] (20 40)")
    ap.add_argument("--height", type=number(unit="m"), nargs="+", default=[0.010], help="cleat heights [m] (0.010)")
    ap.add_argument("--pressure", type=number(strict=False, unit="Pa"), nargs="+", default=[sweep.DEFAULT_PRESSURE],
                    help=f"inflation pressures, gauge [Pa] ({sweep.DEFAULT_PRESSURE:g})")
    ap.add_argument("--mesh", type=parse_mesh, default=sc.DEFAULT_MESH,
                    help=f"tire mesh AROUNDxACROSS ({sc.DEFAULT_MESH[0]}x{sc.DEFAULT_MESH[1]})")
    ap.add_argument("--step", type=number(unit="s"), default=1e-3, help="communication step [s] (1e-3)")
    ap.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default="gauss-seidel")
    ap.add_argument("--iterate", action="store_true", help="iterate each step to a converged interface force")
    ap.add_argument("--beyond", type=number(unit="m"), default=None,
                    help="end each run when the cleat is this far behind the wheel centre [m] (default: when the "
                         "response has settled)")
    ap.add_argument("--fmu", default=None, help="use this FMU instead of building dist/ShellTire.fmu")
    ap.add_argument("--out", default="results/sweep", help="folder of the sweep (default results/sweep)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on the existing Dask cluster at ADDRESS (tcp://host:8786); default: a local cluster")
    ap.add_argument("--workers", type=count, default=None,
                    help="worker processes of the local cluster (default: one per core)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--no-plot", action="store_true")
    a = ap.parse_args(argv)
    if a.workers is not None and a.scheduler is not None:
        ap.error("argument --workers: the local cluster's; the cluster at --scheduler has its own workers")
    if a.workers == 0:
        ap.error("argument --workers: 0 must be an integer >= 1")
    options = {"coupling": a.coupling, "iterate": a.iterate}
    if a.beyond is not None:
        options["beyond"] = a.beyond
    try:
        cases = sweep.grid(a.scenario, a.speed, a.height, a.pressure, mesh=a.mesh, step=a.step, **options)
        sweep.require_dask()
        r = sweep.run_sweep(cases, a.out, fmu=a.fmu, scheduler=a.scheduler, workers=a.workers,
                            progress=not a.no_progress, plot=not a.no_plot)
    except (ValueError, FileNotFoundError, RuntimeError, ImportError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"sweep: {len(r.keys)} case(s): {r.ran} run, {r.skipped} finished before, {len(r.retried)} retried, "
          f"{len(r.failed)} failed")
    for k in r.failed:
        print(f"  failed: {k} (see {a.out}/cases/{k}/error.json)")
    print("  wrote " + ", ".join(str(f) for f in r.files))
    return 1 if r.failed else 0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["sweep"]:
        return sweep_main(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m cosim", description="Quarter vehicle on the ShellTire FMU",
                                 epilog="python -m cosim sweep --help: a grid of cases on Dask distributed")
    ap.add_argument("scenario", choices=sorted(sc.SCENARIOS))
    ap.add_argument("--out", default="results", help="folder for CSV, PNG and summary (default results)")
    ap.add_argument("--speed", type=number(unit="km/h"), nargs="+", default=None,
                    help="forward speed(s) [km/h] (cleat: 20 40; sine: 30; random: 50)")
    ap.add_argument("--mesh", type=parse_mesh, default=sc.DEFAULT_MESH,
                    help=f"tire mesh AROUNDxACROSS ({sc.DEFAULT_MESH[0]}x{sc.DEFAULT_MESH[1]})")
    ap.add_argument("--step", type=number(unit="s"), default=1e-3, help="communication step [s] (1e-3)")
    ap.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default="gauss-seidel")
    ap.add_argument("--iterate", action="store_true", help="iterate each step to a converged interface force")
    ap.add_argument("--fmu", default=None, help="use this FMU instead of building dist/ShellTire.fmu")
    ap.add_argument("--tire", default=None,
                    help="tire definition TOML, or the name of a bundled tire: calibrated (the default, fitted to "
                         "real tires), paper (the paper's Table 1 tire), layered")
    ap.add_argument("--height", type=number(float("-inf"), unit="m"), default=None,
                    help="cleat height [m] (0.010) or drop height of the tread above the road [m] (0.02)")
    ap.add_argument("--duration", type=number(unit="s"), default=None, help="drop: simulated time [s] (0.6)")
    ap.add_argument("--distance", type=number(unit="m"), default=None, help="sine/random: distance driven [m]")
    ap.add_argument("--iso-class", default="C", type=str.upper, choices=sorted(ISO8608_GD),
                    help="random: ISO 8608 class A-H (C)")
    ap.add_argument("--seed", type=count, default=1, help="random: seed of the profile (1)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--vtk", type=count, default=0, metavar="N",
                    help="the FMU writes the deformed tire every N communication steps to OUT/vtk/<run>.pvd (a VTU "
                         "series for ParaView; meshio): displacement, contact pressure, tread deflection, membrane "
                         "strains; 0 = none (default)")
    ap.add_argument("--animate", type=count, default=0, metavar="N",
                    help="write OUT/<run>.gif of the deforming tire (side view, contact patch from below) from the "
                         "FMU's frames every N communication steps (meshio, matplotlib); with --vtk a multiple of "
                         "it; 0 = none (default)")
    a = ap.parse_args(argv)
    check(ap, a)      # every argument is checked before the FMU is built or a run starts
    common = dict(out=a.out, mesh=a.mesh, step=a.step, coupling=a.coupling, iterate=a.iterate, fmu=a.fmu,
                  progress=not a.no_progress, vtk=a.vtk or None, animate=a.animate or None,
                  tire_parameters=None if a.tire is None else {"tire.definition": os.path.abspath(a.tire)
                                                               if os.path.exists(a.tire) else a.tire})
    try:
        common["fmu"] = sc.ensure_fmu(a.fmu)
        runs = []
        if a.scenario == "cleat":
            for v in a.speed or (20.0, 40.0):
                kw = {} if a.height is None else {"height": a.height}
                runs.append(sc.cleat(v, **kw, **common))
        elif a.scenario == "drop":
            kw = {k: v for k, v in (("height", a.height), ("duration", a.duration)) if v is not None}
            runs.append(sc.drop(**kw, **common))
        elif a.scenario == "sine":
            for v in a.speed or (30.0,):
                kw = {} if a.distance is None else {"distance": a.distance}
                runs.append(sc.sine(speed_kmh=v, **kw, **common))
        else:
            for v in a.speed or (50.0,):
                kw = {} if a.distance is None else {"distance": a.distance}
                runs.append(sc.random_road(a.iso_class, speed_kmh=v, seed=a.seed, **kw, **common))
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for r in runs:
        print(f"{r.name}:")
        sc.print_summary(r.summary)
        print("  wrote " + ", ".join(str(f) for f in r.files))
    return 0


sys.exit(main()) if __name__ == "__main__" else None
