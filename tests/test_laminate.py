"""Laminated (cord-rubber) sections: ply rules, classical lamination theory, and the shell
with membrane-bending coupling (issue 16, point 3).

Reference values: closed forms of classical lamination theory (Jones, Mechanics of
Composite Materials, 2nd ed. 1999, ch. 2 and 4; Reddy, Mechanics of Laminated Composite
Plates and Shells, 2nd ed. 2004, ch. 3), the Halpin-Tsai equations (Halpin & Kardos,
Polymer Eng. Sci. 16, 1976), and identities of the formulation (the tangent is the
derivative of the force; the midpoint rule conserves energy).
"""
import numpy as np
import pytest

from conftest import fd_static_tangent, random_state
from tire_core import Isotropic, MaterialError, ModelError, Orthotropic, Section, ShellModel
from tire_core.constraints import Constraints
from tire_core.dynamics import DynamicState, MidpointIntegrator, simulate
from tire_core.element import element_force_tangent
from tire_core.laminate import (CordRubber, Laminate, Layer, halpin_tsai, rotate_plane_stress)
from tire_core.loads import Loads
from tire_core.meshes import rectangle
from tire_core.static import NewtonSolver, require_converged, solve_static

TREAD = Orthotropic(150e6, 10e6, 30e6, 0.1, 0.4, 0.4, 36.36e6, 32.14e6, 7.14e6, density=1250.0)  # paper Table 1
RUBBER = Isotropic(6e6, 0.45, density=1150.0)          # a generic tread compound (order of magnitude)
#: steel cord in rubber: cord 1.6e11 Pa (effective modulus of a twisted steel cord, the
#: order of Clark 1981), 0.8 mm cords at 1.2 mm spacing
STEEL = CordRubber(1.6e11, 0.3, 7800.0, 6e6, 0.45, 1150.0, 0.8e-3, 1.2e-3)


def _Q_closed_form(E1, E2, nu12, G12):
    """Reduced plane-stress stiffness, Jones (1999) eq. 2.61."""
    nu21 = nu12 * E2 / E1
    den = 1.0 - nu12 * nu21
    return np.array([[E1 / den, nu12 * E2 / den, 0.0], [nu12 * E2 / den, E2 / den, 0.0], [0.0, 0.0, G12]])


def test_single_centred_isotropic_layer_is_the_smeared_section():
    """A = Q h, B = 0, D = Q h^3/12 bit for bit, and the shell's section stiffness is that of
    Section(h, material) (paper eq. 8) to round-off."""
    h = 0.012
    lam = Laminate([Layer(RUBBER, 0.0, h, 0.0)])
    Q, Gs = RUBBER.plane_stress()
    A, B, D, H = lam.abd()
    assert np.array_equal(A, Q * h)
    assert np.array_equal(B, np.zeros((3, 3)))
    assert np.array_equal(D, Q * (h ** 3 / 12.0))
    assert np.allclose(H, 5.0 / 6.0 * h * np.diag(Gs), rtol=1e-15, atol=0)
    X, conn = rectangle(0.3, 0.2, 3, 2)
    X[:, :2] += 0.01 * np.sin(9 * X[:, :2])
    smeared = ShellModel(X, conn, Section(h, RUBBER), fibre_angle=0.4)
    layered = ShellModel(X, conn, lam, fibre_angle=0.4)
    assert np.allclose(layered.Dw, smeared.Dw, rtol=0, atol=1e-14 * np.abs(smeared.Dw).max())
    assert not layered.coupled and not smeared.coupled
    assert layered.thickness[0] == h and np.isclose(layered.density[0], RUBBER.density)


def test_plane_stress_ply_matches_the_reduced_stiffness():
    """Orthotropic.plane_stress (3D condensation, eq. 6) = Jones eq. 2.61."""
    Q, _ = TREAD.plane_stress()
    assert np.allclose(Q, _Q_closed_form(150e6, 10e6, 0.1, 36.36e6), rtol=1e-12, atol=0)


