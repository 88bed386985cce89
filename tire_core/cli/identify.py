"""Identification from the command line (``python -m tire_core.identify targets.toml``, or
``python -m tire_core.cli.identify``): fit the parameters of a targets file
(:mod:`tire_core.identify.targets`) and write ``fitted.toml``, ``report.json`` and
``report.md`` to ``--out``.

The progress bar needs tqdm (optional).
"""
import argparse
import sys

from ..settings import mesh_argument
from ..errors import ModelError
from ..identify import IdentificationError, identify, load_targets, write


def parser():
    ap = argparse.ArgumentParser(prog="python -m tire_core.identify",
                                 description="Fit chosen parameters of a tire definition to target data with the "
                                             "virtual test rig; writes fitted.toml, report.json and report.md.")
    ap.add_argument("targets", help="targets file (TOML; example: tire_core/data/targets_example.toml)")
    ap.add_argument("--out", default="results/identify", help="output folder (default results/identify)")
    ap.add_argument("--workers", type=int, default=None,
                    help="processes evaluating the Jacobian's points in parallel (default the file's, else 1)")
    ap.add_argument("--max-evaluations", type=int, default=None,
                    help="cap on the fit's evaluations (default the file's, else 60)")
    ap.add_argument("--mesh", type=mesh_argument, default=None, help="override the file's mesh, AROUNDxACROSS")
    ap.add_argument("--no-sensitivity", action="store_true",
                    help="skip the sensitivity matrix at the solution (saves one evaluation per parameter)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def _progress(total, quiet):
    """A ``progress(evaluations, best cost, stage)`` callback and a closer."""
    if quiet:
        return None, lambda: None
    try:
        from tqdm import tqdm
    except ImportError:
        def cb(n, cost, stage):
            print(f"  evaluation {n} ({stage}): best cost {cost:.4g}", flush=True)
        return cb, lambda: None
    bar = tqdm(total=total, desc="identify", unit="eval")

    def cb(n, cost, stage):
        if n > bar.total:
            bar.total = n
        bar.n = n
        bar.set_postfix_str(f"{stage}, best cost {cost:.4g}")
        bar.refresh()
    return cb, bar.close


def main(argv=None):
    a = parser().parse_args(argv)
    try:
        problem = load_targets(a.targets)
    except ModelError as exc:
        print(f"targets: {exc}", file=sys.stderr)
        return 2
    if a.mesh is not None:
        problem.mesh = a.mesh
    if a.workers is not None and a.workers < 1:
        print(f"--workers {a.workers} must be >= 1", file=sys.stderr)
        return 2
    budget = problem.max_evaluations if a.max_evaluations is None else a.max_evaluations
    print(f"identify {a.targets}: {len(problem.parameters)} parameters, {len(problem.fit_targets)} targets fitted, "
          f"{len(problem.targets) - len(problem.fit_targets)} held out; tire {problem.definition_source}, "
          f"mesh {problem.mesh[0]} x {problem.mesh[1]}, at most {budget} evaluations")
    cb, close = _progress(budget + len(problem.parameters) + 1, a.quiet)
    try:
        res = identify(problem, workers=a.workers, max_evaluations=budget, progress=cb,
                       sensitivity=False if a.no_sensitivity else None)
    except IdentificationError as exc:
        close()
        print(f"identify: {exc}", file=sys.stderr)
        return 1
    close()
    paths = write(res, a.out)
    r = res.report()
    print(f"{res.status}: cost {res.cost0:.4g} -> {res.cost:.4g} in {res.evaluations} evaluations "
          f"(+{res.sensitivity_evaluations} for the sensitivity), {res.wall:.1f} s")
    for p in r["parameters"]:
        print(f"  {p['name']}: {p['initial']:.5g} -> {p['fitted']:.5g} {p['unit']}"
              + (f" (at the {p['at bound']} bound)" if p["at bound"] else ""))
    for t in r["targets"]:
        print(f"  {t['name']}{'' if t['fit'] else ' (hold-out)'}: target {t['target']:.4g}, initial "
              f"{t['initial']:.4g}, fitted {t['fitted']:.4g} {t['unit']}")
    print("wrote " + ", ".join(paths.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
