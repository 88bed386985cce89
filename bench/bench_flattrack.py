"""Cost of the flat track (issue 17): one steady-state point, and the whole MF sweep.

    .venv/bin/python bench/bench_flattrack.py                      # one point, the rig's default mesh
    .venv/bin/python bench/bench_flattrack.py --full --mesh 48x10  # the whole default sweep and the MF fit
    .venv/bin/python bench/bench_flattrack.py --full --out results/bench_flat_track

    # the whole sweep on a local Dask cluster of 2 worker processes, then serially, with the
    # speed-up (serial / parallel, wall and CPU) and the points compared to the bit:
    .venv/bin/python bench/bench_flattrack.py --full --mesh 48x10 --workers 2 --compare --no-point

One point: alpha = 2 deg at 4.5 kN, 2.5 bar, 10 m/s (the issue's conditions), from the
built tire (the inflation, the press-down curve for the load, the free-rolling slip and
the point itself, each timed: wall and CPU).  The full sweep: the flat track's default
sweeps (:mod:`tire_core.rig.flattrack`: 9 slips, 9 slip angles, 5 cambers at 3, 4.5 and
6 kN), the characteristic numbers, the MF 6.1 fit and the residuals of the written file;
with ``--out`` its files (rig.json, CSV, plots, the .tir) are kept there.  ``--workers N``
runs it on a local Dask cluster of N processes (:mod:`tire_core.rig.parallel`); its CPU
is counted twice: the points' own (each point's process time, in its worker: the
inflations, press-downs and free-rolling slips that worker needed included) and every
process's (the client's, and the cluster's processes', read from ``getrusage`` of the
ended children: the start of the workers, their imports and the Dask traffic included).
``--compare`` runs the same sweep serially after it and gives the ratios serial /
parallel of wall and CPU, and whether every point is the same to the bit.  The machine
may be shared: the CPU times and ratios are what compare, not the wall times alone.
"""
import resource
import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from tire_core.rig import Rig  # noqa: E402
from tire_core.rig import flattrack as FT  # noqa: E402
from tire_core.rig.context import RIG_MESH  # noqa: E402
from tire_core.rig.rolling_tests import _free_slip  # noqa: E402
from tire_core.settings import mesh_argument  # noqa: E402


class Clock:
    def __init__(self):
        self.w, self.c = time.perf_counter(), time.process_time()

    def lap(self):
        w, c = time.perf_counter(), time.process_time()
        out = (w - self.w, c - self.c)
        self.w, self.c = w, c
        return out


def one_point(mesh, alpha_deg, load, distance, dt):
    from tire_core.rig import RigSettings
    clk = Clock()
    rig = Rig(None, mesh, settings=RigSettings(dt=dt))
    t_build = clk.lap()
    rig.inflated(FT.FLAT_PRESSURE)
    t_inf = clk.lap()
    d = rig.deflection_at(FT.FLAT_PRESSURE, load)
    t_press = clk.lap()
    s0 = _free_slip(rig, FT.FLAT_PRESSURE, load, FT.FLAT_SPEED)
    t_free = clk.lap()
    p = FT.point(rig, load, alpha=np.radians(alpha_deg), sweep="alpha", distance=distance)
    t_point = clk.lap()
    print(f"mesh {mesh[0]} x {mesh[1]} ({rig.tire.model.n_dof} unknowns), dt {dt:g} s, {FT.FLAT_SPEED:g} m/s, "
          f"{FT.FLAT_PRESSURE / 1e5:g} bar, Fz target {load:g} N (deflection {d * 1e3:.2f} mm), free-rolling slip "
          f"{s0 * 100:.2f} %")
    for name, (w, c) in (("build the tire", t_build), ("inflate", t_inf), ("press-down curve", t_press),
                         ("free-rolling slip (2 runs)", t_free), (f"one point, alpha {alpha_deg:g} deg", t_point)):
        print(f"  {name:32s} {w:8.1f} s wall {c:8.1f} s cpu")
    print(f"  the point: {p.steps} steps ({p.distance:.2f} m), {p.wall / p.steps * 1e3:.1f} ms wall per step, "
          f"settled {p.settled} (drift Fx {p.drift[0]:.1f} N, Fy {p.drift[1]:.1f} N, Mz {p.drift[2]:.2f} N m; "
          f"allowed {p.allowed[0]:.1f}, {p.allowed[1]:.1f}, {p.allowed[2]:.2f})")
    Fz = p.force[2]
    print(f"  Fx {p.force[0]:.1f} N, Fy {p.force[1]:.1f} N, Fz {Fz:.1f} N, Mz {p.moment[2]:.2f} N m: "
          f"Fy/(alpha Fz) {p.force[1] / np.radians(alpha_deg) / Fz:.2f} /rad, "
          f"trail {-p.moment[2] / p.force[1] * 1e3:.1f} mm, "
          f"relaxation length {p.relaxation:.3f} m")
    return p


def _cpu_all():
    """CPU [s] of this process and of its ended children (the cluster's processes, once closed)."""
    me, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def sweep(mesh, dt, workers):
    """The default sweep on a fresh rig; returns (result, wall, cpu of this process, cpu of all)."""
    from tire_core.rig import RigSettings
    rig = Rig(None, mesh, settings=RigSettings(dt=dt))
    done = [0]

    def progress(f):
        if int(f * 20) > done[0]:
            done[0] = int(f * 20)
            print(f"  {f:4.0%} {time.strftime('%H:%M:%S')}", flush=True)
    clk, c_all = Clock(), _cpu_all()
    res = FT.flat_track(rig, progress=progress, workers=workers)
    w, c = clk.lap()
    return rig, res, w, c, _cpu_all() - c_all


