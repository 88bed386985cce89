"""Inflation pressure as a follower load (paper eq. 20-22): tangent, closed-surface
identities, and the small-strain closed forms of an inflated cylinder and sphere."""
import numpy as np
import pytest

from conftest import fd_static_tangent, random_state
from tire_core import Isotropic, Section, ShellModel
from tire_core.constraints import Constraints
from tire_core.loads import Loads
from tire_core.meshes import cylinder, sphere
from tire_core.pressure import Pressure, enclosed_volume
from tire_core.static import NewtonSolver, State, require_converged, solve_static


def test_pressure_tangent_matches_central_differences(rng):
    X, c = sphere(1.0, 2)
    model = ShellModel(X, c, Section(0.01, Isotropic(1e6, 0.3)))
    loads = Loads(model).add(Pressure(model, 2e4))
    cons = Constraints(model.n_nodes).fix([0], "xyz")
    solver = NewtonSolver(model, loads, cons)
    Xr, D, T = random_state(model, rng, pos_amp=0.05, rot_amp=0.1)
    K, Kfd = fd_static_tangent(solver, Xr, D, T, 0.8)
    err = np.abs(K - Kfd).max() / np.abs(K).max()
    assert err < 1e-6, f"pressure tangent off by {err:.2e}"
    # on a closed surface the pressure is conservative (potential -p V): its assembled
    # load stiffness is symmetric, although each element's is not
    Kp = K - solver.dofs.matrix(solver.residual(State(Xr, D, T), 0.0)[2]).toarray()
    assert np.abs(Kp).max() > 0
    assert np.abs(Kp - Kp.T).max() < 1e-10 * np.abs(Kp).max()


def test_pressure_stiffness_on_an_open_surface_is_not_symmetric():
    """On an open patch the follower pressure is not conservative: boundary terms break
    the symmetry of the load stiffness (Schweizerhof & Ramm 1984)."""
    X, c = cylinder(1.0, 1.0, 2, 3, angle=np.pi / 3)
    model = ShellModel(X, c, Section(0.01, Isotropic(1e6, 0.3)))
    solver = NewtonSolver(model, Loads(model).add(Pressure(model, 1e4)), Constraints(model.n_nodes))
    st = State.reference(model)
    Kp = (solver.dofs.matrix(solver.residual(st, 1.0)[2]) - solver.dofs.matrix(solver.residual(st, 0.0)[2])).toarray()
    assert np.abs(Kp - Kp.T).max() > 1e-2 * np.abs(Kp).max()


def test_pressure_on_a_closed_surface_has_no_resultant(rng):
    """Closed cavity: the integral of p n dA and of x x p n dA vanish for any shape."""
    X, c = sphere(1.0, 3)
    model = ShellModel(X, c, Section(0.01, Isotropic(1e6, 0.3)))
    Xr, D, _ = random_state(model, rng, pos_amp=0.1)
    f = Pressure(model, 1e5).force(model, Xr, D, 1.0)[:, :3]
    scale = 1e5 * model.area()
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * scale
    assert np.abs(np.cross(Xr, f).sum(axis=0)).max() < 1e-12 * scale
    # and the force is the derivative of p V: f . delta x = p delta V
    dx = 1e-6 * rng.normal(size=Xr.shape)
    dV = enclosed_volume(Xr + dx, c) - enclosed_volume(Xr - dx, c)
    assert np.isclose((f * dx).sum() * 2, 1e5 * dV, rtol=1e-6)


def test_pressure_step_force_stays_bounded_for_round_off_sized_steps(rng):
    """The discrete-gradient correction divides the miss p dV - f.Delta by |Delta|^2.  A
    step of round-off size (a body at rest whose prescribed nodes move by 1e-17 m) must
    give the midpoint force, not round-off amplified by 1e34 (found when a pressed tire
    at rest failed its first time step)."""
    X, c = sphere(1.0, 3)
    model = ShellModel(X, c, Section(0.01, Isotropic(1e6, 0.3)))
    Xr, D, _ = random_state(model, rng, pos_amp=0.1)
    pr = Pressure(model, 2.5e5)
    f_mid = pr.force(model, Xr, D, 1.0)
    X1 = Xr.copy()
    X1[:5] += 5e-17 * rng.normal(size=(5, 3))
    f = pr.force_step(model, Xr, D, X1, D, 1.0, 1e-4)
    assert np.abs(f - f_mid).max() < 1e-9 * np.abs(f_mid).max()
    # a real step still gets the exact discrete gradient: f . Delta = p (V1 - V0)
    X1 = Xr + 1e-3 * rng.normal(size=Xr.shape)
    f = pr.force_step(model, Xr, D, X1, D, 1.0, 1e-4)
    dV = enclosed_volume(X1, c) - enclosed_volume(Xr, c)
    assert np.isclose(float(np.sum(f[:, :3] * (X1 - Xr))), 2.5e5 * dV, rtol=1e-10)


