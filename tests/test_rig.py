"""The virtual test rig (tire_core.rig): each measurement on a coarse mesh against what
must hold physically, and the command line's files."""
import json
import os

import numpy as np
import pytest

from tire_core.rig import Rig, footprint, kx, radius, rolling_resistance, stiffness
from tire_core.tire import build_tire


@pytest.fixture(scope="module")
def coarse():
    return Rig("paper", (24, 6))


@pytest.fixture(scope="module")
def medium():
    return Rig("paper", (32, 8))


def _belt_estimate(defn, radius0, p):
    """Thin-cylinder membrane growth p R^2 / (E1 h) of the tread belt [m] (hoop stress
    p R / h; Timoshenko & Woinowsky-Krieger, Theory of plates and shells, 1959, sect.
    114; the issue 16 trace), R the crown's mid-surface radius (outer radius less h/2)."""
    tread = next(r for r in defn.regions if r.kind == "tread")
    h, E1 = tread.section.thickness, tread.section.material.E1
    R = radius0 - 0.5 * h
    return p * R ** 2 / (E1 * h)


def test_radius_grows_with_pressure_as_the_belt_membrane(coarse):
    r = radius(coarse, (0.0, 1.0e5, 2.5e5))
    assert np.all(np.diff(r.radius) > 0) and np.all(np.diff(r.width) > 0)
    grow = r.radius[-1] - r.radius[0]
    est = _belt_estimate(coarse.tire.definition, r.radius[0], 2.5e5)
    assert grow == pytest.approx(est, rel=0.10), (grow, est)     # 11.8 mm against 11.4 mm
    assert r.to_dict()["radius growth [mm/bar]"] == pytest.approx(r.growth * 1e8)


def test_vertical_stiffness_rises_with_pressure(coarse):
    k = stiffness(coarse, (1.5e5, 2.5e5))
    assert all(k.converged) and np.all(np.isfinite(k.secant))
    assert k.secant[1] > 1.1 * k.secant[0], k.secant           # the air carries most of the load
    # the tangent at 4 kN lies near the 3-5 kN secant (a smooth, mildly progressive curve)
    assert np.allclose(k.tangent, k.secant, rtol=0.15)
    assert 1e5 < k.secant[1] < 1e6                               # 100-1000 N/mm: a passenger tire


def test_footprint_grows_with_load_and_carries_it(medium):
    f = footprint(medium, (2000.0, 6000.0), 2.5e5)
    a, b = f.prints
    assert a.load == pytest.approx(2000.0, rel=0.03) and b.load == pytest.approx(6000.0, rel=0.03)
    assert b.length > a.length and b.area > a.area and b.width >= a.width
    # the geometric chord of the unloaded circle at the rim travel bounds the length from
    # above: the belt ring bulges fore and aft of the patch instead of sinking into the road
    for fp in (a, b):
        assert fp.length < fp.chord
        assert fp.width < float(np.ptp(medium.tire.outer_surface(medium.tire.model.X0, medium.tire.model.D0)[:, 1]))
    # the contact pressure picture carries the rim's load (static, frictionless): sum p w = Fz
    c = medium.on_rim(2.5e5).contact
    for fp in (a, b):
        assert float(np.sum(fp.points[:, 2] * c.cpw.reshape(-1))) == pytest.approx(fp.load, rel=1e-3)


def _tight(**changes):
    """A 32 x 8 rig whose rolling runs solve Newton to 1e-5 of the force scale: at the
    default 1e-3 the Newton error moves -Fx/Fz of a 1 m run on 32 x 8 by about 10 %
    (0.00371 with solver.contraction 0.7, 0.00418 with 0.3; 0.00397 at 1e-5 and 1e-6),
    while the power balance's coefficient stays within 1 % (0.00374-0.00377)."""
    from tire_core.rig import RigSettings
    from tire_core.rolling import ROLLING_SETTINGS
    base = ROLLING_SETTINGS.with_(**{"solver.rtol": 1e-5, **changes})
    return Rig("paper", (32, 8), settings=RigSettings(base=base))


