"""The flat track's points in parallel on Dask distributed (tire_core.rig.parallel).

A point gives the same result on a worker as in the serial sweep: the points are
independent runs, each worker rebuilds the rig from the client's own tire and settings,
and the kernels give the same bits on one thread as on several (their colouring fixes the
order of every sum).  The sweep here is small: the calibrated default on 48 x 10 (the
coarsest mesh it is made for), dt 4e-4 s, 0.2 m rolls, two points that run (kappa 0.02,
alpha 1 deg at 4.5 kN) and two that fail (the same at 90 kN, beyond the press-down to 25 mm):
serially, then on a local cluster of 2 worker processes.
"""
import sys

import numpy as np
import pytest

from tire_core.errors import ModelError
from tire_core.rig import Rig, RigSettings
from tire_core.rig import flattrack as FT
from tire_core.rig import parallel as P

pytest.importorskip("distributed")

MESH = (48, 10)
SWEEP = dict(loads=[4500.0, 90000.0], kappas=[0.02], alphas_deg=[1.0], gammas_deg=[], distance=0.2,
             max_distance=0.2, window=0.1)


def _rig():
    # the press-down curve to 25 mm in 6 points (4.5 kN is at 15 mm): 0.6 s instead of 5.5 s to 45 mm
    return Rig(None, MESH, settings=RigSettings(dt=4e-4, press_depth=0.025, press_steps=6))


@pytest.fixture(scope="module")
def both():
    said = []
    serial = FT.flat_track(_rig(), **SWEEP)
    par = FT.flat_track(_rig(), workers=2, dashboard_address=":0", say=said.append, **SWEEP)
    return serial, par, said


def test_each_point_is_the_same_in_parallel_as_serially_to_the_bit(both):
    serial, par, _ = both
    assert [(p.sweep, p.load, p.kappa, p.alpha, p.gamma) for p in par.points] == \
        [(p.sweep, p.load, p.kappa, p.alpha, p.gamma) for p in serial.points]      # the plan's order
    ran = [p for p in serial.points if not p.failed]
    assert len(ran) == 2
    for a, b in zip(serial.points, par.points):
        for name in ("force", "moment", "drift", "allowed"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), (a.sweep, name)
        assert (a.deflection, a.static_fz, a.steps, a.settled) == (b.deflection, b.static_fz, b.steps, b.settled) or \
            a.failed
        for k in a.history:
            assert np.array_equal(a.history[k], b.history[k]), k
    # the points did something: driving pushes forward, the yawed rim is pushed left (ISO 8855)
    assert ran[0].force[0] > 0.1 * ran[0].force[2] and ran[1].force[1] > 0.05 * ran[1].force[2]
    assert str([c.to_dict() for c in par.characteristic]) == str([c.to_dict() for c in serial.characteristic])


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(both):
    serial, par, said = both
    for res in (serial, par):
        bad = res.failed
        assert [(p.sweep, p.load) for p in bad] == [("kappa", 90000.0), ("alpha", 90000.0)]
        for p in bad:
            assert "90000 N is above the press-down" in p.error and not p.settled and np.isnan(p.force).all()
        assert not res.settled and res.to_dict()["failed points"] == 2
        assert res.characteristic[1].fz != res.characteristic[1].fz         # NaN: no point at 90 kN ran
    # the parallel sweep says which point failed, and where its dashboard is
    assert any("failed: ModelError: load 90000 N" in s for s in said)
    assert any("Dask dashboard at http" in s for s in said)
    assert par.runner["dashboard"].startswith("http") and par.runner["workers"] == 2
    assert serial.runner["workers"] == 1 and serial.runner["dashboard"] is None


def test_a_worker_keeps_its_rig_for_every_point_of_the_sweep():
    """The per-process cache: the second point of a sweep in a worker finds the rig, and
    with it the inflation, press-downs and free-rolling slips of the first; the rig
    rebuilt from the client's tire and settings has the client's settings."""
    rig = Rig("paper", (24, 6), settings=RigSettings.with_settings({"damping": 0.0}, dt=4e-4))
    spec = P.RigSpec("test-token", rig.tire, rig.config)
    w = P.worker_rig(spec)
    assert P.worker_rig(spec) is w and w.tire is rig.tire
    assert w.config == rig.config
    P._RIGS.clear()


def test_bad_runner_arguments_are_refused_naming_them(tmp_path, capsys):
    with pytest.raises(ModelError, match=r"workers = 0 must be an integer >= 1"):
        P.check_runner(0)
    with pytest.raises(ModelError, match=r"workers = 1.5"):
        P.check_runner(1.5)
    with pytest.raises(ModelError, match=r"scheduler = 'localhost:8786' is not a Dask scheduler address"):
        P.check_runner(None, "localhost:8786")
    with pytest.raises(ModelError, match=r"workers = 2 is for a local cluster"):
        P.check_runner(2, "tcp://127.0.0.1:8786")
    assert P.check_runner() == 1 and P.check_runner(3) == 3 and P.check_runner(None, "tcp://host:8786") == 1
    with pytest.raises(ModelError, match="workers = 0"):
        FT.flat_track(None, workers=0)          # refused before anything is built or run
    from tire_core.cli.rig import main
    for argv, named in ((["--workers", "0"], "--workers"), (["--workers", "two"], "--workers"),
                        (["--scheduler", "host:8786"], "--scheduler")):
        with pytest.raises(SystemExit) as e:
            main(["flat-track", *argv, "--out", str(tmp_path)])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert f"argument {named}" in err and repr(argv[1]) in err


def test_a_scheduler_that_does_not_answer_is_named():
    rig = Rig("paper", (24, 6))
    entries = FT.plan([4500.0], [0.01], [], [])
    with pytest.raises(ModelError, match=r"scheduler = 'tcp://127.0.0.1:1': no Dask scheduler answered"):
        P.run_points(rig, entries, {}, scheduler="tcp://127.0.0.1:1", connect_timeout=2.0)


def test_without_dask_the_parallel_sweep_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ModelError, match=r"needs Dask distributed .*pip install -e \"\.\[sweep\]\""):
        P.require_distributed()
    rig = Rig("paper", (24, 6))
    with pytest.raises(ModelError, match="sweep"):
        FT.flat_track(rig, [4500.0], [0.01], [], [], workers=2)
