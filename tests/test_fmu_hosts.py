"""The real ShellTire FMU in two more importers: the C host tests/c_host/host.c and
libcosimpy (OSP libcosim), each in a subprocess, against fmpy in this process.

The case: the coarse 24 x 6 mesh, the rim 15 mm below first contact with flat ground,
rolling at 2 m/s with the matching spin, five 1 ms communication steps, the rim pose
(x and the rotation about Y) set before every step as the master of a vehicle model
would.  Every host gets the same inputs as exact decimal strings (repr), so
rim.force.z and rim.force.x must agree with fmpy bit for bit: the same Python code
(the FMU's bundled copy of tire_core in the subprocesses, the source tree's here),
the same numba kernels, and libcosim's 1 ms step (10**6 ns / 1e9) is the same double
as 1e-3; the FMU integrates from its own time, so a last-bit difference in the
communication time libcosim passes would not matter either.

The host processes share this process's kernel cache (tire_core.numba_cache keys it to
the source, and the FMU bundles the same sources): the fmpy reference is computed
first, compiling what the suite has not compiled yet, and the hosts then load the
kernels instead of compiling them again beside the suite.  That a copy of tire_core
elsewhere, or a new process, finds them is tested in tests/test_numba_cache.py.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import threading
import time
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from tire_core.experiments import inflate, lowest_point  # noqa: E402
from tire_core.tire import build_tire  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HOST_C = ROOT / "tests" / "c_host" / "host.c"

pytestmark = pytest.mark.skipif(
    not (sys.platform.startswith("linux") and shutil.which("gcc")), reason="needs Linux and gcc"
)

MESH = {"mesh.n_around": 24, "mesh.n_across": 6}
PRESS = 0.015          # rim 15 mm below first contact [m]
SPEED = 2.0            # [m/s]
H = 1e-3               # communication step [s]
N_STEPS = 5
COMPARED = ("rim.force.x", "rim.force.z")
OUTPUTS = COMPARED + ("tire.deflection", "solver.init_time")
TIMEOUT = 300          # per subprocess [s]; a cold numba compile takes ~20 s here


# --------------------------------------------------------------------------
# the case


@pytest.fixture(scope="module")
def case():
    """Initial values and the per-step inputs (pose at the start of each step)."""
    tire = build_tire(n_around=MESH["mesh.n_around"], n_across=MESH["mesh.n_across"])
    first_contact = -float(lowest_point(tire, inflate(tire, 2.5e5).state)[2])
    omega = SPEED / (first_contact - PRESS / 3)   # about the effective rolling radius
    init = {"rim.pos.z": first_contact - PRESS, "rim.lin_vel.x": SPEED, "rim.ang_vel.y": omega}
    steps = []
    for k in range(N_STEPS):
        t = k * H
        a = 0.5 * omega * t
        steps.append({"rim.pos.x": SPEED * t, "rim.rot.e0": math.cos(a), "rim.rot.e2": math.sin(a)})
    return {"init": init, "steps": steps, "first_contact": first_contact}


def fmpy_run(md, unzipdir, vr, case):
    """The case through fmpy's FMU2Slave in this process: rows of OUTPUTS after each step."""
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="reference")
    s.instantiate(loggingOn=False)
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setInteger([vr[k] for k in MESH], list(MESH.values()))
        s.setReal([vr[k] for k in case["init"]], list(case["init"].values()))
        s.exitInitializationMode()
        rows = []
        for k, inputs in enumerate(case["steps"]):
            s.setReal([vr[n] for n in inputs], list(inputs.values()))
            s.doStep(k * H, H)
            rows.append(s.getReal([vr[o] for o in OUTPUTS]))
        s.terminate()
        return rows
    finally:
        s.freeInstance()


# --------------------------------------------------------------------------
# subprocesses

def _site_packages():
    paths = list(site.getsitepackages())
    purelib = sysconfig.get_paths()["purelib"]
    return paths + ([purelib] if purelib not in paths else [])