def test_power_balance_of_free_rolling_closes():
    rr = rolling_resistance(_tight(), load=4000.0, speed=10.0, distance=1.0)
    # the bookkeeping is exact: rim work + Newton error = stored + dissipated, to round-off
    assert abs(rr.closure) < 1e-8 * rr.w_rim
    # the tire dissipates, never creates, energy; the rim puts it in
    assert rr.d_damping > 0 and rr.d_contact > 0 and rr.w_rim > 0
    # steady: the stored energies and the Newton error are small against the dissipation
    assert abs(rr.stored_change) < 0.15 * (rr.d_damping + rr.d_contact)
    assert abs(rr.newton_error) < 1e-3 * rr.w_rim
    # the two rolling resistance coefficients agree (6.2 % measured on 32 x 8: the rest is
    # the change of the stored energies over a run this short, 0.9 J of 8.8 J)
    assert rr.rrc_force > 0 and rr.rrc_power > 0
    assert rr.agreement < 0.08, (rr.rrc_force, rr.rrc_power)
    assert rr.fx_settling.settled


def test_power_balance_closes_with_the_viscoelastic_law():
    # the Prony branches instead of Kelvin-Voigt: the ledger takes the integrator's own
    # dissipation (StepInfo.dissipation) and the branches' springs as stored energy
    rr = rolling_resistance(_tight(**{"viscoelastic.loss_factor": 0.1, "damping": 0.0}), load=4000.0, speed=10.0,
                            distance=1.0)
    assert rr.damping_law["viscoelastic loss factor"] == 0.1 and rr.damping_law["Kelvin-Voigt damping time [s]"] == 0
    assert abs(rr.closure) < 1e-8 * rr.w_rim                  # 1e-13 of it measured
    assert rr.d_damping > 0 and rr.d_contact > 0 and rr.w_rim > 0
    assert rr.branch_change != 0.0                             # the branches store energy, in stored_change
    assert abs(rr.stored_change) < 0.15 * (rr.d_damping + rr.d_contact)
    assert rr.rrc_force > 0 and rr.rrc_power > 0
    assert abs(rr.newton_error) < 1e-3 * rr.w_rim
    assert rr.agreement < 0.08, (rr.rrc_force, rr.rrc_power)   # 3.3 % measured on 32 x 8
    assert rr.fx_settling.settled and rr.halved_steps == 0


def test_ledger_books_every_substep_of_a_halved_step(coarse):
    # run() hands the callback the info of a halved step's last substep only; the ledger
    # records the integrator's substeps itself, so its balance still closes
    from tire_core.dynamics import StepInfo
    from tire_core.rig import EnergyLedger
    from tire_core.rolling import RollingSetup, run
    settings = coarse.config.settings(2.5e5).with_(**{"viscoelastic.loss_factor": 0.1})
    s = RollingSetup(coarse.tire, coarse.deflection_at(2.5e5, 3000.0), 10.0, 0.0, settings=settings, spin="free")
    inner, calls = s.integrator.step, [0]

    def flaky(state, dt):           # every third try of a full step fails: it is halved
        calls[0] += 1
        if dt > 1.5e-4 and calls[0] % 3 == 0:
            return None, StepInfo(False, 0, 0, reason="refused by the test")
        return inner(state, dt)

    s.integrator.step = flaky
    ledger = EnergyLedger(s)
    ledger.mark("start", s.state)
    run(s, 30 * 2e-4, dt=2e-4, callback=ledger)
    ledger.mark("end", s.state)
    ledger.detach()
    assert s.integrator.step is flaky
    (_, e0, ub0, up0, _), (_, e1, ub1, up1, _) = ledger.marks["start"], ledger.marks["end"]
    assert max(ledger.substeps) == 2 and sum(n > 1 for n in ledger.substeps) > 10
    w_rim = sum(ledger.w_rim)
    closure = w_rim + sum(ledger.w_error) - ((e1 - e0) + sum(ledger.d_damp) - sum(ledger.w_contact))
    assert abs(closure) < 1e-8 * w_rim, closure               # 0.39 w_rim booking the last substep only


