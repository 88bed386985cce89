"""The tire: definition file, revolved mesh, inflation, and the paper's static experiments.

Reference data for the vertical stiffness: passenger-car tires of 15-18 inch at 2-2.5 bar
have vertical stiffnesses of about 150-350 N/mm (Pacejka, Tire and Vehicle Dynamics, 3rd
ed. 2012, ch. 9 and App. 3, e.g. about 210 N/mm for the 205/60 R15 reference tire at
2.2 bar); a low-profile 225/45 R17, with its short sidewall, sits in the upper part of
that range.
"""
import numpy as np
import pytest

from tire_core import ModelError
from tire_core.contact import Contact
from tire_core.experiments import DEFAULT_PENALTY, inflate, press
from tire_core.tire import TireSize, build_tire, load_definition, parse_definition


@pytest.fixture(scope="module")
def tire():
    return build_tire()


@pytest.fixture(scope="module")
def paper_tire():
    """The paper's Table 1 tire (bundled as "paper"), for the paper's own figures."""
    return build_tire("paper")


def test_size_string_gives_the_nominal_dimensions():
    s = TireSize.parse("225/45 R17")
    assert np.isclose(s.width, 0.225) and np.isclose(s.section_height, 0.10125)
    assert np.isclose(s.rim_radius, 17 * 0.0254 / 2) and np.isclose(s.outer_radius, 0.21590 + 0.10125)
    assert str(TireSize.parse("205/55ZR16")) == "205/55 R16"
    for bad in ("225-45 R17", "225/45 17", "22/45 R17", "225/45 R40"):
        with pytest.raises(ModelError, match="tire size"):
            TireSize.parse(bad)


def test_default_mesh(tire):
    m = tire.model
    assert m.n_elements == 96 * 20 and m.n_nodes == 96 * 21
    # outer radius of the outer surface equals the nominal one within 1 mm
    assert abs(tire.outer_radius - tire.definition.size.outer_radius) < 1e-3
    # mass of a 225/45 R17 passenger tire: 8.5-11 kg (manufacturers' catalogue range)
    assert 8.5 < tire.mass() < 11.0
    # every element has two parallel edges: its circumferential ones (paper section 4.3)
    P = m.X0[m.conn]
    e1 = P[:, 1] - P[:, 0]
    e3 = P[:, 2] - P[:, 3]
    cos = np.einsum("ec,ec->e", e1, e3) / np.linalg.norm(e1, axis=1) / np.linalg.norm(e3, axis=1)
    assert np.allclose(cos, 1.0, atol=1e-12)
    # directors point out of the cavity, about normal to the surface
    n = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.einsum("ec,ec->e", n, m.D0[m.conn].mean(axis=1)).min() > 0.95
    # beads: two rings at the rim radius plus the profile's offset, at the two sides
    yb = m.X0[tire.bead, 1]
    assert tire.bead.size == 2 * 96 and np.isclose(yb.min(), -yb.max())
    # the mesh is symmetric about the mid-plane y = 0
    assert np.allclose(np.sort(m.X0[:, 1]), np.sort(-m.X0[:, 1]), atol=1e-12)
    assert set(tire.kind) == {"tread", "shoulder", "sidewall"}


