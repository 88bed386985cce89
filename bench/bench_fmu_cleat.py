"""Benchmark: the FMU's accuracy and speed on the fixed-axle cleat, defaults against a
fine reference, as ratios within one run (issue 15).

What it measures
    The 20 km/h fixed-axle cleat, driven through the FMU's inputs only, as any master
    would: the ShellTire FMU built once from this tree (fmu.build) and run by fmpy's
    FMU2Slave, one instance per setting, in this process.  Each instance is
    initialised at ``init.vertical_load`` = 4.5 kN (the FMU finds the rim height,
    output ``init.rim_height``; rim.pos.z is held there), the rim moves along +X at
    20 km/h with a prescribed spin about Y, the same spin for every setting, and a
    10 x 20 mm cleat (edges rounded over 2 mm) meets the tread at the end of a run-in.
    The inputs of each communication step (1 ms, or solver.dt if larger) are the rim's
    state at its start: rim.pos.x = v t, the quaternion of the rotation about Y by
    omega t (e0 = cos(omega t / 2), e2 = sin(omega t / 2)), rim.lin_vel.x = v,
    rim.ang_vel.y = omega.  A discarded step (fmi2Discard) is retried as two halves, as
    the cosim master does, and counted.

    Scenario, all derived from one initialisation of the *reference* setting on flat
    road at the same load (the "probe"; not timed):
      * spin omega = v / R_e, R_e = R0 - d / 3, R0 = tire.unloaded_radius, d = R0 -
        init.rim_height (the reference's), the same value for every setting;
      * the cleat's centre at x = x_f + W / 2 + 3 edge + v run_in at t = 0, where
        x_f = R0 sin(acos(h / R0)) is where the unloaded circle meets the road (h the
        reference's rim height): the tread's front edge, over-estimated (the tread
        ahead of the patch is above the unloaded circle), so the cleat, whose flank is
        down to e^-6 H three edge lengths out, meets the tread shortly after the end of
        the run-in, not before (the reference's force departs 1-3 ms after it);
      * the window (timed and compared) starts at the end of the run-in and lasts
        (2 x_f + W + 6 edge) / v + 4 ms, until the cleat's rear flank has passed the
        same distance behind the axle (50 ms at 20 km/h on the default tire: 30 ..
        80 ms); ``--window`` overrides.
    The prescribed spin is not the free-rolling one: Fx goes from +70 N to about
    -550 N over the run-in (the spin brakes the tire) and is still drifting at its end,
    by some 10 % of the window's Fx range over its last 5 ms; Fz is settled to 2 %.
    The printout says where the reference's force first and last departs from its
    value at the window's start, so the bracket can be checked.

    ``--spin free`` makes the rig what a drum or plank rig is: the wheel spins on its
    bearing with the spin inertia I_w of rim, hub and brake (default the quarter car's,
    cosim.vehicle.QuarterCar.spin_inertia, 0.6 kg m^2; the tire's own inertia is in
    the model), driven by the tire, inside the FMU: ``rim.spin = free`` and
    ``rim.spin_inertia`` = I_w; the master holds the wheel carrier (no spin in its
    inputs after the start) and reads ``rim.spin_rate``.  It starts at the prescribed
    spin; give a run-in long enough for the spin to settle to free rolling (the Fx
    variation over the run-in's last 5 ms is printed).  A mesh's own rolling radius
    then sets its spin, instead of becoming a slip, so the Fx compared is the cleat's
    response of a free rolling tire.  ``--spin master`` integrates the same spin in
    the master instead, I_w d(omega)/dt = M_y from the FMU's rim.moment.y over each
    (sub)step by semi-implicit Euler, feeding the angle and rim.ang_vel.y back: an
    explicit coupling, which diverges on the calibrated tire at 1 ms steps with
    I_w 0.6 kg m^2 (tests/test_force_element_spin.py).

    For each setting: the wall time (perf_counter) and CPU time (process_time, all
    threads of this process) of the stepping loop over the window only, not the
    initialisation or the run-in; the real-time factor = time / simulated time; the
    Newton iterations (output solver.iterations, summed over the window's steps, per
    internal step of solver.dt); the Fz and Fx errors: the RMS over the window of
    (setting - reference) on the reference's time grid (the setting's history
    interpolated onto it), relative to the reference's peak-to-peak range of that
    component; the peak Fz and the Fx range.  Targets (issue 15): FMU defaults Fz within
    3 %, Fx within 10 %, real-time factor <= 20.

Why
    The FMU's defaults (48 x 10, dt 1e-4) are what a master gets without asking; the
    table tells what that costs in accuracy against a fine model, and what the finer
    meshes cost in time, measured in the same run on the same machine, so the ratios
    mean something even when the absolute times do not.

Settings
    ``defaults`` (the FMU's own parameters, tire_core.interface.defaults(); only the
    road, init and scenario parameters are set), or ``AxB[:dt][,name=value...]``: mesh
    A around x B across, solver.dt, any other FMU parameter by name (e.g.
    ``128x16:1e-4,contact.points_per_edge=6``).  Default table: defaults, 96x20:1e-4,
    128x16:1e-4 and the reference 256x24:5e-5.  ``--reference 320x28:2.5e-5`` makes
    a finer reference; the 256x24 row then shows the nominal reference's own error
    against it (its convergence), printed again below the table.

Reference cache
    ``--reference-cache PATH.npz`` saves the reference's history, its timings and the
    derived scenario (spin, cleat position, window) and reuses them on the next run
    (the probe and the reference run are skipped).  The cache is keyed by the git
    commit of HEAD, a digest of tire_core/ and fmu/'s uncommitted diff against it, a
    digest of the code bundled in the FMU, and the scenario (speed, load, cleat,
    run-in, window, step, the reference setting); another key is refused unless
    ``--allow-stale-reference``, with which the cached scenario replaces the command
    line's.

Run: ``python bench/bench_fmu_cleat.py [--settings defaults 96x20:1e-4 ...]
[--reference 256x24:5e-5] [--reference-cache /tmp/ref_cache.npz] [--threads 1]
[--save results.json]``.  Quick check (under a minute):
``--settings defaults --reference 64x12:2e-4 --window 0.01``.

How long: with ``--threads 1`` on a shared 2-core machine (load 2-3) the full default
table took 6.3 min: the reference 256x24 about 3.5 min (probe and own
initialisation 30 s each, the window at real-time factor ~2000 CPU), 128x16 and 96x20
about a minute each, the defaults 20 s; with a valid reference cache some 3 min.  A
finer reference, 320x28:2.5e-5 (real-time factor ~6000 CPU, initialisation 100 s
twice), adds some 13 min.  Per-run work only: nothing of this is in the test suite.
"""
import argparse
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SPEED = 20 / 3.6                    # [m/s]
LOAD = 4500.0                       # [N] init.vertical_load
CLEAT = (0.010, 0.020, 0.002)       # height, width, edge [m]
RUN_IN = 0.030                      # [s]
COMM_STEP = 1e-3                    # [s]
WINDOW_MARGIN = 0.004               # [s] beyond the cleat's passage
NOMINAL_REFERENCE = "256x24:5e-5"
DEFAULT_SETTINGS = ("defaults", "96x20:1e-4", "128x16:1e-4", NOMINAL_REFERENCE)
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "SHELLTIRE_PARDISO_THREADS",
              "SHELLTIRE_THREADS")
