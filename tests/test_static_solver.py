"""The static solver: displacement control and reactions, adaptive load stepping, stop
reasons, symmetry conditions, and refusal of bad input."""
import numpy as np
import pytest

from tire_core import ConvergenceError, Isotropic, ModelError, Section, ShellModel
from tire_core.constraints import Constraints
from tire_core.loads import Loads
from tire_core.meshes import rectangle
from tire_core.static import require_converged, solve_static

E, H, L, B = 1.2e6, 0.1, 10.0, 1.0       # the Sze et al. (2004) strip
EI = E * B * H ** 3 / 12


def strip(n=16, ny=1, width=B):
    X, conn = rectangle(L, width, n, ny)
    model = ShellModel(X, conn, Section(H, Isotropic(E, 0.0)))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    tip = np.flatnonzero(np.isclose(X[:, 0], L))
    cons = Constraints(model.n_nodes).fix(root).clamp_director(root)
    return model, cons, tip


def test_displacement_control_reaction_matches_beam_stiffness():
    """Small tip deflection delta: reaction = 3 EI delta / L^3 (Euler-Bernoulli cantilever;
    shear adds P L/(k G A), 3e-4 of the bending part here)."""
    model, cons, tip = strip()
    delta = 1e-4
    for n in tip:
        cons.prescribe(n, "z", delta)
    res = require_converged(solve_static(model, None, cons, steps=1))
    P = res.steps[-1].reactions[tip, 2].sum()       # the support lifts the tip: +z
    G = E / 2
    expect = delta / (L ** 3 / (3 * EI) + L / (5 / 6 * G * B * H))
    assert np.isclose(P, expect, rtol=3e-3), f"reaction {P:.6g} vs beam {expect:.6g}"
    assert np.allclose(res.displacement(tip[0], 2, model), [delta])


def test_displacement_control_reproduces_force_control_at_large_deflection():
    """Prescribing the tip displacement that P = 4 produced gives back P = 4."""
    model, cons, tip = strip()
    loads = Loads(model).nodal_force(tip, [0, 0, 4.0 / tip.size])
    res_f = require_converged(solve_static(model, loads, cons, steps=10))
    w = res_f.steps[-1].X[tip, 2] - model.X0[tip, 2]
    model2, cons2, tip2 = strip()
    for n, wn in zip(tip2, w):
        cons2.prescribe(n, "z", wn)
    res_d = require_converged(solve_static(model2, None, cons2, steps=10))
    P = res_d.steps[-1].reactions[tip2, 2].sum()
    assert np.isclose(P, 4.0, rtol=1e-4), f"reaction {P} vs 4"
    # the horizontal tip position is free under displacement control and lands where force control put it
    assert np.allclose(res_d.steps[-1].X[tip2, 0], res_f.steps[-1].X[tip, 0], atol=1e-5)


def test_increment_is_cut_when_newton_fails_and_the_path_completes():
    """The full roll-up moment in one increment is far beyond Newton's reach; the solver
    cuts it, records the failures, and still ends at lambda = 1 on the closed form."""
    model, cons, tip = strip(n=24)
    Mmax = 2 * np.pi * EI / L
    loads = Loads(model).nodal_moment(tip, [0, -Mmax / tip.size, 0])
    res = solve_static(model, loads, cons, steps=1, max_iter=12)
    assert res.converged, res.message
    assert len(res.failures) >= 1 and res.failures[0][0] == 1.0
    assert len(res.steps) > 1 and res.load_factors[-1] == 1.0
    assert np.linalg.norm(res.steps[-1].X[tip][:, [0, 2]].mean(axis=0)) < 0.02 * L   # closed into a circle


def test_stop_reason_names_the_load_factor():
    model, cons, tip = strip(n=24)
    Mmax = 2 * np.pi * EI / L
    loads = Loads(model).nodal_moment(tip, [0, -Mmax / tip.size, 0])
    res = solve_static(model, loads, cons, steps=1, max_iter=3, max_cuts=1)
    assert not res.converged
    assert "stopped at load factor 0" in res.message and "failed after 1 cuts" in res.message
    assert "no convergence in 3 iterations" in res.message
    with pytest.raises(ConvergenceError, match="stopped at load factor"):
        require_converged(res)


def test_result_records_newton_history():
    model, cons, tip = strip()
    loads = Loads(model).nodal_force(tip, [0, 0, 4.0 / tip.size])
    res = require_converged(solve_static(model, loads, cons, steps=10))
    assert len(res.steps) == 10
    for s in res.steps:
        assert len(s.residuals) == s.iterations + 1
        # Newton converges fast: the residual falls by orders of magnitude per iteration at the end
        r = np.array(s.residuals)
        assert r[-1] < 1e-6 * r[0] and r[-1] < 1e-2 * r[-2]
        assert s.iterations <= 8
    assert res.message.startswith("converged to load factor 1")


