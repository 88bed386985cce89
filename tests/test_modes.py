"""Natural modes (tire_core.modes, tire_core.rig.modal): the eigensolver against closed
forms, and the clamped-rim tire's modes and their classification."""
import numpy as np
import pytest

from tire_core import Isotropic, Section, ShellModel
from tire_core.constraints import Constraints
from tire_core.meshes import rectangle
from tire_core.modes import natural_modes
from tire_core.newton import State

# a steel strip 1 m x 0.1 m x 10 mm, nu = 0 (so the plate's E/(1 - nu^2) is the beam's E)
L, B, H, E, RHO = 1.0, 0.1, 0.01, 2.1e11, 7800.0
EI_RHOA = E * B * H ** 3 / 12 / (RHO * B * H)


def _strip(nx=20, ny=2):
    nodes, quads = rectangle(L, B, nx, ny)
    return nodes, ShellModel(nodes, quads, Section(H, Isotropic(E, 0.0, RHO)))


def _beam(beta_l):
    """Euler-Bernoulli bending frequency (beta L)^2 / (2 pi) sqrt(EI / (rho A L^4)) [Hz]
    (Blevins, Formulas for natural frequency and mode shape, 1979, Table 8-1)."""
    return beta_l ** 2 / (2 * np.pi) * np.sqrt(EI_RHOA / L ** 4)


def test_cantilever_strip_bending_frequencies_match_euler_bernoulli():
    nodes, m = _strip()
    root = np.flatnonzero(np.isclose(nodes[:, 0], 0.0))
    md = natural_modes(m, State.reference(m), Constraints(m.n_nodes).fix(root, "xyz").clamp_director(root), n_modes=4)
    assert md.frequency.min() > 0                               # clamped: no rigid-body mode
    bending = md.frequency[[0, 1]]                              # out-of-plane, lowest two
    # beta L of a clamped-free beam: 1.87510, 4.69409 (Blevins Table 8-1)
    ref = np.array([_beam(1.87510407), _beam(4.69409113)])
    assert np.allclose(bending, ref, rtol=0.02), (bending, ref)
    # the mode shape is mass-normalised and moves the tip out of plane
    tip = np.flatnonzero(np.isclose(nodes[:, 0], L))
    assert np.abs(md.translation[0][tip, 2]).min() > 10 * np.abs(md.translation[0][tip, :2]).max()


def test_free_strip_has_six_rigid_body_modes_then_free_free_bending():
    _, m = _strip()
    md = natural_modes(m, State.reference(m), Constraints(m.n_nodes), n_modes=8)
    assert np.sum(md.frequency == 0) == 6, md.frequency       # 3 translations + 3 rotations
    assert md.frequency[6] > 0
    # free-free beam: beta L = 4.73004 (Blevins Table 8-1)
    assert md.frequency[6] == pytest.approx(_beam(4.73004074), rel=0.02)


@pytest.fixture(scope="module")
def tire_modes():
    from tire_core.rig import Rig, modes
    rig = Rig("paper", (24, 6))
    return modes(rig, pressure=2.5e5, n_modes=16), modes(rig, pressure=1.5e5, n_modes=8)


def test_clamped_tire_has_no_zero_modes_and_the_rigid_ring_families(tire_modes):
    md, _ = tire_modes
    assert md.zero_modes == 0 and md.modes[0].frequency > 10.0
    assert md.asymmetry < 1e-8                    # the closed cavity's pressure is conservative: K symmetric
    labels = [m.label for m in md.modes]
    for fam in ("lateral", "yaw/camber", "wind-up", "in-plane translation"):
        assert fam in md.first, labels
    # the order of MF-Swift's rigid-ring frequencies for a real tire (real_tires.md):
    # lateral < yaw/camber < wind-up, in-plane translation; each a rigid motion of the ring
    f = md.first
    assert f["lateral"] < f["yaw/camber"] < f["wind-up"]
    assert f["lateral"] < f["in-plane translation"]
    for m in md.modes:
        if m.label in ("lateral", "wind-up", "in-plane translation", "yaw/camber"):
            assert m.rigid > 0.9, (m.label, m.rigid)
    # axisymmetric tire: the n = 1 families come in equal pairs
    yaw = [m.frequency for m in md.modes if m.label == "yaw/camber"]
    assert len(yaw) == 2 and yaw[0] == pytest.approx(yaw[1], rel=1e-6)
    assert any(m.label.startswith("in-plane ring n=2") for m in md.modes)


def test_inflation_stiffens_the_modes(tire_modes):
    # the membrane pre-stress of the pressure raises the frequencies (the tensioned ring):
    # each family's, the lateral one (the sidewall's meridional tension) by more than 3 %
    # from 1.5 to 2.5 bar; the wind-up (sidewall shear, here isotropic rubber) least, 1.8 %
    hi, lo = tire_modes
    for fam in ("lateral", "yaw/camber", "wind-up", "in-plane translation"):
        assert hi.first[fam] > lo.first[fam], (fam, hi.first[fam], lo.first[fam])
    assert hi.first["lateral"] > 1.03 * lo.first["lateral"]
