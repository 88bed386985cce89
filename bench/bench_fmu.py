"""Benchmark: what the FMU costs on top of the solver it wraps.

(a) Overhead.  The default 48 x 10 mesh pressed 20 mm onto flat ground, rolling at
    20 km/h with the matching spin, 20 communication steps of 1 ms with the rim pose set
    before each, once through fmpy's FMU2Slave (ShellTire's own FMI layer, the pythonfmu
    slave) and once calling tire_core.force_element.TireForceElement directly with
    identical inputs, in this process (both use the source tree's tire_core, so the
    difference is the FMI path alone).  Both are initialized once; each repetition
    rewinds both to the initial state (fmi2SetFMUstate / set_state) and runs the 20 steps
    interleaved, step k of one then step k of the other, which goes first alternating
    with k, so that a change of machine load hits both alike.  Wall and CPU time
    (this process) are summed per path.  The outputs of the two must be identical.
    Target: overhead < 5 %.  Also the cost of the per-step FMI calls alone
    (3 fmi2SetReal values in, 2 fmi2GetReal values out), which is the overhead without the
    noise of a 0.1 s step.
(b) Initialization (fmi2Instantiate -> fmi2ExitInitializationMode) of the default
    mesh pressed 20 mm: cold, in a fresh process with a fresh extraction of the FMU and an
    empty kernel cache (SHELLTIRE_CACHE_DIR; numba compiles the bundled tire_core's
    kernels); warm, in a fresh process on another fresh extraction with that cache now
    filled (the cache is keyed to the source, not the folder); and a second
    instance in a process that has the kernels loaded already.

Run: ``python bench/bench_fmu.py [--repeat 3] [--no-cold]``
"""
import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPEED = 20 / 3.6        # [m/s]
DEFLECTION = 0.020      # [m] below first contact
H = 1e-3                # communication step [s]
N_STEPS = 20
MESH = (48, 10)         # the FMU's default

INIT_SCRIPT = r"""
import json, sys, time
t_start = time.perf_counter()
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
unz, z = sys.argv[1], float(sys.argv[2])
md = read_model_description(unz + "/modelDescription.xml")
vr = {v.name: v.valueReference for v in md.modelVariables}
t0 = time.perf_counter()
s = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="init")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.setReal([vr["rim.pos.z"]], [z])
s.exitInitializationMode()
t1 = time.perf_counter()
fz, init_time = s.getReal([vr["rim.force.z"], vr["solver.init_time"]])
s.terminate(); s.freeInstance()
print("RESULT " + json.dumps({"init": t1 - t0, "solver_init_time": init_time, "fz": fz, "process": t1 - t_start,
                              "tire_core": sys.modules["tire_core"].__file__}))
"""


def schedule(z, omega):
    """Initial rim inputs and the pose at the start of each step (rolling at SPEED)."""
    init = {"rim.pos.z": z, "rim.lin_vel.x": SPEED, "rim.ang_vel.y": omega}
    steps = []
    for k in range(N_STEPS):
        a = 0.5 * omega * k * H
        steps.append({"rim.pos.x": SPEED * k * H, "rim.rot.e0": math.cos(a), "rim.rot.e2": math.sin(a)})
    return init, steps


class FmuRun:
    def __init__(self, unzipdir, md, init):
        from fmpy.fmi2 import FMU2Slave
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                           instanceName="bench")
        t = time.perf_counter()
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.s.setInteger([self.vr["mesh.n_around"], self.vr["mesh.n_across"]], list(MESH))
        self.s.setReal([self.vr[k] for k in init], list(init.values()))
        self.s.exitInitializationMode()
        self.init_time = time.perf_counter() - t
        self.start = self.s.getFMUstate()
        self.out = [self.vr["rim.force.x"], self.vr["rim.force.z"]]

    def rewind(self):
        self.s.setFMUstate(self.start)

    def step(self, k, inputs):
        s, vr = self.s, self.vr
        s.setReal([vr[n] for n in inputs], list(inputs.values()))
        s.doStep(k * H, H)
        return s.getReal(self.out)

    def call_cost(self, steps, n=2000):
        """Wall time of the per-step FMI calls without the step: setReal(3) + getReal(2)."""
        s, vr = self.s, self.vr
        names = list(steps[0])
        refs, vals = [vr[n] for n in names], list(steps[0].values())
        s.setFMUstate(self.start)
        t = time.perf_counter()
        for _ in range(n):
            s.setReal(refs, vals)
            s.getReal(self.out)
        return (time.perf_counter() - t) / n


