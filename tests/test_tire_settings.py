"""A tire definition's own settings (its ``[settings]`` table): read and checked by
tire_core.tire, the base of the rig, of the identification and of the FMU, under the
user's explicit settings."""
import tomllib
from importlib import resources

import numpy as np
import pytest

from tire_core.errors import ModelError
from tire_core.rig import Rig, RigSettings
from tire_core.rolling import ROLLING_SETTINGS
from tire_core.settings import COSIM_SETTINGS, Settings, fmu_parameters_over
from tire_core.tire import build_tire, load_definition, parse_settings

OWN = {"contact.friction.tread_stiffness": 2.0e8, "viscoelastic.loss_factor": 0.18, "damping": 0.0}


def _bundled_text():
    return resources.files("tire_core.data").joinpath("225_45R17_paper.toml").read_text()


def _tire_file(tmp_path, settings_text, name="own.toml"):
    """The bundled definition with a [settings] table (TOML text) appended."""
    path = tmp_path / name
    path.write_text(_bundled_text() + "\n[settings]\n" + settings_text)
    return path


QUOTED = '"contact.friction.tread_stiffness" = 2e8\n"viscoelastic.loss_factor" = 0.18\ndamping = 0\n'


def test_the_settings_table_is_read_quoted_or_as_nested_tables(tmp_path):
    a = load_definition(_tire_file(tmp_path, QUOTED, "a.toml"))
    # bare dotted keys are nested tables in TOML: the same names
    b = load_definition(_tire_file(tmp_path, "contact.friction.tread_stiffness = 2e8\n"
                                             "viscoelastic.loss_factor = 0.18\ndamping = 0\n", "b.toml"))
    assert a.settings == b.settings == OWN
    tire = build_tire(a, "205/55 R16", 24, 6)             # another size keeps them
    assert tire.settings == OWN
    tire.settings["damping"] = 1.0                        # a copy: the tire's stay
    assert tire.settings["damping"] == 0.0
    assert build_tire("paper", None, 24, 6).settings == {}  # the bundled tire has none


@pytest.mark.parametrize("text, words", [
    ('"contact.friction.tread_stifness" = 2e8\n', ["contact.friction.tread_stifness", "is not a setting",
                                                   "contact.friction.tread_stiffness", "viscoelastic.loss_factor"]),
    ("contact.frictio.tread_stiffness = 2e8\n", ["contact.frictio.tread_stiffness", "valid names"]),
    ('"viscoelastic.loss_factor" = 1.5\n', ["[settings]", "loss factor", "1.5", "below 1"]),
    ("damping = -1.0\n", ["[settings]", "damping", "-1.0"]),
    ('"contact.points_per_edge" = [2, 3]\n', ["contact.points_per_edge", "must be a number"]),
])
def test_a_bad_setting_is_refused_naming_it(tmp_path, text, words):
    with pytest.raises(ModelError) as err:
        load_definition(_tire_file(tmp_path, text))
    for w in words:
        assert w in str(err.value), (w, str(err.value))
    with pytest.raises(ModelError, match="must be a table"):
        parse_settings(3.0)


def test_the_rig_runs_on_the_tires_settings_under_the_users(tmp_path):
    tire = build_tire(_tire_file(tmp_path, QUOTED), None, 24, 6)
    base = Rig(tire).config.base
    assert base.contact.friction.tread_stiffness == 2.0e8 and base.viscoelastic.loss_factor == 0.18
    assert base.damping == 0.0
    assert base.gravity == ROLLING_SETTINGS.gravity           # the rest stays the rig's
    # explicit settings override the file's, and the record names both
    cfg = Rig(tire, settings=RigSettings.with_settings({"viscoelastic.loss_factor": 0.1, "solver.rtol": 1e-5})).config
    assert cfg.base.viscoelastic.loss_factor == 0.1 and cfg.base.solver.rtol == 1e-5
    assert cfg.base.contact.friction.tread_stiffness == 2.0e8
    assert cfg.changes == {**OWN, "viscoelastic.loss_factor": 0.1, "solver.rtol": 1e-5}
    assert cfg.tire_settings == OWN
    # again over the same tire changes nothing; a tire without settings leaves them be
    assert cfg.over_tire(tire.settings).base == cfg.base
    plain = Rig(build_tire("paper", None, 24, 6)).config
    assert plain.base == ROLLING_SETTINGS and plain.changes == {}


