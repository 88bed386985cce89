"""Benchmark: the default cleat scenario through the FMU (issue 6).

Prints the wall time and real-time factor of the 20 km/h cleat run of
``python -m cosim cleat`` (default mesh 48 x 10, 1 ms Gauss-Seidel coupling), the share of
the wall time spent in the master (vehicle, coupling, recording) against inside the FMU,
and the initialization time.  All from one run.

Run: ``python bench/bench_cosim.py [--speed 20 --mesh 48x10 --step 1e-3]``.
"""
import argparse
import time

from cosim import scenarios as sc
from cosim.__main__ import parse_mesh


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--mesh", type=parse_mesh, default=sc.DEFAULT_MESH)
    ap.add_argument("--step", type=float, default=1e-3)
    a = ap.parse_args(argv)
    t = time.perf_counter()
    fmu = sc.ensure_fmu()
    t_build = time.perf_counter() - t
    r = sc.cleat(a.speed, mesh=a.mesh, step=a.step, fmu=fmu, progress=False)
    s = r.summary
    print(f"cleat {a.speed:g} km/h, mesh {a.mesh[0]}x{a.mesh[1]}, communication step {a.step:g} s, {s['steps']} steps")
    print(f"FMU build {t_build:.1f} s; initialization (probe, inflation, press-down to the load) "
          f"{s['initialization wall [s]']:.1f} s")
    print(f"run wall {s['run wall [s]']:.1f} s for {s['simulated [s]']:.3f} s simulated: real-time factor "
          f"{s['real-time factor']:.0f}")
    print(f"share of the run in the master (vehicle, coupling, recorder): {s['share of wall time in the master']:.2%}; "
          f"inside the FMU: {1 - s['share of wall time in the master']:.2%}")
    print(f"peak Fz {s['peak Fz [N]']:.0f} N (weight {s['weight (m_s + m_u) g [N]']:.0f} N), "
          f"Fx {s['Fx range [N]'][0]:.0f}..{s['Fx range [N]'][1]:.0f} N")


if __name__ == "__main__":
    main()