def _child_env():
    """Environment of a host process: the venv's packages but not the source tree (the
    FMU must bring its own tire_core and slave), and this process's kernel cache."""
    from tire_core.numba_cache import CACHE_ENV, cache_root
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONHOME", "SHELLTIRE_LIBPYTHON", "PYTHONPATH", "NUMBA_CACHE_DIR")}
    env["PYTHONPATH"] = os.pathsep.join(_site_packages())
    env[CACHE_ENV] = str(cache_root())
    return env


LIBCOSIM_SCRIPT = r"""
import json, sys, time
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
fmu, h_ns, ints, init, steps, outs = sys.argv[1], int(sys.argv[2]), *map(json.loads, sys.argv[3:])
log_output_level(CosimLogLevel.WARNING)
ex = CosimExecution.from_step_size(step_size=h_ns)
slave = CosimLocalSlave(fmu_path=fmu, instance_name="tire")
i = ex.add_local_slave(slave)
for vr, val in ints.items():
    assert ex.integer_initial_value(i, int(vr), val)
for vr, val in init.items():
    assert ex.real_initial_value(i, int(vr), val)
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
man = CosimManipulator.create_override()
ex.add_manipulator(man)
rows = []
t0 = time.perf_counter()
for k, inputs in enumerate(steps):
    # overrides take effect on the slave's inputs at the start of the next step
    assert man.slave_real_values(i, [int(v) for v in inputs], list(inputs.values()))
    assert ex.step(1), f"step {k} failed"
    rows.append(obs.last_real_values(i, outs))
wall = time.perf_counter() - t0
core = sys.modules["tire_core"].__file__
del ex, i, obs, man
del slave
import gc; gc.collect()
print("RESULT " + json.dumps({"rows": rows, "wall": wall, "tire_core": core}))
"""


@pytest.fixture(scope="module")
def hosts(fmu_file, md, vr, unzipdir, case, c_host, tmp_path_factory):
    """The host processes, started one after the other when a test asks for them
    (:func:`finish`): the C host, then libcosim."""
    work = tmp_path_factory.mktemp("hosts")
    procs = {}
    # C host: 1 instance; mesh as Integer sets; the pose per step from a file
    sets = [f"i{vr[k]}={v}" for k, v in MESH.items()] + [f"{vr[k]}={v!r}" for k, v in case["init"].items()]
    step_file = work / "steps.txt"
    step_file.write_text("".join(",".join(f"{vr[k]}={v!r}" for k, v in s.items()) + "\n" for s in case["steps"]))
    cmd = [str(c_host), str(unzipdir / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
           (unzipdir / "resources").as_uri(), md.guid, str(N_STEPS), repr(H), ",".join(sets),
           ",".join(str(vr[o]) for o in OUTPUTS), "1", str(step_file)]
    procs["c_host"] = lambda: _Host(cmd, _child_env())
    if _has_libcosimpy():
        args = [json.dumps({str(vr[k]): v for k, v in MESH.items()}),
                json.dumps({str(vr[k]): v for k, v in case["init"].items()}),
                json.dumps([{str(vr[k]): v for k, v in s.items()} for s in case["steps"]]),
                json.dumps([vr[o] for o in OUTPUTS])]
        env = _child_env()
        env.pop("PYTHONPATH")   # a Python host: the venv's own interpreter
        cmd_lc = [sys.executable, "-c", LIBCOSIM_SCRIPT, str(fmu_file), str(round(H * 1e9)), *args]
        procs["libcosim"] = lambda: _Host(cmd_lc, env, cwd=work)
    yield procs
    for h in procs.values():
        if isinstance(h, _Host):
            h.stop()


class _Host:
    """A host subprocess and a thread that collects its output and when it ended."""

    def __init__(self, cmd, env, cwd=None):
        self.started = time.perf_counter()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                                     cwd=cwd)
        self.result = None
        self.thread = threading.Thread(target=self._wait, daemon=True)
        self.thread.start()

    def _wait(self):
        out, err = self.proc.communicate()
        self.result = (self.proc.returncode, out, err, time.perf_counter() - self.started)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.thread.join(10)


def _has_libcosimpy():
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