def test_the_identification_starts_from_the_tires_settings(tmp_path):
    from tire_core.identify.evaluate import build
    from tire_core.identify.fit import FitResult
    from tire_core.identify.targets import load_targets
    _tire_file(tmp_path, QUOTED, "tire.toml")
    (tmp_path / "t.toml").write_text("""
[identify]
tire = "tire.toml"
mesh = [24, 6]
settings = { "viscoelastic.loss_factor" = 0.12 }

[parameters."contact.friction.tread_stiffness"]
bounds = [5.0e7, 5.0e8]

[[targets]]
name = "growth"
measure = "radius_growth"
value = 2.0
unit = "mm/bar"
pressures = [1.0e5, 2.0e5]
""")
    pr = load_targets(tmp_path / "t.toml")
    assert pr.parameters[0].initial == 2.0e8                    # the tire's own value is the start
    base = build(pr, [3.0e8]).config.base
    # the fitted parameter over the targets' fixed setting over the tire's own
    assert base.contact.friction.tread_stiffness == 3.0e8
    assert base.viscoelastic.loss_factor == 0.12 and base.damping == 0.0
    z = np.array([0.5])
    res = FitResult(pr, z, z, {}, {}, 1.0, 1.0, 1, 0, 0.0, "test", "")
    sets = res.fitted_definition()["settings"]
    assert sets == {**OWN, "viscoelastic.loss_factor": 0.12,
                    "contact.friction.tread_stiffness": pytest.approx(res.values[0])}
    # the fitted TOML reads back as a tire with those settings
    back = tmp_path / "fitted.toml"
    back.write_text(res.fitted_toml())
    assert load_definition(back).settings == pytest.approx(sets)
    assert "[settings]" in back.read_text() and tomllib.loads(back.read_text())["settings"]


def test_fmu_parameters_take_the_tires_settings_unless_given():
    p = {"contact.tread_stiffness": 1.0e8, "damping": 1.5e-4, "friction": 0.9}
    got = fmu_parameters_over(OWN, p, given={"damping"})
    assert got == {"contact.tread_stiffness": 2.0e8, "damping": 1.5e-4, "friction": 0.9,
                   "viscoelastic.loss_factor": 0.18}
    assert p["contact.tread_stiffness"] == 1.0e8                # a new dict
    with pytest.raises(ModelError, match=r"viscoelastic.terms_per_decade.*no FMU parameter.*contact.penalty"):
        fmu_parameters_over({"viscoelastic.terms_per_decade": 3}, p)
    # the calibrated default's settings all have FMU parameters, which then carry them
    cal = load_definition(str(resources.files("tire_core.data").joinpath("225_45R17.toml")))
    assert cal.settings
    got = Settings.from_fmu(fmu_parameters_over(cal.settings, {}))
    assert got == COSIM_SETTINGS.with_(**cal.settings)


def _slave(**params):
    """The FMU's slave class in this process (no FMU built), its parameters set by name
    as an importer would (fmi2Set*)."""
    pytest.importorskip("pythonfmu")
    from fmu.shelltire_slave import ShellTire
    from pythonfmu import Integer, Real, String
    s = ShellTire(instance_name="settings-test")
    vr = {v.name: k for k, v in s.vars.items()}
    for name, v in {"mesh.n_around": 24, "mesh.n_across": 6, **params}.items():
        kind = type(s.vars[vr[name]])
        {String: s.set_string, Integer: s.set_integer, Real: s.set_real}[kind]([vr[name]], [v])
    return s


