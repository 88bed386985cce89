"""Benchmark: the kept factorization and the chord predictor turned with the rim
(``MidpointIntegrator.corotate``, tire_core/dynamics.py), on and off, for the bundled
tires.

Each run is the force element the FMU wraps (tire_core.interface.build_element) with
the FMU's settings (mesh 128 x 20 unless --mesh, 8 contact points per edge, dt 4e-4 s,
contraction 0.3), initialized at 4 kN on a 10 mm cleat 0.25 m ahead, then driven at
20 km/h with the rim's spin v / (R0 - d/3) and its quaternion turned with it, in
communication steps of 1 ms (3 substeps each).  Printed per tire and setting: the CPU
time per communication step (this process, one thread), the Newton iterations and
factorizations per step, and the largest difference of the rim force between on and
off, which must be at the Newton tolerance only (the same residual judges both).

Runs alternate on/off per tire, so a change of machine load hits both alike; compare
the ratios within one run.

Run: ``python bench/bench_corotate.py [--mesh 128x20] [--steps 40] [--tires paper calibrated]``
"""
import argparse
import os
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "tire_core" / "data"
TIRES = {"paper": DATA / "225_45R17_paper.toml", "calibrated": DATA / "225_45R17.toml"}
SPEED = 20 / 3.6
LOAD = 4000.0
H = 1e-3


def run(tire, mesh, steps, corotate):
    from tire_core.interface import build_element
    el = build_element({"mesh.n_around": mesh[0], "mesh.n_across": mesh[1], "tire.definition": str(TIRES[tire]),
                        "road.type": "cleat", "road.x": 0.25, "init.vertical_load": LOAD})
    el.integrator.corotate = corotate
    count = [0]
    factorize = el.integrator._factorize_at

    def counted(*a, **k):
        count[0] += 1
        return factorize(*a, **k)
    el.integrator._factorize_at = counted
    r0 = el.tire.outer_radius
    el.initialize(position=(0.0, 0.0, 0.32), velocity=(SPEED, 0, 0), omega=(0, SPEED / r0, 0), vertical_load=LOAD)
    w = SPEED / (r0 - el.outputs["deflection"] / 3)
    z = el.initial_position[2]
    count[0] = 0
    its, force = 0, []
    t0 = time.process_time()
    for k in range(steps):
        th = w * k * H
        o = el.advance(H, (SPEED * k * H, 0.0, z), (np.cos(th / 2), 0.0, np.sin(th / 2), 0.0), (SPEED, 0, 0),
                       (0, w, 0))
        its += o["iterations"]
        force.append(o["force"])
    cpu = (time.process_time() - t0) / steps
    return cpu, its / steps, count[0] / steps, np.array(force)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default="128x20", help="AxB (default %(default)s)")
    ap.add_argument("--steps", type=int, default=40, help="communication steps of 1 ms (default %(default)s)")
    ap.add_argument("--tires", nargs="+", default=list(TIRES), choices=list(TIRES))
    a = ap.parse_args(argv)
    mesh = tuple(int(v) for v in a.mesh.lower().split("x"))
    print(f"mesh {mesh[0]} x {mesh[1]}, {a.steps} steps of {H * 1e3:g} ms at {SPEED * 3.6:g} km/h, {LOAD:g} N")
    print(f"{'tire':<11} {'corotate':<9} {'CPU/step [ms]':>14} {'its/step':>9} {'fact/step':>10}")
    for tire in a.tires:
        res = {c: run(tire, mesh, a.steps, c) for c in (False, True)}
        for c, (cpu, its, fact, _) in res.items():
            print(f"{tire:<11} {str(c):<9} {cpu * 1e3:14.1f} {its:9.2f} {fact:10.2f}")
        off, on = res[False], res[True]
        print(f"{tire:<11} on/off: CPU {on[0] / off[0]:.2f}, iterations {on[1] / off[1]:.2f}, factorizations "
              f"{on[2] / max(off[2], 1e-12):.2f}; largest rim force difference "
              f"{np.abs(on[3] - off[3]).max():.3g} N")


if __name__ == "__main__":
    main()
