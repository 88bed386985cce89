"""The parallel assembly (tire_core/coloring.py): the colouring is valid, and the shell,
contact and mass kernels give the same force, tangent, energy and statistics bit for bit
on 1, 2 and 3 threads (a step must repeat exactly for the FMU's state rollback)."""
import os

import numba
import numpy as np
import pytest

from conftest import random_state
from tire_core import Isotropic, ModelError, Section, ShellModel
from tire_core import coloring
from tire_core.assembly import DofMap, internal
from tire_core.coloring import RUN, check_colors, greedy_colors, set_threads
from tire_core.contact import Contact
from tire_core.dynamics import DynamicState, MidpointIntegrator
from tire_core.element import element_strains, shell_assemble, shell_force
from tire_core.loads import Loads
from tire_core.mass import MassMatrix
from tire_core.meshes import cylinder, rectangle, sphere
from tire_core.road import Cleat

#: thread counts compared: 3 splits the colours unevenly (on 2 cores, 3 runs on 2 threads)
COUNTS = (1, 2, 3)


@pytest.fixture(autouse=True)
def _restore_threads():
    old = coloring.threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    yield
    set_threads(old)


def _meshes():
    return {"cylinder-odd-ring": cylinder(0.3, 0.2, 4, 7)[1],       # a closed ring of 7: more than 4 colours
            "plate": rectangle(1.0, 0.5, 5, 3)[1],
            "sphere": sphere(1.0, 3)[1]}


@pytest.mark.parametrize("run", [1, 4, RUN])
@pytest.mark.parametrize("name", sorted(_meshes()))
def test_colouring_covers_every_element_once_and_no_colour_shares_a_node(name, run):
    conn = _meshes()[name]
    cptr, bptr, order = greedy_colors(conn, run)
    assert cptr[0] == 0 and cptr[-1] == len(bptr) - 1 and np.all(np.diff(cptr) > 0)
    assert bptr[0] == 0 and bptr[-1] == len(conn) and np.all(np.diff(bptr) >= 1) and np.all(np.diff(bptr) <= run)
    assert np.array_equal(np.sort(order), np.arange(len(conn)))         # each element exactly once
    for c in range(len(cptr) - 1):
        runs = [order[bptr[r]:bptr[r + 1]] for r in range(cptr[c], cptr[c + 1])]
        for members in runs:                                              # a run: consecutive elements
            assert np.array_equal(members, np.arange(members[0], members[0] + len(members)))
        nodes = np.concatenate([np.unique(conn[members]) for members in runs])
        assert np.unique(nodes).size == nodes.size, f"colour {c} has two runs on one node"
    assert check_colors(conn, (cptr, bptr, order))
    assert len(cptr) - 1 <= 8
    # a wrong colouring is seen as one: every run in one colour
    if len(cptr) > 2:
        assert not check_colors(conn, (np.array([0, len(bptr) - 1]), bptr, order))


def test_a_structured_mesh_gets_four_balanced_colours():
    cptr, bptr, _ = greedy_colors(rectangle(1.0, 1.0, 8, 6)[1])
    assert np.array_equal(np.diff(cptr), [12, 12, 12, 12]) and np.array_equal(bptr, np.arange(49))


def _on_each_count(fn):
    """fn() on each thread count of COUNTS (set past set_threads' cap at numba's thread
    count); the results, flattened to arrays."""
    out = []
    for n in COUNTS:
        coloring._threads[:] = [n]
        res = fn()
        out.append([np.atleast_1d(np.asarray(r, float)) for r in res])
    return out


def _assert_identical(results):
    for other in results[1:]:
        for a, b in zip(results[0], other):
            assert np.array_equal(a, b)


def _cylinder():
    X, c = cylinder(0.3, 0.2, 4, 7)
    return ShellModel(X, c, Section(0.01, Isotropic(1e7, 0.3)), fibre_angle=0.2)


def test_static_force_tangent_and_energy_are_the_same_on_any_thread_count(rng):
    model = _cylinder()
    X, D, T = random_state(model, rng, pos_amp=0.02, rot_amp=0.2)
    dofs = DofMap(model.conn, np.ones((model.n_nodes, 5), bool))

    def evaluate():
        noise = np.zeros(1)
        f6, data, W = internal(model, X, D, T, dofs, noise=noise)
        return f6, data, W, noise

    res = _on_each_count(evaluate)
    _assert_identical(res)
    # and the same as with the colouring computed on the spot (no colours given)
    f6 = np.zeros((model.n_nodes, 6))
    data, noise = np.zeros(dofs.nnz), np.zeros(1)
    W = shell_assemble((X, D, T), (X, D, T), (model.conn, model.s0, model.Dw), model.s0, 1.0, 0.0, dofs.pos, f6,
                       data, noise, True, True)
    assert np.array_equal(f6, res[0][0]) and np.array_equal(data, res[0][1]) and W == res[0][2][0]