def test_other_size_scales_the_section():
    t = build_tire(size="205/55 R16", n_around=24, n_across=10)
    s = TireSize.parse("205/55 R16")
    assert abs(t.outer_radius - s.outer_radius) < 1e-3
    # the normalised section scales with the section width (up to the arc-length resampling)
    assert np.isclose(np.ptp(t.model.X0[:, 1]), np.ptp(build_tire(n_around=24, n_across=10).model.X0[:, 1]) * 205 / 225,
                      rtol=1e-2)


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["tire"].pop("size"), "'size'"),
    (lambda d: d["materials"]["tread"].pop("G13"), "'G13'"),
    (lambda d: d["materials"]["tread"].update(E1=-5.0), "E1"),
    (lambda d: d["materials"]["tread"].update(colour=1.0), "unknown keys"),
    (lambda d: d["regions"][0].update(kind="bead"), "kind"),
    (lambda d: d["regions"][1].update(material="steel"), "material = 'steel'"),
    (lambda d: d["regions"][2].update(thickness=0.0), "thickness"),
    (lambda d: d["regions"][2].update(points=[[0.0, 0.9]]), "points"),
    (lambda d: d["regions"][3].update(points=[[0.5, 0.5], [0.9, 0.7]]), "must repeat the last point"),
])
def test_malformed_definition_is_refused_naming_the_key(edit, key):
    import copy
    import tomllib
    from importlib import resources
    data = tomllib.loads(resources.files("tire_core.data").joinpath("225_45R17_paper.toml").read_text())
    data = copy.deepcopy(data)
    edit(data)
    with pytest.raises(ModelError, match=key):
        parse_definition(data, "test.toml")


def test_unreadable_or_invalid_toml_is_refused(tmp_path):
    with pytest.raises(ModelError, match="cannot read"):
        load_definition(tmp_path / "missing.toml")
    p = tmp_path / "bad.toml"
    p.write_text("[tire\nsize = 1")
    with pytest.raises(ModelError, match="not valid TOML"):
        load_definition(p)


@pytest.fixture(scope="module")
def inflated(tire):
    res = inflate(tire, 2.5e5)
    assert res.converged, res.message
    return res


def test_inflated_tire_clear_of_the_road_puts_no_net_load_on_the_rim(tire, inflated):
    """Closed-cavity argument (DESIGN.md): tire and rim close the cavity, the pressure on
    the rim band has no resultant, so the beads carry none either."""
    s = inflated.steps[-1]
    F, M = tire.rim_load(s.X, s.D, np.hstack([s.reactions, s.director_reactions]))
    scale = 2.5e5 * np.pi * tire.outer_radius ** 2        # pressure on the side of the cavity
    assert np.abs(F).max() < 1e-9 * scale, f"net rim force {F}"
    assert np.abs(M).max() < 1e-9 * scale * tire.outer_radius, f"net rim moment {M}"
    # but each bead ring carries a large axial pull: the test is not trivially zero
    left = tire.bead[: tire.n_around]
    assert abs(s.reactions[left, 1].sum()) > 1e-2 * scale
    # inflation grows the tire, by a fraction of a millimetre to a few: the steel belt of
    # the calibrated default holds it to 0.9 mm at 2.5 bar (issue 16's target: at most
    # 3 mm/bar, 7.5 mm here; real tires about 2 mm/bar, ../shared/data/real_tires.md)
    r0 = np.hypot(tire.model.X0[:, 0], tire.model.X0[:, 2]).max()
    r1 = np.hypot(s.X[:, 0], s.X[:, 2]).max()
    assert 0.0002 < r1 - r0 < 0.0075


@pytest.fixture(scope="module")
def flat_25(tire, inflated):
    res = press(tire, 2.5e5, "flat", 0.035, steps=7, inflated=inflated, keep_states=True)
    assert res.converged, res.message
    return res


def test_vertical_stiffness_in_the_range_of_real_tires(flat_25):
    """Secant stiffness at 25 mm (about the rated load, 6.0 kN for load index 91) at
    2.5 bar: in 150-350 N/mm (module docstring)."""
    k = flat_25.stiffness(at=0.025)
    assert 150e3 < k < 350e3, f"vertical stiffness {k / 1e3:.0f} N/mm"
    # the rim force is the contact force (static equilibrium, no other load on the tire
    # besides the pressure, whose resultant on the closed cavity vanishes)
    assert np.allclose(flat_25.force[:, 2], flat_25.contact_force, rtol=1e-6)
    assert np.abs(flat_25.force[:, :2]).max() < 1e-6 * flat_25.force[-1, 2]
    # progressive, as measured curves are: the tangent stiffness grows with deflection
    kt = np.diff(flat_25.force[:, 2]) / np.diff(flat_25.deflection)
    assert kt[-1] > kt[1]


