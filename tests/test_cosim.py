"""The co-simulation master with the ShellTire FMU and the quarter vehicle (issue 6):
drop test to static equilibrium, communication-step halving over the cleat, discard and
retry, the FMU-coupled run against a monolithic reference, and the CLI."""
import json

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
from cosim import scenarios as sc  # noqa: E402
from tire_core.settings import COSIM_SETTINGS  # noqa: E402
from cosim.master import CosimError, Master  # noqa: E402
from cosim.roads import ISO8608_GD, iso8608_profile, iso8608_psd  # noqa: E402
from cosim.tires import DirectTire, FmuTire  # noqa: E402
from cosim.vehicle import OM, QuarterCar, TH, VS, VU, VX, ZS, ZU  # noqa: E402

MESH = (24, 6)
#: the coupling's tests run on the paper's tire: on 24 x 6 the calibrated default loses
#: its bead regions (6 elements across its 7 regions, tire_core.tire.CoarseMeshWarning)
#: and is not itself; the coupling's properties do not depend on the tire
PAPER = {"tire.definition": "paper"}
CLEAT = dict(approach=0.12, beyond=0.12, mesh=MESH, progress=False, tire_parameters=PAPER)


@pytest.fixture(scope="module")
def cleat_1ms(fmu_file):
    return sc.cleat(20.0, fmu=fmu_file, step=1e-3, **CLEAT)


# -- the vehicle alone ---------------------------------------------------------------------------
def test_quarter_car_free_fall_and_spin_are_exact():
    """With no tire force the centre of mass falls freely (the suspension force is
    internal) and a constant torque spins the wheel up uniformly: RK4 integrates both
    polynomials exactly."""
    car = QuarterCar(speed=3.0, torque=12.0)
    y0 = car.initial_state(0.4, omega=10.0)
    y, (v, w) = car.advance(0.0, y0, 0.05, lambda s: (np.zeros(3), np.zeros(3)))
    g, ms, mu = car.gravity, car.sprung_mass, car.unsprung_mass

    def cm(y):
        return (ms * y[ZS] + mu * y[ZU]) / (ms + mu)
    assert cm(y) == pytest.approx(cm(y0) - 0.5 * g * 0.05 ** 2, abs=1e-12)
    assert (ms * y[VS] + mu * y[VU]) / (ms + mu) == pytest.approx(-g * 0.05, abs=1e-12)
    assert y[ZS] - y[ZU] > y0[ZS] - y0[ZU]       # the spring, compressed by m_s g, pushes them apart
    assert y[OM] == pytest.approx(10.0 + 12.0 / car.spin_inertia * 0.05, rel=1e-12)
    assert y[TH] == pytest.approx(10.0 * 0.05 + 0.5 * 12.0 / car.spin_inertia * 0.05 ** 2, rel=1e-12)
    # the mean rim velocity carries the rim from start to end
    assert v[0] == pytest.approx(3.0) and v[2] * 0.05 == pytest.approx(y[ZU] - y0[ZU])
    assert w[1] * 0.05 == pytest.approx(y[TH] - y0[TH])


def test_quarter_car_static_equilibrium_under_its_weight():
    """With the rim force equal to (m_s + m_u) g the quarter vehicle stays at rest."""
    car = QuarterCar(speed=0.0)
    y0 = car.initial_state(0.31)
    y, _ = car.advance(0.0, y0, 0.1, lambda s: (np.array([0.0, 0.0, car.weight]), np.zeros(3)))
    assert np.abs(y[[ZS, ZU]] - y0[[ZS, ZU]]).max() < 1e-12
    assert abs(y[VS]) < 1e-12 and abs(y[VU]) < 1e-12


def test_driven_speed_follows_the_tire_force_and_a_brake_torque_slows_the_spin():
    """speed=None: (m_s + m_u) dv/dt = F_x; a brake torque decelerates the spin."""
    car = QuarterCar(speed=None, torque=lambda t: -100.0)
    y0 = car.initial_state(0.31, speed=10.0, omega=30.0)
    F = np.array([-545.0, 0.0, car.weight])
    y, _ = car.advance(0.0, y0, 0.1, lambda s: (F, np.zeros(3)))
    assert y[VX] == pytest.approx(10.0 - 545.0 / 545.0 * 0.1, rel=1e-12)
    assert y[OM] == pytest.approx(30.0 - 100.0 / car.spin_inertia * 0.1, rel=1e-12)


