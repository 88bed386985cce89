"""Geometrically nonlinear benchmarks of Sze, Liu & Lo (2004), "Popular benchmark
problems for geometric nonlinear analysis of shells", Finite Elements in Analysis and
Design 40(11), 1551-1569, section 3.1 (end shear) and 3.2 (end moment).

Both strips have nu = 0, so the shell is a beam: the end moment has a closed-form path
(a circular arc), the end shear is compared with the paper's tabulated tip
displacements (ABAQUS S4R, 16 x 1 mesh).
"""
import numpy as np

from tire_core import Isotropic, Section, ShellModel
from tire_core.constraints import Constraints
from tire_core.loads import Loads
from tire_core.meshes import rectangle
from tire_core.static import solve_static

# Sze et al. (2004), table for the cantilever under end shear: P/Pmax, -U_tip, W_tip
# (kept once, with the demo that plots it)
from tire_core.cli.demo import SZE_END_SHEAR  # noqa: E402


def _strip(L, n):
    X, conn = rectangle(L, 1.0, n, 1)
    model = ShellModel(X, conn, Section(0.1, Isotropic(1.2e6, 0.0)))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    tip = np.flatnonzero(np.isclose(X[:, 0], L))
    cons = Constraints(model.n_nodes).fix(root).clamp_director(root)
    return model, cons, tip


def test_cantilever_end_shear_follows_sze_table():
    """L = 10, b = 1, h = 0.1, E = 1.2e6, nu = 0, P_max = 4 (Sze et al. 2004, 3.1)."""
    model, cons, tip = _strip(10.0, 16)
    loads = Loads(model).nodal_force(tip, [0.0, 0.0, 4.0 / tip.size])
    res = solve_static(model, loads, cons, steps=SZE_END_SHEAR[:, 0])
    assert res.converged, res.message
    lam = res.load_factors
    targets = np.isin(np.round(lam, 12), np.round(SZE_END_SHEAR[:, 0], 12))
    u = -(np.array([s.X[tip, 0].mean() for s in res.steps]) - 10.0)[targets]
    w = np.array([s.X[tip, 2].mean() for s in res.steps])[targets]
    assert targets.sum() == len(SZE_END_SHEAR)
    # the table is ABAQUS S4R to 3 decimals; our 16 x 1 mesh agrees to about 1 % of the tip deflection
    err_u = np.abs(u - SZE_END_SHEAR[:, 1]).max() / SZE_END_SHEAR[-1, 2]
    err_w = np.abs(w - SZE_END_SHEAR[:, 2]).max() / SZE_END_SHEAR[-1, 2]
    assert err_u < 0.01 and err_w < 0.01, f"tip off the Sze table: u {err_u:.3%}, w {err_w:.3%}"
    # equilibrium at the support: the clamp takes the whole end shear
    assert np.isclose(res.steps[-1].reactions[:, 2].sum(), -4.0, rtol=1e-6)


def test_cantilever_rolls_into_a_circle_under_end_moment():
    """L = 12, b = 1, h = 0.1, E = 1.2e6, nu = 0, M_max = 2 pi EI / L = 50 pi / 3
    (Sze et al. 2004, 3.2).  Closed form: the strip bends into an arc of radius EI/M,
    tip at (rho sin(theta), rho (1 - cos(theta))) with theta = M L / EI."""
    L = 12.0
    model, cons, tip = _strip(L, 48)
    EI = 1.2e6 * 1.0 * 0.1 ** 3 / 12.0
    Mmax = 2 * np.pi * EI / L
    assert np.isclose(Mmax, 50 * np.pi / 3)
    # a moment about -y turns the director from +z towards +x, rolling the strip upwards
    loads = Loads(model).nodal_moment(tip, [0.0, -Mmax / tip.size, 0.0])
    res = solve_static(model, loads, cons, steps=np.linspace(0.05, 1.0, 20))
    assert res.converged, res.message
    errs = []
    for s in res.steps:
        M = s.load_factor * Mmax
        th = M * L / EI
        rho = EI / M
        exact = np.array([rho * np.sin(th), rho * (1 - np.cos(th))])
        got = np.array([s.X[tip, 0].mean(), s.X[tip, 2].mean()])
        errs.append(np.linalg.norm(got - exact) / L)
    assert max(errs) < 0.01, f"tip leaves the closed-form arc by {max(errs):.3%} of L"
    # at the full moment the strip closes into a circle: the tip is back at the root
    tipX = res.steps[-1].X[tip].mean(axis=0)
    assert np.linalg.norm(tipX[[0, 2]]) < 0.01 * L
    # the director at the tip turns with the section (towards -x): theta = M L / EI, up to 2 pi
    ang = np.unwrap([np.arctan2(-s.D[tip[0], 0], s.D[tip[0], 2]) for s in res.steps])
    exact = res.load_factors * Mmax * L / EI
    assert np.abs(ang - exact).max() < 0.01 * 2 * np.pi


def test_roll_up_converges_under_refinement():
    """Tip error at M = M_max / 2 (half circle) on 12, 24, 48 elements: it falls at about
    second order (the discrete arc is a polygon of chords)."""
    L, EI = 12.0, 100.0
    M = np.pi * EI / L
    exact = np.array([0.0, 2.0 * EI / M])
    errs = []
    ns = np.array([12, 24, 48])
    for n in ns:
        model, cons, tip = _strip(L, n)
        loads = Loads(model).nodal_moment(tip, [0.0, -M / tip.size, 0.0])
        res = solve_static(model, loads, cons, steps=8)
        assert res.converged, res.message
        got = res.steps[-1].X[tip][:, [0, 2]].mean(axis=0)
        errs.append(np.linalg.norm(got - exact) / L)
    rate = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert np.all(np.diff(errs) < 0), f"error does not fall under refinement: {errs}"
    assert rate > 1.7, f"observed order {rate:.2f} (errors {errs}), expected about 2"
