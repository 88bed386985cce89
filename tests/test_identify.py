"""Identification (tire_core.identify): recovery of known parameters from the model's own
targets, bounds, the targets file's errors, the command line's files, the sensitivity's
signs, and the parallel Jacobian.  Coarse meshes and the cheap static measurements."""
import copy
import json
import subprocess
import sys
import tomllib
from importlib import resources

import numpy as np
import pytest

from tire_core.errors import ModelError
from tire_core.identify import Objective, evaluate, identify, load_targets, parse_targets, write
from tire_core.identify import tomlw
from tire_core.tire import build_tire, load_definition, parse_definition

MESH = [24, 6]
TRUE = {"materials.tread.E1": 4.0e8, "regions.sidewall_*.thickness": 0.009}
START = {"materials.tread.E1": 2.5e8, "regions.sidewall_*.thickness": 0.0065}


def _spec(values=None, start=START, targets=None, **ident):
    """A targets-file dict: the tread's E1 and the sidewalls' thickness against the radius
    growth and Fz at 15 mm (2.5 bar) on 24 x 6."""
    values = values or {"growth": 3.0, "Fz15": 3500.0}
    spec = {"identify": dict({"mesh": MESH, "tire": "paper"}, **ident),
            "parameters": {"materials.tread.E1": {"bounds": [1.0e8, 2.0e9], "initial": start["materials.tread.E1"]},
                           "regions.sidewall_*.thickness": {"bounds": [0.004, 0.016],
                                                            "initial": start["regions.sidewall_*.thickness"]}},
            "targets": targets or [
                {"name": "growth", "measure": "radius_growth", "value": values["growth"], "unit": "mm/bar",
                 "pressures": [1.0e5, 3.0e5]},
                {"name": "Fz15", "measure": "load_deflection", "value": values["Fz15"], "unit": "N",
                 "deflection": 0.015}]}
    return spec


@pytest.fixture(scope="module")
def recovered():
    """Targets made by the model at TRUE, fitted from START."""
    made = evaluate(parse_targets(_spec()), [TRUE[k] for k in TRUE])
    assert made["error"] is None
    spec = _spec(made["values"], fd_step=0.01, gtol=1e-6)
    spec["targets"].append({"name": "kz", "measure": "vertical_stiffness", "value": 300.0, "unit": "N/mm",
                            "fit": False})
    problem = parse_targets(spec)
    return made["values"], identify(problem, max_evaluations=40)


def test_the_fit_recovers_known_parameters(recovered):
    made, res = recovered
    for name, fitted in zip(TRUE, res.values):
        assert fitted == pytest.approx(TRUE[name], rel=0.01), (name, fitted)
    assert res.cost < 1e-6 * res.cost0, (res.cost0, res.cost)
    assert res.status == "converged"
    for t in res.problem.fit_targets:
        assert res.final["values"][t.name] == pytest.approx(made[t.name], rel=1e-3)
    # the hold-out is evaluated at the start and the solution only, never fitted
    assert not res.problem.targets[-1].fit and "kz" in res.initial["values"] and "kz" in res.final["values"]
    rep = res.report()
    assert rep["evaluations of the fit"] == res.evaluations <= 40
    assert rep["evaluations of the sensitivity"] == 3          # the solution with the hold-out, and one per parameter
    assert [t["name"] for t in rep["targets"]] == ["growth", "Fz15", "kz"]


def test_sensitivity_signs_are_physical(recovered):
    _, res = recovered
    S = res.sensitivity                       # rows growth, Fz15, kz; columns E1 tread, sidewall thickness
    el = np.array(res.report()["sensitivity"]["d ln target / d ln parameter"], float)
    # a stiffer belt grows less, about as a membrane: growth ~ 1/E1
    assert S[0, 0] < 0 and -1.2 < el[0, 0] < -0.6, el[0, 0]
    # a stiffer belt and thicker sidewalls carry more load at the same deflection
    assert S[1, 0] > 0 and S[1, 1] > 0
    assert S[2, 1] > 0                        # the hold-out's vertical stiffness too
    # the sidewalls barely move the growth against the belt
    assert abs(el[0, 1]) < 0.2 * abs(el[0, 0])