def test_kx_has_the_sign_of_slip_and_short_runs_are_flagged(medium):
    x = kx(medium, load=4000.0, speed=10.0, slips=(-0.01, 0.01), distance=0.8)
    assert x.fx[0] < 0 < x.fx[1]                                # braking pulls back, driving pushes
    assert x.kx > 0 and 3.0 < x.kx / x.fz.mean() < 60.0
    assert abs(x.fx[0] + x.fx[1]) < 0.3 * (x.fx[1] - x.fx[0])   # near-linear, the rolling resistance aside
    short = kx(medium, load=4000.0, speed=10.0, slips=(-0.01, 0.01), distance=0.06)
    assert not short.settled                                    # 60 mm: the tread state is still building up


def test_cli_writes_json_and_csv_for_a_users_tire(tmp_path):
    from tire_core.cli.rig import main
    # a user's definition: the bundled one with a belt twice as stiff (E1 of the tread)
    from importlib import resources
    text = resources.files("tire_core.data").joinpath("225_45R17_paper.toml").read_text()
    text = text.replace("E1 = 150e6", "E1 = 300e6", 1)
    user = tmp_path / "stiff_belt.toml"
    user.write_text(text)
    out = tmp_path / "rig"
    rc = main(["--tire", str(user), "--mesh", "24x6", "--only", "radius,modes", "--radius-pressures", "0,1e5,2.5e5",
               "--modes", "8", "--no-plots", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "rig.json").read_text())
    assert doc["tire"]["source"] == str(user) and doc["tire"]["mesh [around x across]"] == [24, 6]
    assert set(doc["results"]) == {"radius", "modes"} and set(doc["cost [s]"]) == {"radius", "modes"}
    for name in ("radius.csv", "radius_profiles.csv", "modes.csv", "mode_shapes.csv"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "modes.csv") as fh:
        head = fh.readline().strip().split(",")
    assert "frequency [Hz]" in head and "label" in head
    # the stiffer belt halves the membrane estimate; the rig sees the user's tire
    r = doc["results"]["radius"]
    grow = r["radius change from the lowest pressure [mm]"][-1] * 1e-3
    est = _belt_estimate(build_tire(str(user), None, 24, 6).definition, r["unloaded radius [m]"][0], 2.5e5)
    assert grow == pytest.approx(est, rel=0.15), (grow, est)
    assert grow < 0.7 * 11.4e-3


def test_cli_runs_the_viscoelastic_law_and_records_it(tmp_path):
    from tire_core.cli.rig import main, parser
    out = tmp_path / "rig"
    rc = main(["--tire", "paper", "--mesh", "24x6", "--only", "radius", "--radius-pressures", "0,2.5e5", "--settings",
               "damping=0,viscoelastic.band_low=2", "--loss-factor", "0.15", "--no-plots", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "rig.json").read_text())
    assert doc["rig settings"]["settings changed from the rolling defaults"] == {
        "damping": 0.0, "viscoelastic.band_low": 2.0, "viscoelastic.loss_factor": 0.15}
    law = doc["material damping"]
    assert law["Kelvin-Voigt damping time [s]"] == 0.0 and law["viscoelastic loss factor"] == 0.15
    assert law["viscoelastic band [Hz]"] == [2.0, 2000.0] and law["viscoelastic branches"] > 3
    assert doc["solver settings (rolling and contact)"]["viscoelastic.loss_factor"] == 0.15
    for bad in ("nosuch=1", "viscoelastic.loss_factor=1.5", "damping", "solver.max_halvings=x"):
        with pytest.raises(SystemExit):
            parser().parse_args(["--settings", bad])


# -- the footprint length between the facets ---------------------------------------------
def _tread_line(tire, X, D, ground, points=4):
    """The contact points' grid of (X, D) over flat ground, and its line nearest y = 0."""
    from tire_core.contact import Contact
    from tire_core.rig.static_tests import contact_grid
    c = Contact(tire.model, {"type": "flat", "z0": ground}, 2e9, elements=tire.contact_elements, points=points)
    gx, gy, gg, _, _ = contact_grid(tire, c, X, D, ground)
    return c, gx, gy, gg, int(np.argmin(np.abs(gy[np.argmin(gg.min(axis=1))])))