@pytest.mark.parametrize("noise_force, bounded", [(None, True), (np.inf, False)])
def test_pressure_step_force_is_continuous_for_a_nearly_rigid_step(rng, monkeypatch, noise_force, bounded):
    """A rigid step (the cavity translated and turned, as a rolling tire's is) with a
    non-rigid part of 1e-14 to 1e-11 m: the non-rigid part |q| -> 0 while the miss p dV -
    f.Delta stays round-off, and miss / |q| amplified it: between Newton iterates 6e-14 m
    apart the residual of a dropped tire jumped from 6e-7 to 87 N, and Newton accepted that
    as its round-off floor (a momentum balance 10 times off its tolerance, on an AMD CPU
    and not on the Xeon before).  The capped correction (pressure.NOISE_FORCE) keeps the
    force within 1e-10 of p V^(2/3) of the midpoint force there; with the cap off
    (NOISE_FORCE = inf, the old correction) it is not."""
    from tire_core import pressure as pmod
    from tire_core.rotation import quat_from_rotvec, quat_to_matrix
    if noise_force is not None:
        monkeypatch.setattr(pmod, "NOISE_FORCE", noise_force)
    X, c = sphere(0.3, 4)
    model = ShellModel(X, c, Section(0.01, Isotropic(1e6, 0.3)))
    Xr, D, _ = random_state(model, rng, pos_amp=0.02)
    Xr = Xr + [20.0, 0.0, 0.3]          # 20 m down the road: V's terms cancel to a small sum
    p = 2.5e5
    pr = Pressure(model, p)
    R = quat_to_matrix(quat_from_rotvec([0.0, 6e-3, 0.0]))
    cm = Xr.mean(axis=0)
    X1r = (Xr - cm) @ R.T + cm + [1e-3, 0.0, -1e-4]
    scale = p * enclosed_volume(Xr, c) ** (2.0 / 3.0)
    jumps = []
    for size in (1e-14, 1e-13, 1e-12, 1e-11):
        q = size * rng.normal(size=Xr.shape)
        f = pr.force_step(model, Xr, D, X1r + q, D, 1.0, 1e-4)
        f_mid = pr.force(model, 0.5 * (Xr + X1r + q), D, 1.0)
        jumps.append(np.abs(f - f_mid)[:, :3].max() / scale)
    assert (max(jumps) < 1e-9) == bounded, jumps
    # a real deformation still gets the exact discrete gradient: f . Delta = p (V1 - V0)
    X1 = X1r + 1e-4 * rng.normal(size=Xr.shape)
    f = pr.force_step(model, Xr, D, X1, D, 1.0, 1e-4)
    dV = enclosed_volume(X1, c) - enclosed_volume(Xr, c)
    assert np.isclose(float(np.sum(f[:, :3] * (X1 - Xr))), p * dV, rtol=1e-10)


def test_enclosed_volume_of_sphere_converges():
    """The inscribed bilinear surface misses the sphere's volume at second order."""
    ns = np.array([4, 8, 16])
    errs = [abs(enclosed_volume(*sphere(1.0, n)) - 4 / 3 * np.pi) for n in ns]
    rate = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert 1.8 < rate < 2.2, f"volume converges at order {rate:.2f}, expected 2"


