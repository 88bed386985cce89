"""Benchmark: the tire's cornering through the FMU (issue 17's targets), against
tire_core's own steady point of the same set-up.

What it measures
    The ShellTire FMU, built once from this tree (fmu.build) and run by fmpy's
    FMU2Slave in this process, driven as a vehicle master drives it on flat ground:
    initialised at ``init.vertical_load`` (default 4.5 kN; the FMU finds the rim
    height, output ``init.rim_height``, and rim.pos.z is held there), 2.5 bar, the rim
    yawed by the slip angle alpha about the vertical and moving along +X at 10 m/s,
    spinning about its yawed axle at the spin of free rolling.  The inputs of each
    communication step (1 ms) are the rim's state at its start: rim.pos.x = v t,
    the quaternion q(t) = spin(omega t) * yaw(alpha) (scalar first, rim to global),
    rim.lin_vel.x = v, rim.ang_vel = omega * axle.  One FMU instance per slip angle;
    each starts from the static press (tread undeflected), so each point is a step in
    alpha, and its Fy rise gives the relaxation length.

    Conventions (README "Cornering and camber", tests/test_lateral.py,
    tire_core.lateral): the W axes of the yawed rim (x the heading on the road, y left,
    z up), moments about the contact centre; alpha > 0 is the heading turned left of
    the travel (Pacejka's; ISO 8855's slip angle is -alpha): Fy > 0, Mz < 0, the
    pneumatic trail -Mz/Fy > 0.

    Settling, as the flat-track rig (tire_core.rig.flattrack.roll_point): roll
    ``--distance`` (1.5 m), then on a window (0.4 m, rounded to whole element passings
    and to communication steps) at a time up to ``--max-distance`` (3 m), until the
    means of Fx, Fy and Mz over the last two windows differ by at most 2 % plus 0.4 %
    of Fz (Mz: 2 % plus that force tolerance times a 20 mm lever).  A point that does
    not settle says so.

    The spin of free rolling: omega = (1 + s0) v cos(alpha) / (R0 - d/3) (RollingSetup's
    convention), with d the FMU's rim travel below first contact at the load (from a
    probe instance at alpha = 0, initialisation only), R0 its unloaded radius, and s0
    tire_core.rolling.free_rolling_slip of the same tire, settings, deflection and step
    (two runs of ``--free-window`` at alpha = 0, the rim moment about the axle
    interpolated to zero).

    The direct solver: for each alpha, tire_core.rolling.RollingSetup of the same tire
    and mesh, at the same rim height (the FMU's deflection d), spin and slip angle, with
    the FMU's own settings (tire_core.interface's defaults with the tire definition's
    ``[settings]`` over them, Settings.from_fmu: contact points, Newton settings,
    gravity on the tire's mass), stepped at the FMU's substep (the communication step
    divided into equal substeps no longer than solver.dt), rolled and checked by
    tire_core.rig.flattrack.roll_point with the same distances, window and
    tolerances.  The two paths differ only in the FMU layer: the rim's motion from the
    master's inputs (C1 blend of the extrapolated inputs) instead of the rig's exact
    one, and the loads sampled at the communication points (the FMU's outputs at the end of each
    step) instead of every substep.  ``--rig`` also runs the flat-track rig's own point
    (tire_core.rig.flattrack.point: its settings, dt 2e-4, no gravity, the static load
    control), the way the README's rig numbers were measured.

    Printed per point and path: Fx, Fy, Fz, Mx, Mz, the drifts and whether settled, the
    distance rolled, the relaxation length (63 % of the steady Fy), the wall and CPU
    time; then Ky = (Fy(+a) - Fy(-a)) / 2a and Ky/Fz (Fz the pair's mean rolling Fz)
    from the +-1 deg pair, the pneumatic trail -(Mz(+a) - Mz(-a)) / (Fy(+a) - Fy(-a))
    (and -Mz/Fy per point), against issue 17's targets (Ky/Fz 10-20 /rad, trail
    10-50 mm), and the FMU against the direct solver.

Cost
    The wall and CPU time (perf_counter, process_time) of each point: the FMU's
    instance from instantiation to the end of the roll (initialisation included, listed
    apart), and the direct point's roll (inflation and static press included, listed
    apart).  The whole MF sweep's cost (63 points, tire_core.rig.flattrack's default
    sweep) is estimated as 63 times the mean CPU time of the direct points; the
    measured figure is bench/bench_flattrack.py's.

A failing doStep (fmi2Discard or worse) stops the bench with the FMU's last messages:
a cornering point on flat ground is expected to need no retries.

Load: ``init.vertical_load`` is a static load.  Rolling at the rim height it finds, the
calibrated tire carries more: on 48 x 10, 5.6 kN rolling for 4.5 kN static.  Of that,
12-14 % is the rolling tire's own excess over the static press at the same height (the
constant-loss rubber law is stiffer at the patch's rates than relaxed).  The rest comes
from the FMU's static press: its first secant step, 4 steps of 4.5 mm to 18 mm, lands
on an equilibrium with half the contact points, so the rim ends 1.7 mm lower than a
press in small steps puts 4.5 kN (15.2 mm).
``--deflection D`` holds the rim D below first contact instead (init.vertical_load 0,
rim.pos.z given), to bring the rolling Fz to a target: 13.75 mm gives 4.55 kN on 48 x 10.

Run: ``OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python
bench/bench_lateral_fmu.py [--mesh 48x10] [--tire NAME|TOML] [--alphas 1,2] [--rig]
[--deflection 0.01375] [--param solver.dt=2e-4 ...] [--save out.json]``.  One process
at a time on a shared machine.  On 48 x 10 (the calibrated tire needs at least that: 7
regions across), at ede5b2b on 2 shared cores: the +-1 deg pair, FMU and direct, 40 s
wall; +-1 and +-2 deg with --rig 2.3 min (about 8 s wall, 5-8 s CPU per point and path).
"""
import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from bench_fmu_cleat import Slave, _jsonable, full_parameters  # noqa: E402 (bench/ is on the path: run as a script)

