"""Dynamics: the modified midpoint rule conserves energy and momenta, and a cantilever
vibrates at its closed-form frequency."""
import numpy as np
import pytest

from conftest import released_strip
from tire_core import Isotropic, Section, ShellModel
from tire_core.dynamics import DynamicState, MidpointIntegrator, simulate
from tire_core.loads import Load, Loads
from tire_core.mass import MassMatrix
from tire_core.meshes import rectangle
from tire_core.tire import build_tire


def test_mass_matrix_carries_the_mass_and_rotary_inertia():
    """sum M_phi = rho h A; sum M_d = rho h^3/12 A (consistent mass, eq. 7)."""
    X, c = rectangle(2.0, 0.5, 4, 2)
    model = ShellModel(X, c, Section(0.01, Isotropic(2e11, 0.3, density=7800.0)))
    M = MassMatrix(model)
    assert np.isclose(M.total, 7800 * 0.01 * 1.0)
    assert np.isclose(M.M_d.sum(), 7800 * 0.01 ** 3 / 12 * 1.0)
    # a rigid translation carries momentum m v and energy m v^2 / 2
    V = np.tile([1.0, -2.0, 0.5], (model.n_nodes, 1))
    assert np.allclose(M.linear_momentum(V), 78.0 * np.array([1.0, -2.0, 0.5]))
    assert np.isclose(M.kinetic_energy(V, np.zeros_like(V)), 0.5 * 78.0 * 5.25)


@pytest.fixture(scope="module")
def free_flight():
    """A coarse tire thrown with spin and translation plus random velocities (so that it
    deforms), no road, no pressure, 1000 steps of 0.1 ms."""
    tire = build_tire("paper", n_around=24, n_across=6)
    integ = MidpointIntegrator(tire.model, rtol=1e-11)
    st = DynamicState.rigid(tire.model, [3.0, 0.5, -1.0], [0.5, 30.0, 2.0])
    st.V += 0.5 * np.random.default_rng(0).normal(size=st.V.shape)
    hist = []

    def record(s, info):
        hist.append((sum(integ.energy(s)), *integ.momenta(s), info.iterations, np.abs(np.linalg.norm(s.D, axis=1) - 1).max()))
    E0 = sum(integ.energy(st))
    L0, J0 = integ.momenta(st)
    end = simulate(integ, st, 1e-4, 0.1, callback=record)
    return integ, st, end, E0, L0, J0, hist


def test_free_flight_conserves_energy_and_momenta(free_flight):
    integ, st, end, E0, L0, J0, hist = free_flight
    E = np.array([h[0] for h in hist])
    L = np.array([h[1] for h in hist])
    J = np.array([h[2] for h in hist])
    assert len(hist) == 1000
    assert np.abs(E / E0 - 1).max() < 1e-8, f"energy drift {np.abs(E / E0 - 1).max():.2e}"
    assert np.abs(L - L0).max() / np.linalg.norm(L0) < 1e-8
    assert np.abs(J - J0).max() / np.linalg.norm(J0) < 1e-8
    assert max(h[4] for h in hist) < 1e-14, "directors left the unit sphere"
    # the motion is not trivial: the tire deformed (strain energy came and went) and turned
    _, W = integ.energy(end)
    assert W > 1e-3 * E0
    assert np.linalg.norm(end.X.mean(axis=0) - st.X.mean(axis=0)) > 0.2


def test_step_reuses_the_end_strains_of_the_step_it_continues(free_flight):
    """A step that continues the last one starts from that step's end strains, kept from
    its last residual: they must be the strains of the returned state, bit for bit (else
    the energy of the next step would be measured from another configuration)."""
    from tire_core.element import element_strains
    integ, _, end, *_ = free_flight
    m = integ.model
    new, info = integ.step(end, 1e-4)
    assert info.converged
    assert new.carry is not None and new.carry.V0 is end.V
    assert np.array_equal(new.carry.E, element_strains(new.X, new.D, m.conn, m.s0))
    assert new.copy().carry is None, "a copy starts a new motion"


