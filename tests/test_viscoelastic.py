"""The viscoelastic (Prony series) rubber damping of tire_core.viscoelastic: a loss
factor held constant over a band, a midpoint step that dissipates exactly what the law
says and never creates energy, a tangent that is the derivative of the residual, and a
vibrating strip that decays at the rate of the complex modulus."""
import numpy as np
import pytest

from conftest import released_strip
from tire_core import Isotropic, Section, ShellModel
from tire_core.constraints import Constraints
from tire_core.director import update_directors
from tire_core.dynamics import DynamicState, MidpointIntegrator, simulate
from tire_core.errors import ModelError
from tire_core.meshes import cylinder
from tire_core.newton import State
from tire_core.viscoelastic import Prony, make_prony


# -- the law in the frequency domain ------------------------------------------------------------
@pytest.mark.parametrize("eta, band", [(0.1, (10.0, 1000.0)), (0.2, (1.0, 2000.0))])
def test_constant_loss_series_holds_its_loss_factor_over_the_band(eta, band):
    """The fitted series' loss factor is within 5 % of eta across the band, and its
    storage modulus rises over the band as a constant-loss material's must (causality,
    Kramers-Kronig): the constant-Q modulus ~ (i omega)^(2 gamma), tan(pi gamma) = eta
    (Kjartansson, J. Geophys. Res. 84 (1979) 4737, eq. 2-4), so by the factor
    (f_high / f_low)^((2 / pi) arctan eta); here within 10 %."""
    p = Prony.constant_loss(eta, *band)
    f = np.geomspace(*band, 200)
    assert np.abs(p.loss_factor(f) / eta - 1).max() < 0.05
    rise = p.storage_ratio(band[1]) / p.storage_ratio(band[0])
    kk = (band[1] / band[0]) ** (2 / np.pi * np.arctan(eta))
    assert rise - 1 == pytest.approx(kk - 1, rel=0.10)
    # relaxed: no stiffening at zero frequency, and all branches positive
    assert p.storage_ratio(1e-9) == pytest.approx(1.0, abs=1e-6)
    assert min(p.moduli) > 0 and min(p.times) > 0


def test_kelvin_voigt_loss_grows_where_the_series_does_not():
    """Kelvin-Voigt (eta = beta omega) tuned to the series at 10 Hz is ten times lossier
    at 100 Hz; the series is not (the reason for the law, issue 16)."""
    p = Prony.constant_loss(0.15, 1.0, 1000.0)
    beta = p.loss_factor(10.0) / (2 * np.pi * 10.0)
    assert beta * 2 * np.pi * 100.0 / p.loss_factor(100.0) == pytest.approx(10.0, rel=0.1)


@pytest.mark.parametrize("args, words", [
    (((0.1, -0.2), (1e-3, 1e-2)), "modulus 1 = -0.2"),
    (((0.1,), (1e-3, 1e-2)), "1 moduli"),
    (((0.1,), (float("nan"),)), "relaxation time 0 = nan"),
])
def test_bad_series_is_refused_naming_the_value(args, words):
    with pytest.raises(ModelError, match=words):
        Prony(*args)


@pytest.mark.parametrize("args, words", [((1.5, 1.0, 10.0), "loss factor 1.5"), ((0.1, 10.0, 1.0), "band")])
def test_bad_constant_loss_is_refused(args, words):
    with pytest.raises(ModelError, match=words):
        Prony.constant_loss(*args)
    assert make_prony(0.0) is None


# -- the midpoint step ---------------------------------------------------------------------
def test_step_dissipates_what_the_law_says_and_never_creates_energy():
    """Kinetic + strain + branch energy falls by exactly the step's dissipation (to the
    Newton tolerance, 1e-9 of the energy over 200 steps), the dissipation of every step
    is >= 0, and the total never rises; with Kelvin-Voigt damping on as well."""
    prony = Prony((0.15, 0.1), (1 / (2 * np.pi * 8.0), 1 / (2 * np.pi * 80.0)))
    integ, s, f1, tip, dt = released_strip(damping=2e-5, viscoelastic=prony)
    E0 = integ.total_energy(s)
    total, lost, lost_steps = [], [0.0], []

    def record(state, info):
        total.append(integ.total_energy(state))
        lost_steps.append(info.dissipation)
        lost.append(lost[-1] + info.dissipation)
    simulate(integ, s, dt, 200 * dt, callback=record)
    total, lost = np.array(total), np.array(lost[1:])
    assert np.abs(total + lost - E0).max() < 1e-9 * E0
    assert min(lost_steps) > 0.0
    assert np.all(np.diff(total) <= 1e-12 * E0)
    assert lost[-1] > 0.5 * E0          # and it does damp: over half the energy is gone in 2.4 periods