class DirectRun:
    def __init__(self, tire, init):
        from tire_core.force_element import TireForceElement
        self.fe = TireForceElement(tire)
        self.v = [init["rim.lin_vel.x"], 0.0, 0.0]
        self.w = [0.0, init["rim.ang_vel.y"], 0.0]
        self.z = init["rim.pos.z"]
        t = time.perf_counter()
        self.fe.initialize([0.0, 0.0, self.z], [1.0, 0.0, 0.0, 0.0], self.v, self.w)
        self.init_time = time.perf_counter() - t
        self.start = self.fe.get_state()

    def rewind(self):
        self.fe.set_state(self.start)

    def step(self, k, inputs):
        o = self.fe.advance(H, [inputs["rim.pos.x"], 0.0, self.z],
                            [inputs["rim.rot.e0"], 0.0, inputs["rim.rot.e2"], 0.0], self.v, self.w)
        return [float(o["force"][0]), float(o["force"][2])]


def interleaved(runners, steps):
    """Rewind all runners, then step them in turn; returns {name: (wall, cpu, rows)}."""
    names = list(runners)
    acc = {n: [0.0, 0.0, []] for n in names}
    for r in runners.values():
        r.rewind()
    for k, inputs in enumerate(steps):
        for n in (names if k % 2 == 0 else names[::-1]):
            w, c = time.perf_counter(), time.process_time()
            row = runners[n].step(k, inputs)
            acc[n][0] += time.perf_counter() - w
            acc[n][1] += time.process_time() - c
            acc[n][2].append(row)
    return acc


