"""Element-level verification: exact tangents, rigid-body invariance, director update.

Reference values here are identities of the formulation (DESIGN.md, "Checks that follow
from the physics"): the tangent is the derivative of the force, which is the derivative
of the energy; rigid motions give zero strain and zero force; the director stays a unit
vector under the rotation update.
"""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import fd_static_tangent, random_state
from tire_core import Isotropic, Orthotropic, Section, ShellModel
from tire_core.assembly import DofMap, internal
from tire_core.newton import reduce_force
from tire_core.constraints import Constraints
from tire_core.director import nodal_bases, update_directors
from tire_core.element import element_force_tangent, element_strains
from tire_core.loads import Loads
from tire_core.meshes import cylinder, rectangle, sphere
from tire_core.static import NewtonSolver

TREAD = Orthotropic(150e6, 10e6, 30e6, 0.1, 0.4, 0.4, 36.36e6, 32.14e6, 7.14e6)   # paper Table 1


def _pack(Xe):
    """Element slots (8, 3) -> node-major 24-vector [phi_1, d_1, ...]."""
    return np.hstack([Xe[:4], Xe[4:]]).ravel()


def _unpack(q):
    q = q.reshape(4, 6)
    return np.vstack([q[:, :3], q[:, 3:]])


def _models():
    Xc, cc = cylinder(0.3, 0.2, 3, 4, angle=np.pi / 2)
    Xs, cs = sphere(1.0, 2)
    Xp, cp = rectangle(1.0, 0.5, 3, 2)
    Xp[:, :2] += 0.05 * np.sin(7 * Xp[:, :2])          # distorted plate
    return [
        ShellModel(Xc, cc, Section(0.01, TREAD), fibre_angle=0.3),
        ShellModel(Xs, cs, Section(0.02, Isotropic(2e11, 0.3))),
        ShellModel(Xp, cp, Section(0.05, Isotropic(1e7, 0.2))),
    ]


@pytest.mark.parametrize("model", _models(), ids=["cylinder-orthotropic", "sphere", "distorted-plate"])
def test_element_force_and_tangent_match_central_differences(model, rng):
    """f = dW/dq and K = df/dq in all 24 element unknowns at random large deformations."""
    X, D, _ = random_state(model, rng)
    h = 1e-6
    for e in range(min(model.n_elements, 4)):
        nodes = model.conn[e]
        Xe = np.vstack([X[nodes], D[nodes]])
        W, f, K = element_force_tangent(Xe, model.s0[e], model.Dw[e])
        q = _pack(Xe)
        Kfd = np.empty((24, 24))
        ffd = np.empty(24)
        for i in range(24):
            dq = np.zeros(24)
            dq[i] = h * max(1.0, abs(q[i]))
            Wp, fp, _ = element_force_tangent(_unpack(q + dq), model.s0[e], model.Dw[e])
            Wm, fm, _ = element_force_tangent(_unpack(q - dq), model.s0[e], model.Dw[e])
            Kfd[:, i] = (fp - fm) / (2 * dq[i])
            ffd[i] = (Wp - Wm) / (2 * dq[i])
        errK = np.abs(K - Kfd).max() / np.abs(K).max()
        errf = np.abs(f - ffd).max() / np.abs(f).max()
        assert errK < 1e-6, f"element {e}: tangent off by {errK:.2e} (relative)"
        assert errf < 1e-6, f"element {e}: force is not the energy gradient ({errf:.2e})"
        assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max()), "hyperelastic tangent must be symmetric"


def test_assembled_reduced_tangent_matches_central_differences(rng):
    """The assembled 5-unknown tangent, with moment loads and the nodal director term,
    is the derivative of the assembled reduced residual at a non-equilibrium state."""
    Xm, cm = cylinder(0.3, 0.3, 3, 3, angle=np.pi / 2)
    model = ShellModel(Xm, cm, Section(0.01, TREAD), fibre_angle=0.2)
    cons = Constraints(model.n_nodes).fix([0], "xyz").clamp_director([0]).fix([5], "z")
    loads = Loads(model).nodal_moment(np.arange(model.n_nodes), rng.normal(size=(model.n_nodes, 3)))
    loads.nodal_force([3, 7], [1.0, -2.0, 0.5])
    solver = NewtonSolver(model, loads, cons)
    X, D, T = random_state(model, rng, pos_amp=0.03, rot_amp=0.2)
    K, Kfd = fd_static_tangent(solver, X, D, T, 0.7)
    err = np.abs(K - Kfd).max() / np.abs(K).max()
    assert err < 1e-6, f"assembled reduced tangent off by {err:.2e} (relative)"
    # the non-symmetric part is real (moment loads, director term away from equilibrium)
    assert np.abs(K - K.T).max() > 1e-6 * np.abs(K).max()