def test_bad_vehicle_and_master_settings_are_refused():
    with pytest.raises(ValueError, match="sprung_mass"):
        QuarterCar(sprung_mass=-1.0)
    with pytest.raises(ValueError, match="coupling"):
        Master(QuarterCar(), DirectTire(), coupling="newton")
    with pytest.raises(ValueError, match="communication step"):
        Master(QuarterCar(), DirectTire(), step=0.0)


def test_iso8608_profile_has_the_class_spectrum():
    """The drawn profile's variance equals the integral of G_d over the band (ISO 8608
    eq. for the displacement PSD, class C: G_d(n0) = 256e-6 m^3, w = 2)."""
    x, h = iso8608_profile("C", 2000.0, dx=0.05, band=(0.05, 2.0), dn=0.0005, seed=3)
    n = np.arange(0.05, 2.0 + 0.00025, 0.0005)
    var = np.sum(iso8608_psd(n, "C") * 0.0005)
    assert np.var(h) == pytest.approx(var, rel=0.1)
    assert ISO8608_GD["D"] == 4 * ISO8608_GD["C"]
    with pytest.raises(ValueError, match="road class"):
        iso8608_psd(0.1, "Z")


# -- through the FMU ---------------------------------------------------------------------------
def test_drop_test_settles_to_the_weight(fmu_file):
    """The quarter vehicle released with the tread 5 mm above the road, the suspension
    latched at its static length until touchdown, settles to Fz = (m_s + m_u) g within
    1 %.  The damper is set to critical damping of the body mode (c = 2 sqrt(k m_s) =
    7.5 kN s/m) so that it settles within the test's 0.75 s: a linear two-mass model
    (250 N/mm tire, both masses arriving at sqrt(2 g h) = 0.31 m/s) settles to 1 % of the
    weight 0.60 s after the release."""
    car = QuarterCar(damper=7.5e3, speed=0.0)
    r = sc.drop(height=0.005, duration=0.75, vehicle=car, mesh=MESH, fmu=fmu_file, progress=False,
                tire_parameters=PAPER)
    t, Fz = r.record.array("t [s]"), r.record.array("Fz [N]")
    assert Fz[0] == 0.0                      # in the air at the start
    assert Fz.max() > 1.1 * car.weight       # the landing overshoots
    late = t > 0.65
    assert np.abs(Fz[late] / car.weight - 1.0).max() < 0.01


def test_halving_the_communication_step_changes_the_cleat_peak_little(fmu_file, cleat_1ms):
    """Peak Fz over the cleat at H = 1 ms and 0.5 ms (Gauss-Seidel with extrapolation)
    differ by less than 2 %.  Justification: the coupling error of the extrapolated
    force is second order in H, about (H/T)^2 of the force swing for a load that rises
    over T; the cleat is crossed in T = (patch 0.1 m + cleat 0.02 m) / 5.6 m/s = 21 ms,
    so (1/21)^2 of the 3 kN swing is 7 N, and the 2 % bound keeps a margin of 10 for the
    faster content (tread impact, wheel hop) that the tire's internal 0.1 ms step
    resolves and the master does not."""
    r2 = sc.cleat(20.0, fmu=fmu_file, step=0.5e-3, **CLEAT)
    p1, p2 = cleat_1ms.summary["peak Fz [N]"], r2.summary["peak Fz [N]"]
    print(f"peak Fz: H = 1 ms {p1:.1f} N, H = 0.5 ms {p2:.1f} N ({(p1 - p2) / p2:+.2%})")
    assert p1 > 1.10 * cleat_1ms.summary["weight (m_s + m_u) g [N]"]     # the cleat is felt
    assert abs(p1 - p2) < 0.02 * p2