def finish(procs, name):
    """(return code, stdout, stderr, wall time [s]) of a host, started now if it has not
    been (libcosim after the C host)."""
    if name == "libcosim" and not isinstance(procs["c_host"], _Host):
        finish(procs, "c_host")
    if not isinstance(procs[name], _Host):
        procs[name] = procs[name]()
    h = procs[name]
    h.thread.join(max(1.0, TIMEOUT - (time.perf_counter() - h.started)))
    if h.result is None:
        h.stop()
        pytest.fail(f"{name} did not finish in {TIMEOUT} s")
    return h.result


@pytest.fixture(scope="module")
def reference(hosts, md, unzipdir, vr, case):
    """fmpy in this process, computed before any host starts: it compiles whatever
    kernels the suite has not, and the hosts load them."""
    return fmpy_run(md, unzipdir, vr, case)


def _check_reference_is_the_case(rows, case):
    # the case is the one meant: the rim stays 15 mm below first contact (tire.deflection,
    # the FMU's unloaded radius minus the rim height above the lowest tread point, is the
    # 15 mm less the contact penetration, below 1 mm), the tire carries a few kN (4.5 kN at
    # 20 mm on 32 x 8 in tests/test_fmu.py; 3.45 kN here), and the longitudinal force is
    # not a trivial zero (it changes sign within the case)
    defl = [r[OUTPUTS.index("tire.deflection")] for r in rows]
    assert all(PRESS - 1e-3 < d < PRESS for d in defl), defl
    fz = [r[OUTPUTS.index("rim.force.z")] for r in rows]
    assert all(2.5e3 < f < 5e3 for f in fz), fz
    assert max(abs(r[OUTPUTS.index("rim.force.x")]) for r in rows) > 10.0, rows


def _compared(rows):
    return [[r[OUTPUTS.index(o)] for o in COMPARED] for r in rows]


# --------------------------------------------------------------------------
# tests

def test_c_host_runs_the_real_fmu_bit_identically_to_fmpy(hosts, reference, case, unzipdir, capsys):
    rc, out, err, wall = finish(hosts, "c_host")
    assert rc == 0, err[-3000:]
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0][0] == "time" and len(rows) == N_STEPS + 1, out
    got = [[float(x) for x in r] for r in rows[1:]]
    assert [g[0] for g in got] == pytest.approx([(k + 1) * H for k in range(N_STEPS)], abs=1e-12)
    got = [g[1:] for g in got]
    _check_reference_is_the_case(reference, case)
    assert _compared(got) == _compared(reference)    # bit-identical
    init = got[0][OUTPUTS.index("solver.init_time")]
    with capsys.disabled():
        print(f"\n  C host: init {init:.1f} s (solver.init_time), process {wall:.1f} s; "
              f"Fz {got[-1][1]:.6f} N, Fx {got[-1][0]:.6f} N after {N_STEPS} steps = fmpy bit for bit")


def test_libcosimpy_runs_the_real_fmu_bit_identically_to_fmpy(hosts, reference, case, capsys):
    if "libcosim" not in hosts:
        pytest.skip("libcosimpy is not installed")
    rc, out, err, wall = finish(hosts, "libcosim")
    assert rc == 0, err[-3000:]
    assert "error" not in err.lower(), err[-3000:]
    lines = [ln for ln in out.splitlines() if ln.startswith("RESULT ")]
    assert lines, out + err
    res = json.loads(lines[-1][len("RESULT "):])
    got = res["rows"]
    assert len(got) == N_STEPS
    _check_reference_is_the_case(reference, case)
    # libcosim unpacks the FMU itself; the slave ran on that copy's tire_core
    assert "resources" in res["tire_core"] and str(ROOT) not in res["tire_core"], res["tire_core"]
    assert _compared(got) == _compared(reference)    # bit-identical
    init = got[0][OUTPUTS.index("solver.init_time")]
    with capsys.disabled():
        print(f"\n  libcosim: init {init:.1f} s (solver.init_time), process {wall:.1f} s; "
              f"Fz {got[-1][1]:.6f} N = fmpy bit for bit")