def init_in_subprocess(unzipdir, z, cache_dir):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["SHELLTIRE_CACHE_DIR"] = str(cache_dir)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", INIT_SCRIPT, str(unzipdir), repr(z)], capture_output=True, text=True,
                          env=env, timeout=900, cwd=cache_dir, check=False)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"init subprocess failed:\n{proc.stderr[-3000:]}")
    res = json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])
    res["wall"] = wall
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="pairs of runs (FMU, direct), order alternating")
    ap.add_argument("--no-cold", action="store_true", help="skip the subprocess initialization timings")
    a = ap.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="bench_fmu_"))
    try:
        return _bench(a, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _bench(a, work):
    from fmpy import extract, read_model_description

    from fmu.build import build
    from tire_core.experiments import inflate, lowest_point
    from tire_core.tire import build_tire

    fmu = build(work / "ShellTire.fmu", quiet=True)
    md = read_model_description(str(fmu))
    print(f"ShellTire FMU {fmu.stat().st_size / 1e3:.0f} kB; mesh {MESH[0]} x {MESH[1]}, rim {DEFLECTION * 1e3:.0f} mm "
          f"below first contact, {SPEED * 3.6:.0f} km/h, {N_STEPS} steps of {H * 1e3:.0f} ms; CPUs: {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.2f}")

    tire = build_tire(n_around=MESH[0], n_across=MESH[1])
    first_contact = -float(lowest_point(tire, inflate(tire, 2.5e5).state)[2])
    z = first_contact - DEFLECTION
    omega = SPEED / (first_contact - DEFLECTION / 3)
    init, steps = schedule(z, omega)

    # -- (a) overhead ----------------------------------------------------------------
    unz = extract(str(fmu), str(work / "inprocess"))
    direct = DirectRun(tire, init)
    fmu_run = FmuRun(unz, md, init)
    t_fmu, t_dir, c_fmu, c_dir, ratios, cratios = [], [], [], [], [], []
    same = True
    for r in range(a.repeat):
        order = {"fmu": fmu_run, "direct": direct} if r % 2 == 0 else {"direct": direct, "fmu": fmu_run}
        res = interleaved(order, steps)
        (wf, cf, rows_fmu), (wd, cd, rows_dir) = res["fmu"], res["direct"]
        same = same and rows_fmu == rows_dir
        t_fmu.append(wf), t_dir.append(wd), c_fmu.append(cf), c_dir.append(cd)
        ratios.append(wf / wd - 1.0)
        cratios.append(cf / cd - 1.0)
        print(f"  repetition {r + 1} ({next(iter(order))} first at even steps): wall FMU {wf:.3f} s, direct "
              f"{wd:.3f} s, overhead {100 * ratios[-1]:+.2f} %; CPU FMU {cf:.3f} s, direct {cd:.3f} s, "
              f"{100 * cratios[-1]:+.2f} %")
    call = fmu_run.call_cost(steps)
    per_step = min(t_dir) / N_STEPS
    print(f"(a) FMU overhead, {N_STEPS} steps of 1 ms (10 internal steps each), {a.repeat} repetitions:")
    print(f"    FMU (fmpy FMU2Slave)      wall median {statistics.median(t_fmu):.3f} s, min {min(t_fmu):.3f} s; "
          f"CPU median {statistics.median(c_fmu):.3f} s")
    print(f"    TireForceElement direct   wall median {statistics.median(t_dir):.3f} s, min {min(t_dir):.3f} s; "
          f"CPU median {statistics.median(c_dir):.3f} s")
    print(f"    overhead: wall {100 * statistics.median(ratios):+.2f} % (median of repetitions), "
          f"{100 * (min(t_fmu) / min(t_dir) - 1):+.2f} % (of the minima); CPU "
          f"{100 * statistics.median(cratios):+.2f} %   (target < 5 %)")
    print(f"    per-step FMI calls alone (fmi2SetReal x3 + fmi2GetReal x2): {call * 1e6:.0f} us = "
          f"{100 * call / per_step:.3f} % of a {per_step * 1e3:.0f} ms step")
    print(f"    outputs FMU vs direct: {'bit-identical' if same else 'DIFFERENT'} "
          f"(Fz after {N_STEPS} steps {rows_fmu[-1][1]:.3f} N, Fx {rows_fmu[-1][0]:.3f} N)")
    print(f"    in-process initialization: FMU {fmu_run.init_time:.2f} s, direct {direct.init_time:.2f} s "
          f"(kernels already loaded)")
    fmu_run.s.freeFMUstate(fmu_run.start)
    fmu_run.s.terminate()
    fmu_run.s.freeInstance()

    # -- (b) initialization ----------------------------------------------------------------
    print("(b) FMU initialization, fmi2Instantiate -> fmi2ExitInitializationMode, default mesh pressed 20 mm:")
    t = time.perf_counter()
    second = FmuRun(unz, md, init)
    second.s.freeInstance()
    print(f"    second instance, kernels loaded in this process: {second.init_time:6.2f} s "
          f"({time.perf_counter() - t:.2f} s with freeing)")
    if not a.no_cold:
        fresh = extract(str(fmu), str(work / "fresh"))
        cache = work / "numba_cache"
        cache.mkdir()
        cold = init_in_subprocess(fresh, z, cache)
        warm = init_in_subprocess(extract(str(fmu), str(work / "fresh2")), z, cache)
        for label, res in (("cold: fresh process, fresh extraction, empty kernel cache", cold),
                           ("warm: fresh process, another fresh extraction, filled kernel cache", warm)):
            print(f"    {label}: {res['init']:6.2f} s (solver.init_time {res['solver_init_time']:.2f} s; process "
                  f"{res['wall']:.2f} s; Fz {res['fz']:.1f} N)")
        print(f"    cold - warm = {cold['init'] - warm['init']:.1f} s of numba compilation; the subprocesses ran "
              f"{Path(cold['tire_core']).parent}")
        if cold["fz"] != warm["fz"]:
            print("    NOTE: cold and warm static Fz differ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
