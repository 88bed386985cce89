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
    return build_tire(n_around=32, n_across=8)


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
