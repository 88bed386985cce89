"""Benchmark: the fixed-axle cleat run at 20 km/h on the default mesh (issue 4).

Prints the real-time factor (wall time per simulated second), Newton iterations and
factorizations per step, and the share of the wall time spent in assembly (residuals:
shell, inertia, pressure, contact, friction; tangents) against the linear solver
(factorizations, solves), all from one run.  Target: real-time factor <= 50 on one core
(Project Chrono's shell tire: 650-1000).

Run: ``python bench/bench_cleat.py [--around 96 --across 20 --window 0.05 --dt 5e-4]``.  The
window is the simulated time measured (default 50 ms: the cleat passes the whole
contact patch, from first touch at the front of the tread to leaving it at the back),
after a run-in (default 30 ms, not timed) in which the start transient of the
rigid-rolling initial state settles (the brush law's tread deflections start at zero
and settle once the tread has passed through the 84 mm patch, 15 ms at 20 km/h); the
cleat meets the tread at the end of the run-in.

The time step is the accuracy's price, so the benchmark prints it next to the speed: the
same window is run again at ``--reference-dt`` (default 1e-4 s; untimed, 0 to skip), and
the Fx and Fz histories are compared with it (RMS difference relative to the
reference's range, as in ``bench/study_cleat.py``, and the peaks).
"""
import argparse
import os
import time

import numpy as np

