"""The virtual flat-track rig (issue 17 point 2): ``python -m tire_core.rig flat-track`` on
a coarse mesh, its settled points, the signs of ISO 8855 as tire_core.lateral states them,
its files, and its characteristic numbers against tire_core.lateral's own measurement of
the same run.

24 x 6 at 10 m/s, 2.5 bar, 4.5 kN, dt 4e-4 s (on this mesh the steady Fy at 2 deg differs
from dt 2e-4 s by 0.2 %), sweeps of 7 slips, 4 slip angles and 2 cambers, and combined slip
(4 slips at 3 deg): 17 points, about 60 s.  Averaging windows of 0.8 m: on this mesh Mz
swings by about +-2 N m on the fixed axle, and with the default 0.4 m windows the combined
points' Mz means differed by 1.3-1.7 N m from window to window (their tolerance 1.2-1.3
N m) for as long as they rolled; two windows of 0.8 m settle every point.
"""
import csv
import json

import numpy as np
import pytest

from tire_core.cli.rig import main
from tire_core.lateral import patch, rise_distance, steady_point
from tire_core.rig import Rig, RigSettings
from tire_core.rig import flattrack as FT
from tire_core.rolling import RollingSetup

MESH = "24x6"
DT = 4e-4
LOAD = 4500.0
KAPPAS = (-0.1, -0.03, -0.01, 0.0, 0.01, 0.03, 0.1)
#: combined slip: these slip ratios at this slip angle [deg]
COMBINED_ALPHA = 3.0
COMBINED_KAPPAS = (-0.1, -0.03, 0.03, 0.1)
#: averaging window [m], distance before the first check and at most (see above)
WINDOW, DISTANCE, MAX_DISTANCE = 0.8, 1.6, 3.2


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("flat_track")
    rc = main(["flat-track", "--tire", "paper", "--mesh", MESH, "--dt", str(DT), "--loads", str(LOAD),
               f"--kappas={','.join(map(str, KAPPAS))}", "--alphas=-3,-1,1,3", "--gammas=-2,2", "--distance", str(DISTANCE),
               "--max-distance", str(MAX_DISTANCE), "--window", str(WINDOW), f"--combined-alphas={COMBINED_ALPHA}",
               f"--combined-kappas={','.join(map(str, COMBINED_KAPPAS))}", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "rig.json").read_text())
    return out, doc["results"]["flat_track"], doc


def _points(res, **fixed):
    return [p for p in res["points"] if all(p[k] == v for k, v in fixed.items())]


def test_every_point_is_rolled_until_it_settles(sweep):
    """Each point reports its own settling: the change of Fx, Fy and Mz between the last
    two windows against the tolerance it was judged by (2 % plus a floor of 0.4 % Fz; for
Mz, 2 % plus the force tolerance at a 20 mm lever),
    and all settle here; the load is the measured rolling Fz, near the static target."""
    _, res, _ = sweep
    pts = res["points"]
    assert len(pts) == 7 + 4 + 2 + 4      # kappa 0 is the free-rolling point of all three sweeps
    for p in pts:
        assert p["settled"], p
        floor = 0.004 * p["Fz [N]"]
        for ch in ("Fx [N]", "Fy [N]"):
            assert abs(p[f"drift {ch}"]) <= 0.02 * abs(p[ch]) + floor
        assert abs(p["drift Mz [N m]"]) <= 0.02 * abs(p["Mz [N m]"]) + (floor + 0.02 * abs(p["Fy [N]"])) * 0.02
        assert p["distance [m]"] >= 1.2 - 1e-9
        assert p["Fz [N]"] == pytest.approx(LOAD, rel=0.08)         # under slip the held deflection's Fz moves
    assert res["all settled"]


