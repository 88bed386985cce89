"""Settings and the tire on its rim: one place for the defaults, one wiring of contact,
pressure, rim and integrator."""
import dataclasses

import numpy as np
import pytest

from tire_core import settings as st
from tire_core.errors import ModelError
from tire_core.pressure import Pressure
from tire_core.settings import ContactSettings, FrictionSettings, PressureSettings, Settings, SolverSettings
from tire_core.tire import build_tire
from tire_core.tire_on_rim import TireOnRim, cavity_pressure


def test_every_setting_has_a_unit_a_validity_and_a_source():
    rows = st.describe()
    assert len(rows) == 24        # 19 + the four of ViscoelasticSettings + solver.contraction
    for name, default, unit, valid, source in rows:
        assert unit and valid and len(source) > 10, name


@pytest.mark.parametrize("make, message", [
    (lambda: ContactSettings(penalty=-1.0), r"contact penalty = -1.0 must be finite and > 0 \[N/m\^3\] "
                                            r"\(setting contact.penalty\)"),
    (lambda: ContactSettings(points_per_edge=1), r"contact points per edge = 1 must be an integer >= 2"),
    (lambda: ContactSettings(points_per_edge=2.5), r"= 2.5 must be an integer"),
    (lambda: FrictionSettings(model="coulomb"), r"friction model 'coulomb' is not one of brush, viscous"),
    (lambda: FrictionSettings(tread_stiffness=float("nan")), r"tread stiffness = nan must be finite and > 0"),
    (lambda: PressureSettings(-1.0), r"inflation pressure = -1.0 must be finite and >= 0 \[Pa\]"),
    (lambda: Settings().with_(**{"viscoelastic.loss_factor": 1.2}), r"loss factor = 1.2 must be below 1"),
    (lambda: Settings().with_(**{"viscoelastic.band_high": 0.5}), r"band \[1.0, 0.5\] Hz must have band_low"),
    (lambda: SolverSettings(dt=0.0), r"internal step dt = 0.0 must be finite and > 0 \[s\]"),
    (lambda: SolverSettings(max_halvings=-1), r"max_halvings = -1 must be an integer >= 0"),
    (lambda: SolverSettings(rim_extrapolation="first"), r"rim extrapolation 'first' is not one of second, end"),
    (lambda: Settings(gravity=-9.8), r"gravity = -9.8 must be finite and >= 0 \[m/s\^2\]"),
    (lambda: Settings(contact=3), r"contact must be a ContactSettings, got int"),
    (lambda: Settings().with_(**{"contact.points": 3}), r"no setting 'contact.points'"),
])
def test_a_bad_setting_is_refused_naming_it_and_what_is_valid(make, message):
    with pytest.raises(ModelError, match=message):
        make()


def test_settings_are_frozen_and_changed_by_dotted_name():
    s = Settings()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.gravity = 0.0
    t = s.with_(**{"contact.friction.coefficient": 0.8, "solver.dt": 2e-4, "gravity": 0})
    assert (t.contact.friction.coefficient, t.solver.dt, t.gravity) == (0.8, 2e-4, 0.0)
    assert isinstance(t.gravity, float) and s.contact.friction.coefficient == 1.0


def test_the_fmu_names_map_onto_the_settings_and_back():
    values = Settings().fmu_values()
    assert values["contact.points_per_edge"] == 4 and values["gravity"] == st.STANDARD_GRAVITY
    assert Settings.from_fmu(values) == Settings()
    s = Settings.from_fmu({"friction": 0.6, "rim.extrapolation": "end", "mesh.n_around": 32, "road.type": "flat"})
    assert s.contact.friction.coefficient == 0.6 and s.solver.rim_extrapolation == "end"


