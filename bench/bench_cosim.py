"""Benchmark: the main job's cleat scenario through the FMU (issues 6 and 15).

Prints the wall time and real-time factor of the cleat runs of ``python -m cosim cleat``
(the FMU's default mesh and settings, 1 ms Gauss-Seidel coupling), the share of the wall
time spent in the master (vehicle, coupling, recording) against inside the FMU, and the
initialization time.  All from one run.

``--reference AxB:dt`` also runs the same quarter vehicle on a refined tire (mesh A x B,
solver.dt, the other FMU parameters at their defaults, the same coupling) and prints, per
speed, the errors of the default run against it: the RMS over the run of the difference
of the wheel's Fz and Fx histories (the default run's interpolated onto the reference's
time grid), relative to the reference's range, with the real-time factors of both
(issue 15: the quarter-car main job within Fz 3 % and Fx 10 % of its refined run).

Run: ``python bench/bench_cosim.py [--speed 20 40 --mesh 128x20 --step 1e-3 --reference 256x24:5e-5]``.
"""
import argparse
import time

import numpy as np

from cosim import scenarios as sc
from cosim.__main__ import parse_mesh


def _setting(text):
    mesh, _, dt = text.partition(":")
    return parse_mesh(mesh), (float(dt) if dt else None)


def errors(run, ref):
    """RMS of (run - ref) / ptp(ref) of Fz and Fx over the reference's time grid."""
    t, tr = run.record.array("t [s]"), ref.record.array("t [s]")
    out = {}
    for k in ("Fz [N]", "Fx [N]"):
        a = np.interp(tr, t, run.record.array(k))
        b = ref.record.array(k)
        out[k] = float(np.sqrt(np.mean((a - b) ** 2)) / np.ptp(b))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, nargs="+", default=[20.0])
    ap.add_argument("--mesh", type=parse_mesh, default=sc.DEFAULT_MESH)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--reference", type=_setting, default=None, help="refined run AxB:dt, e.g. 256x24:5e-5")
    a = ap.parse_args(argv)
    t = time.perf_counter()
    fmu = sc.ensure_fmu()
    t_build = time.perf_counter() - t
    print(f"FMU build {t_build:.1f} s")
    rows = []
    for speed in a.speed:
        r = sc.cleat(speed, mesh=a.mesh, step=a.step, fmu=fmu, progress=False)
        s = r.summary
        print(f"cleat {speed:g} km/h, mesh {a.mesh[0]}x{a.mesh[1]}, communication step {a.step:g} s, {s['steps']} steps")
        print(f"  initialization (probe, inflation, press-down to the load) {s['initialization wall [s]']:.1f} s")
        print(f"  run wall {s['run wall [s]']:.1f} s for {s['simulated [s]']:.3f} s simulated: real-time factor "
              f"{s['real-time factor']:.0f}")
        print(f"  share of the run in the master (vehicle, coupling, recorder): "
              f"{s['share of wall time in the master']:.2%}; inside the FMU: "
              f"{1 - s['share of wall time in the master']:.2%}")
        print(f"  peak Fz {s['peak Fz [N]']:.0f} N (weight {s['weight (m_s + m_u) g [N]']:.0f} N), "
              f"Fx {s['Fx range [N]'][0]:.0f}..{s['Fx range [N]'][1]:.0f} N")
        if a.reference is not None:
            mesh, dt = a.reference
            params = {} if dt is None else {"solver.dt": dt}
            ref = sc.cleat(speed, mesh=mesh, step=a.step, fmu=fmu, progress=False, tire_parameters=params)
            e = errors(r, ref)
            rs = ref.summary
            print(f"  reference {mesh[0]}x{mesh[1]}{'' if dt is None else f', dt {dt:g}'}: real-time factor "
                  f"{rs['real-time factor']:.0f}, peak Fz {rs['peak Fz [N]']:.0f} N, Fx "
                  f"{rs['Fx range [N]'][0]:.0f}..{rs['Fx range [N]'][1]:.0f} N")
            rows.append((speed, e["Fz [N]"], e["Fx [N]"], s["real-time factor"], rs["real-time factor"]))
    if rows:
        print("\nmain job against its refined run (RMS / reference range; targets Fz 3 %, Fx 10 %)")
        print(f"{'speed':>8} {'Fz err':>8} {'Fx err':>8} {'RTF':>6} {'RTF ref':>8} {'ref/run':>8}")
        for speed, ez, ex, r0, r1 in rows:
            print(f"{speed:>5g} km/h {ez:>7.1%} {ex:>7.1%} {r0:>6.0f} {r1:>8.0f} {r1 / r0:>8.1f}")


if __name__ == "__main__":
    main()