TARGETS = {"Fz": 0.03, "Fx": 0.10, "rtf": 20.0}


# -- settings --------------------------------------------------------------------------------
def parse_setting(spec):
    """``{FMU parameter: value}`` of a setting string (see the module docstring)."""
    spec = spec.strip()
    if spec == "defaults":
        return {}
    head, *extras = spec.split(",")
    params = {}
    mesh, _, dt = head.partition(":")
    try:
        a, b = mesh.lower().split("x")
        params["mesh.n_around"], params["mesh.n_across"] = int(a), int(b)
        if dt:
            params["solver.dt"] = float(dt)
        for e in extras:
            k, v = e.split("=", 1)
            k, v = k.strip(), v.strip()
            try:
                params[k] = int(v)
            except ValueError:
                try:
                    params[k] = float(v)
                except ValueError:
                    params[k] = v
    except ValueError:
        raise SystemExit(f"setting {spec!r}: expected 'defaults' or AxB[:dt][,name=value...], "
                         f"e.g. 128x16:1e-4") from None
    return params


def full_parameters(params):
    """The setting's parameters with what the FMU fills in (for labels, keys and the
    record): its defaults, with the tire definition's own settings over those not given
    (as the FMU runs it, tire_core.settings.fmu_parameters_over)."""
    from tire_core.interface import PARAMETER, defaults
    from tire_core.settings import fmu_parameters_over
    from tire_core.tire import load_definition
    p = defaults(PARAMETER)
    p.update(params)
    own = load_definition(p["tire.definition"] or None).settings
    return fmu_parameters_over(own, p, given=set(params))


