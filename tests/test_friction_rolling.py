"""Friction and rolling: the step Jacobian with contact and friction against finite
differences, rolling resistance of the right sign and size, braking force against the
slip, and the fixed-axle cleat test on a coarse mesh."""
import numpy as np
import pytest

from tire_core import Isotropic, ModelError, Section, ShellModel
from tire_core.contact import Contact
from tire_core.director import nodal_bases, update_directors
from tire_core.dynamics import MidpointIntegrator
from tire_core.element import element_strains
from tire_core.loads import Loads
from tire_core.meshes import rectangle
from tire_core.road import Flat, Sine
from tire_core.rolling import RollingSetup, cleat_setup, run
from tire_core.tire import build_tire


@pytest.mark.parametrize("road, mu", [(Flat(-0.0015), 0.0), (Flat(-0.0015), 0.8), (Sine(0.001, 0.05, z0=-0.0015), 0.8)],
                         ids=["flat-frictionless", "flat-friction", "sine-friction"])
def test_step_jacobian_with_contact_and_friction_matches_central_differences(road, mu):
    """A plate facing down, pressed into the road and sliding at 0.3 m/s: the Jacobian
    of the midpoint step (shell, inertia, null-space projector, contact at the midpoint,
    regularised friction from the slip) is the derivative of the step residual."""
    X, c = rectangle(0.1, 0.1, 3, 3)
    X = X[:, [1, 0, 2]]
    m = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4, density=1000.0)))
    con = Contact(m, road, 1e9, points=3, friction=mu, v_reg=0.05)
    integ = MidpointIntegrator(m, loads=Loads(m).add(con))
    rng = np.random.default_rng(0)
    dt = 1e-3
    X0, D0 = m.X0.copy(), m.D0.copy()
    V0, W0 = np.tile([0.3, 0.1, 0.0], (m.n_nodes, 1)), np.zeros_like(X0)
    X1 = X0 + dt * V0 + 1e-4 * rng.normal(size=X0.shape)
    D1, T1 = update_directors(D0, nodal_bases(D0), 0.01 * rng.normal(size=(m.n_nodes, 2)))
    E0 = element_strains(X0, D0, m.conn, m.s0)
    r5, _, data, _, _ = integ._residual(X0, D0, V0, W0, X1, D1, T1, E0, dt, 1.0, True)
    assert con.active_points > 20
    if mu:
        assert np.linalg.norm(con.friction_force) > 0.1 * con.normal_force * mu
    K = integ.dofs.matrix(data).toarray()
    n, h = m.n_nodes * 5, 1e-8
    Kfd = np.empty((n, n))
    for j in range(n):
        du = np.zeros(n)
        du[j] = h
        f = du.reshape(-1, 5)
        Dp, Tp = update_directors(D1, T1, f[:, 3:])
        Dq, Tq = update_directors(D1, T1, -f[:, 3:])
        rp = integ._residual(X0, D0, V0, W0, X1 + f[:, :3], Dp, Tp, E0, dt, 1.0, False)[0].ravel()
        rq = integ._residual(X0, D0, V0, W0, X1 - f[:, :3], Dq, Tq, E0, dt, 1.0, False)[0].ravel()
        Kfd[:, j] = (rp - rq) / (2 * h)
    # entry-wise relative error (floored at 1e-4 of the largest entry, the finite
    # difference noise), so that the small director couplings count too
    err = np.abs(K - Kfd) / (np.abs(Kfd) + 1e-4 * np.abs(Kfd).max())
    assert err.max() < 1e-3, f"step Jacobian off by {err.max():.2e} (entry-wise)"


def test_friction_input_is_checked():
    X, c = rectangle(0.1, 0.1, 1, 1)
    m = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4)))
    with pytest.raises(ModelError, match="friction coefficient"):
        Contact(m, Flat(), 1e9, friction=-0.1)
    with pytest.raises(ModelError, match="v_reg"):
        Contact(m, Flat(), 1e9, friction=0.5, v_reg=0.0)


@pytest.fixture(scope="module")
def tire():
    return build_tire(n_around=32, n_across=8)


def _means(tire, slip):
    s = RollingSetup(tire, 2.5e5, 0.02, speed=5.0, slip=slip)
    r = run(s, 0.03, dt=2e-4)
    half = len(r.t) // 2
    return r.force[half:].mean(axis=0), r.moment[half:].mean(axis=0)