def test_inflated_sphere_grows_by_the_membrane_formula():
    """Thin sphere under internal pressure: u = p R^2 (1 - nu) / (2 E h)
    (e.g. Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, 1959, ch. 14)."""
    R, h, E, nu, p = 1.0, 0.01, 1e9, 0.3, 1e3
    expect = p * R ** 2 * (1 - nu) / (2 * E * h)
    mean_err, spread = [], []
    for n in (8, 16):
        X, c = sphere(R, n)
        model = ShellModel(X, c, Section(h, Isotropic(E, nu)))
        # remove the six rigid modes without restraining the growth: poles on the axes
        ax = lambda v: int(np.argmin(np.linalg.norm(X - v, axis=1)))
        cons = Constraints(model.n_nodes)
        cons.fix([ax([1, 0, 0]), ax([-1, 0, 0])], "yz").fix([ax([0, 1, 0]), ax([0, -1, 0])], "xz")
        cons.fix([ax([0, 0, 1]), ax([0, 0, -1])], "xy")
        res = require_converged(solve_static(model, Loads(model).add(Pressure(model, p)), cons, steps=1))
        u = (np.linalg.norm(res.steps[-1].X, axis=1) - np.linalg.norm(X, axis=1)) / expect
        mean_err.append(abs(u.mean() - 1))
        spread.append(u.max() - u.min())
    # the 3-valent cube corners of the mesh grow less; the defect shrinks under refinement
    assert mean_err[1] < mean_err[0] and spread[1] < spread[0]
    assert mean_err[1] < 0.005, f"mean growth off by {mean_err[1]:.2%}"


@pytest.mark.parametrize("ends, factor", [("free", 1.0), ("plane strain", 1 - 0.3 ** 2)])
def test_inflated_cylinder_grows_by_the_hoop_formula(ends, factor):
    """Long thin cylinder: hoop stress p R / h, radial growth u = p R^2 / (E h) with free
    ends, times (1 - nu^2) with the axial strain held (plane strain)."""
    R, L, h, E, nu, p = 0.5, 0.4, 0.005, 1e9, 0.3, 1e3
    X, c = cylinder(R, L, 4, 32)
    model = ShellModel(X, c, Section(h, Isotropic(E, nu)))
    left = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    right = np.flatnonzero(np.isclose(X[:, 0], L))
    cons = Constraints(model.n_nodes).symmetry(left, [1, 0, 0])
    if ends == "plane strain":
        cons.symmetry(right, [1, 0, 0])
    # a ring of nodes fixes the rigid in-plane translations
    top = int(np.argmin(np.linalg.norm(X - [0, 0, R], axis=1)))
    side = int(np.argmin(np.linalg.norm(X - [0, R, 0], axis=1)))
    cons.fix([top], "y").fix([side], "z")
    res = require_converged(solve_static(model, Loads(model).add(Pressure(model, p)), cons, steps=1))
    r = np.linalg.norm(res.steps[-1].X[:, 1:], axis=1) - R
    expect = factor * p * R ** 2 / (E * h)
    # the 32-gon is a little stiffer than the circle; 1 % covers it
    assert np.abs(r.mean() / expect - 1) < 0.01, f"{ends}: growth {r.mean():.4e} vs {expect:.4e}"


def test_small_solve_matches_lapack():
    """blocks.solve3, the hand-written 3x3 solve of the pressure's rigid-motion
    projection, agrees with LAPACK's to round-off, also where it must pivot (a zero
    leading entry) and for the point-inertia tensors it is used on; A and b stay as given."""
    from tire_core.blocks import solve3
    rng = np.random.default_rng(3)
    cases = [rng.normal(size=(3, 3)) for _ in range(20)]
    cases.append(np.array([[0.0, 2.0, 1.0], [1.0, 0.0, 3.0], [4.0, 1.0, 0.0]]))
    for _ in range(5):
        r = rng.normal(size=(50, 3))
        cases.append(np.sum(r * r) * np.eye(3) - r.T @ r)
    for A in cases:
        b = rng.normal(size=3)
        A0, b0 = A.copy(), b.copy()
        x = np.empty(3)
        solve3(A, b, x)
        assert np.array_equal(A, A0) and np.array_equal(b, b0)
        ref = np.linalg.solve(A, b)
        assert np.abs(x - ref).max() <= 1e-12 * np.linalg.cond(A) * max(1.0, np.abs(ref).max())
    with pytest.raises(ValueError):
        solve3(np.zeros((3, 3)), np.ones(3), np.empty(3))