def label(spec):
    p = full_parameters(parse_setting(spec))
    text = f"{p['mesh.n_around']} x {p['mesh.n_across']}, dt {p['solver.dt']:g}"
    extra = {k: v for k, v in parse_setting(spec).items() if k not in ("mesh.n_around", "mesh.n_across", "solver.dt")}
    if extra:
        text += ", " + ", ".join(f"{k} {v}" for k, v in extra.items())
    return f"defaults ({text})" if spec == "defaults" else text


def comm_step(params):
    return max(COMM_STEP, full_parameters(params)["solver.dt"])


# -- the FMU, as a master drives it ----------------------------------------------------------
class Slave:
    """One ShellTire instance through fmpy's FMU2Slave, with the log kept."""

    def __init__(self, unzipdir, md, name):
        import fmpy
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.log = []

        def logger(env, inst, status, category, message):
            self.log.append((int(status), message.decode(errors="replace").replace("%%", "%")))
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(logger)
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier=md.coSimulation.modelIdentifier,
                           instanceName=name)
        self.s.instantiate(callbacks=self._cb, loggingOn=True)

    def set(self, values):
        for k, v in values.items():
            if k not in self.vr:
                raise SystemExit(f"the FMU has no variable {k!r}")
            f = {"Real": self.s.setReal, "Integer": self.s.setInteger, "String": self.s.setString}[self.types[k]]
            f([self.vr[k]], [v])

    def get(self, names):
        out = {}
        for n in names:
            f = self.s.getInteger if self.types[n] == "Integer" else self.s.getReal
            out[n] = f([self.vr[n]])[0]
        return out

    def initialize(self, params, inputs):
        self.set(params)
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.set(inputs)
        self.s.exitInitializationMode()
        return self.get(["init.rim_height", "tire.unloaded_radius", "rim.force.x", "rim.force.y", "rim.force.z",
                         "solver.init_time"])

    def warnings(self):
        """Messages with a status above ok (fmi2Warning and worse)."""
        return [m for s, m in self.log if s >= 1]

    def close(self):
        try:
            self.s.terminate()
        finally:
            self.s.freeInstance()


def road_parameters(sc):
    H, W, e = sc["cleat"]
    return {"road.type": "cleat", "road.z0": 0.0, "road.height": H, "road.width": W, "road.edge": e,
            "road.x": sc["cleat_x"], "init.vertical_load": sc["load"]}


def start_inputs(sc, omega):
    return {"rim.pos.x": 0.0, "rim.pos.y": 0.0, "rim.pos.z": 0.30, "rim.rot.e0": 1.0, "rim.rot.e1": 0.0,
            "rim.rot.e2": 0.0, "rim.rot.e3": 0.0, "rim.lin_vel.x": sc["speed"], "rim.lin_vel.y": 0.0,
            "rim.lin_vel.z": 0.0, "rim.ang_vel.x": 0.0, "rim.ang_vel.y": omega, "rim.ang_vel.z": 0.0}


def probe(unzipdir, md, ref_params, sc):
    """Rim height and unloaded radius of the reference setting at the load, flat road."""
    s = Slave(unzipdir, md, "probe")
    try:
        t = time.perf_counter()
        out = s.initialize({**ref_params, "road.type": "flat", "road.z0": 0.0, "init.vertical_load": sc["load"]},
                           start_inputs(sc, 0.0))
        out["wall"] = time.perf_counter() - t
        out["warnings"] = s.warnings()
        return out
    finally:
        s.close()


def derive(sc, rim_height, radius, window=None):
    """Spin, cleat position and window from the reference's rim height and radius."""
    H, W, e = sc["cleat"]
    v = sc["speed"]
    d = radius - rim_height
    omega = v / (radius - d / 3.0)
    x_f = radius * math.sin(math.acos(rim_height / radius))
    cleat_x = x_f + 0.5 * W + 3.0 * e + v * sc["run_in"]
    if window is None:
        window = (2.0 * x_f + W + 6.0 * e) / v + WINDOW_MARGIN
        window = math.ceil(window / sc["step"] - 1e-9) * sc["step"]
    return {"reference_rim_height": rim_height, "reference_unloaded_radius": radius, "reference_deflection": d,
            "omega": omega, "tread_front": x_f,
            "unloaded_circle_at_cleat_top": math.sqrt(radius ** 2 - (rim_height - H) ** 2), "cleat_x": cleat_x,
            "window": window}