def test_the_old_module_constants_are_the_settings_defaults():
    from cosim import master, scenarios, vehicle  # noqa: F401
    from tire_core import experiments, force_element, rolling
    s = Settings()
    assert experiments.DEFAULT_PENALTY == s.contact.penalty == 2.0e9
    assert experiments.DEFAULT_CONTACT_POINTS == rolling.DEFAULT_DYNAMIC_CONTACT_POINTS == 4
    assert scenarios.DEFAULT_CONTACT_POINTS == 8 and scenarios.DEFAULT_MESH == (128, 24)
    assert rolling.DEFAULT_FRICTION == 1.0 and rolling.DEFAULT_DAMPING == 1.5e-4 and rolling.DEFAULT_RTOL == 1e-3
    assert force_element.DEFAULT_STEP == 1e-4 and force_element.MAX_RIM_ACCELERATION == 1e3
    assert vehicle.GRAVITY == force_element.STANDARD_GRAVITY == 9.80665
    assert st.TIRE_CORE_MESH == st.MeshSettings(96, 20)


@pytest.fixture(scope="module")
def tire():
    return build_tire(n_around=16, n_across=6)


def test_the_rim_band_pressure_has_no_resultant_and_no_moment_about_the_axle(tire):
    """The one cavity semantics: the rim band closes the cavity.  Its pressure acts on the
    bead nodes only, with no resultant and no moment about the axle at any rigid pose of
    the rim, so in statics (beads held) it changes the bead reactions only."""
    from tire_core.rotation import quat_from_rotvec, quat_to_matrix
    m, p = tire.model, 2.5e5
    R = quat_to_matrix(quat_from_rotvec([0.1, 0.7, -0.2]))
    c = np.array([0.3, -0.1, 0.5])
    X = m.X0 @ R.T + c
    band = cavity_pressure(tire, p).force(m, X, m.D0, 1.0) - Pressure(m, p, follow_load_factor=False).force(
        m, X, m.D0, 1.0)
    rest = np.setdiff1d(np.arange(m.n_nodes), tire.bead)
    assert np.abs(band[rest]).max() == 0.0
    f = band[tire.bead, :3]
    scale = np.abs(f).sum()
    assert scale > 0
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * scale
    assert np.abs(np.cross(X[tire.bead] - c, f).sum(axis=0)).max() < 1e-12 * scale * tire.outer_radius


def test_the_press_down_and_the_force_element_share_one_tire_on_rim(tire):
    from tire_core.experiments import press
    from tire_core.force_element import TireForceElement
    res = press(tire, 2.0e5, "flat", 0.01, steps=2, contact_points=3)
    assert res.converged and res.force[-1, 2] > 0
    # (FMU parameters that are not given take the FMU's defaults, COSIM_SETTINGS)
    fe = TireForceElement(tire, st.COSIM_SETTINGS.with_(**{"pressure.inflation": 2.0e5,
                                                           "contact.points_per_edge": 3, "gravity": 0.0}))
    assert isinstance(fe, TireOnRim)
    same = TireForceElement(tire, settings=Settings.from_fmu({"inflation_pressure": 2.0e5,
                                                              "contact.points_per_edge": 3, "gravity": 0.0}))
    assert same.fingerprint == fe.fingerprint and same.config == fe.config
    assert sorted(fe.settings) == sorted(["pressure", "road", "friction", "damping", "penalty", "contact_points",
                                          "dt", "gravity", "v_reg", "rtol", "max_iter", "max_halvings",
                                          "friction_model", "tread_stiffness", "rim_extrapolation"])
    rig = TireOnRim(tire, Settings(pressure=PressureSettings(2.0e5)))
    rig.inflate()
    assert rig.unloaded_radius == pytest.approx(tire.outer_radius, rel=0.05)
    assert rig.unloaded_radius == tire.outer_radius_at(rig.inflated.state.X, rig.inflated.state.D)
    with pytest.raises(ModelError, match="settings must be a tire_core.settings.Settings"):
        TireOnRim(tire, {"gravity": 0.0})
    with pytest.raises(ModelError, match="friction model 'dry' is not one of"):
        TireForceElement(tire, Settings().with_(**{"contact.friction.model": "dry"}))