def test_the_fmu_runs_a_tire_file_on_its_settings_and_the_parameters_set_override(tmp_path):
    path = str(_tire_file(tmp_path, QUOTED))
    s = _slave(**{"tire.definition": path, "viscoelastic.loss_factor": 0.1})
    s.setup_experiment(0.0)
    s.exit_initialization_mode()
    el = s.element.config
    assert el.contact.friction.tread_stiffness == 2.0e8 and el.damping == 0.0        # the file's
    assert el.viscoelastic.loss_factor == 0.1                                        # the importer's
    assert el.contact.points_per_edge == COSIM_SETTINGS.contact.points_per_edge     # the FMU's own
    # the parameters read back what the tire runs with
    vr = {v.name: k for k, v in s.vars.items()}
    assert s.vars[vr["contact.tread_stiffness"]].getter() == 2.0e8
    # the paper's bundled tire, named, has no [settings] and runs on the FMU's defaults
    b = _slave(**{"tire.definition": "paper"})
    b.setup_experiment(0.0)
    b.exit_initialization_mode()
    assert b.element.config.contact.friction.tread_stiffness == COSIM_SETTINGS.contact.friction.tread_stiffness
    assert b.element.config.damping == COSIM_SETTINGS.damping
    assert "225_45R17_paper.toml" in b.element.tire.definition.source
    # the default, the calibrated tire, runs on its own
    c = _slave()
    c.setup_experiment(0.0)
    c.exit_initialization_mode()
    assert c.element.config.contact.friction.tread_stiffness == 2.0e8 and c.element.config.damping == 0.0
    assert c.element.config.viscoelastic.loss_factor == 0.18


def test_a_run_given_no_settings_runs_on_the_tires_and_given_settings_are_used_as_they_are(tmp_path):
    """TireOnRim and RollingSetup without settings start from the tire's own (over the
    defaults, resp. the rolling defaults); a Settings given is used as it is; for_tire
    builds one from the tire's with explicit changes over them."""
    from tire_core.rolling import RollingSetup
    from tire_core.settings import for_tire
    from tire_core.tire_on_rim import TireOnRim
    tire = build_tire(_tire_file(tmp_path, QUOTED), None, 24, 6)
    run = TireOnRim(tire)
    assert run.config == Settings().with_(**OWN)
    assert run.contact.tread_stiffness == 2.0e8
    rolling = RollingSetup(tire, deflection=0.01, speed=2.0)
    assert rolling.config == ROLLING_SETTINGS.with_(**OWN) and rolling.config.gravity == 0.0
    assert TireOnRim(tire, Settings()).config == Settings()            # explicit: as it is
    s = for_tire(tire, ROLLING_SETTINGS, {"damping": 1e-4})
    assert s.damping == 1e-4 and s.viscoelastic.loss_factor == 0.18 and s.gravity == 0.0
    plain = build_tire("paper", None, 24, 6)                              # no settings: the defaults
    assert TireOnRim(plain).config == Settings() and for_tire(plain, ROLLING_SETTINGS) == ROLLING_SETTINGS


def test_a_direct_tire_runs_on_the_tires_settings_as_the_fmu_does(tmp_path):
    """interface.build_element (the co-simulation's direct tire, and the FMU's builder)
    gives the tire file's settings to the parameters that were not given, as the FMU
    does, so a direct run and an FMU run of the same tire file agree."""
    from tire_core.interface import build_element
    path = str(_tire_file(tmp_path, QUOTED))
    base = {"tire.definition": path, "mesh.n_around": 24, "mesh.n_across": 6}
    fe = build_element(base)
    assert fe.config.damping == 0.0 and fe.config.viscoelastic.loss_factor == 0.18
    assert fe.config.contact.friction.tread_stiffness == 2.0e8
    # the rest are the FMU's defaults
    assert fe.config.contact.points_per_edge == COSIM_SETTINGS.contact.points_per_edge
    fe = build_element({**base, "damping": 1e-4, "contact.tread_stiffness": 1e8})     # given: they win
    assert fe.config.damping == 1e-4 and fe.config.contact.friction.tread_stiffness == 1e8
    assert fe.config.viscoelastic.loss_factor == 0.18


def test_the_rig_command_line_prints_the_damping_the_tire_runs_with(tmp_path, capsys):
    """The rig CLI's line of the material damping is the law the run uses: the tire's
    own (loss factor 0.18, no Kelvin-Voigt) under the user's --settings (it once printed
    the rig's defaults without the tire's)."""
    from tire_core.cli.rig import main
    path = _tire_file(tmp_path, QUOTED)
    rc = main(["--tire", str(path), "--mesh", "24x6", "--only", "radius", "--radius-pressures", "0,1e5",
               "--no-plots", "--out", str(tmp_path / "rig")])
    assert rc == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("material damping"))
    assert "Kelvin-Voigt 0 s" in line and "loss factor 0.18" in line, line
