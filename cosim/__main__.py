"""Command line: ``python -m cosim {cleat,drop,sine,random} [options]``.

Builds the FMU (dist/ShellTire.fmu) unless ``--fmu`` names one, runs the scenario with
the quarter vehicle's defaults, and writes CSV, PNG and a summary to ``--out``.
"""
import argparse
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
    if a.duration is not None and a.duration < a.step:
        ap.error(f"argument --duration: {a.duration:g} s is shorter than one communication step (--step {a.step:g} s)")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m cosim", description="Quarter vehicle on the ShellTire FMU")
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
    ap.add_argument("--height", type=number(float("-inf"), unit="m"), default=None,
                    help="cleat height [m] (0.010) or drop height of the tread above the road [m] (0.02)")
    ap.add_argument("--duration", type=number(unit="s"), default=None, help="drop: simulated time [s] (0.6)")
    ap.add_argument("--distance", type=number(unit="m"), default=None, help="sine/random: distance driven [m]")
    ap.add_argument("--iso-class", default="C", type=str.upper, choices=sorted(ISO8608_GD),
                    help="random: ISO 8608 class A-H (C)")
    ap.add_argument("--seed", type=count, default=1, help="random: seed of the profile (1)")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    check(ap, a)      # every argument is checked before the FMU is built or a run starts
    common = dict(out=a.out, mesh=a.mesh, step=a.step, coupling=a.coupling, iterate=a.iterate, fmu=a.fmu,
                  progress=not a.no_progress)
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
