"""Benchmark: assembly of internal force and tangent against one sparse LU factorization.

A closed cylinder of about 2000 elements (40 along x 50 around), deformed at random, one
edge clamped.  Printed figures, all from the same run:

* assembly time (force + tangent) and force-only time, best of N;
* one sparse LU factorization of that same matrix and one solve with it, for each
  backend of :class:`tire_core.linsolve.LinearSolver` that is installed (SuperLU always,
  PARDISO with MKL: there the numeric factorization with the analysis kept, as the
  integrator refactorizes);
* kernel throughput in element evaluations (force and tangent) per second;
* the assembly on each thread count of ``--threads`` (default 1 and 2,
  :func:`tire_core.coloring.set_threads`), the counts taking turns within each best-of
  loop so that a load from other jobs falls on all of them alike, and the ratio of each
  to the first (the speed-up).  The other figures are at the first count.

Targets (issue 2): assembly cheaper than one factorization; >= 1e5 element evaluations
per second on one core.

Run: ``python bench/bench_assembly.py [--along 40 --around 50 --repeat 20 --threads 1,2]``
"""
import argparse
import time

import numpy as np

from tire_core import Isotropic, Section, ShellModel
from tire_core.assembly import DofMap, internal
from tire_core.coloring import set_threads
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


def best_of_each(fns, repeat):
    """Best time of each of fns, called in turn in each round."""
    best = [np.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t)
    return best


def on_threads(n, fn):
    def run():
        set_threads(n)
        fn()
    return run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--along", type=int, default=40)
    ap.add_argument("--around", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--threads", default="1,2", help="thread counts of the assembly, comma-separated")
    a = ap.parse_args(argv)
    counts = [int(n) for n in a.threads.split(",")]

    X, conn = cylinder(0.3, 0.2, a.along, a.around)
    model = ShellModel(X, conn, Section(0.01, Isotropic(1e7, 0.3)))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    cons = Constraints(model.n_nodes).fix(root).clamp_director(root)
    t = time.perf_counter()
    dofs = DofMap(model.conn, cons.free_mask())
    t_pattern = time.perf_counter() - t
    rng = np.random.default_rng(1)
    Xd = model.X0 + 1e-3 * rng.standard_normal(model.X0.shape)
    asm = lambda: internal(model, Xd, model.D0, model.T0, dofs)                        # noqa: E731
    force = lambda: internal(model, Xd, model.D0, model.T0, dofs, want_tangent=False)  # noqa: E731
    for n in counts:                # compile / warm up (and start the threads)
        set_threads(n)
        asm()
        force()
    t_asm_n = best_of_each([on_threads(n, asm) for n in counts], a.repeat)
    t_force_n = best_of_each([on_threads(n, force) for n in counts], a.repeat)
    set_threads(counts[0])
    t_asm, t_force = t_asm_n[0], t_force_n[0]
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
    for n, ta, tf in zip(counts, t_asm_n, t_force_n):
        print(f"assembly force+tangent    {ta * 1e3:9.2f} ms   on {n} thread(s): x{t_asm / ta:.2f} of {counts[0]}")
        print(f"assembly force only       {tf * 1e3:9.2f} ms   on {n} thread(s): x{t_force / tf:.2f} of {counts[0]}")
    for backend, (t_f, t_s) in lin.items():
        print(f"LU factorization {backend:8s} {t_f * 1e3:9.2f} ms")
        print(f"LU solve         {backend:8s} {t_s * 1e3:9.2f} ms")
    if "pardiso" in lin:
        print(f"PARDISO / SuperLU         {lin['pardiso'][0] / t_lu:9.3f} factorization, "
              f"{lin['pardiso'][1] / lin['superlu'][1]:.3f} solve")
    print(f"ratio assembly / LU       {t_asm / t_lu:9.3f}   (SuperLU; target < 1)")
    print(f"element evaluations/s     {ne / t_asm:9.3g}   (force and tangent, {counts[0]} thread(s); target >= 1e5)")
    print(f"element evaluations/s     {ne / t_force:9.3g}   (force only, {counts[0]} thread(s))")


if __name__ == "__main__":
    main()
