"""Benchmark: assembly of internal force and tangent against one sparse LU factorization.

A closed cylinder of about 2000 elements (40 along x 50 around), deformed at random, one
edge clamped.  Printed figures, all from the same run:

* assembly time (force + tangent) and force-only time, best of N;
* one sparse LU factorization of that same matrix and one solve with it, for each
  backend of :class:`tire_core.linsolve.LinearSolver` that is installed (SuperLU always,
  PARDISO with MKL: there the numeric factorization with the analysis kept, as the
  integrator refactorizes);
* kernel throughput in element evaluations (force and tangent) per second.

Targets (issue 2): assembly cheaper than one factorization; >= 1e5 element evaluations
per second on one core.

Run: ``python bench/bench_assembly.py [--along 40 --around 50 --repeat 20]``
"""
import argparse
import time

import numpy as np

from tire_core import Isotropic, Section, ShellModel
from tire_core.assembly import DofMap, internal
from tire_core.constraints import Constraints
from tire_core.linsolve import LinearSolver, pardiso_available
from tire_core.meshes import cylinder


def best_of(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--along", type=int, default=40)
    ap.add_argument("--around", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=20)
    a = ap.parse_args(argv)

    X, conn = cylinder(0.3, 0.2, a.along, a.around)
    model = ShellModel(X, conn, Section(0.01, Isotropic(1e7, 0.3)))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    cons = Constraints(model.n_nodes).fix(root).clamp_director(root)
    t = time.perf_counter()
    dofs = DofMap(model.conn, cons.free_mask())
    t_pattern = time.perf_counter() - t
    rng = np.random.default_rng(1)
    Xd = model.X0 + 1e-3 * rng.standard_normal(model.X0.shape)
    internal(model, Xd, model.D0, model.T0, dofs)            # compile / warm up

    t_asm = best_of(lambda: internal(model, Xd, model.D0, model.T0, dofs), a.repeat)
    t_force = best_of(lambda: internal(model, Xd, model.D0, model.T0, dofs, want_tangent=False), a.repeat)
    _, data, _ = internal(model, Xd, model.D0, model.T0, dofs)
    K = dofs.matrix(data)
    lin = {}
    b = np.ones(K.shape[0])
    for backend in ("superlu", "pardiso") if pardiso_available() else ("superlu",):
        solver = LinearSolver(backend)
        solver.factorize(K)
        t_lu = best_of(lambda: solver.factorize(K), max(2, a.repeat // 5))
        lu = solver.factorize(K)
        t_solve = best_of(lambda: lu.solve(b), a.repeat)
        lin[backend] = (t_lu, t_solve)
    t_lu = lin["superlu"][0]
    ne = model.n_elements
    print(f"mesh: {ne} elements, {model.n_nodes} nodes, {dofs.n_free} free unknowns, {dofs.nnz} nonzeros")
    print(f"pattern (once)            {t_pattern * 1e3:9.2f} ms")
    print(f"assembly force+tangent    {t_asm * 1e3:9.2f} ms")
    print(f"assembly force only       {t_force * 1e3:9.2f} ms")
    for backend, (t_f, t_s) in lin.items():
        print(f"LU factorization {backend:8s} {t_f * 1e3:9.2f} ms")
        print(f"LU solve         {backend:8s} {t_s * 1e3:9.2f} ms")
    if "pardiso" in lin:
        print(f"PARDISO / SuperLU         {lin['pardiso'][0] / t_lu:9.3f} factorization, "
              f"{lin['pardiso'][1] / lin['superlu'][1]:.3f} solve")
    print(f"ratio assembly / LU       {t_asm / t_lu:9.3f}   (SuperLU; target < 1)")
    print(f"element evaluations/s     {ne / t_asm:9.3g}   (force and tangent; target >= 1e5)")
    print(f"element evaluations/s     {ne / t_force:9.3g}   (force only)")


if __name__ == "__main__":
    main()
