"""The one table of the FMU's variables (tire_core/interface.py): the FMU registers
exactly it, its defaults are tire_core's settings, the README lists every variable, and
the co-simulation's monolithic reference is made from the same parameter names."""
import re
from pathlib import Path

import pytest

from tire_core import interface
from tire_core.errors import ModelError
from tire_core.settings import COSIM_MESH, COSIM_SETTINGS, Settings

ROOT = Path(__file__).resolve().parents[1]


def test_the_fmu_registers_the_table_with_its_types_causalities_and_units(md):
    by = {v.name: v for v in md.modelVariables}
    assert list(by) == [v.name for v in interface.VARIABLES]
    for v in interface.VARIABLES:
        got = by[v.name]
        assert (got.type, got.causality) == (v.kind, v.causality), v.name
        assert got.description.endswith(f"[{v.unit}]"), (v.name, got.description)
        if v.causality in (interface.INPUT, interface.PARAMETER) and v.kind != interface.STRING:
            assert float(got.start) == pytest.approx(v.default, rel=0, abs=0), v.name


def test_setting_defaults_are_the_fmus_settings():
    """The FMU's parameter defaults are COSIM_SETTINGS: tire_core's defaults but for the
    contact points, the step and Newton's contraction (from the cleat study), and COSIM_MESH."""
    s = COSIM_SETTINGS
    assert s == Settings().with_(**{"contact.points_per_edge": 8, "solver.dt": 4e-4, "solver.contraction": 0.3})
    p = interface.defaults(interface.PARAMETER)
    assert p["friction"] == s.contact.friction.coefficient and p["solver.dt"] == s.solver.dt == 4e-4
    assert p["contact.points_per_edge"] == s.contact.points_per_edge == 8 and p["gravity"] == s.gravity
    assert (p["mesh.n_around"], p["mesh.n_across"]) == (COSIM_MESH.n_around, COSIM_MESH.n_across)
    for v in interface.VARIABLES:
        if v.setting:
            assert Settings.from_fmu({v.name: v.default}) == s, v.name


def test_the_readme_lists_every_variable():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text[text.index("| causality | variables |"):]
    table = table[:table.index("\n\n")]
    listed = set()
    for item in re.findall(r"`([a-z_0-9.]+(?:\{[a-z0-9,]+\})?[a-z_0-9.]*)`", table):
        m = re.match(r"(.*)\{(.*)\}(.*)", item)
        listed |= {f"{m[1]}{c}{m[3]}" for c in m[2].split(",")} if m else {item}
    missing = [v.name for v in interface.VARIABLES if v.name not in listed]
    assert not missing, f"the README's FMU table lacks {missing}"


def test_bad_parameters_are_refused_naming_them():
    with pytest.raises(ModelError, match="unknown tire parameter 'mesh.n_round'"):
        interface.check_parameters({"mesh.n_round": 32})
    with pytest.raises(ModelError, match=r"solver.dt = nan must be a finite number \[s\]"):
        interface.check_parameters({"solver.dt": float("nan")})
    with pytest.raises(ModelError, match="mesh.n_around = 32.5 must be an integer"):
        interface.check_parameters({"mesh.n_around": 32.5})
    with pytest.raises(ModelError, match="road.type = 'gravel' is not one of flat, cleat"):
        interface.road(interface.check_parameters({"road.type": "gravel"}))


def test_roads_of_fmu_parameters_are_tire_cores_roads(tmp_path):
    import numpy as np
    from tire_core.road import Ramp, profile
    p = interface.check_parameters({"road.type": "ramp", "road.height": 0.05, "road.x": 2.0, "road.length": 0.5})
    assert np.array_equal(interface.road(p).params, Ramp(0.05, x0=2.0, x1=2.5).params)
    f = tmp_path / "road.csv"
    x = np.linspace(0.0, 3.0, 31)
    np.savetxt(f, np.column_stack([x, 0.01 * np.sin(x)]), delimiter=",")
    p = interface.check_parameters({"road.type": "profile", "road.file": str(f), "road.z0": 0.1})
    assert np.array_equal(interface.road(p).grid, profile(f, 0.1).grid)