@pytest.mark.parametrize("model", _models(), ids=["cylinder-orthotropic", "sphere", "distorted-plate"])
def test_rigid_motion_gives_zero_strain_and_force(model, rng):
    """Large rigid rotation (about 2.6 rad) plus translation: all strains and forces vanish."""
    R = Rotation.from_rotvec([1.2, -1.9, 1.1]).as_matrix()
    X = model.X0 @ R.T + np.array([3.0, -2.0, 5.0])
    D = model.D0 @ R.T
    s = element_strains(X, D, model.conn, model.s0)
    assert np.abs(s).max() < 1e-12, f"rigid motion strained the shell: {np.abs(s).max():.2e}"
    dofs = DofMap(model.conn, np.ones((model.n_nodes, 5), bool))
    f6, data, W = internal(model, X, D, nodal_bases(D), dofs)
    # force scale: the same model under a uniform 0.1 % stretch
    f_ref = internal(model, 1.001 * model.X0, model.D0, model.T0, dofs, False)[0]
    scale = np.abs(f_ref).max()
    assert np.abs(f6).max() < 1e-9 * scale, f"rigid motion gave force {np.abs(f6).max():.2e} vs {scale:.2e}"
    assert abs(W) < 1e-15 * scale * np.ptp(model.X0)


def test_reference_configuration_is_stress_free_with_non_normal_directors(rng):
    """Directors that are not normal to the surface (averaged on a coarse sphere) still
    give zero reference strain, since E^0 is computed with the same forms."""
    X, c = sphere(1.0, 2)
    D = X / np.linalg.norm(X, axis=1, keepdims=True) + 0.1 * rng.normal(size=X.shape)
    model = ShellModel(X, c, Section(0.01, Isotropic(1e9, 0.3)), directors=D)
    s = element_strains(model.X0, model.D0, model.conn, model.s0)
    assert np.abs(s).max() == 0.0
    assert np.abs(model.s0[:, 6::8]).max() > 1e-3     # the reference shear is really non-zero