def run_setting(unzipdir, md, spec, sc):
    """Initialise and drive one setting; its history and timings."""
    import numpy as np
    params = parse_setting(spec)
    h = comm_step(params)
    n_run_in = int(round(sc["run_in"] / h))
    n_window = int(round(sc["window"] / h))
    v, omega = sc["speed"], sc["omega"]
    s = Slave(unzipdir, md, spec.replace(",", "_"))
    res = {"spec": spec, "label": label(spec), "parameters": full_parameters(params), "comm_step": h}
    try:
        t = time.perf_counter()
        spin_params = ({"rim.spin": "free", "rim.spin_inertia": sc["spin_inertia"]}
                       if sc.get("spin") == "free" else {})
        init = s.initialize({**road_parameters(sc), **params, **spin_params}, start_inputs(sc, omega))
        res["init_wall"] = time.perf_counter() - t
        z = init["init.rim_height"]
        res.update(rim_height=z, unloaded_radius=init["tire.unloaded_radius"], static_fz=init["rim.force.z"],
                   static_fx=init["rim.force.x"])
        out_names = ["rim.force.x", "rim.force.z", "rim.moment.y"]
        refs_out = [s.vr[n] for n in out_names]
        ref_it, ref_pts = [s.vr["solver.iterations"]], [s.vr["contact.points"]]
        in_names = ["rim.pos.x", "rim.pos.z", "rim.rot.e0", "rim.rot.e2", "rim.ang_vel.y"]
        refs_in = [s.vr[n] for n in in_names]
        ref_my = [s.vr["rim.moment.y"]]
        discards = [0]
        # the wheel's spin: prescribed (omega t), or free on its bearing with the spin
        # inertia I_w, I_w d(omega)/dt = M_y (the tire's moment on the rim about the axle),
        # integrated by the master per (sub)step, semi-implicit Euler: omega from the
        # moment at the step's end, then the angle with the new omega
        wheel = {"theta": 0.0, "omega": omega}
        mode = sc.get("spin", "prescribed")
        free = mode == "master"         # the master's own spin integration
        inside = mode == "free"         # the FMU's free spin: the inputs hold the carrier
        ref_rate = [s.vr["rim.spin_rate"]]

        def step(t0, dt, depth=0):
            """Advance over [t0, t0 + dt], halving where the FMU discards; iterations."""
            from fmpy.fmi1 import FMICallException
            a = 0.0 if inside else 0.5 * (wheel["theta"] if free else omega * t0)
            s.s.setReal(refs_in, [v * t0, z, math.cos(a), math.sin(a), 0.0 if inside else wheel["omega"]])
            try:
                s.s.doStep(t0, dt)
                if inside:
                    wheel["omega"] = s.s.getReal(ref_rate)[0]
                if free:
                    wheel["omega"] += dt * s.s.getReal(ref_my)[0] / sc["spin_inertia"]
                    wheel["theta"] += dt * wheel["omega"]
                return s.s.getInteger(ref_it)[0]
            except FMICallException as exc:
                if exc.status != 2 or depth >= 4:
                    msgs = "; ".join(m for st, m in s.log[-5:] if st >= 2)
                    raise RuntimeError(f"{spec}: doStep({t0:.6g}, {dt:.3g}) failed: {exc}: {msgs}") from None
                discards[0] += 1
                return step(t0, dt / 2, depth + 1) + step(t0 + dt / 2, dt / 2, depth + 1)

        n = n_run_in + n_window
        T = np.arange(1, n + 1) * h
        F = np.zeros((n, 3))
        iters = np.zeros(n, int)
        points = np.zeros(n, int)
        spin = np.zeros(n)
        for k in range(n_run_in):
            iters[k] = step(k * h, h)
            F[k] = s.s.getReal(refs_out)
            points[k] = s.s.getInteger(ref_pts)[0]
            spin[k] = wheel["omega"]
        res["discards_run_in"] = discards[0]
        w, c = time.perf_counter(), time.process_time()
        for k in range(n_run_in, n):
            iters[k] = step(k * h, h)
            F[k] = s.s.getReal(refs_out)
            points[k] = s.s.getInteger(ref_pts)[0]
            spin[k] = wheel["omega"]
        res["wall"], res["cpu"] = time.perf_counter() - w, time.process_time() - c
        res["discards_window"] = discards[0] - res["discards_run_in"]
        res["warnings"] = s.warnings()
    finally:
        s.close()
    dt = res["parameters"]["solver.dt"]
    simulated = n_window * h
    res.update(simulated=simulated, rtf_wall=res["wall"] / simulated, rtf_cpu=res["cpu"] / simulated,
               iterations_window=int(iters[n_run_in:].sum()),
               iterations_per_substep=float(iters[n_run_in:].sum() / (simulated / dt)))
    res["history"] = {"t": T, "fx": F[:, 0], "fz": F[:, 1], "my": F[:, 2], "iterations": iters,
                      "contact_points": points, "omega": spin}
    return res