ROOT = Path(__file__).resolve().parents[1]

SPEED = 10.0            # [m/s]
LOAD = 4500.0           # [N] init.vertical_load
PRESSURE = 2.5e5        # [Pa]
COMM_STEP = 1e-3        # [s]
TARGET_KY_FZ = (10.0, 20.0)     # [1/rad], issue 17
TARGET_TRAIL = (0.010, 0.050)   # [m], issue 17
SWEEP_POINTS = 63       # tire_core.rig.flattrack's default sweep (3 loads x 21 points)
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "SHELLTIRE_PARDISO_THREADS",
              "SHELLTIRE_THREADS")


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mesh", default="48x10", help="elements around x across (default %(default)s)")
    ap.add_argument("--tire", default="", help="tire definition TOML or bundled name (default: the FMU's default)")
    ap.add_argument("--alphas", default="1", help="slip angles [deg], comma-separated; each is run at + and - "
                                                  "(default %(default)s; the first gives Ky)")
    ap.add_argument("--speed", type=float, default=SPEED, help="[m/s] (default %(default)s)")
    ap.add_argument("--load", type=float, default=LOAD, help="init.vertical_load [N] (default %(default)s)")
    ap.add_argument("--deflection", type=float, default=None,
                    help="instead of --load: hold the rim this far [m] below first contact (init.vertical_load 0, "
                         "rim.pos.z given), e.g. to bring the rolling Fz to a target")
    ap.add_argument("--pressure", type=float, default=PRESSURE, help="inflation_pressure [Pa] (default %(default)s)")
    ap.add_argument("--distance", type=float, default=None,
                    help="rolled before the first settling check [m] (default the flat-track rig's, 1.5)")
    ap.add_argument("--max-distance", type=float, default=None, help="largest distance [m] (default the rig's, 3)")
    ap.add_argument("--window", type=float, default=None, help="averaging window [m] (default the rig's, 0.4)")
    ap.add_argument("--free-window", type=float, default=0.05,
                    help="length of each free-rolling-slip run [s] (default %(default)s: 0.5 m at 10 m/s)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="any other FMU parameter (also used by the direct solver), e.g. solver.dt=2e-4")
    ap.add_argument("--no-direct", action="store_true", help="the FMU only")
    ap.add_argument("--rig", action="store_true", help="also the flat-track rig's own point (its settings)")
    ap.add_argument("--threads", type=int, default=None, help="set the thread variables to N before importing numpy")
    ap.add_argument("--save", default=None, metavar="out.json", help="write the results (and histories) here")
    return ap.parse_args(argv)


def _value(text):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


# -- the set-up ------------------------------------------------------------------------------
def fmu_parameters(a):
    """The FMU parameters this bench sets (by name)."""
    n_around, n_across = (int(v) for v in a.mesh.lower().split("x"))
    p = {"mesh.n_around": n_around, "mesh.n_across": n_across, "road.type": "flat", "road.z0": 0.0,
         "inflation_pressure": float(a.pressure),
         "init.vertical_load": float(a.load) if a.deflection is None else 0.0}
    if a.tire:
        p["tire.definition"] = a.tire
    for item in a.param:
        k, _, v = item.partition("=")
        p[k.strip()] = _value(v.strip())
    return p


def substep(full):
    """The FMU's internal step for a communication step: equal substeps no longer than solver.dt."""
    n = max(1, math.ceil(COMM_STEP / full["solver.dt"] - 1e-9))
    return COMM_STEP / n


def pose(t, z, q0, omega, axle, v):
    """The rim inputs at time t: position, quaternion spin(omega t) * q0, velocities."""
    import numpy as np
    from tire_core.rotation import quat_from_rotvec, quat_multiply
    w = omega * np.asarray(axle)
    q = quat_multiply(quat_from_rotvec(w * t), q0)
    q = q / np.linalg.norm(q)
    return {"rim.pos.x": v * t, "rim.pos.y": 0.0, "rim.pos.z": z, "rim.rot.e0": q[0], "rim.rot.e1": q[1],
            "rim.rot.e2": q[2], "rim.rot.e3": q[3], "rim.lin_vel.x": v, "rim.lin_vel.y": 0.0, "rim.lin_vel.z": 0.0,
            "rim.ang_vel.x": w[0], "rim.ang_vel.y": w[1], "rim.ang_vel.z": w[2]}


def windows(unloaded_radius, n_around, v, step, window, distance, max_distance):
    """(samples per window, samples before the first check, largest samples): the
    window a whole number of element passings, rounded to samples (roll_point's rule)."""
    passing = 2.0 * math.pi * unloaded_radius / n_around / v
    w = max(2, int(round(max(1, round(window / v / passing)) * passing / step)))
    n_first = max(2 * w, int(round(distance / v / step)))
    n_max = max(n_first, int(round(max_distance / v / step)))
    return w, n_first, n_max


def fmu_point(unz, md, params, alpha, sc):
    """One slip angle through the FMU: initialise at the load with the rim yawed, roll
    until settled; the point's loads (W axes, about the contact centre), drifts, history
    and timings."""
    import numpy as np
    from fmpy.fmi1 import FMICallException
    from tire_core.lateral import contact_centre, rise_distance, wheel_loads
    from tire_core.rotation import quat_from_rotvec, quat_to_matrix
    from tire_core.rig import flattrack as ft
    v, omega = sc["speed"], sc["omega"] * math.cos(alpha)
    q0 = quat_from_rotvec([0.0, 0.0, alpha])
    axle = quat_to_matrix(q0)[:, 1]
    w0, c0 = time.perf_counter(), time.process_time()
    s = Slave(unz, md, f"alpha_{math.degrees(alpha):+g}")
    res = {"alpha": alpha, "omega": omega}
    try:
        init = s.initialize(params, pose(0.0, sc.get("rim_height", 0.30), q0, omega, axle, v))
        res["init_wall"], res["init_cpu"] = time.perf_counter() - w0, time.process_time() - c0
        z = init["init.rim_height"]
        res.update(rim_height=z, unloaded_radius=init["tire.unloaded_radius"], static_fz=init["rim.force.z"])
        w, n_first, n_max = windows(init["tire.unloaded_radius"], params["mesh.n_around"], v, COMM_STEP,
                                    sc["window"], sc["distance"], sc["max_distance"])
        outs = [s.vr[f"rim.force.{c}"] for c in "xyz"] + [s.vr[f"rim.moment.{c}"] for c in "xyz"]
        ins = list(pose(0.0, z, q0, omega, axle, v))
        refs_in = [s.vr[k] for k in ins]
        ref_it = [s.vr["solver.iterations"]]
        centre0 = np.array([0.0, 0.0, z])
        offset = centre0 - contact_centre(centre0, q0, 0.0)
        F, M, it = np.zeros((n_max, 3)), np.zeros((n_max, 3)), np.zeros(n_max, int)
        n, t = 0, 0.0
        while True:
            todo = n_first if n == 0 else min(w, n_max - n)
            for k in range(n, n + todo):
                t = k * COMM_STEP
                s.s.setReal(refs_in, list(pose(t, z, q0, omega, axle, v).values()))
                try:
                    s.s.doStep(t, COMM_STEP)
                except FMICallException as exc:
                    msgs = "; ".join(m for st, m in s.log[-5:] if st >= 2)
                    raise RuntimeError(f"alpha {math.degrees(alpha):+g} deg: doStep({t:.6g}) failed: {exc}: "
                                       f"{msgs}") from None
                y = s.s.getReal(outs)
                F[k], M[k] = y[:3], y[3:]
                it[k] = s.s.getInteger(ref_it)[0]
            n += todo
            FW, MW = wheel_loads(F[:n], M[:n], q0, offset)
            Fm, Mm, drift, allowed, settled = ft.settling(FW, MW, n, w, ft.TOL, ft.FLOOR_SHARE, ft.TRAIL_SCALE)
            if settled or n >= n_max:
                break
        res["wall"], res["cpu"] = time.perf_counter() - w0, time.process_time() - c0
        res["warnings"] = s.warnings()
    finally:
        s.close()
    rolled = v * COMM_STEP * np.arange(1, n + 1)
    res.update(force=Fm, moment=Mm, drift=drift, allowed=allowed, settled=settled, distance=float(rolled[-1]),
               steps=n, window_samples=w, iterations=int(it[:n].sum()),
               relaxation=rise_distance(rolled, FW[:, 1], Fm[1]) if Fm[1] != 0 else float("nan"),
               history={"x": rolled, "Fx": FW[:, 0], "Fy": FW[:, 1], "Fz": FW[:, 2], "Mz": MW[:, 2]})
    return res


def direct_point(tire, settings, deflection, slip, alpha, dt, sc):
    """One slip angle with tire_core's RollingSetup at the FMU's rim height, spin and
    settings, rolled and checked by the flat-track rig's roll_point."""
    from tire_core.lateral import rise_distance
    from tire_core.rig import flattrack as ft
    from tire_core.rolling import RollingSetup
    w0, c0 = time.perf_counter(), time.process_time()
    setup = RollingSetup(tire, deflection, sc["speed"], slip, settings=settings, slip_angle=alpha)
    init_wall, init_cpu = time.perf_counter() - w0, time.process_time() - c0
    r, FW, MW, F, M, drift, allowed, settled = ft.roll_point(setup, sc["distance"], sc["max_distance"], dt,
                                                             sc["window"], ft.TOL, ft.FLOOR_SHARE)
    rolled = r.x - setup.centre0[0]
    return {"alpha": alpha, "omega": setup.omega, "static_fz": float(setup.static_force[2]), "force": F,
            "moment": M, "drift": drift, "allowed": allowed, "settled": settled, "distance": float(rolled[-1]),
            "steps": len(r.t), "iterations": int(r.iterations.sum()),
            "relaxation": rise_distance(rolled, FW[:, 1], F[1]) if F[1] != 0 else float("nan"),
            "init_wall": init_wall, "init_cpu": init_cpu, "wall": time.perf_counter() - w0,
            "cpu": time.process_time() - c0,
            "history": {"x": rolled, "Fx": FW[:, 0], "Fy": FW[:, 1], "Fz": FW[:, 2], "Mz": MW[:, 2]}}


def rig_point(rig, load, alpha, sc):
    """The flat-track rig's own point (tire_core.rig.flattrack.point)."""
    from tire_core.rig import flattrack as ft
    w0, c0 = time.perf_counter(), time.process_time()
    p = ft.point(rig, load, alpha=alpha, pressure=sc["pressure"], speed=sc["speed"], distance=sc["distance"],
                 max_distance=sc["max_distance"], window=sc["window"])
    return {"alpha": alpha, "static_fz": p.static_fz, "force": p.force, "moment": p.moment, "drift": p.drift,
            "allowed": p.allowed, "settled": p.settled, "distance": p.distance, "steps": p.steps,
            "relaxation": p.relaxation, "wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
            "init_wall": float("nan"), "init_cpu": float("nan"), "deflection": p.deflection}


# -- the numbers -----------------------------------------------------------------------------
def pair_numbers(pos, neg):
    """Ky, Ky/Fz, the trail of a +-alpha pair, and the per-point trails."""
    a = pos["alpha"]
    dF = pos["force"][1] - neg["force"][1]
    fz = 0.5 * (pos["force"][2] + neg["force"][2])
    ky = dF / (2 * a)
    return {"alpha_deg": math.degrees(a), "Ky": ky, "Fz": fz, "Ky/Fz": ky / fz,
            "trail": -(pos["moment"][2] - neg["moment"][2]) / dF,
            "trail+": -pos["moment"][2] / pos["force"][1], "trail-": -neg["moment"][2] / neg["force"][1],
            "asymmetry Fy": (pos["force"][1] + neg["force"][1]) / dF * 2,
            "settled": bool(pos["settled"] and neg["settled"])}


def show_points(title, pts):
    print(f"\n{title}")
    head = (f"{'alpha':>6} {'Fx [N]':>8} {'Fy [N]':>8} {'Fz [N]':>8} {'Mx [Nm]':>8} {'Mz [Nm]':>8} "
            f"{'-Mz/Fy':>7} {'dFy/allow':>10} {'dMz/allow':>10} {'settled':>7} {'rolled':>6} {'sigma':>6} "
            f"{'static Fz':>9} {'init s':>6} {'wall s':>7} {'CPU s':>7}")
    print(head)
    print("-" * len(head))
    for p in pts:
        F, M = p["force"], p["moment"]
        print(f"{math.degrees(p['alpha']):>+6g} {F[0]:>8.1f} {F[1]:>8.1f} {F[2]:>8.1f} {M[0]:>8.2f} {M[2]:>8.2f} "
              f"{-M[2] / F[1] * 1e3:>5.1f}mm {p['drift'][1]:>4.1f}/{p['allowed'][1]:<5.1f} "
              f"{p['drift'][2]:>4.2f}/{p['allowed'][2]:<5.2f} {str(p['settled']):>7} {p['distance']:>5.2f}m "
              f"{p['relaxation']:>5.3f}m {p['static_fz']:>9.1f} {p['init_wall']:>6.1f} {p['wall']:>7.1f} "
              f"{p['cpu']:>7.1f}")


def show_pairs(title, pairs):
    for q in pairs:
        ok_k = TARGET_KY_FZ[0] <= q["Ky/Fz"] <= TARGET_KY_FZ[1]
        ok_t = TARGET_TRAIL[0] <= q["trail"] <= TARGET_TRAIL[1]
        print(f"{title} +-{q['alpha_deg']:g} deg: Ky {q['Ky'] / 1e3:.1f} kN/rad, Fz {q['Fz']:.0f} N, Ky/Fz "
              f"{q['Ky/Fz']:.2f} /rad ({'met' if ok_k else 'MISSED'}: {TARGET_KY_FZ[0]:g}-{TARGET_KY_FZ[1]:g}); trail "
              f"{q['trail'] * 1e3:.1f} mm (+: {q['trail+'] * 1e3:.1f}, -: {q['trail-'] * 1e3:.1f}; "
              f"{'met' if ok_t else 'MISSED'}: {TARGET_TRAIL[0] * 1e3:g}-{TARGET_TRAIL[1] * 1e3:g} mm); "
              f"Fy(+a)+Fy(-a) {q['asymmetry Fy']:.1e} of the half range; "
              f"{'settled' if q['settled'] else 'NOT settled'}")


def main(argv=None):
    a = parse_args(argv)
    if a.threads:
        for k in THREAD_ENV:
            os.environ[k] = str(a.threads)
    sys.path.insert(0, str(ROOT))
    import tempfile
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_lateral_fmu_") as work:
        out = _bench(a, Path(work))
    total = time.perf_counter() - t_start
    print(f"\ntotal wall time {total:.0f} s ({total / 60:.1f} min)")
    if a.save:
        out["total_wall"] = total
        Path(a.save).write_text(json.dumps(out, indent=1, default=_jsonable))
        print(f"wrote {a.save}")


def _bench(a, work):
    import importlib
    import pkgutil
    import subprocess

    import numba
    import numpy as np
    from fmpy import extract, read_model_description

    from fmu.build import build
    import tire_core
    from tire_core.interface import check_parameters
    from tire_core.rig import flattrack as ft
    from tire_core.rolling import free_rolling_slip
    from tire_core.settings import Settings
    from tire_core.tire import build_tire
    from tire_core.tire_on_rim import TireOnRim
    from tire_core.experiments import lowest_point

    t = time.perf_counter()
    fmu = build(work / "ShellTire.fmu", quiet=True)
    # the FMU runs the tire_core this process imports: import all of it now
    for m in pkgutil.walk_packages(tire_core.__path__, "tire_core."):
        importlib.import_module(m.name)
    md = read_model_description(str(fmu))
    unz = extract(str(fmu), str(work / "unzipped"))
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "tire_core", "fmu"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):       # not a git checkout (an export of a commit)
        commit, dirty = os.environ.get("BENCH_COMMIT", "unknown"), ""
    print(f"ShellTire FMU built in {time.perf_counter() - t:.0f} s from {ROOT} (commit {commit}"
          f"{'; uncommitted in tire_core/fmu: ' + '; '.join(dirty.splitlines()) if dirty else ', clean'})")
    env = ", ".join(f"{k}={os.environ.get(k, '(unset)')}" for k in THREAD_ENV[:3])
    print(f"threads: numba {numba.get_num_threads()}; {env}; CPUs {os.cpu_count()}, load average "
          f"{os.getloadavg()[0]:.2f}", flush=True)

    params = fmu_parameters(a)
    full = check_parameters(full_parameters(params))
    settings = Settings.from_fmu(full)
    dt = substep(full)
    sc = {"speed": a.speed, "load": a.load, "pressure": a.pressure,
          "distance": ft.DISTANCE if a.distance is None else a.distance,
          "max_distance": ft.MAX_DISTANCE if a.max_distance is None else a.max_distance,
          "window": ft.WINDOW if a.window is None else a.window}
    tire = build_tire(full["tire.definition"] or None, size=full["tire.size"] or None,
                      n_around=full["mesh.n_around"], n_across=full["mesh.n_across"])
    held = (f"init.vertical_load {sc['load']:g} N" if a.deflection is None else
            f"the rim held {a.deflection * 1e3:g} mm below first contact (init.vertical_load 0)")
    print(f"tire {tire.definition.name!r} ({tire.definition.size}, {tire.definition.source}), mesh "
          f"{tire.n_around} x {tire.n_across}; FMU settings: solver.dt {full['solver.dt']:g} (substep {dt:.4g} s of "
          f"the {COMM_STEP * 1e3:g} ms communication step), contact points {full['contact.points_per_edge']}/edge, "
          f"tread stiffness {full['contact.tread_stiffness']:g}, friction {full['friction']:g}, loss factor "
          f"{full['viscoelastic.loss_factor']:g} ({full['viscoelastic.band_low']:g}-"
          f"{full['viscoelastic.band_high']:g} Hz), damping {full['damping']:g}, gravity {full['gravity']:g}, "
          f"contraction {full['solver.contraction']:g}; {sc['pressure'] / 1e5:g} bar, {sc['speed']:g} m/s, "
          f"{held}; settling: first check at {sc['distance']:g} m, windows {sc['window']:g} m, at most "
          f"{sc['max_distance']:g} m", flush=True)

    # the probe: the FMU's rim height at the load, upright, initialisation only
    tor = TireOnRim(tire, settings)
    inf = tor.inflate()
    first_contact = float(tire.rim_centre[2] - lowest_point(tire, inf.state)[2])
    if a.deflection is not None:
        sc["rim_height"] = first_contact - a.deflection
    w0 = time.perf_counter()
    s = Slave(unz, md, "probe")
    try:
        probe = s.initialize(params, pose(0.0, sc.get("rim_height", 0.30), np.array([1.0, 0, 0, 0]), 0.0, [0, 1, 0],
                                          a.speed))
        warn = s.warnings()
    finally:
        s.close()
    d = first_contact - probe["init.rim_height"]
    R0 = float(tor.unloaded_radius)
    print(f"probe: initialised in {time.perf_counter() - w0:.1f} s: rim height {probe['init.rim_height'] * 1e3:.2f} "
          f"mm, static Fz {probe['rim.force.z']:.1f} N, unloaded radius {probe['tire.unloaded_radius'] * 1e3:.2f} mm "
          f"(direct {R0 * 1e3:.2f}), deflection below first contact {d * 1e3:.2f} mm"
          + (f"; FMU warnings: {warn}" if warn else ""), flush=True)

    w0, c0 = time.perf_counter(), time.process_time()
    s0 = free_rolling_slip(tire, a.speed, d, window=a.free_window, dt=dt, settings=settings)
    sc["free_slip"] = s0
    sc["omega"] = (1.0 + s0) * a.speed / (R0 - d / 3.0)         # at alpha = 0; times cos(alpha) per point
    sc["free_slip_wall"], sc["free_slip_cpu"] = time.perf_counter() - w0, time.process_time() - c0
    print(f"free-rolling slip {s0 * 100:.3f} % (relative to v / (R0 - d/3); 2 runs of {a.free_window * a.speed:g} m, "
          f"{sc['free_slip_wall']:.1f} s wall, {sc['free_slip_cpu']:.1f} s CPU): omega {sc['omega']:.4f} rad/s at "
          f"alpha 0", flush=True)

    alphas = [float(x) for x in a.alphas.split(",") if x.strip()]
    angles = [math.radians(sg * x) for x in alphas for sg in (1, -1)]
    results = {"fmu": [], "direct": [], "rig": []}
    for al in angles:
        print(f"FMU alpha {math.degrees(al):+g} deg ...", flush=True)
        p = fmu_point(unz, md, params, al, sc)
        results["fmu"].append(p)
        print(f"  Fy {p['force'][1]:.1f} N, Mz {p['moment'][2]:.2f} N m, Fz {p['force'][2]:.1f} N, "
              f"{'settled' if p['settled'] else 'NOT settled'} at {p['distance']:.2f} m; {p['wall']:.1f} s wall, "
              f"{p['cpu']:.1f} s CPU" + (f"; warnings {p['warnings'][:3]}" if p["warnings"] else ""), flush=True)
        if not a.no_direct:
            print(f"direct alpha {math.degrees(al):+g} deg ...", flush=True)
            q = direct_point(tire, settings, d, s0, al, dt, sc)
            results["direct"].append(q)
            print(f"  Fy {q['force'][1]:.1f} N, Mz {q['moment'][2]:.2f} N m, Fz {q['force'][2]:.1f} N, "
                  f"{'settled' if q['settled'] else 'NOT settled'} at {q['distance']:.2f} m; {q['wall']:.1f} s "
                  f"wall, {q['cpu']:.1f} s CPU", flush=True)
    if a.rig:
        from tire_core.rig.context import Rig
        rig = Rig(tire)
        for al in angles:
            print(f"rig alpha {math.degrees(al):+g} deg ...", flush=True)
            results["rig"].append(rig_point(rig, a.load, al, sc))

    print(f"\n=== Cornering through the FMU: tire {tire.definition.name!r}, {tire.n_around} x {tire.n_across}, "
          f"{sc['pressure'] / 1e5:g} bar, {sc['speed']:g} m/s, {held}, "
          f"free-rolling slip {s0 * 100:.3f} %, communication step {COMM_STEP * 1e3:g} ms, substep {dt:.4g} s ===")
    print("W axes (x heading, y left, z up), moments about the contact centre; alpha > 0 heading left of the travel; "
          "dFy/allow, dMz/allow: change between the last two windows / tolerance; sigma: 63 % of the steady Fy; "
          "time per point: the FMU's from instantiation (init apart), the direct one's from the set-up (inflation "
          "and press in init)")
    summary = {}
    for name, title in (("fmu", "FMU (fmpy FMU2Slave)"), ("direct", "direct (RollingSetup, the FMU's settings)"),
                        ("rig", "flat-track rig point (its own settings, dt 2e-4, no gravity)")):
        pts = results[name]
        if not pts:
            continue
        show_points(title, pts)
        pairs = [pair_numbers(pts[2 * i], pts[2 * i + 1]) for i in range(len(pts) // 2)]
        show_pairs(name, pairs)
        summary[name] = pairs
    if results["direct"]:
        print("\nFMU against direct (FMU / direct - 1):")
        for p, q in zip(results["fmu"], results["direct"]):
            rel = lambda i, k: p[k][i] / q[k][i] - 1      # noqa: E731
            print(f"  {math.degrees(p['alpha']):+g} deg: Fy {rel(1, 'force'):+.2%}, Mz {rel(2, 'moment'):+.2%}, "
                  f"Fz {rel(2, 'force'):+.2%}, Mx {rel(0, 'moment'):+.2%}, Fx {p['force'][0]:.1f} vs "
                  f"{q['force'][0]:.1f} N; static Fz {p['static_fz']:.1f} vs {q['static_fz']:.1f} N; CPU "
                  f"{p['cpu']:.1f} vs {q['cpu']:.1f} s")
        for pf, pd in zip(summary["fmu"], summary["direct"]):
            print(f"  Ky/Fz {pf['Ky/Fz']:.3f} vs {pd['Ky/Fz']:.3f} /rad ({pf['Ky/Fz'] / pd['Ky/Fz'] - 1:+.2%}); trail "
                  f"{pf['trail'] * 1e3:.2f} vs {pd['trail'] * 1e3:.2f} mm")
    for name in ("fmu", "direct", "rig"):
        pts = results[name]
        if pts:
            cpu = np.mean([p["cpu"] for p in pts])
            wall = np.mean([p["wall"] for p in pts])
            print(f"cost {name}: {wall:.1f} s wall, {cpu:.1f} s CPU per point (mean of {len(pts)})"
                  + (f"; a {SWEEP_POINTS}-point MF sweep ~ {SWEEP_POINTS * cpu / 60:.0f} min CPU (estimate)"
                     if name != "fmu" else ""))
    return {"commit": commit, "uncommitted": dirty, "parameters": full, "scenario": sc, "probe": probe,
            "deflection": d, "unloaded_radius": R0, "substep": dt, "tire": tire.definition.name,
            "mesh": [tire.n_around, tire.n_across], "results": results, "summary": summary}


if __name__ == "__main__":
    main()