def test_the_load_control_puts_the_free_rolling_tire_on_the_target_load(sweep):
    """Load control "rolling" (the default): per camber a calibration roll at the static
    press's deflection (whose static Fz is the target within load_control's 0.5 %) carried
    more than the target rolling (+1.4 % upright, +3.9 % at 2 deg on 24 x 6); the points then
    roll at the deflection one Newton step on it gives, and their free-rolling Fz is on the
    target within 1 % (twice the static press's tolerance), closer than before."""
    _, res, _ = sweep
    cal = {c["gamma [deg]"]: c for c in res["settings"]["load control calibration"]}
    assert res["settings"]["load control"] == "rolling" and sorted(cal) == [-2.0, 0.0, 2.0]
    for g, c in cal.items():
        assert not c["error"] and c["static Fz [N]"] == pytest.approx(LOAD, rel=FT.LOAD_TOL)
        free = _points(res, kappa=0.0, **{"alpha [deg]": 0.0, "gamma [deg]": g})
        assert len(free) == 1 and free[0]["deflection [m]"] == c["rolling deflection [m]"]
        fz = free[0]["Fz [N]"]
        assert fz == pytest.approx(LOAD, rel=0.01), (g, fz)
        assert abs(fz - LOAD) < abs(c["rolling Fz there [N]"] - LOAD)
        # the rolling tire carries more than the static press at the same deflection, so
        # its deflection is less than the static one
        assert c["rolling deflection [m]"] < c["static deflection [m]"]


def test_an_unknown_load_control_is_refused_before_anything_runs():
    from tire_core.errors import ModelError
    with pytest.raises(ModelError, match="load_control = 'pid' is not one of rolling, static"):
        FT.flat_track(Rig("paper", (24, 6), settings=RigSettings(dt=DT)), loads=[LOAD], load_control="pid")


def test_a_point_too_short_to_settle_says_so():
    """The check is made, not assumed: 0.1 m at 3 deg (a third of the relaxation length)
    is still rising, and the point says it has not settled."""
    rig = Rig("paper", (24, 6), settings=RigSettings(dt=DT))
    p = FT.point(rig, LOAD, alpha=np.radians(3.0), distance=0.1, max_distance=0.1, window=0.04)
    assert not p.settled and p.drift[1] > p.allowed[1]


def test_signs_are_those_of_iso_8855_as_lateral_states_them(sweep):
    """Driving (kappa > 0) pushes forward; the rim yawed left (alpha > 0) is pushed left
    (Fy > 0) and turned back (Mz < 0); the camber thrust points to the lean side (gamma > 0,
    the top to the right: Fy < 0); the mirror images (-alpha, -gamma) mirror Fy and Mz
    (the default tire is symmetric: to round-off, which the rolling carries on; judged
    against 1e-6 of Fz, and of Fz times the 0.3 m radius for Mz: a thousandth of the
    Newton tolerance, solver.rtol 1e-3 of the force scale.  Relative to the camber's
    15 N of Fy the two runs differ by 1.2e-6 on an AMD EPYC)."""
    _, res, _ = sweep
    fx = {p["kappa"]: p["Fx [N]"] for p in _points(res, **{"alpha [deg]": 0.0, "gamma [deg]": 0.0})}
    assert fx[0.01] > fx[0.0] > fx[-0.01] and fx[0.01] > 0 > fx[-0.01]
    al = {p["alpha [deg]"]: p for p in _points(res, kappa=0.0, **{"gamma [deg]": 0.0})}
    for a in (1.0, 3.0):
        assert al[a]["Fy [N]"] > 0 and al[a]["Mz [N m]"] < 0
        assert al[-a]["Fy [N]"] == pytest.approx(-al[a]["Fy [N]"], abs=1e-6 * LOAD)
        assert al[-a]["Mz [N m]"] == pytest.approx(-al[a]["Mz [N m]"], abs=0.3e-6 * LOAD)
    assert al[3.0]["Fy [N]"] > al[1.0]["Fy [N]"] > 0
    ga = {p["gamma [deg]"]: p for p in _points(res, kappa=0.0, **{"alpha [deg]": 0.0})}
    assert ga[2.0]["Fy [N]"] < 0 < ga[-2.0]["Fy [N]"]
    assert ga[-2.0]["Fy [N]"] == pytest.approx(-ga[2.0]["Fy [N]"], abs=1e-6 * LOAD)


