"""``python -m cosim sweep`` (issue 18 point 1): a grid of cleat cases on a 2-worker Dask
LocalCluster gives the results of the cases run one by one; a worker killed mid-sweep
and a case that raises lose no finished case and the sweep completes; a rerun does no
work.  Coarse mesh (24 x 6) and short runs (the cleat 0.1 m ahead, the run ending 0.01 m
past it: 13-20 communication steps)."""
import functools
import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
pytest.importorskip("distributed")
import cloudpickle  # noqa: E402 (a dependency of distributed)

from cosim import sweep  # noqa: E402
from cosim.master import CosimError  # noqa: E402

MESH = (24, 6)
CASES = sweep.grid(speeds=[20.0, 30.0], heights=[0.010], pressures=[2.0e5, 2.5e5], mesh=MESH, approach=0.1,
                   beyond=0.01)

# the worker-killing task below is pickled by value: the workers need not import this module
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _quiet(text):
    pass


def _stamps(folder):
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def serial(fmu_file):
    """The 4 cases one by one in this process.  Run first: on a cold numba cache they
    compile the kernels here, under the suite's compile lock (conftest.py), and the
    sweep's workers load them instead of compiling them side by side."""
    return [sweep.run_case(case, fmu_file) for case in CASES]


@pytest.fixture(scope="module")
def cluster(serial):
    """The sweep's own LocalCluster (:func:`cosim.sweep._local_cluster`: processes, one
    thread each, allowed-failures 0) of 2 workers, shared by the sweeps below, which
    reach it as an existing cluster (``scheduler=``); started after :func:`serial`."""
    ENVIRON["before"] = sweep._nanny_environ()
    c = sweep._local_cluster(2, dashboard_address=":0")
    ENVIRON["after"] = sweep._nanny_environ()
    yield c.scheduler_address
    c.close()


#: this process's environment variables that a nanny writes, before and after the
#: cluster fixture started one
ENVIRON = {}


@pytest.fixture(scope="module")
def swept(cluster, fmu_file, tmp_path_factory):
    """The 4 cases on the 2-worker LocalCluster."""
    out = tmp_path_factory.mktemp("sweep")
    r = sweep.run_sweep(CASES, out, fmu=fmu_file, scheduler=cluster, progress=True, say=_quiet)
    return r, out


def test_a_sweep_on_two_workers_gives_the_results_of_the_cases_run_one_by_one(swept, serial):
    r, out = swept
    assert r.ran == 4 and r.skipped == 0 and not r.failed and not r.retried
    assert r.dashboard and r.dashboard.startswith("http")
    deflection = {}
    for k, case, ref in zip(r.keys, CASES, serial):
        folder = out / "cases" / k
        assert json.loads((folder / "params.json").read_text())["case"] == case
        got = sweep.read_record(folder / "record.csv")
        assert list(got) == list(ref["columns"])
        for name, col in ref["columns"].items():
            # the same FMU and inputs in another process: the same numbers (a round-off
            # allowance for the thread count of numba's parallel kernels in the reference)
            np.testing.assert_allclose(got[name], col, rtol=0, atol=1e-9 * max(np.abs(col).max(), 1e-30),
                                       err_msg=f"{name} of case {k}")
        summary = json.loads((folder / "summary.json").read_text())
        for name in ("peak Fz [N]", "peak |a_u| [m/s^2]"):
            assert summary[name] == pytest.approx(ref["summary"][name], rel=1e-9)
        deflection[case["speed_kmh"], case["pressure"]] = got["tire deflection [m]"][0]
    # the pressure reached the FMU: at 2.5 bar the tire carries the same weight with a
    # smaller static deflection than at 2.0 bar (its vertical stiffness rises with the
    # pressure, tests/test_tire.py::test_stiffness_rises_with_pressure; on 24 x 6 by
    # 0.06 mm of 18.6 mm), the same at both speeds (the press-down is static)
    for v in (20.0, 30.0):
        assert deflection[v, 2.5e5] < deflection[v, 2.0e5] - 1e-5, deflection
        assert deflection[v, 2.0e5] == deflection[20.0, 2.0e5]
    rows = {row["case"]: row for row in r.rows}
    assert set(rows) == set(r.keys) and all(row["status"] == "done" for row in rows.values())
    assert all(row["Fx range [N]"] == pytest.approx(row["Fx max [N]"] - row["Fx min [N]"]) for row in rows.values())
    text = (out / "sweep.csv").read_text().splitlines()
    assert len(text) == 5 and text[0].startswith("case,status,scenario,speed [km/h]")
    assert (out / "sweep.png").stat().st_size > 10_000


def _must_not_run(case, digest, data):
    raise AssertionError("a finished case ran again")


def test_a_rerun_does_no_work(swept, fmu_file):
    r, out = swept
    before = {k: _stamps(out / "cases" / k) for k in r.keys}
    again = sweep.run_sweep(CASES, out, fmu=fmu_file, workers=2, progress=False, say=_quiet, task=_must_not_run)
    assert again.ran == 0 and again.skipped == 4 and not again.failed
    assert again.dashboard is None                      # no cluster was started
    assert {k: _stamps(out / "cases" / k) for k in r.keys} == before
    assert [row["case"] for row in again.rows] == [row["case"] for row in r.rows]
    # a case finished by another build of the FMU (its sources edited since) is kept and named
    params = out / "cases" / r.keys[0] / "params.json"
    p = json.loads(params.read_text())
    params.write_text(json.dumps(dict(p, **{"fmu guid": "another-build"})))
    said = []
    try:
        again = sweep.run_sweep(CASES, out, fmu=fmu_file, progress=False, plot=False, say=said.append,
                                task=_must_not_run)
    finally:
        params.write_text(json.dumps(p))
    assert again.ran == 0 and any("1 of the finished cases were computed by another build" in t for t in said), said
    assert {row["case"]: row["fmu guid"] for row in again.rows}[r.keys[0]] == "another-build"