def test_rotation_by_90_degrees_swaps_the_axes_and_30_degrees_is_the_textbook_formula():
    Q, _ = TREAD.plane_stress()
    Q90 = rotate_plane_stress(Q, np.pi / 2)
    swap = np.array([[Q[1, 1], Q[0, 1], 0.0], [Q[0, 1], Q[0, 0], 0.0], [0.0, 0.0, Q[2, 2]]])
    assert np.allclose(Q90, swap, rtol=0, atol=1e-12 * Q.max())
    # Jones (1999) eq. 2.85
    t = np.deg2rad(30.0)
    c, s = np.cos(t), np.sin(t)
    Q11, Q12, Q22, Q66 = Q[0, 0], Q[0, 1], Q[1, 1], Q[2, 2]
    Qb = rotate_plane_stress(Q, t)
    ref = {(0, 0): Q11 * c ** 4 + 2 * (Q12 + 2 * Q66) * s ** 2 * c ** 2 + Q22 * s ** 4,
           (0, 1): (Q11 + Q22 - 4 * Q66) * s ** 2 * c ** 2 + Q12 * (s ** 4 + c ** 4),
           (1, 1): Q11 * s ** 4 + 2 * (Q12 + 2 * Q66) * s ** 2 * c ** 2 + Q22 * c ** 4,
           (0, 2): (Q11 - Q12 - 2 * Q66) * s * c ** 3 + (Q12 - Q22 + 2 * Q66) * s ** 3 * c,
           (1, 2): (Q11 - Q12 - 2 * Q66) * s ** 3 * c + (Q12 - Q22 + 2 * Q66) * s * c ** 3,
           (2, 2): (Q11 + Q22 - 2 * Q12 - 2 * Q66) * s ** 2 * c ** 2 + Q66 * (s ** 4 + c ** 4)}
    for (i, j), v in ref.items():
        assert np.isclose(Qb[i, j], v, rtol=1e-12), (i, j)
        assert Qb[j, i] == Qb[i, j]


def test_symmetric_laminate_has_no_coupling():
    """[+22/-22/90/-22/+22] about the reference surface: B = 0 (Jones 1999, section 4.3)."""
    t = 1e-3
    ang = np.deg2rad([22.0, -22.0, 90.0, -22.0, 22.0])
    lam = Laminate([Layer(STEEL, a, t, z) for a, z in zip(ang, t * np.arange(-2.0, 3.0))])
    A, B, D, _ = lam.abd()
    assert np.abs(B).max() <= 1e-15 * np.abs(A).max() * t
    assert np.abs(D).max() > 0.0


def test_unsymmetric_cross_ply_coupling_is_the_closed_form():
    """[0/90], each ply t thick, the 0 ply below (z = -t/2), the 90 ply above (z = +t/2):
    B = sum Qbar_k t_k z_k = (t^2/2) (Qbar_90 - Qbar_0), i.e.
    B11 = -B22 = (t^2 / 2) (Q22 - Q11), B12 = B66 = B16 = B26 = 0 (Jones 1999 eq. 4.61 for
    the antisymmetric cross-ply with two layers); A = t (Q0 + Q90), D = (2 t^3 / 3) (Q0 + Q90) / 2."""
    t = 2e-3
    lam = Laminate([Layer(TREAD, 0.0, t, -t / 2), Layer(TREAD, np.pi / 2, t, t / 2)])
    Q = _Q_closed_form(150e6, 10e6, 0.1, 36.36e6)
    A, B, D, _ = lam.abd()
    b = 0.5 * t ** 2 * (Q[1, 1] - Q[0, 0])
    assert np.isclose(B[0, 0], b, rtol=1e-12) and np.isclose(B[1, 1], -b, rtol=1e-12)
    assert np.abs(B - np.diag([b, -b, 0.0])).max() < 1e-12 * abs(b)
    assert np.isclose(A[0, 0], t * (Q[0, 0] + Q[1, 1]), rtol=1e-12)
    assert np.isclose(D[0, 0], (2 * t) ** 3 / 12 * 0.5 * (Q[0, 0] + Q[1, 1]), rtol=1e-12)
    assert np.isclose(lam.thickness, 2 * t) and np.isclose(lam.density, TREAD.density)


