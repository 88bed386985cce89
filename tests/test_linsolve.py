"""The sparse direct solvers of the tangent (tire_core.linsolve): both backends solve the
tire's dynamic tangent, agree with each other, keep PARDISO's analysis while the pattern
holds, refuse a replaced factorization, copy without their factors, and name a bad
choice; PARDISO's single-precision factors give Newton directions that leave the
converged solution as it is."""
import copy

import numpy as np
import pytest
import scipy.sparse as sp

from tire_core import ModelError
from tire_core.linsolve import LinearSolver, factorize, pardiso_available, pardiso_threads, resolve_backend
from tire_core.rolling import RollingSetup, run
from tire_core.tire import build_tire

needs_pardiso = pytest.mark.skipif(not pardiso_available(), reason="Intel MKL (PARDISO) is not installed")


@pytest.fixture(scope="module")
def setup():
    return RollingSetup(build_tire("paper", n_around=24, n_across=6), 0.02, speed=5.0, slip=-0.02)


@pytest.fixture(scope="module")
def tangent(setup):
    """The midpoint rule's tangent of a pressed, rolling, braked tire (pressure,
    contact and friction in it: not symmetric)."""
    integ = setup.integrator
    st = setup.state
    from tire_core.element import element_strains
    m = integ.model
    dt = 1e-4
    E0 = element_strains(st.X, st.D, m.conn, m.s0)
    X1 = st.X + dt * st.V
    from tire_core.dynamics import StepStart
    from tire_core.newton import State
    start = StepStart(st.X, st.D, st.V, st.W, E0, np.zeros((integ.n_history, 3)), dt, 1.0)
    data = integ.tangent(start, State(X1, st.D, st.T))[2]
    return integ.dofs.matrix(data).tocsr()


def _rel_residual(K, x, b):
    return np.linalg.norm(K @ x - b) / np.linalg.norm(b)


def test_superlu_solves_the_unsymmetric_tangent(tangent):
    K = tangent
    asym = abs(K - K.T).max() / abs(K).max()
    assert asym > 1e-6, "the test matrix should not be symmetric"
    b = np.random.default_rng(0).standard_normal(K.shape[0])
    x = LinearSolver("superlu").factorize(K).solve(b)
    assert _rel_residual(K, x, b) < 1e-10


@needs_pardiso
def test_pardiso_agrees_with_superlu_and_repeats_bit_for_bit(tangent):
    K = tangent
    b = np.random.default_rng(1).standard_normal(K.shape[0])
    x_s = LinearSolver("superlu").factorize(K).solve(b)
    solver = LinearSolver("pardiso")
    x_p = solver.factorize(K).solve(b)
    assert _rel_residual(K, x_p, b) < 1e-10
    assert np.linalg.norm(x_p - x_s) < 1e-8 * np.linalg.norm(x_s)
    # one thread: the same factorization and solve give the same bits (FMU rollback)
    assert np.array_equal(solver.factorize(K).solve(b), x_p)


@needs_pardiso
def test_pardiso_keeps_its_analysis_and_refuses_a_replaced_factorization(tangent):
    K = tangent
    b = np.ones(K.shape[0])
    solver = LinearSolver("pardiso")
    f1 = solver.factorize(K)
    handle = solver._handle
    pattern = handle.pattern
    K2 = K.copy()
    K2.data *= 1.5
    f2 = solver.factorize(K2)
    assert handle.pattern is pattern              # numeric phase only
    assert np.allclose(f2.solve(b) * 1.5, LinearSolver("superlu").factorize(K).solve(b), rtol=1e-8)
    with pytest.raises(RuntimeError, match="replaced"):
        f1.solve(b)
    # another pattern: analysed anew, and solved right
    n = 50
    A = sp.random(n, n, density=0.1, random_state=3, format="csr") + 10 * sp.eye(n, format="csr")
    x = solver.factorize(A).solve(np.ones(n))
    assert handle.pattern is not pattern
    assert _rel_residual(A, x, np.ones(n)) < 1e-12


