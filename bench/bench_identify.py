"""Cost of one identification evaluation per measurement (tire_core.identify): builds the
tire at its definition's values and runs each kind of target once on a chosen mesh,
printing the wall seconds of the build and of each rig measurement.  A fit costs about
(1 + parameters) such evaluations per iteration, the Jacobian's points in parallel with
--workers.

    python bench/bench_identify.py --mesh 48x10 [--only radius_growth,kx_fz]
"""
import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from tire_core.identify import evaluate, parse_targets  # noqa: E402

#: one target of each kind (values are irrelevant: only the model's side is run)
TARGETS = {
    "radius_growth": {"value": 2.0, "unit": "mm/bar"},
    "load_deflection": {"value": 2500.0, "unit": "N", "deflection": 0.010},
    "footprint_length": {"value": 132.0, "unit": "mm", "load": 4000.0},
    "mode_frequency": {"value": 76.6, "unit": "Hz", "mode": "in-plane translation"},
    "kx_fz": {"value": 20.0, "unit": "-"},
    "rolling_resistance": {"value": 0.009, "unit": "-"},
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="48x10", help="AROUNDxACROSS (default 48x10)")
    ap.add_argument("--only", default=",".join(TARGETS), help="kinds of targets, comma-separated")
    a = ap.parse_args(argv)
    mesh = [int(x) for x in a.mesh.lower().split("x")]
    for kind in [k.strip() for k in a.only.split(",") if k.strip()]:
        spec = {"identify": {"mesh": mesh},
                "parameters": {"materials.tread.E1": {"bounds": [1.0e8, 2.0e10]}},
                "targets": [dict(TARGETS[kind], name=kind, measure=kind)]}
        pr = parse_targets(spec)
        t = time.perf_counter()
        ev = evaluate(pr, pr.initial)
        wall = time.perf_counter() - t
        cost = ", ".join(f"{k} {v:.2f} s" for k, v in ev["cost"].items())
        print(f"{kind:20s} {wall:7.2f} s  ({cost}){'  ERROR ' + ev['error'] if ev['error'] else ''}"
              f"  value {ev['values'].get(kind, float('nan')):.4g} {TARGETS[kind]['unit']}", flush=True)


if __name__ == "__main__":
    main()