def test_symmetry_plane_half_model_equals_full_model():
    """A strip cut along its centre line with a symmetry condition (y fixed, director in
    the x-z plane) deflects like the full strip under the same load per width, here with
    nu = 0.3 so that the plate is really two-dimensional."""
    def run(width, ny, sym):
        X, conn = rectangle(L, width, 8, ny)
        model = ShellModel(X, conn, Section(H, Isotropic(E, 0.3)))
        root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
        tip = np.flatnonzero(np.isclose(X[:, 0], L))
        cons = Constraints(model.n_nodes).fix(root).clamp_director(root)
        if sym:
            cons.symmetry(np.flatnonzero(np.isclose(X[:, 1], width)), [0, 1, 0])
        # line load along the tip edge, 0.2 N per metre of width
        edges = np.stack([tip[:-1], tip[1:]], axis=1)
        loads = Loads(model).line_load(edges, [0, 0, 0.2])
        res = require_converged(solve_static(model, loads, cons, steps=4))
        return res.steps[-1].X[tip, 2].min(), res.steps[-1].X[tip, 2].max()
    full = run(1.0, 4, False)
    half = run(0.5, 2, True)
    assert np.isclose(half[0], full[0], rtol=1e-8) and np.isclose(half[1], full[1], rtol=1e-8)


@pytest.mark.parametrize("make, key", [
    (lambda X, c: ShellModel(X[:, :2], c, Section(0.1, Isotropic(1e6, 0.0))), "shape"),
    (lambda X, c: ShellModel(X, c + 100, Section(0.1, Isotropic(1e6, 0.0))), "outside"),
    (lambda X, c: ShellModel(X, c[:, ::-1], Section(0.1, Isotropic(1e6, 0.0)), directors=np.tile([0, 0, 1.0], (len(X), 1))), "oriented"),
    (lambda X, c: ShellModel(X, c, [Section(0.1, Isotropic(1e6, 0.0))], section_index=np.full(len(c), 3)), "section_index"),
])
def test_bad_model_input_is_refused(make, key):
    X, conn = rectangle(1.0, 1.0, 2, 2)
    with pytest.raises(ModelError, match=key):
        make(X, conn)


def test_bad_constraints_and_steps_are_refused():
    model, cons, tip = strip()
    with pytest.raises(ModelError, match="outside"):
        cons.fix([10 ** 6])
    with pytest.raises(ModelError, match="'w'"):
        cons.fix([0], "w")
    with pytest.raises(ModelError, match="coordinate axis"):
        cons.symmetry([0], [1, 1, 0])
    with pytest.raises(ModelError, match="steps"):
        solve_static(model, None, cons, steps=[0.5, 0.2])
    with pytest.raises(ModelError, match="constraints are for"):
        solve_static(model, None, Constraints(3))


def test_symmetry_needs_in_plane_reference_directors():
    """On a curved symmetric part the averaged normals at the symmetry edge lean out of
    the plane; projecting them during the solve would strain the unloaded shell.  The
    solver refuses, and project_directors makes the reference stress free."""
    from tire_core.meshes import cylinder
    X, conn = cylinder(25.0, 25.0, 4, 4, np.deg2rad(40), 0.0)
    model = ShellModel(X, conn, Section(0.25, Isotropic(4.32e8, 0.0)))
    crown = np.flatnonzero(np.isclose(X[:, 1], 0))
    cons = Constraints(model.n_nodes).symmetry(crown, [0, 1, 0])
    cons.fix(np.flatnonzero(np.isclose(X[:, 0], 25)), "yz").fix(np.flatnonzero(np.isclose(X[:, 0], 0)), "x")
    with pytest.raises(ModelError, match="project_directors"):
        solve_static(model, None, cons, steps=1)
    model.project_directors(crown, [0, 1, 0])
    res = require_converged(solve_static(model, None, cons, steps=1))
    assert np.abs(res.state.X - X).max() == 0.0 and res.steps[-1].energy == 0.0


def test_node_on_two_symmetry_planes_keeps_its_director_on_their_intersection():
    cons = Constraints(2).symmetry([0], [1, 0, 0]).symmetry([0], [0, 1, 0])
    free = cons.free_mask()
    assert free[0].tolist() == [False, False, True, False, False]
    assert free[1].all()
    from tire_core.director import nodal_bases
    D = np.array([[0.1, -0.2, 0.97], [0, 0, 1.0]])
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    D2, T2 = cons.apply_to_directors(D, nodal_bases(D))
    assert np.allclose(D2[0], [0, 0, 1])


def test_a_chattering_contact_stops_the_path_instead_of_creeping_for_ever():
    """Pressing a coarse tire (16 x 5) onto a sine road, Newton fails and succeeds in
    turn as contact points chatter in and out near load factor 0.61; each success used
    to reset the cut count, so the increments shrank without end and the call never
    returned.  It now stops, names the load factor, and says why."""
    from tire_core.errors import ConvergenceError
    from tire_core.force_element import TireForceElement
    from tire_core.road import Sine
    from tire_core.tire import build_tire
    tire = build_tire("paper", n_around=16, n_across=5)
    R0 = TireForceElement(tire, road=Sine(0.01, 1.0)).initialize([0.0, 0.0, 2.0]).unloaded_radius
    fe = TireForceElement(tire, road=Sine(0.01, 1.0))    # 4 contact points per edge, the default
    with pytest.raises(ConvergenceError, match=r"stalled at load factor 0\.\d+: increments below"):
        fe.initialize([0.0, 0.0, R0], [1, 0, 0, 0], [20 / 3.6, 0, 0], [0, 17.2, 0], vertical_load=5344.62)
