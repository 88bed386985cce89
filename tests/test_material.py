"""Materials: plane-stress condensation, the convected transformation, and refusal of
non-physical parameters."""
import numpy as np
import pytest

from tire_core import Isotropic, MaterialError, ModelError, Orthotropic, Section
from tire_core.material import convected_stiffness, fibre_frame

# paper Table 1 (N1 circumferential, N2 lateral)
TREAD = dict(E1=150e6, E2=10e6, E3=30e6, nu12=0.1, nu13=0.4, nu23=0.4, G12=36.36e6, G13=32.14e6, G23=7.14e6)
SIDEWALL = dict(E1=17e6, E2=19e6, E3=17e6, nu12=0.2, nu13=0.4, nu23=0.4, G12=7.5e6, G13=6.07e6, G23=6.43e6)


@pytest.mark.parametrize("p", [TREAD, SIDEWALL], ids=["tread", "sidewall"])
def test_condensation_equals_reduced_stiffness(p):
    """Eq. (6) applied to the 3D orthotropic stiffness gives the classical reduced
    stiffness Q11 = E1/(1 - nu12 nu21), Q12 = nu12 E2/(1 - nu12 nu21), Q66 = G12
    (Jones, Mechanics of Composite Materials, 2nd ed. 1999, eq. 2.61)."""
    m = Orthotropic(**p)
    Q, Gs = m.plane_stress()
    nu21 = p["nu12"] * p["E2"] / p["E1"]
    den = 1 - p["nu12"] * nu21
    expect = np.array([[p["E1"] / den, p["nu12"] * p["E2"] / den, 0],
                       [p["nu12"] * p["E2"] / den, p["E2"] / den, 0],
                       [0, 0, p["G12"]]])
    assert np.allclose(Q, expect, rtol=1e-12, atol=1e-6)
    assert np.allclose(Gs, [p["G13"], p["G23"]], rtol=1e-12)


@pytest.mark.parametrize("p", [TREAD, SIDEWALL, dict(E1=6e6, E2=6e6, E3=6e6, nu12=0.49, nu13=0.49, nu23=0.49,
                                                     G12=2.0134e6, G13=2.0134e6, G23=2.0134e6)],
                         ids=["tread", "sidewall", "rubber"])
def test_the_stiffnesses_are_symmetric_bit_for_bit(p):
    """The 3D stiffness and the condensed Q are exactly symmetric, whatever LAPACK's
    inverse of the compliance does with the last bit on this CPU (a laminate of one
    centred layer is then A = Q h bit for bit)."""
    m = Orthotropic(**p)
    C = m.stiffness3d()
    Q, _ = m.plane_stress()
    assert np.array_equal(C, C.T) and np.array_equal(Q, Q.T)
    assert np.allclose(C @ m.compliance(), np.eye(6), rtol=0, atol=1e-12)


def test_isotropic_condensation_is_plane_stress_hooke():
    """Isotropic: Q = E/(1-nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0, (1-nu)/2]]."""
    E, nu = 2.1e11, 0.3
    Q, Gs = Isotropic(E, nu).plane_stress()
    expect = E / (1 - nu ** 2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    assert np.allclose(Q, expect, rtol=1e-12)
    assert np.allclose(Gs, E / (2 * (1 + nu)))


def test_convected_stiffness_of_isotropic_material_is_frame_independent():
    """On a skewed, stretched basis the isotropic convected stiffness is
    C^{abcd} = lam A^ab A^cd + mu (A^ac A^bd + A^ad A^bc), lam = E nu/(1-nu^2), for any angle."""
    E, nu = 1e7, 0.25
    Q, Gs = Isotropic(E, nu).plane_stress()
    A1 = np.array([2.0, 0.0, 0.0])
    A2 = np.array([0.7, 1.3, 0.0])
    Am = np.array([[A1 @ A1, A1 @ A2], [A1 @ A2, A2 @ A2]])
    Ai = np.linalg.inv(Am)
    lam, mu = E * nu / (1 - nu ** 2), E / (2 * (1 + nu))
    C = lambda a, b, c, d: lam * Ai[a, b] * Ai[c, d] + mu * (Ai[a, c] * Ai[b, d] + Ai[a, d] * Ai[b, c])
    v = [(0, 0), (1, 1), (0, 1)]
    expect = np.array([[C(*i, *j) for j in v] for i in v])
    for ang in (0.0, 0.4, 2.0):
        B = fibre_frame(A1[None], A2[None], np.array([ang]))
        Dm, Ds = convected_stiffness(Q[None], Gs[None], B)
        assert np.allclose(Dm[0], expect, rtol=1e-12)
        assert np.allclose(Ds[0], Gs[0] * Ai, rtol=1e-12)


def test_fibre_angle_turns_the_stiff_direction():
    """With N1 at angle aleph from G1 on an orthonormal basis, the stiffness along
    (cos a, sin a) is Q11 = E1/(1 - nu12 nu21)."""
    Q, Gs = Orthotropic(**TREAD).plane_stress()
    A1, A2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    for ang in (0.0, 0.5, np.pi / 2):
        B = fibre_frame(A1[None], A2[None], np.array([ang]))
        Dm, _ = convected_stiffness(Q[None], Gs[None], B)
        c, s = np.cos(ang), np.sin(ang)
        e = np.array([c * c, s * s, 2 * c * s])     # Voigt strain of a unit stretch along N1
        assert np.isclose(e @ Dm[0] @ e, Q[0, 0], rtol=1e-12)


@pytest.mark.parametrize("bad, key", [
    (dict(TREAD, E1=-1.0), "E1"),
    (dict(TREAD, G23=0.0), "G23"),
    (dict(TREAD, E2=float("nan")), "E2"),
    (dict(TREAD, nu23=0.9), "positive definite"),      # nu23^2 > E2/E3
    (dict(SIDEWALL, nu12=1.2), "positive definite"),
])
def test_non_physical_orthotropic_parameters_are_refused(bad, key):
    with pytest.raises(MaterialError, match=key):
        Orthotropic(**bad)


@pytest.mark.parametrize("E, nu, key", [(1e9, 0.5, "nu"), (1e9, -1.0, "nu"), (0.0, 0.3, "E")])
def test_non_physical_isotropic_parameters_are_refused(E, nu, key):
    with pytest.raises(MaterialError, match=key):
        Isotropic(E, nu)


def test_message_names_the_offending_values():
    with pytest.raises(MaterialError) as exc:
        Orthotropic(**dict(TREAD, nu23=0.9))
    assert "nu23=0.9" in str(exc.value) and "E=(1.5e+08, 1e+07, 3e+07)" in str(exc.value)


@pytest.mark.parametrize("kw, key", [(dict(thickness=-0.01), "thickness"), (dict(shear_factor=0.0), "shear_factor")])
def test_bad_section_is_refused(kw, key):
    args = dict(thickness=0.01, material=Isotropic(1e9, 0.3))
    args.update(kw)
    with pytest.raises(ModelError, match=key):
        Section(**args)