# -- comparison ------------------------------------------------------------------------------
def window_mask(t, sc):
    t0 = sc["run_in"]
    return (t > t0 + 1e-9) & (t < t0 + sc["window"] + 1e-9)


def errors(res, ref, sc):
    """RMS of (setting - reference) over the window on the reference's grid / reference range."""
    import numpy as np
    rt, st = ref["history"]["t"], res["history"]["t"]
    m = window_mask(rt, sc)
    out = {}
    for c in ("fx", "fz"):
        r = ref["history"][c][m]
        x = np.interp(rt[m], st, res["history"][c])
        out[c] = float(np.sqrt(np.mean((x - r) ** 2)) / np.ptp(r))
    return out


def extremes(res, sc):
    import numpy as np
    m = window_mask(res["history"]["t"], sc)
    fx, fz = res["history"]["fx"][m], res["history"]["fz"][m]
    return {"peak_fz": float(fz.max()), "fx_min": float(fx.min()), "fx_max": float(fx.max()),
            "fz_range": float(np.ptp(fz)), "fx_range": float(np.ptp(fx))}


def response_bracket(ref, sc, frac=0.02):
    """First and last time [s] at which the reference's Fz or Fx departs by more than
    ``frac`` of its window range from its value at the window's start; and how much each
    varied over the last 5 ms of the run-in, relative to that range."""
    import numpy as np
    t = ref["history"]["t"]
    m = window_mask(t, sc)
    k0 = int(np.argmax(m)) - 1          # the sample at the window's start (end of the run-in)
    out = {}
    for c in ("fz", "fx"):
        f = ref["history"][c]
        rng = np.ptp(f[m])
        dep = np.nonzero(m & (np.abs(f - f[k0]) > frac * rng))[0]
        quiet = (t > sc["run_in"] - 0.005 - 1e-9) & (t <= sc["run_in"] + 1e-9)
        out[c] = {"first": float(t[dep[0]]) if len(dep) else None, "last": float(t[dep[-1]]) if len(dep) else None,
                  "run_in_variation": float(np.ptp(f[quiet]) / rng) if quiet.any() else None}
    return out