def test_balanced_angle_pair_has_no_membrane_shear_coupling():
    """A [+theta/-theta] pair: A16 = A26 = 0 (balanced), but as it is not symmetric B16, B26 != 0."""
    t = 1e-3
    th = np.deg2rad(22.0)
    lam = Laminate([Layer(STEEL, th, t, -t / 2), Layer(STEEL, -th, t, t / 2)])
    A, B, D, H = lam.abd()
    assert abs(A[0, 2]) < 1e-14 * A[0, 0] and abs(A[1, 2]) < 1e-14 * A[0, 0]
    assert abs(H[0, 1]) < 1e-14 * H[0, 0]
    assert abs(B[0, 2]) > 1e-3 * A[0, 0] * t and abs(B[1, 2]) > 1e-6 * A[0, 0] * t
    assert np.abs(B[:2, :2]).max() < 1e-14 * A[0, 0] * t


def test_halpin_tsai_limits_and_bounds():
    """V_f = 0 gives the rubber, V_f = 1 the cord (for every xi); in between, the estimate
    lies between the Reuss (series) and the Voigt (parallel) bounds, E1 is on the Voigt one."""
    Ef, Em = 1.6e11, 6e6
    for xi in (1.0, 2.0, np.inf):
        assert halpin_tsai(Ef, Em, 0.0, xi) == Em
        assert np.isclose(halpin_tsai(Ef, Em, 1.0, xi), Ef, rtol=1e-12)
    for Vf in (0.1, 0.3, 0.6):
        voigt = Ef * Vf + Em * (1 - Vf)
        reuss = 1.0 / (Vf / Ef + (1 - Vf) / Em)
        assert halpin_tsai(Ef, Em, Vf, np.inf) == voigt
        assert reuss < halpin_tsai(Ef, Em, Vf, 2.0) < voigt
    # the ply: V_f = pi d^2 / (4 s t)
    t = 1.0e-3
    Vf = np.pi * 0.8e-3 ** 2 / (4 * 1.2e-3 * t)
    assert np.isclose(STEEL.volume_fraction(t), Vf, rtol=1e-15)
    c = STEEL.engineering(t)
    assert np.isclose(c["E1"], 1.6e11 * Vf + 6e6 * (1 - Vf), rtol=1e-15)
    assert np.isclose(c["nu12"], 0.3 * Vf + 0.45 * (1 - Vf), rtol=1e-15)
    assert np.isclose(c["density"], 7800 * Vf + 1150 * (1 - Vf), rtol=1e-15)
    assert 6e6 < c["E2"] < 1e8 and c["G12"] < c["E2"]      # rubber-dominated across the cords


def test_bad_plies_and_layers_are_refused():
    with pytest.raises(MaterialError, match="overlap"):
        CordRubber(1.6e11, 0.3, 7800.0, 6e6, 0.45, 1150.0, 1.2e-3, 1.0e-3)
    with pytest.raises(MaterialError, match="less than the cord diameter"):
        STEEL.lamina(0.5e-3)
    with pytest.raises(MaterialError, match="rubber_nu"):
        CordRubber(1.6e11, 0.3, 7800.0, 6e6, 0.5, 1150.0, 0.8e-3, 1.2e-3)
    with pytest.raises(ModelError, match="overlap"):
        Laminate([Layer(RUBBER, 0.0, 2e-3, 0.0), Layer(RUBBER, 0.0, 2e-3, 1.5e-3)])
    with pytest.raises(ModelError, match="thickness"):
        Layer(RUBBER, 0.0, -1e-3, 0.0)
    with pytest.raises(MaterialError, match="less than the cord diameter"):
        Laminate([Layer(STEEL, 0.0, 0.5e-3, 0.0)])


# -- the shell with a coupled section ---------------------------------------------------------

CROSS = Laminate([Layer(TREAD, 0.0, 2e-3, -1e-3), Layer(TREAD, np.pi / 2, 2e-3, 1e-3)])
BELT = Laminate([Layer(RUBBER, 0.0, 1.5e-3, -2.25e-3), Layer(STEEL, np.deg2rad(22.0), 1e-3, -1e-3),
                 Layer(STEEL, np.deg2rad(-22.0), 1e-3, 0.0), Layer(RUBBER, 0.0, 2.5e-3, 1.75e-3)])