def test_default_penalty_keeps_penetration_below_a_millimetre_at_rated_load(flat_25):
    Fz = flat_25.force[:, 2]
    k = np.searchsorted(Fz, 6.0e3)      # first step at or above the rated load 6.0 kN
    assert flat_25.penetration[k] < 1e-3, f"penetration {flat_25.penetration[k] * 1e3:.2f} mm at {Fz[k]:.0f} N"


def test_stiffness_rises_with_pressure(tire, inflated):
    ks = []
    for p in (1.5e5, 2.5e5, 3.5e5):
        # at 2.5 bar the module's inflation (the one press() would compute) is reused
        r = press(tire, p, "flat", 0.015, steps=3, inflated=inflated if p == 2.5e5 else None)
        assert r.converged, r.message
        ks.append(r.stiffness())
    assert ks[0] < ks[1] < ks[2], f"stiffness {np.round(np.array(ks) / 1e3)} N/mm at 1.5/2.5/3.5 bar"


def _patch_centre_in_contact(tire, res):
    c = Contact(tire.model, res.road, DEFAULT_PENALTY, elements=tire.contact_elements, points=4)
    st = res.states[-1]
    pts = c.patch(st.X, st.D)
    centre = np.hypot(pts[:, 0], pts[:, 1]) < 0.02
    on = pts[:, 2] > 0
    return on[centre].mean(), on.sum()


def test_uninflated_tire_lifts_off_in_the_middle_of_the_patch(paper_tire):
    """Paper Fig. 2, on the paper's tire: at 35 mm, 0 bar gives a ring of contact around
    an empty centre (the tread buckles), 2 bar a full patch."""
    tire = paper_tire
    r0 = press(tire, 0.0, "flat", 0.035, steps=7, keep_states=True)
    r2 = press(tire, 2.0e5, "flat", 0.035, steps=7, keep_states=True)
    assert r0.converged and r2.converged
    frac0, n0 = _patch_centre_in_contact(tire, r0)
    frac2, n2 = _patch_centre_in_contact(tire, r2)
    assert frac0 == 0.0, f"0 bar: {frac0:.0%} of the patch centre touches"
    assert frac2 > 0.4, f"2 bar: only {frac2:.0%} of the patch centre touches"
    assert n2 > 2 * n0
    assert r2.force[-1, 2] > 2 * r0.force[-1, 2]


def test_in_element_contact_points_let_a_coarse_mesh_feel_the_cleat():
    """The 10 x 20 mm cleat placed between two node columns of a coarse mesh (64 x 16,
    31 mm elements around; the paper's tire): with contact at the nodes only (the paper's rule) the tire
    does not feel the cleat until the tread reaches the ground; with 4 x 4 points per
    element the curve comes within 10 % of the curve on the mesh refined by two in each
    direction (128 x 32).  Fz compared at 5, 10, ..., 35 mm."""
    from tire_core.experiments import lowest_point
    from tire_core.road import Cleat
    d_eval = np.arange(5, 36, 5) * 1e-3

    inflated = {}           # (n_around, n_across) -> (tire, inflation): the 64 x 16 one serves twice

    def curve(na, nc, pts):
        if (na, nc) not in inflated:
            t = build_tire("paper", n_around=na, n_across=nc)
            inflated[na, nc] = t, inflate(t, 2.5e5)
        t, inf = inflated[na, nc]
        low = lowest_point(t, inf.state)
        half_element = np.pi * 0.317 / 64
        road = Cleat(0.010, 0.020, x=low[0] + half_element, z0=low[2] - 0.010)
        r = press(t, 2.5e5, road, 0.035, steps=7, contact_points=pts, inflated=inf)
        assert r.converged, r.message
        return np.interp(d_eval, r.deflection, r.force[:, 2])

    fine = curve(128, 32, 4)
    coarse = curve(64, 16, 4)
    nodal = curve(64, 16, 2)
    dev = np.abs(coarse - fine) / fine
    assert dev.max() < 0.10, f"coarse mesh with in-element points off by {np.round(dev * 100, 1)} %"
    assert nodal[0] < 0.05 * fine[0], "nodal contact should miss the cleat between the nodes"
    assert np.abs(nodal - fine).max() > 2 * np.abs(coarse - fine).max()


