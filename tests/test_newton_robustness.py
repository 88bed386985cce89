"""Newton's method stops where the arithmetic does (issue 13, points 1-3).

* statics: a problem whose round-off floor lies far above 1e-8 of its force scale (a
  steel cantilever placed 100 m to 10 km from the origin, where the coordinates' units
  in the last place set the floor) converges with the defaults, gives the answer of the
  same problem at the origin, and says at what residual it stopped;
* the checked linear solve of statics repairs a slightly wrong factorization by
  iterative refinement, and falls back to SuperLU when refinement cannot;
* dynamics: the default tolerance does not make small loads vanish.
"""
import numpy as np
import pytest
import scipy.sparse as sp

from tire_core import Isotropic, Section, ShellModel
from tire_core import linsolve
from tire_core.constraints import Constraints
from tire_core.loads import Loads
from tire_core.meshes import rectangle
from tire_core.static import solve_static

L, B, T, E = 1.0, 0.1, 0.01, 2.1e11      # a steel strip: the floor of its residual is high


def offset_cantilever(offset, P):
    X, conn = rectangle(L, B, 16, 2, origin=(offset, offset, offset))
    model = ShellModel(X, conn, Section(T, Isotropic(E, 0.3)))
    x = X[:, 0] - offset
    root, tip = np.flatnonzero(np.isclose(x, 0.0)), np.flatnonzero(np.isclose(x, L))
    cons = Constraints(model.n_nodes).fix(root, "xyz").clamp_director(root)
    loads = Loads(model).nodal_force(tip, [0.0, 0.0, P / tip.size])
    res = solve_static(model, loads, cons, steps=1)
    w = float((res.state.X[tip, 2] - X[tip, 2]).mean())
    return res, w


@pytest.mark.parametrize("offset", [1e2, 1e4])
def test_static_newton_converges_at_a_round_off_floor_far_above_its_tolerance(offset):
    """At 100 m from the origin the residual of a 1 mN tip load cannot come below 1e-2 of
    its force scale (ulp(100 m) = 1.4e-14 m against 60 mm elements of a steel strip).
    Before issue 13 the load stepping halved the increment until it gave up ("stalled at
    load factor 0.00269"); now the iterate is accepted at the floor, and it is the answer:
    the tip deflection equals that of the strip at the origin to 1e-5 (the floor's
    corrections are 1e-14 m against 0.2 mm)."""
    P = 1e-3
    ref, w_ref = offset_cantilever(0.0, P)
    assert ref.converged and not ref.at_floor, ref.message
    # Euler-Bernoulli: w = P L^3 / (3 EI), 1.2 % softer from shear and the plate's nu
    EI = E * B * T ** 3 / 12
    assert 0.97 < w_ref / (P * L ** 3 / (3 * EI)) < 1.0
    res, w = offset_cantilever(offset, P)
    assert res.converged, res.message
    assert res.at_floor, "the residual floor at this offset lies above the tolerance: it must be reported"
    assert "round-off floor" in res.message and "residual" in res.message, res.message
    step = res.steps[-1]
    assert step.residuals[-1] > 1e-8 * np.abs(step.reactions).sum(), "not a problem whose floor is above 1e-8"
    assert abs(w / w_ref - 1.0) < 1e-5, f"at {offset:g} m: tip deflection {w:.9g} vs {w_ref:.9g} at the origin"


def _spd(n=60, seed=3):
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=0.1, random_state=rng) + sp.eye(n) * n
    return (A + A.T).tocsr(), rng.normal(size=n)


class _Off:
    """A factorization whose solves are wrong by a relative ``err`` (as a pivot
    perturbation may leave one)."""

    def __init__(self, K, err):
        self.lu, self.err = linsolve._superlu(K), err

    def solve(self, b):
        x = self.lu.solve(b)
        return x * (1.0 + self.err)