def test_the_csv_files_and_the_plot_are_written(sweep):
    out, res, doc = sweep
    for name, n in (("flat_track_kappa", 7), ("flat_track_alpha", 5), ("flat_track_gamma", 3),
                    ("flat_track_combined", 5)):
        rows = list(csv.DictReader(open(out / f"{name}.csv")))
        assert len(rows) == n, name
        assert {"Fx [N]", "Fy [N]", "Fz [N]", "Mz [N m]", "settled", "drift Fy [N]"} <= set(rows[0])
    step = list(csv.DictReader(open(out / "flat_track_alpha_step.csv")))
    assert len(step) > 100 and float(step[0]["Fy [N]"]) < 0.2 * float(step[-1]["Fy [N]"])    # the step's rise
    pytest.importorskip("matplotlib")
    assert (out / "flat_track.png").stat().st_size > 10_000
    assert (out / "flat_track_combined.png").stat().st_size > 10_000
    assert doc["tire"]["mesh [around x across]"] == [24, 6] and doc["cost [s]"]["flat_track"]["wall"] > 0


def test_characteristic_numbers_are_lateral_steady_points(sweep):
    """The rig's alpha = 1 deg point is tire_core.lateral's steady point of the same
    RollingSetup (same deflection, spin, step and rolled distance): the same loads to
    round-off, and the characteristic numbers follow from it: Ky from the +-1 deg pair,
    the trail -dMz/dFy, the relaxation length lateral.rise_distance's of that run.  Ky/Fz
    within test_lateral's 4-25 /rad, the trail 5-60 mm (coarse mesh), the camber
    stiffness negative, Kx > 0."""
    _, res, _ = sweep
    p1 = next(p for p in _points(res, kappa=0.0, **{"gamma [deg]": 0.0}) if p["alpha [deg]"] == 1.0)
    rig = Rig("paper", (24, 6), settings=RigSettings(dt=DT))
    s0 = FT._free_slip(rig, FT.FLAT_PRESSURE, LOAD, FT.FLAT_SPEED)
    s = RollingSetup(rig.tire, p1["deflection [m]"], FT.FLAT_SPEED, s0, settings=rig.config.settings(FT.FLAT_PRESSURE),
                     slip_angle=np.radians(1.0))
    sp = steady_point(s, p1["steps"] * DT, dt=DT, window=WINDOW / FT.FLAT_SPEED)
    assert sp.force[1] == pytest.approx(p1["Fy [N]"], rel=1e-6)
    assert sp.moment[2] == pytest.approx(p1["Mz [N m]"], rel=1e-6)
    FW, _ = s.wheel_loads(sp.run.force, sp.run.moment)
    sigma = rise_distance(sp.run.x - s.centre0[0], FW[:, 1], p1["Fy [N]"])
    c = res["characteristic"][0]
    assert c["lateral relaxation length [m]"] == pytest.approx(sigma, rel=1e-6)
    m1 = next(p for p in res["points"] if p["alpha [deg]"] == -1.0)
    ky = (p1["Fy [N]"] - m1["Fy [N]"]) / np.radians(2.0)
    assert c["Ky [N/rad]"] == pytest.approx(ky, rel=1e-9)
    assert c["pneumatic trail [m]"] == pytest.approx(-(p1["Mz [N m]"] - m1["Mz [N m]"]) / (p1["Fy [N]"] - m1["Fy [N]"]))
    assert 4 < c["Ky/Fz [1/rad]"] < 25 and 0.005 < c["pneumatic trail [m]"] < 0.06
    assert c["camber stiffness dFy/dgamma [N/rad]"] < 0 and c["Kx [N per unit slip]"] > 0
    # the relaxation length is of the order of the patch length (test_lateral's bound)
    length = patch(s).length
    if length > 0.02:
        assert 0.5 * length < sigma < 5.0 * length