def test_bounds_are_respected():
    # 1 mm/bar is out of reach with E1 <= 6e8: the fit ends on the upper bound, never past it
    spec = _spec({"growth": 1.0, "Fz15": 3500.0})
    spec["parameters"] = {"materials.tread.E1": {"bounds": [1.0e8, 6.0e8], "initial": 3.0e8}}
    spec["targets"] = spec["targets"][:1]
    res = identify(parse_targets(spec), max_evaluations=12, sensitivity=False)
    assert res.values[0] <= 6.0e8 * (1 + 1e-12) and res.values[0] == pytest.approx(6.0e8, rel=1e-3)
    assert all(0.0 <= z <= 1.0 for _, _, zs in res.history for z in zs)
    assert res.report()["parameters"][0]["at bound"] == "upper"
    assert res.cost < res.cost0


def test_the_jacobian_is_the_same_in_worker_processes():
    from concurrent.futures import ProcessPoolExecutor
    problem = parse_targets(_spec())
    z = np.array([p.to_unit(p.initial) for p in problem.parameters])
    J1 = Objective(problem).jac(z)
    with ProcessPoolExecutor(max_workers=2) as pool:
        J2 = Objective(problem, pool).jac(z)
    assert np.array_equal(J1, J2)
    assert np.all(np.isfinite(J1)) and J1.shape == (2, 2)


def _bad(mutate):
    spec = copy.deepcopy(_spec())
    mutate(spec)
    with pytest.raises(ModelError) as exc:
        parse_targets(spec, "t.toml")
    return str(exc.value)


@pytest.mark.parametrize("mutate, words", [
    (lambda s: s["targets"][0].update(measure="growth"), ["measure = 'growth'", "radius_growth", "kx_fz"]),
    (lambda s: s["targets"][0].update(unit="mm"), ["unit = 'mm'", "mm/bar"]),
    (lambda s: s["targets"][1].pop("deflection"), ["#2 'Fz15'", "needs 'deflection'"]),
    (lambda s: s["targets"][1].update(deflection=15), ["deflection = 15", "SI", "0.010"]),
    (lambda s: s["targets"][0].update(loud=1), ["unknown keys ['loud']", "pressures"]),
    (lambda s: s["targets"][1].update(name="growth"), ["unique"]),
    (lambda s: [t.update(fit=False) for t in s["targets"]], ["fit = false", "at least one"]),
    (lambda s: s["targets"].append({"name": "m", "measure": "mode_frequency", "value": 70.0, "unit": "Hz",
                                    "mode": "windup"}), ["mode = 'windup'", "wind-up"]),
    (lambda s: s["parameters"].update({"materials.belt.E1": {"bounds": [1, 2]}}), ["no material 'belt'", "tread"]),
    (lambda s: s["parameters"].update({"regions.belt.E1": {"bounds": [1, 2]}}), ["no region matches 'belt'",
                                                                               "sidewall_left"]),
    (lambda s: s["parameters"].update({"tread_stiffness": {"bounds": [1, 2]}}),
     ["'tread_stiffness' is not a parameter", "contact.friction.tread_stiffness"]),
    (lambda s: s["parameters"].update({"contact.points_per_edge": {"bounds": [2, 6]}}), ["integer"]),
    (lambda s: s["parameters"]["materials.tread.E1"].update(bounds=[2.0e9, 1.0e8]), ["lower < upper"]),
    (lambda s: s["parameters"]["materials.tread.E1"].update(initial=5.0e9), ["outside bounds"]),
    (lambda s: s["parameters"]["materials.tread.E1"].update(bounds=[0.0, 1.0e9]), ["log-scale", "linear"]),
    (lambda s: s["parameters"].update({"materials.tread.E9": {"bounds": [1, 2]}}), ["no key 'E9'", "E1"]),
    (lambda s: s["identify"].update(mesh=[24]), ["mesh = [24]", "n_around"]),
    (lambda s: s["identify"].update(tyre="x"), ["unknown keys ['tyre']", "tire"]),
    (lambda s: s["identify"].update(rig={"press_steps": 2.5}), ["rig.press_steps = 2.5", "integer"]),
    (lambda s: s["identify"].update(settings={"dampin": 1.0}), ["settings", "dampin"]),
    (lambda s: s["identify"].update(tire="missing.toml"), ["missing.toml", "cannot read"]),
    (lambda s: s.pop("parameters"), ["no [parameters.NAME]"]),
])
def test_bad_targets_entries_are_named(mutate, words):
    msg = _bad(mutate)
    for w in words:
        assert w in msg, (w, msg)
    assert msg.startswith("t.toml")