def _turned(tire, angle):
    """The reference configuration turned about the axle (+Y) by ``angle`` [rad]."""
    ca, sa = np.cos(angle), np.sin(angle)
    Rm = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
    return tire.model.X0 @ Rm.T, tire.model.D0 @ Rm.T


@pytest.mark.parametrize("n_around", [48, 96, 192])
def test_footprint_length_of_a_rigid_cylinder_is_its_chord(n_around):
    # the undeformed tire cut by flat ground d above its lowest point: along the crown's
    # centre line, a circle of the centre line's radius R cut by a chord of length
    # 2 sqrt(2 R d - d^2) (closed form), wherever the nodes fall
    from tire_core.rig.static_tests import measure_footprint
    tire = build_tire("paper", None, n_around, 6)
    step = 2 * np.pi / n_around
    for phase in (0.0, 0.3, 0.7):
        X, D = _turned(tire, phase * step)
        chi = tire.outer_surface(X, D)
        for d in (5e-3, 10e-3, 15e-3):
            ground = float(chi[:, 2].min()) + d
            c, gx, gy, gg, j = _tread_line(tire, X, D, ground)
            R = float(np.hypot(gx[:, j], gg[:, j] + ground).max())     # the axle is the origin
            pen = ground + R                                # the circle's depth below the ground
            chord = 2 * np.sqrt(2 * R * pen - pen ** 2)
            fp = measure_footprint(tire, c, X, D, ground, 0.0, d, R)
            assert fp.length == pytest.approx(chord, abs=1e-6), (n_around, phase, d, fp.length, chord)
            # the facets alone cut short by up to the sag of a facet over the edge's slope
            sag = (R * step) ** 2 / (8 * R)
            assert chord - 2 * sag / (chord / (2 * R)) * 1.05 < fp.length_facets <= chord + 1e-9


@pytest.mark.parametrize("n_around", [48, 96])
def test_footprint_length_of_a_pressed_membrane_is_its_flat_with_the_arcs_cut(n_around):
    # a pressed inflated membrane: flat over |x| <= a, sunk delta into the road (the
    # penalty's penetration), and free arcs of radius rho tangent to the flat beyond it;
    # the contact (gap < 0) ends where the arcs cut the road: a + sqrt(2 rho delta -
    # delta^2) (closed form).  The measured length follows a smoothly as the flat's
    # edges pass between the nodes.
    from tire_core.rig.static_tests import measure_footprint
    tire = build_tire("paper", None, n_around, 6)
    X0, D0 = tire.model.X0, tire.model.D0
    h = 0.5 * tire.model.thickness_at_nodes()[:, None]
    chi0 = tire.outer_surface(X0, D0)
    ground, rho, delta = float(chi0[:, 2].min()), 0.25, 1.5e-4
    facet = 2 * np.pi * tire.outer_radius / n_around
    got, exact, facets = [], [], []
    for a in np.linspace(0.03, 0.03 + facet, 7):
        u = np.maximum(np.abs(chi0[:, 0]) - a, 0.0)
        z = ground - delta + rho - np.sqrt(np.maximum(rho * rho - u * u, 0.0))
        chi = chi0.copy()
        low = (chi0[:, 2] < 0) & (u < 0.8 * rho)
        chi[low, 2] = z[low]
        X = chi - h * D0
        c, gx, gy, gg, j = _tread_line(tire, X, D0, ground)
        fp = measure_footprint(tire, c, X, D0, ground, 0.0, delta, tire.outer_radius)
        got.append(fp.length)
        facets.append(fp.length_facets)
        exact.append(2 * (a + np.sqrt(2 * rho * delta - delta ** 2)))
    got, exact, facets = map(np.array, (got, exact, facets))
    assert np.allclose(got, exact, atol=1e-6), (got - exact)
    # the facet-linear ends stay near the last node in contact: off by up to most of a facet
    assert np.max(np.abs(facets - exact)) > 0.3 * facet