def test_in_plane_pull_of_a_free_unsymmetric_plate_curves_it_as_the_closed_form():
    """A free [0/90] plate pulled along x by N (per width) at its two ends: homogeneous
    membrane strain and curvature, ``[E; k] = [[A, B], [B, D]]^-1 [N, 0, 0, 0, 0, 0]``, i.e.
    ``k = -(D - B A^-1 B)^-1 B A^-1 N``, ``E = A^-1 (N - B k)`` (Jones 1999, eq. 4.21 and
    section 4.5).  The deflection w of the shell is ``-1/2 (k11 x^2 + k22 y^2)`` about
    the centre (k = a.d_,b, so k11 = -w_xx for a director along +z).  For the [0/90]
    plate B11 = -B22 and k22 is ~0.  The closed form is linear: the shell's curvature
    differs from it by about the beam-column moment N w of the bow w ~ k L^2 / 8, a
    fraction N L^2 / (8 (D - B A^-1 B)11) (5 % at N = 2 N/m, 0.05 % at the N below)."""
    L, b, nx, ny = 0.2, 0.1, 8, 4
    X, conn = rectangle(L, b, nx, ny)
    model = ShellModel(X, conn, CROSS)
    assert model.coupled
    N = 0.02                                        # [N/m], small: the linear regime
    c = 4 + (nx + 1) * 2                            # centre node
    xa = np.flatnonzero(np.isclose(X[:, 1], b / 2))
    cons = Constraints(model.n_nodes).fix([c]).clamp_director([c]).fix(xa, "y")
    left, right = np.flatnonzero(np.isclose(X[:, 0], 0.0)), np.flatnonzero(np.isclose(X[:, 0], L))
    wts = np.full(ny + 1, b / ny)
    wts[[0, -1]] *= 0.5
    loads = Loads(model)
    for nodes, sgn in ((left, -1.0), (right, 1.0)):
        for n, w in zip(nodes[np.argsort(X[nodes, 1])], wts):
            loads.nodal_force([n], [sgn * N * w, 0.0, 0.0])
    st = require_converged(solve_static(model, loads, cons, steps=1, rtol=1e-10)).state
    ek = CROSS.plate_compliance() @ np.array([N, 0, 0, 0, 0, 0])
    A, B, D, _ = CROSS.abd()
    k_ref = -np.linalg.solve(D - B @ np.linalg.solve(A, B), B @ np.linalg.solve(A, [N, 0, 0]))
    assert np.allclose(ek[3:], k_ref, rtol=1e-10)
    x, y = X[:, 0] - X[c, 0], X[:, 1] - X[c, 1]
    w = st.X[:, 2] - X[:, 2]
    M = np.stack([x * x, y * y, x * y, x, y, np.ones_like(x)], 1)
    coef = np.linalg.lstsq(M, w, rcond=None)[0]
    k11, k22, k12 = -2 * coef[0], -2 * coef[1], -coef[2]
    assert abs(ek[4]) < 1e-12 * abs(ek[3]) and ek[3] > 0     # this plate bows towards -z
    assert np.isclose(k11, ek[3], rtol=1e-3), (k11, ek[3])
    assert abs(k22) < 1e-4 * abs(k11) and abs(k12) < 1e-6 * abs(k11)
    # the membrane stretch E11 = du/dx, from the end displacements
    E11 = ((st.X[right, 0] - X[right, 0]).mean() - (st.X[left, 0] - X[left, 0]).mean()) / L
    assert np.isclose(E11, ek[0], rtol=1e-3), (E11, ek[0])