def test_combined_slip_follows_the_friction_ellipse(sweep):
    """Issue 17 point 1, combined slip: at a fixed slip angle (3 deg) a growing slip ratio,
    driving or braking, takes lateral force away (|Fy| falls with |kappa|: the brush's
    sliding zone grows and the friction left for Fy shrinks); Fx keeps the sign of kappa
    (how much the slip angle takes of it is not resolved here: at 3 deg the brush law
    takes 1-2 %, and braking at kappa -0.1 this mesh is in a stick-slip limit cycle whose
    Fx swings by +-2400 N about a mean that moved by 6 % with 0.2 mm of deflection); the
    resultant stays within mu Fz (the brush law's friction coefficient, 1.0
    by default: tire_core.settings); signs of ISO 8855 as tire_core.lateral states them
    (Fx with kappa, Fy > 0 for alpha > 0)."""
    _, res, doc = sweep
    mu = res["settings"]["friction coefficient"]
    at = {p["kappa"]: p for p in _points(res, **{"alpha [deg]": COMBINED_ALPHA, "gamma [deg]": 0.0})}
    pure = {p["kappa"]: p for p in _points(res, **{"alpha [deg]": 0.0, "gamma [deg]": 0.0})}
    assert sorted(at) == sorted((0.0,) + COMBINED_KAPPAS)
    assert all(p["settled"] for p in at.values()), [p for p in at.values() if not p["settled"]]
    assert {p["sweep"] for k, p in at.items() if k != 0} == {"combined"}
    fy = {k: p["Fy [N]"] for k, p in at.items()}
    assert fy[0.0] > 0.2 * LOAD                            # 3 deg: well into the nonlinear range
    for side in (1, -1):
        ks = [0.0] + [side * k for k in sorted(abs(k) for k in COMBINED_KAPPAS if k * side > 0)]
        f = [fy[k] for k in ks]
        # each step down by more than the two points' own uncertainty, the change of their
        # Fy between their last two windows
        u = [at[k]["drift Fy [N]"] for k in ks]
        assert all(f[i] - f[i + 1] > u[i] + u[i + 1] and f[i + 1] > 0 for i in range(len(f) - 1)), (side, f, u)
    for k in COMBINED_KAPPAS:
        fx, fx_pure = at[k]["Fx [N]"], pure[k]["Fx [N]"]
        assert np.sign(fx) == np.sign(k) == np.sign(fx_pure)
        # the friction ellipse: the resultant within mu Fz (2 % for the window means)
        assert np.hypot(fx, fy[k]) <= 1.02 * mu * at[k]["Fz [N]"]
    rows = list(csv.DictReader(open(sweep[0] / "flat_track_combined.csv")))
    assert [float(r["kappa"]) for r in rows] == sorted(at) and {float(r["alpha [deg]"]) for r in rows} == {3.0}


def test_bad_sweep_arguments_fail_at_once_naming_them(capsys, tmp_path):
    for argv, named in ((["--loads=-5"], "--loads"), (["--alphas", "x"], "--alphas"), (["--mesh", "3x1"], "--mesh"),
                        (["--distance", "0"], "--distance"), (["--combined-alphas", "x"], "--combined-alphas"),
                        (["--workers", "0"], "--workers")):
        with pytest.raises(SystemExit) as e:
            main(["flat-track", *argv, "--out", str(tmp_path)])
        assert e.value.code == 2
        assert f"argument {named}" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    assert "flat-track" in capsys.readouterr().out          # the rig's help names its subcommands


def test_load_control_stays_on_the_loading_path_of_the_calibrated_tire():
    """The calibrated default's belt has a second static equilibrium with the middle of
    the patch lifted off; pressed in 4 steps (4.3 mm each) at -4 deg camber on 48 x 10 the
    rig's load control landed there and failed ("carries 4404 N at 17.07 mm, not 4500 N").
    In steps of at most 2 mm (tire_core.tire_on_rim.press_steps) it finds the load, on the
    patch's full count of contact points."""
    from tire_core.tire_on_rim import STATIC_PRESS_STEP, press_steps
    assert press_steps(0.017, 4) == 9 and press_steps(0.003, 4) == 4 and STATIC_PRESS_STEP == 0.002
    rig = Rig(None, (48, 10), settings=RigSettings(dt=DT))
    d, f = FT.load_control(rig, FT.FLAT_PRESSURE, LOAD, camber=np.radians(-4.0))
    assert f == pytest.approx(LOAD, rel=FT.LOAD_TOL)
    pr = FT._static_press(rig, FT.FLAT_PRESSURE, np.radians(-4.0), d)
    curve = FT.press_curve(rig, FT.FLAT_PRESSURE, np.radians(-4.0))
    k = int(np.searchsorted(curve.deflection, d))
    assert pr.contact_points[-1] >= 0.9 * curve.contact_points[k]