def test_a_region_parameter_moves_those_regions_only():
    spec = _spec()
    spec["parameters"] = {"regions.tread.E1": {"bounds": [1.0e8, 2.0e9]},
                          "contact.friction.tread_stiffness": {"bounds": [3.0e7, 1.0e9]}}
    pr = parse_targets(spec)
    e1, kt = pr.parameters
    assert e1.initial == 150e6 and e1.log and kt.initial == 1.0e8 and kt.log and kt.unit == "N/m^3"
    data = pr.definition_at([7.0e8, 2.0e8])
    defn = parse_definition(data)
    by = {r.name: r.section.material.E1 for r in defn.regions}
    assert by["tread"] == 7.0e8 and by["shoulder_left"] == by["shoulder_right"] == 150e6
    assert pr.rig_settings([7.0e8, 2.0e8]).base.contact.friction.tread_stiffness == 2.0e8


def test_the_toml_writer_reads_back_the_layered_definition():
    text = resources.files("tire_core.data").joinpath("225_45R17_layered.toml").read_text()
    data = tomllib.loads(text)
    assert tomllib.loads(tomlw.dumps(data, "a header")) == data


def test_the_command_line_writes_the_fitted_tire_and_the_report(tmp_path):
    from tire_core.cli.identify import main
    (tmp_path / "tire.toml").write_text(resources.files("tire_core.data").joinpath("225_45R17_paper.toml").read_text())
    (tmp_path / "t.toml").write_text("""
[identify]
tire = "tire.toml"            # relative to this file
mesh = [24, 6]
settings = { damping = 1.0e-4 }

[parameters."materials.tread.E1"]
bounds = [1.0e8, 2.0e9]

[[targets]]
name = "growth"
measure = "radius_growth"
value = 3.0
unit = "mm/bar"
pressures = [1.0e5, 2.0e5, 3.0e5]

[[targets]]
name = "width growth"
measure = "width_growth"
value = 2.0
unit = "mm/bar"
pressures = [1.0e5, 2.0e5, 3.0e5]
fit = false
""")
    out = tmp_path / "out"
    assert main([str(tmp_path / "t.toml"), "--out", str(out), "--max-evaluations", "10", "--quiet"]) == 0
    rep = json.loads((out / "report.json").read_text())
    fitted = rep["parameters"][0]["fitted"]
    assert rep["targets"][0]["fitted"] == pytest.approx(3.0, rel=0.02)
    assert not rep["targets"][1]["fit"] and rep["targets"][1]["fitted"] > 0
    assert rep["cost fitted"] < 0.01 * rep["cost initial"]
    assert np.shape(rep["sensitivity"]["d target / d ln parameter [target unit]"]) == (2, 1)
    assert "| growth | mm/bar | yes |" in (out / "report.md").read_text()
    # the fitted TOML is a tire definition that loads and builds, with the fitted E1
    defn = load_definition(out / "fitted.toml")
    assert next(r for r in defn.regions if r.name == "tread").section.material.E1 == fitted
    assert tomllib.loads((out / "fitted.toml").read_text())["settings"] == {"damping": 1.0e-4}
    assert build_tire(defn, None, 24, 6).model.n_elements == 144
    # the problem reads the file the same way
    assert load_targets(tmp_path / "t.toml").definition_source == str(tmp_path / "tire.toml")