def test_free_rolling_has_a_rolling_resistance_of_the_right_sign(tire):
    """Fixed axle at 20 mm deflection, 5 m/s, friction 1.0, damping on.  Free rolling is
    where the rim carries no torque (My = 0); interpolated between two spins, the force
    on the rim there points backwards (resistance), with a coefficient -Fx/Fz of
    0.001-0.03 (passenger tires: about 0.007-0.012, e.g. Pacejka 2012, sec. 9.2)."""
    F0, M0 = _means(tire, 0.0)
    F1, M1 = _means(tire, 0.03)
    assert M0[1] * M1[1] < 0, f"the two spins must bracket free rolling: My = {M0[1]:.1f}, {M1[1]:.1f}"
    w = M0[1] / (M0[1] - M1[1])
    Fx = F0[0] + w * (F1[0] - F0[0])
    Fz = F0[2] + w * (F1[2] - F0[2])
    assert -0.03 * Fz < Fx < -0.001 * Fz, f"rolling resistance force {Fx:.1f} N at Fz = {Fz:.0f} N"


def test_braking_slip_gives_a_force_against_the_slip(tire):
    """Rim spinning 5 % slower than free rolling: the patch slides forward, the road
    pulls the tire back, the force on the rim is backwards and about mu Fz."""
    F, M = _means(tire, -0.05)
    assert F[0] < -0.5 * F[2], f"braking force {F[0]:.0f} N at Fz = {F[2]:.0f} N"
    assert F[0] > -1.05 * F[2]           # not more than the friction limit mu Fz
    assert M[1] > 0                       # and the braking torque on the rim


def test_fixed_axle_cleat_run_shows_the_fz_and_fx_spikes(tire):
    """Coarse mesh over the 10 x 20 mm cleat at 20 km/h: Fz and Fx leave their rolling
    values by far while the cleat passes through the contact patch."""
    s = cleat_setup(tire, 20 / 3.6, approach=0.03)      # meets the tread at x = 0.03 m
    r = run(s, 0.04, dt=2e-4)
    x = r.x
    before = (x > 0.01) & (x < 0.03)
    over = np.abs(x - s.cleat_x) < 0.06
    Fz0, Fx0 = r.force[before, 2].mean(), r.force[before, 0].mean()
    assert r.force[over, 2].max() > Fz0 + 500, "no Fz spike over the cleat"
    assert np.abs(r.force[over, 0] - Fx0).max() > 300, "no Fx spike over the cleat"
    assert np.all(np.isfinite(r.force))


def test_cleat_inside_the_pressed_tire_is_refused(tire):
    """A cleat closer to the axle than the front of the pressed tread would start the run
    with the cleat inside the tread: the setup refuses it and names the distance.  The
    default position is clear: in the static state the cleat road gives the contact
    force of the flat ground."""
    with pytest.raises(ModelError, match=r"cleat_x = 0.1 m puts the cleat into the pressed tire; it must be at least 0\.1"):
        cleat_setup(tire, 20 / 3.6, cleat_x=0.10)
    s = cleat_setup(tire, 20 / 3.6)
    st, m = s.state, tire.model
    on_cleat = s.contact.force(m, st.X, st.D, 1.0)
    s.contact.road = Flat(s.ground)
    on_flat = s.contact.force(m, st.X, st.D, 1.0)
    assert np.abs(on_flat).max() > 100.0                     # the tire stands on the ground
    assert np.abs(on_cleat - on_flat).max() < 1e-9 * np.abs(on_flat).max()


def test_chord_predictor_and_broyden_change_only_the_iteration(tire):
    """The default start (chord of the last step) and the Broyden updates of the reused
    factorization reach the solution of the plain endpoint-velocity / modified-Newton
    iteration to within the Newton tolerance, in fewer iterations."""
    import copy
    s = RollingSetup(tire, 2.5e5, 0.02, speed=5.0, rtol=1e-8)
    plain = copy.deepcopy(s)
    plain.integrator.predictor, plain.integrator.broyden = "velocity", False
    # plain modified Newton needs the strict refresh rule to finish a step within
    # max_iter; a halved step would be another discretization, not another iteration
    plain.integrator.contraction = 0.2
    r = run(s, 0.004, dt=2e-4)
    r0 = run(plain, 0.004, dt=2e-4)
    scale = np.abs(r0.force).max()
    assert np.abs(r.force - r0.force).max() < 1e-6 * scale
    assert np.abs(r.moment - r0.moment).max() < 1e-6 * np.abs(r0.moment).max() + 1e-6
    assert r.iterations.sum() < r0.iterations.sum()