def test_vibrating_strip_decays_at_the_rate_of_the_complex_modulus():
    """A stiffness-proportional law leaves the undamped modes uncoupled, so the first
    bending mode is a one-degree-of-freedom oscillator with the branch:
    m tau s^3 + m s^2 + k (1 + g) tau s + k = 0, k/m = (2 pi f1)^2 (the characteristic
    equation of m x'' + k (x + g z) = 0, z' = x' - z / tau).  The strip's decay rate and
    frequency are those of its complex root, to 3 % and 1 %."""
    g, tau = 0.2, 1 / (2 * np.pi * 8.4)
    integ, s, f1, tip, dt = released_strip(viscoelastic=Prony((g,), (tau,)))
    w = []
    simulate(integ, s, dt, 400 * dt, callback=lambda state, info: w.append(state.X[tip, 2].mean()))
    w = np.array(w)
    t = dt * np.arange(1, w.size + 1)
    k = np.flatnonzero(np.diff(np.sign(w)) != 0)
    tz = t[k] - w[k] * dt / (w[k + 1] - w[k])
    period = 2 * np.mean(np.diff(tz))
    # the envelope: the extreme of each half period, fitted in log
    peaks = [(t[a:b][np.argmax(np.abs(w[a:b]))], np.abs(w[a:b]).max()) for a, b in zip(k[:-1], k[1:])]
    tp, ap = np.array(peaks).T
    sigma = -np.polyfit(tp, np.log(ap), 1)[0]
    wn2 = (2 * np.pi * f1) ** 2
    roots = np.roots([tau, 1.0, (1 + g) * tau * wn2, wn2])
    r = roots[np.argmax(roots.imag)]
    assert sigma == pytest.approx(-r.real, rel=0.03)
    assert 2 * np.pi / period == pytest.approx(r.imag, rel=0.01)
    # and it is not the undamped strip's: it decays, and it is stiffer
    assert -r.real > 0.03 * r.imag and r.imag > 2 * np.pi * f1 * 1.02


def test_midpoint_tangent_with_branches_matches_central_differences(rng):
    """The step tangent (Kelvin-Voigt and two branches on, from a state whose branch
    strains are not zero) is the derivative of the step residual, by central
    differences over the free unknowns of a curved orthotropic-free shell patch."""
    X, conn = cylinder(0.3, 0.2, 3, 2, angle=np.pi / 2)
    model = ShellModel(X, conn, Section(0.01, Isotropic(1e8, 0.3, density=1100.0)))
    prony = Prony((0.3, 0.2), (1e-3, 1e-2))
    cons = Constraints(model.n_nodes).fix(np.arange(3)).clamp_director(np.arange(3))
    integ = MidpointIntegrator(model, cons, damping=1e-4, viscoelastic=prony)
    dt = 2e-4
    X0 = model.X0 + 1e-3 * rng.normal(size=X.shape)
    s0 = DynamicState(0.0, X0, model.D0.copy(), 0.5 * rng.normal(size=X.shape), np.zeros_like(X))
    s0.Z = 1e-3 * rng.normal(size=(2, model.n_elements, model.s0.shape[1]))
    start = integ._start(s0, dt)
    assert np.abs(start.offset).max() > 0
    x = integ._predict(s0, dt, False)
    K = integ.dofs.matrix(integ.tangent(start, x)[2]).toarray()
    free = integ.dofs.free_flat

    def r_of(u):
        full = np.zeros(model.n_nodes * 5)
        full[free] = u
        full = full.reshape(-1, 5)
        D2, T2 = update_directors(x.D, x.T, full[:, 3:])
        return integ.residual(start, State(x.X + full[:, :3], D2, T2))[0].ravel()[free]
    n, h = integ.dofs.n_free, 1e-7
    Kfd = np.column_stack([(r_of(h * e) - r_of(-h * e)) / (2 * h) for e in np.eye(n)])
    assert np.abs(K - Kfd).max() < 1e-5 * np.abs(K).max()