def test_midpoint_force_tangent_energy_and_strains_are_the_same_on_any_thread_count(rng):
    model = _cylinder()
    X0, D0, _ = random_state(model, rng)
    X1, D1, T1 = random_state(model, rng, rigid=False)
    X1 = X0 + 0.1 * (X1 - model.X0)
    E0 = element_strains(X0, D0, model.conn, model.s0)
    Xm, Dm = 0.5 * (X0 + X1), 0.5 * (D0 + D1)
    ref = (model.conn, model.s0, model.Dw)
    dofs = DofMap(model.conn, np.ones((model.n_nodes, 5), bool))

    def evaluate():
        f_a, n_a, data = np.zeros((model.n_nodes, 6)), np.zeros(1), np.zeros(dofs.nnz)
        W_a = shell_assemble((Xm, Dm, T1), (X1, D1, T1), ref, E0, 0.5, 0.3, dofs.pos, f_a, data, n_a, True, False,
                             model.colors)
        f_b, n_b, E1 = np.zeros((model.n_nodes, 6)), np.zeros(1), np.empty_like(E0)
        W_b = shell_force((Xm, Dm), (X1, D1), ref, E0, 0.5, 0.3, f_b, n_b, True, True, E1, model.colors)
        return f_a, data, W_a, n_a, f_b, W_b, n_b, E1

    res = _on_each_count(evaluate)
    _assert_identical(res)
    f_a, _, W_a, n_a, f_b, W_b, n_b, E1 = res[0]
    assert np.array_equal(f_a, f_b) and W_a == W_b and np.array_equal(n_a, n_b)
    assert np.array_equal(E1, element_strains(X1, D1, model.conn, model.s0))


def _plate_on_cleat(penalty=1e9):
    X, c = rectangle(0.3, 0.3, 6, 6)
    X = X[:, [1, 0, 2]] + [0.0, 0.0, 0.011]      # director -z, towards the road
    model = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4, density=1100.0)))
    contact = Contact(model, Cleat(0.01, 0.02, x=0.15, edge=0.004), penalty=penalty, points=3, friction=0.8,
                      elements=np.arange(3, model.n_elements))
    return model, contact


def test_contact_and_mass_kernels_are_the_same_on_any_thread_count(rng):
    model, contact = _plate_on_cleat()
    assert check_colors(model.conn[contact.elements], contact.colors)
    dofs = DofMap(model.conn, np.ones((model.n_nodes, 5), bool))
    X0, D0, T0 = random_state(model, rng, pos_amp=0.002, rot_amp=0.05, rigid=False)
    X0[:, 2] -= 0.002
    X1 = X0 + 1e-4 * rng.normal(size=X0.shape)
    H0 = 1e-5 * rng.normal(size=(contact.history_size, 3))
    mass = MassMatrix(model)

    def evaluate():
        report = {}
        H1 = np.empty_like(H0)
        f = contact.force_step(model, X0, D0, X1, D0, 1.0, 1e-4, H0, H1, report=report)
        cs = report["contact"]
        data = np.zeros(dofs.nnz)
        contact.tangent_step(model, X0, D0, X1, D0, T0, T0, 1.0, 1e-4, dofs, data, H0)
        mass.add_tangent(3.0, T0, T0, dofs.pos, data)
        patch = contact.patch(X0, D0)
        return (f, H1, data, patch, cs.points, cs.normal_force, cs.max_penetration, cs.unconverged,
                cs.friction_force)

    res = _on_each_count(evaluate)
    _assert_identical(res)
    assert res[0][4][0] >= 10, "too few points in contact to test the contact kernel"


def test_a_dynamic_step_with_contact_is_the_same_on_any_thread_count():
    model, contact = _plate_on_cleat(penalty=1e7)
    integ = MidpointIntegrator(model, loads=Loads(model).add(contact))
    # 0.05 mm above the cleat, falling onto it and sliding at 1 m/s
    st = DynamicState.rigid(model, [1.0, 0.0, -1.0], [0.0, 0.0, 0.0], X=model.X0 + [0.0, 0.0, 0.0009])

    def evaluate():
        integ.forget_factorization()
        s, fz = st, []
        for _ in range(6):
            s, info = integ.step(s, 2e-5)
            assert info.converged
            fz.append(info.loads["contact"].normal_force)
        return s.X, s.D, s.V, s.W, s.H, info.reaction, fz

    res = _on_each_count(evaluate)
    _assert_identical(res)
    assert np.count_nonzero(res[0][6]) >= 2, "the plate did not land on the cleat"


def test_the_thread_count_is_checked_and_capped(monkeypatch):
    import tire_core
    assert tire_core.set_threads is set_threads
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)      # (restored after the test)
    set_threads(1)
    assert "OMP_WAIT_POLICY" not in os.environ
    set_threads(2)          # more than one thread: OpenMP's threads sleep between loops
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    set_threads(2)          # a policy the user set is kept
    assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"
    with pytest.raises(ModelError):
        set_threads(0)
    with pytest.raises(ModelError):
        set_threads("two")
    set_threads(10 ** 6)
    assert coloring.threads() == numba.config.NUMBA_NUM_THREADS
    assert set_threads(1) == numba.config.NUMBA_NUM_THREADS and coloring.threads() == 1
    # the environment is read once, at the first use
    monkeypatch.setattr(coloring, "_threads", [])
    monkeypatch.setenv(coloring.THREADS_ENV, "1")
    assert coloring.threads() == 1
    monkeypatch.setattr(coloring, "_threads", [])
    monkeypatch.setenv(coloring.THREADS_ENV, "")
    assert coloring.threads() == coloring.DEFAULT_THREADS
    monkeypatch.setattr(coloring, "_threads", [])
    monkeypatch.setenv(coloring.THREADS_ENV, "-2")
    with pytest.raises(ModelError):
        coloring.threads()