def _faulty(case, digest, data, kill, fail, flag):
    """The case ``kill`` kills its worker process the first time; the case ``fail``
    raises a CosimError every time; the others run."""
    if case == kill and not os.path.exists(flag):
        open(flag, "x").close()
        os._exit(17)
    if case == fail:
        raise CosimError("test: the co-simulation could not go on")
    return sweep._execute(case, digest, data)


def test_a_killed_worker_and_a_failing_case_lose_no_finished_case(cluster, fmu_file, tmp_path):
    out = tmp_path / "sweep"
    kill, fail = CASES[3], CASES[0]
    task = functools.partial(_faulty, kill=kill, fail=fail, flag=str(tmp_path / "killed"))
    events, stamps = [], {}

    def on_case(key, status, client):
        events.append((key, status))
        if status == "done":
            stamps[key] = _stamps(out / "cases" / key)

    r = sweep.run_sweep(CASES, out, fmu=fmu_file, scheduler=cluster, progress=False, plot=False, say=_quiet,
                        task=task, on_case=on_case)
    k_kill, k_fail = (r.keys[CASES.index(c)] for c in (kill, fail))
    assert (tmp_path / "killed").exists()               # a worker process did die
    # the sweep completed: every case but the failing one finished, the killed one on its retry
    assert r.failed == [k_fail] and sorted(r.retried) == sorted([k_kill, k_fail])
    assert r.ran == 3
    assert events.index((k_kill, "retry")) < events.index((k_kill, "done"))
    done_before_kill = [k for k, s in events[:events.index((k_kill, "retry"))] if s == "done"]
    assert done_before_kill, events                     # the kill came mid-sweep
    # nothing lost: each finished case's files are as they were written
    for k in stamps:
        assert sweep.is_finished(out / "cases" / k) and _stamps(out / "cases" / k) == stamps[k]
    errors = json.loads((out / "cases" / k_kill / "error.json").read_text())
    assert [(e["attempt"], e["type"]) for e in errors] == [(1, "KilledWorker")]
    errors = json.loads((out / "cases" / k_fail / "error.json").read_text())
    assert [(e["attempt"], e["type"], e["expected"]) for e in errors] == [(1, "CosimError", True),
                                                                           (2, "CosimError", True)]
    assert "could not go on" in errors[-1]["message"] and "_faulty" in errors[-1]["traceback"]
    rows = {row["case"]: row for row in r.rows}
    assert rows[k_fail]["status"] == "failed" and rows[k_fail]["last error"].startswith("CosimError")
    assert rows[k_kill]["status"] == "done" and rows[k_kill]["failed attempts"] == 1
    assert sum(row["status"] == "done" for row in rows.values()) == 3


def _worker_settings():
    import dask
    import numba
    return {"numba threads": numba.config.NUMBA_NUM_THREADS, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "MALLOC_TRIM_THRESHOLD_": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "profiler": dask.config.get("distributed.worker.profile.enabled")}


def test_the_local_workers_run_one_kernel_thread_without_the_trim_threshold_or_the_profiler(cluster):
    """sweep.WORKER_CONFIG reaches the workers: one numba thread (given as the nanny's
    env it came after numba's import, and the workers ran one thread per core), glibc's
    trim threshold as in this process (Dask's 65536 tripled a case's page faults), no
    statistical profiler; and this process's environment is as it was.  It runs after the
    worker killed above was restarted by its nanny: that one lost the profiler setting
    while the nanny kept only a shallow copy of the configuration."""
    from distributed import Client
    with Client(cluster) as client:
        got = client.run(_worker_settings)
    assert len(got) == 2
    for settings in got.values():
        assert settings == {"numba threads": 1, "OMP_NUM_THREADS": "1", "profiler": False,
                            "MALLOC_TRIM_THRESHOLD_": ENVIRON["before"]["MALLOC_TRIM_THRESHOLD_"]}, settings
    assert ENVIRON["after"] == ENVIRON["before"]


# -- no work before the checks; no dask outside the sweep ------------------------------------
@pytest.mark.parametrize("argv, named, value", [
    (["--pressure", "-1"], "--pressure", "-1"),
    (["--speed", "20", "0"], "--speed", "0"),
    (["--height", "nan"], "--height", "nan"),
    (["--mesh", "3x1"], "--mesh", "3x1"),
    (["--workers", "0"], "--workers", "0"),
    (["--workers", "2", "--scheduler", "tcp://localhost:8786"], "--workers", "--scheduler"),
])
def test_a_bad_sweep_argument_fails_at_once_naming_it(monkeypatch, tmp_path, capsys, argv, named, value):
    from cosim.__main__ import main

    def no_work(*a, **k):
        raise AssertionError("work started before the arguments were checked")
    monkeypatch.setattr(sweep, "run_sweep", no_work)
    with pytest.raises(SystemExit) as e:
        main(["sweep", "cleat", "--out", str(tmp_path)] + argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {named}" in err and value in err, err


def test_without_dask_the_sweep_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)     # import distributed -> ImportError
    with pytest.raises(ImportError, match=r'pip install -e "\.\[sweep\]"'):
        sweep.require_dask()


def test_the_core_and_the_rest_of_cosim_do_not_import_dask():
    code = ("import sys, tire_core, tire_core.tire, cosim, cosim.scenarios, cosim.master, cosim.tires, cosim.sweep, "
            "cosim.__main__; bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')); "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)