import tire_core.dynamics as dyn
import tire_core.linsolve as linsolve
from tire_core.linsolve import LinearSolver
from tire_core.rolling import ROLLING_SETTINGS, cleat_setup, free_rolling_slip, run
from tire_core.tire import build_tire


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--around", type=int, default=96)
    ap.add_argument("--across", type=int, default=20)
    ap.add_argument("--window", type=float, default=0.05)
    ap.add_argument("--dt", type=float, default=5e-4)
    ap.add_argument("--reference-dt", type=float, default=1e-4,
                    help="time step of an untimed reference run of the same window (0: none)")
    ap.add_argument("--run-in", type=float, default=0.03)
    ap.add_argument("--predictor", choices=("chord", "velocity"), default="chord",
                    help="Newton start of each step (MidpointIntegrator predictor)")
    ap.add_argument("--no-broyden", action="store_true", help="plain modified Newton (no Broyden updates)")
    ap.add_argument("--linear-solver", choices=("auto", "superlu", "pardiso"), default=None,
                    help="sparse solver of the tangent (default: SHELLTIRE_LINEAR_SOLVER or auto)")
    ap.add_argument("--precision", choices=("single", "double"), default="single",
                    help="precision of PARDISO's factors (MidpointIntegrator linear_precision)")
    ap.add_argument("--friction-model", choices=("brush", "viscous"), default="brush",
                    help="friction law of the contact (tire_core.contact.Contact)")
    ap.add_argument("--save", default=None, help="write t, force, moment, iterations to this .npz file")
    a = ap.parse_args(argv)
    if a.linear_solver:
        os.environ["SHELLTIRE_LINEAR_SOLVER"] = a.linear_solver
    tire = build_tire(n_around=a.around, n_across=a.across)
    v = 20 / 3.6
    # spin at the free-rolling speed (two short runs, untimed); the cleat meets the tread
    # at the end of the run-in, so that the window covers its passage
    t = time.perf_counter()
    law = dict(settings=ROLLING_SETTINGS.with_(**{"contact.friction.model": a.friction_model}))
    slip = free_rolling_slip(tire, v, **law)      # (always with the integrator's defaults)
    t_cal = time.perf_counter() - t
    s = cleat_setup(tire, v, approach=v * a.run_in, slip=slip, **law)
    s.integrator.predictor, s.integrator.broyden = a.predictor, not a.no_broyden
    s.integrator.linear = LinearSolver(a.linear_solver, a.precision)
    # count the steps that Newton could not do whole (advance() then halves them)
    halved = [0]
    orig_step = s.integrator.step

    def counted_step(state, dt):
        if dt < 0.99 * a.dt:
            halved[0] += 1
        return orig_step(state, dt)
    s.integrator.step = counted_step
    run(s, a.run_in, dt=a.dt)
    halved_run_in, halved[0] = halved[0], 0
    # time split: residuals (force only), tangent assembly, factorization, solves, rest
    timers = dict.fromkeys(("residual", "tangent", "factorize", "solve"), 0.0)
    orig_fact = LinearSolver.factorize
    orig_eval = {name: getattr(dyn.MidpointIntegrator, name) for name in ("residual", "tangent", "_noise")}
    orig_solves = {cls: cls.solve for cls in (linsolve._PardisoFactor, linsolve._SuperLUFactor)}

    def timed(key, fn):
        def wrapper(*args, **kw):
            t = time.perf_counter()
            out = fn(*args, **kw)
            timers[key] += time.perf_counter() - t
            return out
        return wrapper
    LinearSolver.factorize = timed("factorize", orig_fact)
    # the step residual, force only and with the tangent; the round-off estimate _noise
    # is a force evaluation too
    for name, key in (("residual", "residual"), ("tangent", "tangent"), ("_noise", "residual")):
        setattr(dyn.MidpointIntegrator, name, timed(key, orig_eval[name]))
    for cls, fn in orig_solves.items():
        cls.solve = timed("solve", fn)
    nfact = []
    r = run(s, a.window, dt=a.dt, callback=lambda st, info: nfact.append(info.factorizations))
    LinearSolver.factorize = orig_fact
    for name, fn in orig_eval.items():
        setattr(dyn.MidpointIntegrator, name, fn)
    for cls, fn in orig_solves.items():
        cls.solve = fn
    wall = r.wall
    print(f"mesh {tire.model.n_elements} elements, {tire.model.n_dof} unknowns; {len(r.t)} steps of {a.dt:g} s "
          f"over the cleat at 20 km/h; {a.friction_model} friction; linear solver {s.integrator.linear.backend} "
          f"({s.integrator.linear.precision})")
    print(f"wall time {wall:.1f} s for {r.t[-1] - r.t[0] + a.dt:.3f} s simulated: real-time factor "
          f"{wall / a.window:.0f}   (target <= 50; Chrono ChReissnerTire 650-1000)")
    print(f"Newton iterations per step {r.iterations.mean():.2f}, factorizations per step {np.mean(nfact):.2f}")
    share = {k: v / wall for k, v in timers.items()}
    print(f"time split: assembly {share['residual'] + share['tangent']:.0%} (residuals {share['residual']:.0%}, "
          f"tangents {share['tangent']:.0%}), linear solver {share['factorize'] + share['solve']:.0%} "
          f"(factorization {share['factorize']:.0%}, solves {share['solve']:.0%}), "
          f"rest (updates, bookkeeping) {1 - sum(share.values()):.0%}")
    print(f"sub-steps after halving: {halved_run_in} in the run-in, {halved[0]} in the window")
    print(f"free-rolling slip {slip:+.4f} relative to speed/(R0 - deflection/3), found in {t_cal:.0f} s (untimed)")
    print(f"peak Fz {r.force[:, 2].max():.0f} N, Fx range {r.force[:, 0].min():.0f}..{r.force[:, 0].max():.0f} N")
    if a.reference_dt > 0:
        ref = cleat_setup(tire, v, approach=v * a.run_in, slip=slip, **law)
        ref.integrator.linear = LinearSolver(a.linear_solver, a.precision)
        run(ref, a.run_in, dt=a.reference_dt)
        rr = run(ref, a.window, dt=a.reference_dt)
        err = [np.sqrt(np.mean((np.interp(rr.t, r.t, r.force[:, c]) - rr.force[:, c]) ** 2)) / np.ptp(rr.force[:, c])
               for c in (0, 2)]
        print(f"against dt = {a.reference_dt:g} s (untimed, real-time factor {rr.wall / a.window:.0f}): Fx error "
              f"{err[0]:.1%}, Fz error {err[1]:.1%} (RMS / range); peak Fz {rr.force[:, 2].max():.0f} N, Fx range "
              f"{rr.force[:, 0].min():.0f}..{rr.force[:, 0].max():.0f} N")
    if a.save:
        np.savez(a.save, t=r.t, force=r.force, moment=r.moment, iterations=r.iterations, factorizations=nfact,
                 slip=slip)


if __name__ == "__main__":
    main()