@pytest.mark.parametrize("lam", [CROSS, BELT], ids=["cross-ply", "belt"])
def test_coupled_element_force_and_tangent_match_central_differences(lam, rng):
    """f = dW/dq and K = df/dq in all 24 element unknowns, with the coupling blocks."""
    X0, conn = rectangle(0.1, 0.08, 2, 2)
    X0[:, :2] += 0.004 * np.sin(17 * X0[:, :2])
    X0[:, 2] = 0.01 * X0[:, 0] * X0[:, 1] / 0.008
    model = ShellModel(X0, conn, lam, fibre_angle=0.3)
    assert model.coupled and np.abs(model.Dw[:, :, 0:3, 3:6]).max() > 0
    X, D, _ = random_state(model, rng, pos_amp=0.03)
    h = 1e-6
    for e in range(model.n_elements):
        Xe = np.vstack([X[model.conn[e]], D[model.conn[e]]])
        W, f, K = element_force_tangent(Xe, model.s0[e], model.Dw[e])
        q = np.hstack([Xe[:4], Xe[4:]]).ravel()
        Kfd, ffd = np.empty((24, 24)), np.empty(24)
        for i in range(24):
            dq = np.zeros(24)
            dq[i] = h * max(1.0, abs(q[i]))
            qp, qm = (q + dq).reshape(4, 6), (q - dq).reshape(4, 6)
            Wp, fp, _ = element_force_tangent(np.vstack([qp[:, :3], qp[:, 3:]]), model.s0[e], model.Dw[e])
            Wm, fm, _ = element_force_tangent(np.vstack([qm[:, :3], qm[:, 3:]]), model.s0[e], model.Dw[e])
            Kfd[:, i] = (fp - fm) / (2 * dq[i])
            ffd[i] = (Wp - Wm) / (2 * dq[i])
        assert np.abs(K - Kfd).max() / np.abs(K).max() < 1e-6
        assert np.abs(f - ffd).max() / np.abs(f).max() < 1e-6
        assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())


def test_coupled_assembled_reduced_tangent_matches_central_differences(rng):
    """The assembled 5-unknown tangent (shell_assemble, the kernels of the solver) is the
    derivative of the assembled residual with a coupled section."""
    X0, conn = rectangle(0.1, 0.08, 3, 2)
    model = ShellModel(X0, conn, BELT, fibre_angle=0.2)
    cons = Constraints(model.n_nodes).fix([0]).clamp_director([0]).fix([5], "z")
    loads = Loads(model).nodal_force([3, 7], [1.0, -2.0, 0.5])
    solver = NewtonSolver(model, loads, cons)
    X, D, T = random_state(model, rng, pos_amp=0.02, rot_amp=0.2)
    K, Kfd = fd_static_tangent(solver, X, D, T, 0.7)
    assert np.abs(K - Kfd).max() / np.abs(K).max() < 1e-6


def test_midpoint_rule_conserves_energy_with_a_coupled_section():
    """A free [0/90] strip, thrown with spin and random nodal velocities, no loads: the
    modified midpoint rule keeps the total energy to the Newton tolerance (DESIGN.md
    point 6) with the coupling blocks in the stresses, and the strain energy is not trivial."""
    X, conn = rectangle(0.2, 0.05, 8, 2)
    model = ShellModel(X, conn, CROSS)
    integ = MidpointIntegrator(model, rtol=1e-12)
    st = DynamicState.rigid(model, [1.0, 0.0, 0.5], [0.0, 20.0, 5.0], about=X.mean(axis=0))
    st.V += 0.3 * np.random.default_rng(2).normal(size=st.V.shape)
    E0 = sum(integ.energy(st))
    E, W = [], []

    def record(s, info):
        k, w = integ.energy(s)
        E.append(k + w)
        W.append(w)
    simulate(integ, st, 2e-5, 4e-3, callback=record)
    E = np.array(E)
    assert len(E) == 200
    assert np.abs(E / E0 - 1).max() < 1e-9, f"energy drift {np.abs(E / E0 - 1).max():.2e}"
    assert max(W) > 1e-2 * E0


# -- layered regions in the tire definition ---------------------------------------------------

LAYERED = "225_45R17_layered.toml"


def _layered_data():
    import tomllib
    from importlib import resources
    return tomllib.loads(resources.files("tire_core.data").joinpath(LAYERED).read_text())