def test_python_m_tire_core_identify_names_a_bad_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[identify]\ntire = "paper"\nmesh = [24, 6]\n[parameters."materials.tread.E1"]\nbounds = [1e8, 2e9]\n'
                   '[[targets]]\nmeasure = "radius_growth"\nvalue = 2.0\nunit = "mm per bar"\n')
    out = subprocess.run([sys.executable, "-m", "tire_core.identify", str(bad)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2
    assert "unit = 'mm per bar' is not one of ['mm/bar', 'm/Pa']" in out.stderr


def test_write_gives_the_three_files(recovered, tmp_path):
    _, res = recovered
    paths = write(res, tmp_path)
    assert sorted(p.split("/")[-1] for p in paths.values()) == ["fitted.toml", "report.json", "report.md"]
    assert "kz" in (tmp_path / "report.md").read_text()


def test_a_failing_trial_point_is_rejected_not_fatal():
    # nu12 above about 2.5 makes the tread's compliance indefinite (MaterialError): the
    # forward difference from 2.0 fails and is taken backwards; a trial step there gets a
    # huge residual, which the trust region rejects
    spec = _spec()
    spec["identify"]["fd_step"] = 0.2
    spec["parameters"] = {"materials.tread.nu12": {"bounds": [0.1, 3.5], "initial": 2.0}}
    spec["targets"] = spec["targets"][:1]
    obj = Objective(parse_targets(spec))
    z = np.array([obj.p.parameters[0].to_unit(2.0)])
    obj.run([z], None)
    J = obj.jac(z)
    assert np.all(np.isfinite(J)) and len(obj.failed) == 1
    assert "materials.tread.nu12 = 2.68" in obj.failed[0] and "not positive definite" in obj.failed[0]
    from tire_core.identify.fit import FAILED_RESIDUAL
    assert obj.fun(z + 0.2)[0] == FAILED_RESIDUAL                     # cached: not evaluated again
    assert obj.count == 3


def test_the_bundled_example_targets_the_default_tire():
    # tire_core/data/targets_example.toml parses against the bundled default (the
    # calibrated 225/45 R17), holds targets out, and every parameter resolves on it
    from tire_core.tire import DEFAULT_TIRE
    path = resources.files("tire_core.data").joinpath("targets_example.toml")
    problem = load_targets(path)
    assert problem.definition_source == f"<bundled {DEFAULT_TIRE}>"
    assert problem.definition["tire"]["name"].startswith("225/45 R17, calibrated")
    assert problem.fit_targets and any(not t.fit for t in problem.targets)
    assert problem.mesh == (48, 10)
    own = problem.definition["settings"]
    for p in problem.parameters:
        # initial = "definition": the calibrated tire's own values, its [settings] for settings
        current = own[p.name] if p.kind == "setting" else problem.definition
        if p.kind == "definition":
            for key in p.slots[0]:
                current = current[key]
        assert p.initial == current, p.name
    parse_definition(problem.definition_at(problem.initial), problem.definition_source, problem.size)
    # the upper bounds build too, and reach the definition and the rig's settings
    upper = [p.upper for p in problem.parameters]
    data = problem.definition_at(upper)
    parse_definition(data, problem.definition_source, problem.size)
    rig = problem.rig_settings(upper)
    for p in problem.parameters:
        if p.kind == "definition":
            got = data
            for key in p.slots[0]:
                got = got[key]
        else:
            got = rig.changes[p.name]
        assert got == p.upper, p.name