def test_a_discarded_step_is_retried_in_halves(fmu_file):
    """A tire that may take only one internal step per communication step with 6
    Newton iterations discards some steps at the cleat; the master halves them and the
    run completes.  Without halving the same run stops and names the step."""
    params = {"solver.dt": 1e-3, "solver.max_iterations": 6, "solver.max_halvings": 0, "solver.rtol": 1e-6}
    r = sc.cleat(20.0, fmu=fmu_file, step=1e-3, **dict(CLEAT, tire_parameters={**PAPER, **params}))
    print(f"discarded steps: {r.summary['discarded steps']} of {r.summary['steps']}")
    assert r.summary["discarded steps"] > 0
    t = r.record.array("t [s]")
    assert t[-1] == pytest.approx(round(0.24 / (20 / 3.6) / 1e-3) * 1e-3, abs=1e-12)
    h = r.record.array("step [s]")
    assert h.min() < 1e-3 and np.isclose(np.sum(h[1:]), t[-1] - t[0])
    tire = FmuTire(fmu_file, sc._tire_parameters(MESH, {"road.type": "cleat", "road.x": 0.12}, {**PAPER, **params}))
    m = Master(QuarterCar(), tire, step=1e-3, max_halvings=0)
    m.initialize()
    with pytest.raises(CosimError, match=r"discarded the step at t = "):
        m.run(0.24 / (20 / 3.6))
    tire.close()


def test_fmu_cleat_run_agrees_with_the_monolithic_reference(fmu_file, cleat_1ms):
    """The same quarter vehicle with the solver called directly and coupled tightly
    (exchange at every internal step of the FMU's: H / ceil(H / solver.dt), 1/3 ms at
    H = 1 ms and solver.dt = 0.4 ms, iterated to 1e-6 of the weight) against the FMU run
    coupled by Gauss-Seidel with extrapolation at H = 1 ms and 0.5 ms.  Peak Fz agrees
    within 3 % at 1 ms.  The Fx swing is the tread's response to the cleat's edges,
    which rises over the cleat's crossing, T = 20 mm / 5.6 m/s = 3.6 ms, not over the
    patch's: the second-order coupling error (H/T)^2 is then 8 % of the swing at 1 ms,
    and the swing is held to 5 % there; halving H must shrink the difference at least
    fourfold, to within 1.5 % (second order; measured at 4e-4 s: 3.4 % and 0.5 %), so
    what is left is the coupling's, not the solver's (whose factorization kept across
    communication steps changes Newton iterates only within the tolerance)."""
    H = 1e-3
    ref = sc.cleat(20.0, direct=True, step=H / np.ceil(H / COSIM_SETTINGS.solver.dt - 1e-9), iterate=True, **CLEAT)
    half = sc.cleat(20.0, fmu=fmu_file, step=H / 2, **CLEAT)
    a, b = cleat_1ms.summary, ref.summary
    print(f"FMU: peak Fz {a['peak Fz [N]']:.1f} N, Fx {a['Fx range [N]']}; monolithic: peak Fz "
          f"{b['peak Fz [N]']:.1f} N, Fx {b['Fx range [N]']}; wall {a['run wall [s]']:.1f} s vs {b['run wall [s]']:.1f} s")
    assert a["peak Fz [N]"] == pytest.approx(b["peak Fz [N]"], rel=0.03)

    def swing(r):
        lo, hi = r.summary["Fx range [N]"]
        return hi - lo
    e1, e2 = abs(swing(cleat_1ms) / swing(ref) - 1), abs(swing(half) / swing(ref) - 1)
    print(f"Fx swing off the monolithic run by {e1:.2%} at H = 1 ms, {e2:.2%} at 0.5 ms")
    assert e1 < 0.05 and e2 < 0.015 and e2 < 0.25 * e1 + 1e-3


def test_iterated_coupling_rolls_the_fmu_back_and_converges(fmu_file):
    """Jacobi coupling iterated with get/set FMU state: every step converges to the
    interface tolerance within the allowed iterations, at least one step needs more than
    one pass (the tire was rolled back), and the result is close to Gauss-Seidel's."""
    params = sc._tire_parameters(MESH, {"road.type": "flat"}, None)
    runs = {}
    for coupling, iterate in (("jacobi", True), ("gauss-seidel", False)):
        m = Master(QuarterCar(), FmuTire(fmu_file, params), step=1e-3, coupling=coupling, iterate=iterate,
                   tol=1e-4, max_iterations=8)
        m.initialize()
        m.run(0.006)
        runs[coupling] = m
        m.tire.close()
    it = runs["jacobi"]
    assert it.unconverged == 0
    assert it.coupling_iterations > it.steps
    a, b = it.record.array("Fz [N]"), runs["gauss-seidel"].record.array("Fz [N]")
    assert np.abs(a - b).max() < 0.02 * it.vehicle.weight