def test_director_update_keeps_unit_length_and_orthonormal_basis(rng):
    D = rng.normal(size=(50, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    T = nodal_bases(D)
    for _ in range(200):
        D, T = update_directors(D, T, rng.normal(size=(50, 2)) * 0.5)
    assert np.abs(np.linalg.norm(D, axis=1) - 1).max() < 1e-14
    assert np.abs(np.einsum("ncj,nc->nj", T, D)).max() < 1e-14
    assert np.abs(np.einsum("nci,ncj->nij", T, T) - np.eye(2)).max() < 1e-14
    assert np.abs(np.cross(T[:, :, 0], T[:, :, 1]) - D).max() < 1e-14


def test_director_update_is_the_exponential_map():
    """beta along t1 turns d by |beta| towards t1: d' = cos|b| d + sin|b| t1 (great circle)."""
    D = np.array([[0.0, 0.0, 1.0]])
    T = nodal_bases(D)
    for ang in (1e-9, 0.3, 2.0):
        Dn, _ = update_directors(D, T, np.array([[ang, 0.0]]))
        expect = np.cos(ang) * D[0] + np.sin(ang) * T[0, :, 0]
        assert np.allclose(Dn[0], expect, atol=1e-15)


def test_direct_strain_kernel_matches_the_strain_forms(rng):
    """The kernels' strains and gradients (from the kinematic vectors) are those of the
    sparse forms C_k of tire_core.shape: s_k = 1/2 X.C_k X - s0_k, B_k = C_k X."""
    from tire_core.element import N_KIN, NF, _gradients, _kinematics, _strains
    from tire_core.shape import FORM_COLS, FORM_PTR, FORM_ROWS, FORM_VALS
    for _ in range(20):
        Xe = rng.normal(size=(8, 3))
        s0 = rng.normal(size=NF)
        B1 = np.zeros((NF, 8, 3))
        for k in range(NF):
            for p in range(FORM_PTR[k], FORM_PTR[k + 1]):
                B1[k, FORM_ROWS[p]] += FORM_VALS[p] * Xe[FORM_COLS[p]]
        s1 = 0.5 * np.einsum("ac,kac->k", Xe, B1) - s0
        kin = np.empty((N_KIN, 4, 3))
        s2, B2 = np.empty(NF), np.full((NF, 8, 3), np.nan)
        _kinematics(Xe, kin)
        _strains(kin, s0, s2)
        _gradients(kin, B2)
        assert np.abs(s1 - s2).max() < 1e-14 and np.abs(B1 - B2).max() < 1e-14


def test_director_update_kernel_matches_the_array_form(rng):
    """The numba loop of update_directors does what the array form with rotate() does,
    for large, small (series branch) and zero increments."""
    from tire_core.director import _update_directors_numpy
    D = rng.normal(size=(200, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    T = nodal_bases(D)
    for scale in (1.0, 1e-4, 1e-10, 0.0):
        beta = rng.normal(size=(200, 2)) * scale
        Dn, Tn = update_directors(D, T, beta)
        Dr, Tr = _update_directors_numpy(D, T, beta)
        assert np.abs(Dn - Dr).max() < 1e-15 and np.abs(Tn - Tr).max() < 1e-15


def test_internal_force_is_reduced_consistently(rng):
    """reduce_force is P^T f: translations unchanged, director part projected on (t1, t2)."""
    f6 = rng.normal(size=(5, 6))
    D = rng.normal(size=(5, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    T = nodal_bases(D)
    r = reduce_force(f6, T)
    assert np.array_equal(r[:, :3], f6[:, :3])
    assert np.allclose(r[:, 3], np.einsum("nc,nc->n", f6[:, 3:], T[:, :, 0]))
    assert np.allclose(r[:, 4], np.einsum("nc,nc->n", f6[:, 3:], T[:, :, 1]))


@pytest.mark.parametrize("model", _models(), ids=["cylinder-orthotropic", "sphere", "distorted-plate"])
def test_force_only_step_kernel_matches_shell_assemble(model, rng):
    """shell_force, the midpoint residual's force-only path, gives shell_assemble's
    energy, round-off size and force bit for bit (the force and the round-off size come
    from the same kernels), with and without damping; the section stiffness it relies on
    has no membrane-bending-shear coupling."""
    from tire_core.element import shell_assemble, shell_force
    X0, D0, _ = random_state(model, rng)
    X1, D1, T1 = random_state(model, rng, rigid=False)
    X1 = X0 + 0.1 * (X1 - model.X0)
    E0 = element_strains(X0, D0, model.conn, model.s0)
    Xm, Dm = 0.5 * (X0 + X1), 0.5 * (D0 + D1)
    ref = (model.conn, model.s0, model.Dw)
    for visc in (0.0, 0.7):
        f_a, n_a = np.zeros((model.n_nodes, 6)), np.zeros(1)
        W_a = shell_assemble((Xm, Dm, T1), (X1, D1, T1), ref, E0, 0.5, visc, np.zeros((0, 20, 20), np.int64), f_a,
                             np.zeros(0), n_a, False, False)
        f_b, n_b = np.zeros((model.n_nodes, 6)), np.zeros(1)
        W_b = shell_force((Xm, Dm), (X1, D1), ref, E0, 0.5, visc, f_b, n_b, True, True, np.zeros((0, 0)))
        assert np.array_equal(n_a, n_b) and W_a == W_b and np.array_equal(f_a, f_b)
        assert 0.0 < np.sqrt(n_a[0]) < 1e-13 * np.linalg.norm(f_a)
    blocks = np.zeros((8, 8), bool)
    for lo, hi in ((0, 3), (3, 6), (6, 8)):
        blocks[lo:hi, lo:hi] = True
    assert np.all(model.Dw[:, :, ~blocks] == 0.0)


@pytest.mark.parametrize("model", _models(), ids=["cylinder-orthotropic", "sphere", "distorted-plate"])
def test_strain_energy_kernel_is_the_assembly_energy(model, rng):
    """strain_energy, the energy-only kernel of the FMU's outputs, gives the W of a
    static assembly bit for bit at a deformed state, 0 at a rigid motion of the
    reference (rigid motions give zero strain), and it is the energy whose gradient is
    the internal force: W(q + e v) - W(q - e v) = 2 e f.v to second order in e."""
    from tire_core.element import strain_energy
    X, D, T = random_state(model, rng)
    X, D, T = random_state(model, rng, pos_amp=0.01, rot_amp=0.05, rigid=False)
    W_assembly = internal(model, X, D, T, want_tangent=False)[2]
    W = strain_energy(X, D, model.conn, model.s0, model.Dw)
    assert W == W_assembly and W > 0.0
    Xr, Dr, _ = random_state(model, rng, pos_amp=0.0, rot_amp=0.0)
    assert abs(strain_energy(Xr, Dr, model.conn, model.s0, model.Dw)) <= 1e-20 * max(W, 1.0)
    # the force is the position gradient of the energy (directors held)
    f6 = internal(model, X, D, T, want_tangent=False)[0]
    v = rng.normal(size=X.shape)
    eps = 1e-7 * np.ptp(model.X0, axis=0).max()
    dW = (strain_energy(X + eps * v, D, model.conn, model.s0, model.Dw)
          - strain_energy(X - eps * v, D, model.conn, model.s0, model.Dw)) / (2 * eps)
    assert dW == pytest.approx(float(np.sum(f6[:, :3] * v)), rel=1e-5)