def test_copies_start_without_a_factorization(tangent):
    for backend in ("superlu", "pardiso") if pardiso_available() else ("superlu",):
        solver = LinearSolver(backend)
        f = solver.factorize(tangent)
        assert copy.deepcopy(f) is None
        twin = copy.deepcopy(solver)
        assert twin.backend == backend and twin._handle is None


def test_a_bad_backend_is_named(monkeypatch):
    with pytest.raises(ModelError, match=r"linear solver 'umfpack' is not one of auto, superlu, pardiso"):
        LinearSolver("umfpack")
    with pytest.raises(ModelError, match=r"linear solver precision 'half' is not one of double, single"):
        LinearSolver("superlu", "half")
    monkeypatch.setenv("SHELLTIRE_LINEAR_SOLVER", "mumps")
    with pytest.raises(ModelError, match=r"SHELLTIRE_LINEAR_SOLVER='mumps' is not one of auto, superlu, pardiso"):
        resolve_backend()
    monkeypatch.setenv("SHELLTIRE_PARDISO_THREADS", "two")
    with pytest.raises(ModelError, match=r"SHELLTIRE_PARDISO_THREADS='two' must be a whole number >= 1"):
        pardiso_threads()
    monkeypatch.setenv("SHELLTIRE_PARDISO_THREADS", "2")
    assert pardiso_threads() == 2
    monkeypatch.setenv("SHELLTIRE_LINEAR_SOLVER", "superlu")
    assert LinearSolver().backend == "superlu"
    assert factorize(sp.eye(3, format="csr") * 2.0).solve(np.ones(3)).tolist() == [0.5, 0.5, 0.5]


@needs_pardiso
def test_a_rolling_run_is_the_same_with_either_backend(setup):
    """Braking slip, 10 steps: the rim force with PARDISO equals SuperLU's to 1e-9 of
    its size (both solve each Newton step to round-off)."""
    forces = {}
    for backend in ("superlu", "pardiso"):
        s = copy.deepcopy(setup)
        s.integrator.linear = LinearSolver(backend)
        s.integrator.rtol = 1e-10
        forces[backend] = run(s, 1e-3, dt=1e-4).force
    scale = np.abs(forces["superlu"]).max()
    assert np.abs(forces["pardiso"] - forces["superlu"]).max() < 1e-9 * scale


@needs_pardiso
def test_single_precision_pardiso_solves_to_float32_accuracy(tangent):
    """float32 factors: the relative residual is that of single precision (float32 eps
    6e-8 times the conditioning), far from double's, and copies keep the precision."""
    K = tangent
    b = np.random.default_rng(2).standard_normal(K.shape[0])
    solver = LinearSolver("pardiso", "single")
    x = solver.factorize(K).solve(b)
    assert x.dtype == np.float64
    r_single = _rel_residual(K, x, b)
    r_double = _rel_residual(K, LinearSolver("pardiso").factorize(K).solve(b), b)
    assert r_single < 1e-3, f"single-precision residual {r_single:.2e}"
    assert r_single > 1e3 * r_double, "the factors should be float32"
    assert copy.deepcopy(solver).precision == "single"


@needs_pardiso
def test_single_precision_factors_leave_the_rolling_solution_as_it_is(setup):
    """The integrator's default (single-precision factors) against double: Newton judges
    convergence on the double-precision residual, so at rtol 1e-10 the rim force agrees
    to 1e-9 of its size over 10 braked rolling steps."""
    assert setup.integrator.linear.precision == "single"
    forces = {}
    for precision in ("double", "single"):
        s = copy.deepcopy(setup)
        s.integrator.linear = LinearSolver("pardiso", precision)
        s.integrator.rtol = 1e-10
        forces[precision] = run(s, 1e-3, dt=1e-4).force
    scale = np.abs(forces["double"]).max()
    assert np.abs(forces["single"] - forces["double"]).max() < 1e-9 * scale