def test_cli_writes_csv_plot_and_summary(fmu_file, tmp_path, capsys):
    from cosim.__main__ import main
    rc = main(["sine", "--speed", "20", "--distance", "0.02", "--mesh", "24x6", "--fmu", str(fmu_file),
               "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    csv = (tmp_path / "sine_20kmh.csv").read_text().splitlines()
    assert csv[0].split(",")[:3] == ["t [s]", "x [m]", "v_x [m/s]"]
    assert len(csv) == 1 + 1 + int(round(0.02 / (20 / 3.6) / 1e-3))
    s = json.loads((tmp_path / "sine_20kmh_summary.json").read_text())
    assert s["steps"] == len(csv) - 2 and s["real-time factor"] > 0
    assert (tmp_path / "sine_20kmh.png").stat().st_size > 10_000
    # a 24 x 6 mesh is far from the mesh on which the cleat's Fx converges: the summary
    # (and the plot) say so
    assert "Fx is not converged on 24 x 6" in s["Fx caveat"]
    assert "peak Fz" in capsys.readouterr().out
    assert s["tire"] == "calibrated"                     # the default
    with pytest.raises(SystemExit):
        main(["drop", "--mesh", "3x1", "--fmu", str(fmu_file)])
    # --tire takes a bundled tire's name or a file, checked before the FMU is built
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["drop", "--tire", "nosuch.toml", "--fmu", str(fmu_file)])
    err = capsys.readouterr().err
    assert "argument --tire: cannot read tire definition 'nosuch.toml'" in err
    assert "calibrated, paper, layered" in err            # what would be valid
    rc = main(["sine", "--tire", "paper", "--speed", "20", "--distance", "0.01", "--mesh", "24x6", "--fmu",
               str(fmu_file), "--out", str(tmp_path / "paper"), "--no-progress"])
    assert rc == 0
    s = json.loads((tmp_path / "paper" / "sine_20kmh_summary.json").read_text())
    assert s["tire"] == "paper" and "tire paper" in s["title"]


def test_the_fx_caveat_names_a_coarse_setting_and_not_a_converged_one():
    """A plot from a setting that the free-spin cleat study found outside the Fx target
    (README 'Accuracy and cost': 48 x 10 with 4 points 24 %, 96 x 20 with 8 points 14 %,
    192 x 10 with 4 points 14 %) carries a caveat; the settings found within it (128 x 12
    with 8 points 8.6 %, 192 x 10 with 6 points 7.6 %, 256 x 10 with 4 points 5.7 %) and
    the FMU's defaults none."""
    assert sc.fx_caveat({}) == ""                                                        # the defaults
    for na, nc, pts in ((48, 10, 4), (96, 20, 8), (192, 10, 4)):
        text = sc.fx_caveat({"mesh.n_around": na, "mesh.n_across": nc, "contact.points_per_edge": pts})
        assert f"Fx is not converged on {na} x {nc} with {pts} contact points" in text
    for na, nc, pts in ((128, 12, 8), (192, 10, 6), (256, 10, 4)):
        assert sc.fx_caveat({"mesh.n_around": na, "mesh.n_across": nc, "contact.points_per_edge": pts}) == ""


def test_random_road_scenario_drives_the_fmu_over_its_profile(fmu_file, tmp_path):
    """The ISO 8608 scenario writes its profile, the FMU reads it (road.type profile),
    and the vehicle starts in equilibrium on it: Fz at the start is the weight."""
    r = sc.random_road("D", speed_kmh=30.0, distance=0.02, seed=2, out=tmp_path, mesh=MESH, fmu=fmu_file,
                       progress=False)
    prof = np.loadtxt(tmp_path / "random_D_30kmh_road.csv", delimiter=",")
    assert prof.shape[1] == 2 and np.ptp(prof[:, 1]) > 1e-3
    Fz = r.record.array("Fz [N]")
    assert Fz[0] == pytest.approx(r.summary["weight (m_s + m_u) g [N]"], rel=1e-3)
    assert (tmp_path / "random_D_30kmh.png").exists() and (tmp_path / "random_D_30kmh.csv").exists()