def test_cantilever_first_bending_frequency():
    """Released from a static tip deflection, the strip vibrates at
    f1 = 1.8751^2 / (2 pi) sqrt(EI / (rho A L^4)) (Euler-Bernoulli; e.g. Blevins, Formulas
    for Natural Frequency and Mode Shape, 1979, table 8-1), energy kept."""
    integ, s, f1, tip, dt = released_strip()
    w, E_tot = [], []

    def record(state, info):
        w.append(state.X[tip, 2].mean())
        E_tot.append(sum(integ.energy(state)))
    simulate(integ, s, dt, 300 * dt, callback=record)
    w = np.array(w)
    t = dt * np.arange(1, len(w) + 1)
    k = np.flatnonzero(np.diff(np.sign(w)) != 0)
    tz = t[k] - w[k] * dt / (w[k + 1] - w[k])          # zero crossings, linear interpolation
    period = 2 * np.mean(np.diff(tz))
    assert abs(1 / period / f1 - 1) < 0.01, f"f = {1 / period:.3f} Hz vs {f1:.3f} Hz"
    assert np.abs(np.array(E_tot) / E_tot[0] - 1).max() < 1e-8


def test_free_flight_with_inflation_pressure_conserves_energy_and_momenta():
    """The cavity closed by the rim band (pressure on it passed to the beads), 2 bar
    applied at once to the spinning, flying tire, which then breathes: T + W - p V and
    both momenta stay constant over 1000 steps.  The pressure force of each step is the
    discrete gradient of ``Pressure.force_step``."""
    from tire_core.pressure import Pressure
    tire = build_tire("paper", n_around=24, n_across=6)
    pressure = Pressure(tire.model, 2.0e5, closure=tire.rim_band())
    loads = Loads(tire.model).add(pressure)
    integ = MidpointIntegrator(tire.model, loads=loads, rtol=1e-11)
    st = DynamicState.rigid(tire.model, [3.0, 0.5, -1.0], [0.5, 30.0, 2.0])
    E0 = integ.total_energy(st)
    L0, J0 = integ.momenta(st)
    scale = 2.0e5 * pressure.volume(st.X)          # p V, the largest energy term
    hist = []
    simulate(integ, st, 1e-4, 0.1, callback=lambda s, i: hist.append(
        (integ.total_energy(s), *integ.momenta(s), integ.energy(s)[1], pressure.volume(s.X))))
    E = np.array([h[0] for h in hist])
    L = np.array([h[1] for h in hist])
    J = np.array([h[2] for h in hist])
    assert len(hist) == 1000
    assert np.abs(E - E0).max() / scale < 1e-8, f"energy drift {np.abs(E - E0).max() / scale:.2e} of p V"
    assert np.abs(L - L0).max() / np.linalg.norm(L0) < 1e-8
    assert np.abs(J - J0).max() / np.linalg.norm(J0) < 1e-8
    # the pressure did work: the tire took up strain energy and its volume grew
    assert max(h[3] for h in hist) > 1e-3 * scale
    assert max(h[4] for h in hist) > 1.01 * pressure.volume(tire.model.X0)


def test_midpoint_force_alone_would_not_conserve_the_pressure_energy():
    """Without the correction of force_step the energy error is visible: the test above
    can fail."""
    from tire_core.pressure import Pressure
    tire = build_tire("paper", n_around=24, n_across=6)
    pressure = Pressure(tire.model, 2.0e5, closure=tire.rim_band())
    loads = Loads(tire.model).add(_MidpointOnly(pressure))
    integ = MidpointIntegrator(tire.model, loads=loads, rtol=1e-11)
    st = DynamicState.rigid(tire.model, [0.0, 0.0, 0.0], [0.0, 30.0, 0.0])
    E0 = integ.total_energy(st)
    s = simulate(integ, st, 1e-4, 0.01)
    assert abs(integ.total_energy(s) - E0) / (2.0e5 * pressure.volume(st.X)) > 1e-8


class _MidpointOnly(Load):
    """A pressure seen only through force/tangent/potential: the protocol's default
    midpoint step, no discrete gradient."""

    def __init__(self, p):
        self.p, self.closure = p, p.closure

    def force(self, *a, report=None):
        return self.p.force(*a)

    def tangent(self, *a):
        return self.p.tangent(*a)

    def potential(self, *a):
        return self.p.potential(*a)