def test_the_calibrated_layered_tire_builds_weighs_and_holds_its_belt():
    """tire_core/data/225_45R17.toml, the default (issue 16, candidate F3; bench/calibration_log.md):
    it loads and builds; its mass lies between the 7.7 kg of the MF-Swift belt (rigid
    ring) of the smaller 205/60 R15 (real_tires.md) and 10.5 kg; and its steel belt
    holds the radius growth within issue 16's 3 mm/bar target (the bundled
    single-material tire grows 4.5 mm/bar), here on a coarse mesh at 1, 2 and 3 bar."""
    from importlib import resources
    from tire_core.mass import MassMatrix
    from tire_core.rig import Rig, radius
    from tire_core.tire import build_tire, load_definition
    path = resources.files("tire_core.data").joinpath("225_45R17.toml")
    tire = build_tire(load_definition(path), n_around=32, n_across=8)
    mass = float(MassMatrix(tire.model).M_phi.sum())
    assert 7.7 < mass < 10.5, mass
    r = radius(Rig(str(path), (32, 8)), pressures=(1e5, 2e5, 3e5))
    assert 0.0 < r.growth * 1e8 < 3.0, r.growth * 1e8
    # it carries the settings it is calibrated with (the log's F3), and the rig runs on them
    assert tire.settings == {"contact.friction.tread_stiffness": 2.0e8, "viscoelastic.loss_factor": 0.18,
                             "viscoelastic.band_low": 3.0, "damping": 0.0}
    base = Rig(tire).config.base
    assert base.contact.friction.tread_stiffness == 2.0e8 and base.viscoelastic.loss_factor == 0.18
    assert base.viscoelastic.band_low == 3.0 and base.damping == 0.0


def test_a_mesh_coarser_than_the_regions_is_laid_out_evenly_and_names_the_regions_left_out():
    """The calibrated tire has 7 regions across (beads, sidewalls, shoulders, tread).
    With fewer elements across, the mesh is even in arc length and each element takes
    the region at its middle: the narrow bead/apex regions (18 mm) get no element at
    6 across, and the warning names them; the layout stays symmetric, the tread keeps
    its contact elements, and 7 across resolve every region again without a warning."""
    import warnings
    from importlib import resources
    from tire_core.tire import CoarseMeshWarning
    path = resources.files("tire_core.data").joinpath("225_45R17.toml")
    d = load_definition(path)
    with pytest.warns(CoarseMeshWarning, match=r"'bead_left', 'bead_right'.*n_across >= 7"):
        tire = build_tire(d, n_around=16, n_across=6)
    names = [d.regions[k].name for k in tire.region[::16]]
    assert names == ["sidewall_left", "shoulder_left", "tread", "tread", "shoulder_right", "sidewall_right"]
    y = tire.profile[:, 0]
    assert np.abs(y + y[::-1]).max() < 1e-9
    # equal arcs: their chords differ only by the curvature (the shoulder's arc is the
    # most curved, and its chord the shortest)
    seg = np.linalg.norm(np.diff(tire.profile, axis=0), axis=1)
    assert seg.max() / seg.min() < 1.15
    assert len(tire.contact_elements) == 16 * 4
    with warnings.catch_warnings():
        warnings.simplefilter("error", CoarseMeshWarning)
        fine = build_tire(d, n_around=16, n_across=7)
    assert sorted(set(fine.region.tolist())) == list(range(7))
    with pytest.raises(ModelError, match="n_across = 1 must be >= 2"):
        build_tire(d, n_around=16, n_across=1)