def test_checked_solve_refines_a_slightly_wrong_factorization(monkeypatch):
    K, b = _spd()
    monkeypatch.setattr(linsolve, "factorize", lambda K, backend=None: _Off(K, 1e-6))
    x, err = linsolve.solve_checked(K, b)
    assert err <= linsolve.CHECK_RTOL
    assert np.allclose(K @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_checked_solve_falls_back_to_superlu_when_refinement_cannot_repair(monkeypatch):
    K, b = _spd()
    monkeypatch.setattr(linsolve, "factorize", lambda K, backend=None: _Off(K, 0.9))
    x, err = linsolve.solve_checked(K, b, refinements=1)
    assert err <= linsolve.CHECK_RTOL
    assert linsolve.backward_error(K, x, b) == err


def test_checked_solve_says_when_no_solver_is_accurate(monkeypatch):
    K, b = _spd()
    monkeypatch.setattr(linsolve, "factorize", lambda K, backend=None: _Off(K, 0.9))
    with pytest.raises(RuntimeError, match=r"backward error .* needed"):
        linsolve.solve_checked(K, b, rtol=1e-30, refinements=0)


# -- dynamics: small loads are not lost in the tolerance ---------------------------------------
G = 9.80665


@pytest.fixture(scope="module")
def small_tire():
    from tire_core.tire import build_tire
    return build_tire("paper", n_around=32, n_across=8)


def test_a_tire_on_a_falling_rim_falls_at_g_and_weighs_nothing(small_tire):
    """The rim in free fall, given as any master would sample it: z = z0 - g t^2 / 2 and
    v = -g t at each communication point.  The inflated tire on it, force element
    defaults (rtol 1e-3): the tire falls with the rim, its momentum is -m g t (within 1 %
    after 10 ms), and once the start has passed (the first step knows no acceleration
    yet) the rim feels no weight (within 1 % of m g over the second half).  Before issue
    13 the tire's weight, 88 N, lay below the default tolerance beside the pressure
    forces: Newton took no iteration, the free nodes kept their velocity, and the rim
    carried them."""
    from tire_core.force_element import TireForceElement
    fe = TireForceElement(small_tire).initialize([0.0, 0.0, 0.6])
    m = float(fe.mass.M_phi.sum())
    h, n = 1e-4, 100
    Fz = []
    for k in range(n):
        t = k * h
        o = fe.advance(h, [0.0, 0.0, 0.6 - 0.5 * G * t * t], [1, 0, 0, 0], [0.0, 0.0, -G * t], [0, 0, 0])
        Fz.append(o["force"][2])
    P = fe.integrator.momenta(fe.state)[0]
    assert abs(P[2] / (-m * G * n * h) - 1.0) < 0.01, f"momentum {P[2]:.4g} vs -m g t = {-m * G * n * h:.4g} N s"
    late = np.abs(Fz[n // 2:]).max()
    assert late < 0.01 * m * G, f"rim force up to {late:.3g} N in free fall (weight {m * G:.1f} N)"


def test_the_steps_reduce_without_blas(small_tire, monkeypatch, rng):
    """The norms and dot products of the Newton loops are the project's own serial sums
    (newton.vnorm, vdot): equal to numpy's to round-off, and a rolling force-element
    step with its inflation and press-down calls neither np.linalg.norm nor np.dot, whose
    OpenBLAS threads (started for vectors of over 10k entries) made the main job several
    times slower on a 2-core machine with other jobs on it, and the sums depend on the
    thread count."""
    from tire_core.force_element import TireForceElement
    from tire_core.newton import vdot, vnorm
    a, b = rng.normal(size=(30000, 2)).T
    assert vnorm(a) == pytest.approx(np.linalg.norm(a), rel=1e-13)
    assert vdot(a, b) == pytest.approx(float(np.dot(a, b)), rel=1e-11, abs=1e-11 * vnorm(a) * vnorm(b))

    norm, dot = np.linalg.norm, np.dot

    def refuse_large(f):
        def call(*args, **kw):
            # per-row norms (axis given) do not reach BLAS; the vectors of this small tire
            # are 1-2k long, the default tire's 16-80k
            if kw.get("axis") is None and max(np.size(x) for x in args[:2]) > 500:
                raise AssertionError("a BLAS reduction of a large vector in the solver's loop")
            return f(*args, **kw)
        return call
    monkeypatch.setattr(np.linalg, "norm", refuse_large(norm))
    monkeypatch.setattr(np, "dot", refuse_large(dot))
    fe = TireForceElement(small_tire).initialize([0.0, 0.0, 0.3], velocity=[5.0, 0.0, 0.0], vertical_load=3000.0)
    z = fe.initial_position[2]
    for k in range(3):
        fe.advance(1e-3, [5e-3 * k, 0.0, z], [1, 0, 0, 0], [5.0, 0.0, 0.0], [0.0, 5.0 / 0.31, 0.0])
    assert fe.outputs["force"][2] > 1e3


def test_a_tire_on_a_held_rim_balances_its_weight_by_the_rim_force(small_tire):
    """The rim held still in the air: the impulse of gravity and of the rim on the tire
    equals the tire's momentum, m g t + integral F dt = -P (F: force of the tire on
    the rim), within 1 % of m g t over 10 ms.  Before issue 13 the rim force stayed at
    the beads' weight and nothing else moved."""
    from tire_core.force_element import TireForceElement
    fe = TireForceElement(small_tire).initialize([0.0, 0.0, 0.6])
    m = float(fe.mass.M_phi.sum())
    h, n = 1e-4, 100
    impulse = 0.0
    for _ in range(n):
        impulse += h * fe.advance(h, [0.0, 0.0, 0.6], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])["force"][2]
    P = fe.integrator.momenta(fe.state)[0][2]
    t = n * h
    assert abs(-m * G * t - impulse - P) < 0.01 * m * G * t, \
        f"momentum {P:.4g} N s, gravity {-m * G * t:.4g}, rim impulse on the tire {-impulse:.4g}"
    assert impulse < -0.5 * m * G * t * 0.1, "the rim carries more than the beads' weight once the tire sags"


# -- the one Newton loop (issue 14): why it stops, and its policies -----------------------------
from tire_core.director import nodal_bases  # noqa: E402
from tire_core import newton  # noqa: E402


class _Cubic(newton.NewtonProblem):
    """x^3 = c at the three translations of one node (the director stays): Newton's
    iteration converges quadratically from x = 1; ``wrong`` turns the correction round."""

    def __init__(self, c, wrong=False, singular=False, fresh=True):
        self.c = np.asarray(c, float)
        self.free_flat, self.n_nodes, self.size, self.where = np.arange(3), 1, 1.0, "the cubic"
        self.wrong, self.singular, self.fresh = wrong, singular, fresh
        self.calls = {"rejected": 0, "failed": 0, "accepted": 0}

    def evaluate(self, s):
        rf = s.X[0] ** 3 - self.c
        return newton.Evaluation(rf, float(np.linalg.norm(rf)), float(np.linalg.norm(self.c)))

    def converged(self, s, ev):
        return ev.rn <= 1e-12 * ev.scale

    def direction(self, s, ev):
        if self.singular:
            raise newton.SolveFailed("singular on purpose")
        du = -ev.rf / (3.0 * s.X[0] ** 2)
        fresh, self.fresh = self.fresh, True     # the first correction from a "reused" tangent
        return (-du if self.wrong else du), fresh

    def accepted(self, alpha, du, ev, ev_new):
        self.calls["accepted"] += 1

    def rejected(self):
        self.calls["rejected"] += 1
        self.wrong = False

    def failed(self):
        self.calls["failed"] += 1


def _one_node(x=1.0):
    D = np.array([[0.0, 0.0, 1.0]])
    return newton.State(np.full((1, 3), x), D, nodal_bases(D))


def test_newton_loop_converges_and_leaves_its_start_alone():
    start = _one_node()
    r = newton.solve(_Cubic([8.0, 27.0, 1.0]), start, 20)
    assert r.converged and r.status == newton.CONVERGED and r.message == "converged"
    assert np.allclose(r.state.X, [[2.0, 3.0, 1.0]], rtol=1e-12)
    assert 4 <= r.iterations <= 8 and len(r.residuals) == r.iterations + 1
    assert np.all(start.X == 1.0), "the start state was modified"


@pytest.mark.parametrize("case, status, words", [
    (dict(c=[1.5, 1.2, 1.0], max_iter=2), newton.MAX_ITERATIONS, "no convergence in 2 iterations (the cubic)"),
    (dict(c=[8.0, 27.0, 1.0], wrong=True), newton.DIVERGED, "diverged"),
    (dict(c=[np.nan, 1.0, 1.0]), newton.NOT_FINITE, "residual not finite at iteration 0 (the cubic)"),
    (dict(c=[8.0, 1.0, 1.0], singular=True), newton.SOLVE_FAILED, "(the cubic): singular on purpose"),
])
def test_newton_loop_says_why_and_where_it_stopped(case, status, words):
    max_iter = case.pop("max_iter", 6)
    p = _Cubic(**case)
    r = newton.solve(p, _one_node(), max_iter)
    assert not r.converged and r.status == status, r.message
    assert words in r.message, r.message
    assert p.calls["failed"] == 1 and r.where == "the cubic"
    if status in (newton.MAX_ITERATIONS, newton.DIVERGED):
        assert f"residual {r.residual:.3e}" in r.message


def test_backtracking_rejects_a_stale_step_that_does_not_descend_and_damps_a_fresh_one():
    # from a reused tangent: rejected, the problem asked again at the same iterate
    p = _Cubic([8.0, 27.0, 1.0], wrong=True, fresh=False)
    r = newton.solve(p, _one_node(), 20, newton.Backtracking())
    assert r.converged and p.calls["rejected"] == 1
    assert r.residuals[0] == r.residuals[1], "a rejected step leaves the iterate where it was"
    # a full step that overshoots x^3 = 1e-3 from x = 1 by far is damped, not rejected
    p = _Cubic([1e-3, 1e-3, 1e-3])
    full = newton.solve(p, _one_node(), 40)
    damped = newton.solve(_Cubic([1e-3, 1e-3, 1e-3]), _one_node(), 40, newton.Backtracking())
    assert full.converged and damped.converged
    assert np.allclose(damped.state.X, 0.1, rtol=1e-10)


def test_statics_with_a_line_search_reach_the_same_equilibrium():
    """The line search is a policy of the one loop that statics may use too: on the
    Sze strip under a small end shear it ends where the full steps do.  (It costs
    iterations there: a good Newton step from the flat strip raises the residual norm
    before it falls, as the membrane strains of the rotation enter; statics keep the
    full step by default.)"""
    X, conn = rectangle(10.0, 1.0, 16, 1)
    model = ShellModel(X, conn, Section(0.1, Isotropic(1.2e6, 0.0)))
    root, tip = np.flatnonzero(np.isclose(X[:, 0], 0.0)), np.flatnonzero(np.isclose(X[:, 0], 10.0))
    cons = Constraints(model.n_nodes).fix(root).clamp_director(root)
    loads = Loads(model).nodal_force(tip, [0.0, 0.0, 0.01 / tip.size])
    a = solve_static(model, loads, cons, steps=1)
    b = solve_static(model, loads, cons, steps=1, line_search=newton.Backtracking())
    assert a.converged and b.converged, b.message
    w = a.state.X[tip, 2] - X[tip, 2]
    assert np.allclose(b.state.X[tip, 2] - X[tip, 2], w, rtol=1e-6, atol=0), "another equilibrium"


def test_static_residual_returns_its_round_off_instead_of_keeping_it():
    from tire_core.static import NewtonSolver, State
    X, conn = rectangle(1.0, 0.1, 4, 1)
    model = ShellModel(X, conn, Section(0.01, Isotropic(E, 0.3)))
    solver = NewtonSolver(model, None, Constraints(model.n_nodes))
    out = solver.residual(State.reference(model), 1.0)
    assert len(out) == 6 and out[5] >= 0.0
    assert not hasattr(solver, "noise")


def test_a_residual_that_jumped_up_is_no_round_off_floor():
    """The floor test: a stall (the residual not halved) after a correction of round-off
    size.  A residual that jumped far above the least of the iteration is not a stall but
    a discontinuity (the pressure correction's amplified round-off once made a dropped
    tire's residual jump from 3.6e-7 to 59 N between iterates 1.3e-14 m apart, and it was
    accepted as converged)."""
    tiny = newton.FLOOR_ULPS * newton.EPS * 0.3
    assert newton.at_round_off_floor([126.0, 3.6e-7, 3.4e-7], tiny, 0.3)            # a stall
    assert not newton.at_round_off_floor([126.0, 3.6e-7, 58.9], tiny, 0.3)          # a jump
    assert not newton.at_round_off_floor([126.0, 3.6e-7, 3.4e-7], 10 * tiny, 0.3)   # still moving
    assert newton.at_round_off_floor([1e-3, 4e-7, 3.8e-6], tiny, 0.3)               # within FLOOR_RISE