def _same(a, b):
    names = ("force", "moment", "drift", "allowed")
    return all(np.array_equal(getattr(p, n), getattr(q, n), equal_nan=True) for p, q in zip(a.points, b.points)
               for n in names) and len(a.points) == len(b.points)


def full(mesh, dt, out, workers=1, compare=False):
    from tire_core.cli.flattrack import summary
    from tire_core.mf.fit import residuals
    from tire_core.mf.flat_track import fit_flat_track, write_flat_track_tir
    from tire_core.mf.tir import MagicFormula
    from tire_core.rig.output import write_csv, write_json
    rig, res, w, c, c_all = sweep(mesh, dt, workers)
    pts_cpu = sum(p.cpu for p in res.points)
    doc = json.loads(json.dumps(res.to_dict(), default=lambda v: v.tolist() if hasattr(v, "tolist") else v))
    how = "serially" if workers == 1 else f"on {workers} Dask workers ({res.runner.get('worker processes used')} used)"
    print(f"whole MF sweep, mesh {mesh[0]} x {mesh[1]}, dt {dt:g} s, {how}: {len(res.points)} points, {w:.0f} s wall, "
          f"{c:.0f} s cpu in this process, {c_all:.0f} s cpu of all processes, {pts_cpu:.0f} s cpu of the points "
          f"({w / len(res.points):.1f} s wall per point, the inflation, press-downs and free-rolling slips included)")
    for line in summary(doc):
        print("  " + line)
    cost = {"wall [s]": w, "cpu this process [s]": c, "cpu all processes [s]": c_all, "cpu of the points [s]": pts_cpu,
            "workers": workers, "points": len(res.points)}
    if compare and workers != 1:
        _, ser, ws, cs, cs_all = sweep(mesh, dt, 1)
        sp = sum(p.cpu for p in ser.points)
        same = _same(ser, res)
        print(f"the same sweep serially: {ws:.0f} s wall, {cs:.0f} s cpu ({cs_all:.0f} s of all processes, {sp:.0f} s of "
              f"the points); serial / parallel: wall {ws / w:.2f}, cpu of all processes {cs_all / c_all:.2f}, cpu of the "
              f"points {sp / pts_cpu:.2f}; every point the same to the bit: {same}")
        cost["serial"] = {"wall [s]": ws, "cpu [s]": cs, "cpu all processes [s]": cs_all, "cpu of the points [s]": sp,
                          "speed-up (serial wall / parallel wall)": ws / w,
                          "cpu ratio (serial / parallel, all processes)": cs_all / c_all,
                          "cpu ratio (serial / parallel, the points)": sp / pts_cpu, "points the same to the bit": same}
    mf, data = fit_flat_track(doc)
    target = out or tempfile.mkdtemp()
    os.makedirs(target, exist_ok=True)
    tir = write_flat_track_tir(os.path.join(target, "shelltire_225_45R17.tir"), doc, mf)
    check = residuals(MagicFormula(tir).params, data)
    print("  MF 6.1 fit and file: the written file at the rig's points, % of each load's peak:")
    for ch, loads in check.items():
        print(f"    {ch}: " + ", ".join(f"{L:g} N rms {v['rms [% of peak]']:.2f} max {v['max [% of peak]']:.2f}"
                                        for L, v in loads.items()))
    if out:
        write_csv(out, res)
        opts = {"flat_track": {"loads": list(FT.LOADS), "kappas": list(FT.KAPPAS), "alphas": list(FT.ALPHAS_DEG),
                               "gammas": list(FT.GAMMAS_DEG), "pressure": FT.FLAT_PRESSURE, "speed": FT.FLAT_SPEED,
                               "distance": FT.DISTANCE, "max_distance": FT.MAX_DISTANCE, "window": FT.WINDOW,
                               "tol": FT.TOL, "dt": dt, "workers": workers}}
        write_json(out, rig, {"flat_track": res}, {"flat_track": (w, c)}, opts)
        with open(os.path.join(out, "bench_cost.json"), "w", encoding="utf-8") as fh:
            json.dump(cost, fh, indent=1)
        from tire_core.cli.flattrack import plots
        plots(out, doc)
        print(f"  wrote {out}/ (and bench_cost.json)")
    return cost


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", type=mesh_argument, default=RIG_MESH, help="AROUNDxACROSS (default the rig's)")
    ap.add_argument("--dt", type=float, default=2e-4, help="time step [s] (default 2e-4, the rig's)")
    ap.add_argument("--alpha", type=float, default=2.0, help="slip angle of the one point [deg]")
    ap.add_argument("--load", type=float, default=FT.NOMINAL_LOAD, help="load of the one point [N]")
    ap.add_argument("--distance", type=float, default=FT.DISTANCE, help="distance before the first check [m]")
    ap.add_argument("--full", action="store_true", help="the whole MF sweep too")
    ap.add_argument("--out", default=None, help="keep the full sweep's files here")
    ap.add_argument("--workers", type=int, default=1, help="the full sweep on a local Dask cluster of N processes")
    ap.add_argument("--compare", action="store_true", help="with --workers N > 1: the full sweep serially too")
    ap.add_argument("--no-point", action="store_true", help="skip the one point")
    a = ap.parse_args(argv)
    if a.workers < 1:
        ap.error(f"--workers {a.workers}: give 1 (serial) or more")
    mesh = tuple(a.mesh)
    if not a.no_point:
        one_point(mesh, a.alpha, a.load, a.distance, a.dt)
    if a.full:
        full(mesh, a.dt, a.out, a.workers, a.compare)
    return 0


if __name__ == "__main__":
    sys.exit(main())