# -- cache -----------------------------------------------------------------------------------
def git_commit():
    """HEAD's commit, and the uncommitted changes of tire_core/ and fmu/ (``git status
    --porcelain`` text, and a digest of their diff against HEAD; both empty if none)."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    try:
        head = git("rev-parse", "HEAD").strip()
        dirty = git("status", "--porcelain", "--", "tire_core", "fmu").strip()
        diff = git("diff", "HEAD", "--", "tire_core", "fmu")
    except (OSError, subprocess.CalledProcessError):
        return "unknown", "", ""
    return head, dirty, hashlib.sha256(diff.encode()).hexdigest()[:16] if dirty else ""


def cache_key(commit, uncommitted, code, sc_cli, ref_spec):
    return {"commit": commit, "uncommitted": uncommitted, "code": code, "scenario": sc_cli, "reference": ref_spec,
            "reference_parameters": {k: v for k, v in full_parameters(parse_setting(ref_spec)).items()}}


def load_cache(path, key, allow_stale):
    """(reference result, derived scenario) from the cache at ``path``, or None if absent."""
    import numpy as np
    if not path or not Path(path).is_file():
        return None
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        hist = {k[2:]: z[k] for k in z.files if k.startswith("h_")}
    differ = [k for k in key if meta["key"].get(k) != key[k]]
    if differ:
        what = ", ".join(f"{k}: cached {json.dumps(meta['key'].get(k))}, now {json.dumps(key[k])}" for k in differ)
        if not allow_stale:
            raise SystemExit(f"reference cache {path} is of another {'/'.join(differ)} ({what}); delete it, or pass "
                             f"--allow-stale-reference to use it anyway")
        print(f"WARNING: using the stale reference cache {path} ({what}); its scenario replaces the command "
              f"line's", flush=True)
    ref = meta["result"]
    ref["history"] = hist
    ref["cached"] = True
    return ref, meta["scenario"]


def save_cache(path, key, ref, sc):
    import numpy as np
    result = {k: v for k, v in ref.items() if k != "history"}
    meta = json.dumps({"key": key, "scenario": sc, "result": result, "saved": time.strftime("%Y-%m-%d %H:%M:%S")})
    tmp = Path(str(path) + ".tmp.npz")
    np.savez(tmp, meta=np.array(meta), **{f"h_{k}": v for k, v in ref["history"].items()})
    tmp.replace(path)


# -- main ------------------------------------------------------------------------------------
def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--settings", nargs="+", default=list(DEFAULT_SETTINGS),
                    help="settings to run: 'defaults' or AxB[:dt][,name=value...] (default: %(default)s)")
    ap.add_argument("--reference", default=NOMINAL_REFERENCE,
                    help="the reference setting, against which the errors are taken (default: %(default)s)")
    ap.add_argument("--reference-cache", default=None, metavar="PATH.npz",
                    help="save the reference's history here, and reuse it when commit, code and scenario match")
    ap.add_argument("--allow-stale-reference", action="store_true",
                    help="use a reference cache of another commit or scenario (its scenario wins)")
    ap.add_argument("--window", type=float, default=None,
                    help="simulated time compared and timed [s] (default: the cleat's passage, from the reference)")
    ap.add_argument("--spin", choices=("prescribed", "free", "master"), default="prescribed",
                    help="the wheel's spin: prescribed at v / (R0 - d/3) of the reference; free on its bearing "
                         "inside the FMU (rim.spin = free) from that start; or master: free, integrated by this "
                         "master, I_w d(omega)/dt = M_y (an explicit coupling)")
    ap.add_argument("--spin-inertia", type=float, default=None,
                    help="I_w of rim, hub and brake [kg m^2] for --spin free or master (default: the quarter car's)")
    ap.add_argument("--run-in", type=float, default=RUN_IN, help="untimed run before the cleat meets the tread [s]")
    ap.add_argument("--speed", type=float, default=SPEED * 3.6, help="[km/h]")
    ap.add_argument("--load", type=float, default=LOAD, help="init.vertical_load [N]")
    ap.add_argument("--threads", type=int, default=None,
                    help="set OMP/MKL/NUMBA_NUM_THREADS, SHELLTIRE_PARDISO_THREADS and SHELLTIRE_THREADS (the "
                         "shell assembly's) to N before importing numpy")
    ap.add_argument("--save", default=None, metavar="results.json", help="write the results (and histories) here")
    return ap.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    if a.threads:
        for k in THREAD_ENV:
            os.environ[k] = str(a.threads)
    t_start = time.perf_counter()
    sys.path.insert(0, str(ROOT))
    if a.spin_inertia is None:
        from cosim.vehicle import QuarterCar
        a.spin_inertia = QuarterCar().spin_inertia
    import tempfile
    import numpy as np
    with tempfile.TemporaryDirectory(prefix="bench_fmu_cleat_") as work:
        results = _bench(a, Path(work), np)
    total = time.perf_counter() - t_start
    print(f"total wall time {total:.0f} s ({total / 60:.1f} min)")
    if a.save:
        results["total_wall"] = total
        Path(a.save).write_text(json.dumps(results, indent=1, default=_jsonable))
        print(f"wrote {a.save}")


def _jsonable(x):
    import numpy as np
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x).__name__)


def _bench(a, work, np):
    import importlib
    import pkgutil

    import numba
    from fmpy import extract, read_model_description

    from fmu.build import build
    import tire_core
    from tire_core.linsolve import pardiso_available, resolve_backend

    t = time.perf_counter()
    fmu = build(work / "ShellTire.fmu", quiet=True)
    # the FMU runs the tire_core this process imports (the source tree's, identical to the
    # bundled copy: the FMU refuses another): import all of it now, so that files edited
    # while the bench runs do not enter it
    for m in pkgutil.walk_packages(tire_core.__path__, "tire_core."):
        importlib.import_module(m.name)
    md = read_model_description(str(fmu))
    unz = extract(str(fmu), str(work / "unzipped"))
    code = hashlib.sha256((Path(unz) / "resources" / "build_manifest.json").read_bytes()).hexdigest()[:16]
    commit, dirty, diff = git_commit()
    print(f"ShellTire FMU built in {time.perf_counter() - t:.0f} s ({fmu.stat().st_size / 1e3:.0f} kB); commit "
          f"{commit[:10]}{f' + uncommitted changes in tire_core/fmu (diff {diff})' if dirty else ''}, bundled code "
          f"{code}")
    if dirty:
        print("  uncommitted: " + "; ".join(dirty.splitlines()))
    env = ", ".join(f"{k}={os.environ.get(k, '(unset)')}" for k in THREAD_ENV)
    print(f"threads: numba {numba.get_num_threads()} (NUMBA_NUM_THREADS config {numba.config.NUMBA_NUM_THREADS}); "
          f"{env}; linear solver {resolve_backend()} (PARDISO {'available' if pardiso_available() else 'absent'}); "
          f"CPUs {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}", flush=True)

    sc_cli = {"speed": a.speed / 3.6, "load": a.load, "cleat": list(CLEAT), "run_in": a.run_in,
              "step": COMM_STEP, "window": a.window, "spin": a.spin, "spin_inertia": a.spin_inertia}
    specs = list(dict.fromkeys(a.settings))
    ref_spec = a.reference
    key = cache_key(commit, diff, code, sc_cli, ref_spec)
    cached = load_cache(a.reference_cache, key, a.allow_stale_reference)
    results = {}
    if cached:
        ref, sc = cached
        results[ref_spec] = ref
        print(f"reference {ref_spec} from {a.reference_cache} (run in {ref['wall']:.0f} s wall)")
    else:
        p = probe(unz, md, parse_setting(ref_spec), sc_cli)
        sc = {**sc_cli, **derive(sc_cli, p["init.rim_height"], p["tire.unloaded_radius"], a.window)}
        print(f"probe: reference {label(ref_spec)} at {sc['load']:.0f} N on flat road, initialised in "
              f"{p['wall']:.0f} s: rim height {p['init.rim_height'] * 1e3:.2f} mm, unloaded radius "
              f"{p['tire.unloaded_radius'] * 1e3:.2f} mm, Fz {p['rim.force.z']:.1f} N"
              + (f"; FMU warnings: {p['warnings']}" if p["warnings"] else ""))
    spin = ({"free": f"free spin in the FMU (I_w {sc['spin_inertia']:g} kg m2) from",
             "master": f"free spin by the master (I_w {sc['spin_inertia']:g} kg m2) from"}.get(sc.get("spin"), "spin"))
    print(f"scenario: {sc['speed'] * 3.6:.0f} km/h, fixed axle at {sc['load']:.0f} N, {spin} {sc['omega']:.4f} rad/s "
          f"(v / (R0 - d/3) of the reference: R0 {sc['reference_unloaded_radius'] * 1e3:.2f} mm, d "
          f"{sc['reference_deflection'] * 1e3:.2f} mm), cleat {sc['cleat'][0] * 1e3:g} x {sc['cleat'][1] * 1e3:g} mm "
          f"(edge {sc['cleat'][2] * 1e3:g} mm) centred {sc['cleat_x'] * 1e3:.1f} mm ahead at t = 0 (tread front "
          f"taken at {sc['tread_front'] * 1e3:.1f} mm, where the unloaded circle meets the road); run-in "
          f"{sc['run_in'] * 1e3:g} ms, window "
          f"{sc['window'] * 1e3:g} ms ({sc['run_in'] * 1e3:g} .. {(sc['run_in'] + sc['window']) * 1e3:g} ms), "
          f"communication step {sc['step'] * 1e3:g} ms", flush=True)

    order = ([ref_spec] if ref_spec not in results else []) + [s for s in specs if s != ref_spec]
    for spec in order:
        print(f"running {label(spec)} ...", flush=True)
        r = run_setting(unz, md, spec, sc)
        results[spec] = r
        print(f"  initialised in {r['init_wall']:.0f} s (rim height {r['rim_height'] * 1e3:.2f} mm, unloaded radius "
              f"{r['unloaded_radius'] * 1e3:.2f} mm, static Fz {r['static_fz']:.1f} N); window {r['wall']:.1f} s wall, "
              f"{r['cpu']:.1f} s CPU; discarded steps {r['discards_run_in']} in the run-in, {r['discards_window']} in "
              f"the window" + (f"; FMU warnings: {r['warnings'][:5]}" if r["warnings"] else ""), flush=True)
        if spec == ref_spec and a.reference_cache:
            save_cache(a.reference_cache, key, r, sc)
            print(f"  saved the reference to {a.reference_cache}")
    ref = results[ref_spec]

    rows = [ref_spec] + [s for s in specs if s != ref_spec] if ref_spec not in specs else specs
    base = results.get("defaults")
    br = response_bracket(ref, sc)
    head = (f"{'setting':<34} {'Fz err':>7} {'Fx err':>7} {'RTF wall':>9} {'RTF CPU':>8} {'time/def':>8} "
            f"{'it/step':>7} {'peak Fz':>8} {'Fx range [N]':>14} {'init [s]':>8}")
    print()
    print(f"Fixed-axle cleat through the FMU, {sc['speed'] * 3.6:.0f} km/h, {sc['load'] / 1e3:g} kN, "
          f"{sc['cleat'][0] * 1e3:g} x {sc['cleat'][1] * 1e3:g} mm cleat, window {sc['window'] * 1e3:g} ms; errors: "
          f"RMS of (setting - reference) / reference's range, reference {label(ref_spec)}")
    print(head)
    print("-" * len(head))
    for spec in rows:
        r = results[spec]
        ex = extremes(r, sc)
        r["extremes"] = ex
        if spec == ref_spec:
            ez = ex_ = "—"
        else:
            e = errors(r, ref, sc)
            r["errors"] = e
            ez, ex_ = f"{e['fz']:.1%}", f"{e['fx']:.1%}"
        ratio = f"{r['wall'] / base['wall']:.2f}" if base else "—"
        name = label(spec) + (" (cached)" if r.get("cached") else "") + (" [ref]" if spec == ref_spec else "")
        print(f"{name:<34} {ez:>7} {ex_:>7} {r['rtf_wall']:>9.0f} {r['rtf_cpu']:>8.0f} {ratio:>8} "
              f"{r['iterations_per_substep']:>7.2f} {ex['peak_fz']:>8.0f} "
              f"{ex['fx_min']:>6.0f}..{ex['fx_max']:<6.0f} {r['init_wall']:>8.0f}")
    print(f"targets: FMU defaults Fz error <= {TARGETS['Fz']:.0%}, Fx error <= {TARGETS['Fx']:.0%}, real-time factor "
          f"<= {TARGETS['rtf']:g}" + (
              f"; defaults now: Fz {base['errors']['fz']:.1%} "
              f"({'met' if base['errors']['fz'] <= TARGETS['Fz'] else 'missed'}), Fx {base['errors']['fx']:.1%} "
              f"({'met' if base['errors']['fx'] <= TARGETS['Fx'] else 'missed'}), RTF {base['rtf_wall']:.0f} "
              f"({'met' if base['rtf_wall'] <= TARGETS['rtf'] else 'missed'})" if base and "errors" in base else ""))
    print("RTF: wall (or CPU) time of the window's stepping loop / simulated time; time/def: wall time relative to "
          "the defaults'; it/step: Newton iterations per internal step of solver.dt; peak Fz and Fx range over the "
          "window")
    fmt = lambda x: "—" if x is None else f"{x * 1e3:.0f} ms"      # noqa: E731
    print(f"reference's response to the cleat (departure > 2 % of the range from the window-start value): Fz "
          f"{fmt(br['fz']['first'])} .. {fmt(br['fz']['last'])}, Fx {fmt(br['fx']['first'])} .. "
          f"{fmt(br['fx']['last'])}; variation over the last 5 ms of the run-in: Fz "
          f"{br['fz']['run_in_variation']:.1%}, Fx {br['fx']['run_in_variation']:.1%} of the range")
    if ref_spec != NOMINAL_REFERENCE and NOMINAL_REFERENCE in results:
        e = results[NOMINAL_REFERENCE]["errors"]
        print(f"convergence of the nominal reference {label(NOMINAL_REFERENCE)} against {label(ref_spec)}: "
              f"Fz {e['fz']:.1%}, Fx {e['fx']:.1%}")
    return {"commit": commit, "uncommitted": dirty, "uncommitted_diff": diff, "code": code, "scenario": sc,
            "reference": ref_spec,
            "response": br, "threads": {k: os.environ.get(k) for k in THREAD_ENV} | {"numba": numba.get_num_threads()},
            "results": results}


if __name__ == "__main__":
    main()