def test_layered_example_tire_builds_with_coupled_sections():
    """The example definition: every region a Laminate; the belt regions (+-22 deg steel,
    90 deg polyester, rubber: unsymmetric) couple membrane and bending, their +-22 pair is
    balanced (A16 = A26 = 0); the mass is sum rho_k t_k over the area."""
    from importlib import resources
    from tire_core.tire import build_tire, load_definition
    d = load_definition(resources.files("tire_core.data").joinpath(LAYERED))
    assert all(isinstance(r.section, Laminate) for r in d.regions)
    tread = next(r.section for r in d.regions if r.name == "tread")
    A, B, D, H = tread.abd()
    assert np.isclose(tread.thickness, 0.014) and abs(tread.top + tread.bottom) < 1e-12
    assert np.abs(B).max() > 1e-3 * np.abs(A).max() * tread.thickness
    assert abs(A[0, 2]) < 1e-12 * A[0, 0] and abs(A[1, 2]) < 1e-12 * A[0, 0]
    # the shoulder gives no z (stacked from the cavity out): the same plies at the same depths
    sh = next(r.section for r in d.regions if r.name == "shoulder_left")
    assert [round(l.z, 12) for l in sh.layers[:4]] == [-0.005, -0.004, -0.003, -0.002]
    tire = build_tire(d, n_around=16, n_across=6)
    m = tire.model
    assert m.coupled
    areal = np.array([d.regions[k].section.areal_density for k in tire.region])
    assert np.isclose(tire.mass(), float((areal * m.dA.sum(axis=1)).sum()), rtol=1e-12)
    assert 8.0 < tire.mass() < 14.0


def test_bundled_smeared_tire_has_no_coupling_blocks():
    """The bundled Table 1 tire stays smeared: Dw has exact zeros off the diagonal blocks."""
    from tire_core.tire import build_tire
    m = build_tire("paper", n_around=16, n_across=6).model
    assert not m.coupled
    assert not np.any(m.Dw[:, :, 0:3, 3:8]) and not np.any(m.Dw[:, :, 3:6, 0:3]) and not np.any(m.Dw[:, :, 6:8, 0:6])


def test_stacked_and_positioned_layers_give_the_same_section():
    from tire_core.tire import parse_definition
    data = _layered_data()
    tread = next(r for r in data["regions"] if r["name"] == "tread")
    ref = parse_definition(data).regions[2].section.abd()
    for layer in tread["layers"]:
        del layer["z"]
    stacked = parse_definition(data).regions[2].section.abd()
    for a, b in zip(ref, stacked):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(a).max())


@pytest.mark.parametrize("edit, message", [
    (lambda r, d: r.update(material="tread_rubber"), "either 'layers' or"),
    (lambda r, d: r["layers"][1].update(ply="kevlar"), "ply = 'kevlar' is not defined"),
    (lambda r, d: r["layers"][0].update(material="steel_belt"), "material = 'steel_belt' is not defined"),
    (lambda r, d: r["layers"][1].update(material="liner"), "exactly one of 'ply'"),
    (lambda r, d: r["layers"][1].update(angle="22"), "angle = '22' must be a finite number"),
    (lambda r, d: r["layers"][1].update(thickness=-0.001), "thickness = -0.001 must be > 0"),
    (lambda r, d: r["layers"][1].update(spin=1.0), "unknown keys \\['spin'\\]"),
    (lambda r, d: r["layers"][1].update(thickness=0.0005), "less than the cord diameter"),
    (lambda r, d: [l.update(z=l["z"] + 0.001) for l in r["layers"]], "must be centred"),
    (lambda r, d: r["layers"][1].update(z=-0.006), "overlap"),
    (lambda r, d: r["layers"][1].pop("z"), "in every layer or in none"),
    (lambda r, d: r.update(layers=[]), "non-empty array"),
    (lambda r, d: d["plies"]["steel_belt"].update(spacing=0.5e-3), "plies.steel_belt.*spacing"),
    (lambda r, d: d["plies"]["steel_belt"].pop("diameter"), "plies.steel_belt.*missing key 'diameter'"),
    (lambda r, d: d["materials"]["liner"].update(nu=0.5), "materials.liner.*nu = 0.5"),
])
def test_bad_layered_regions_name_the_value_and_what_is_valid(edit, message):
    from tire_core.tire import parse_definition
    data = _layered_data()
    tread = next(r for r in data["regions"] if r["name"] == "tread")
    edit(tread, data)
    with pytest.raises(ModelError, match=message):
        parse_definition(data, "layered.toml")
