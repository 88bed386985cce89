"""Friction and rolling: the step Jacobian with contact and friction against finite
differences, rolling resistance of the right sign and size, braking force against the
slip, and the fixed-axle cleat test on a coarse mesh."""
import numpy as np
import pytest

from tire_core import Isotropic, ModelError, Section, ShellModel
from tire_core.contact import Contact
from tire_core.director import nodal_bases, update_directors
from tire_core.dynamics import MidpointIntegrator, StepStart
from tire_core.element import element_strains
from tire_core.loads import Loads
from tire_core.meshes import rectangle
from tire_core.newton import State
from tire_core.road import Flat, Sine
from tire_core.rolling import ROLLING_SETTINGS, RollingSetup, cleat_setup, run
from tire_core.tire import build_tire


_CASES = {
    "flat-frictionless": (Flat(-0.0015), 0.0, "brush", 1e8, 0.0),
    "flat-viscous": (Flat(-0.0015), 0.8, "viscous", 1e8, 0.0),
    "sine-viscous": (Sine(0.001, 0.05, z0=-0.0015), 0.8, "viscous", 1e8, 0.0),
    # brush law: sticking (cap mu p/kt = 12 mm above the 0.3 mm of a step), from a
    # deflected start, and sliding (cap 12 um) on the turning normal of the sine road
    "flat-brush-stick": (Flat(-0.0015), 0.8, "brush", 1e8, 1e-4),
    "sine-brush-stick": (Sine(0.001, 0.05, z0=-0.0015), 0.8, "brush", 1e8, 1e-4),
    "sine-brush-sliding": (Sine(0.001, 0.05, z0=-0.0015), 0.8, "brush", 1e11, 1e-5),
}


@pytest.mark.parametrize("case", list(_CASES))
def test_step_jacobian_with_contact_and_friction_matches_central_differences(case):
    """A plate facing down, pressed into the road and sliding at 0.3 m/s: the Jacobian
    of the midpoint step (shell, inertia, null-space projector, contact at the midpoint,
    friction: the velocity-regularised law from the slip, or the brush law from the
    tread deflection at the start of the step) is the derivative of the step residual."""
    road, mu, law, kt, u0 = _CASES[case]
    X, c = rectangle(0.1, 0.1, 3, 3)
    X = np.ascontiguousarray(X[:, [1, 0, 2]])   # C order, as the solver's own arrays (one compile)
    m = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4, density=1000.0)))
    con = Contact(m, road, 1e9, points=3, friction=mu, v_reg=0.05, friction_model=law, tread_stiffness=kt)
    integ = MidpointIntegrator(m, loads=Loads(m).add(con))
    rng = np.random.default_rng(0)
    dt = 1e-3
    X0, D0 = m.X0.copy(), m.D0.copy()
    V0, W0 = np.tile([0.3, 0.1, 0.0], (m.n_nodes, 1)), np.zeros_like(X0)
    X1 = X0 + dt * V0 + 1e-4 * rng.normal(size=X0.shape)
    D1, T1 = update_directors(D0, nodal_bases(D0), 0.01 * rng.normal(size=(m.n_nodes, 2)))
    E0 = element_strains(X0, D0, m.conn, m.s0)
    H0 = u0 * rng.normal(size=(integ.n_history, 3))
    H1 = np.zeros_like(H0)
    start = StepStart(X0, D0, V0, W0, E0, H0, dt, 1.0)
    r5, _, data, _, _ = integ.tangent(start, State(X1, D1, T1))
    report = {}
    integ.residual(start, State(X1, D1, T1), H1=H1, report=report)
    cs = report["contact"]
    assert cs.points > 20
    if mu and law == "brush" and kt < 1e10:
        # sticking: about the spring force kt A (0 + 0.3 mm)/2 on the 0.01 m^2 plate
        assert np.linalg.norm(cs.friction_force) > 0.5 * kt * 0.01 * 0.3e-3 / 2
    elif mu:
        assert np.linalg.norm(cs.friction_force) > 0.1 * cs.normal_force * mu
    if law == "brush" and mu:
        assert integ.n_history == con.elements.size * 9
        moved = np.linalg.norm(H1, axis=1).max()
        # sticking: the deflection follows the 0.3 mm of the step; sliding: held at the cap
        assert (moved > 1e-4) if kt < 1e10 else (0 < moved < 3e-5), f"tread deflection {moved:.2e} m"
    else:
        assert integ.n_history == 0
    K = integ.dofs.matrix(data).toarray()
    n, h = m.n_nodes * 5, 1e-8
    Kfd = np.empty((n, n))
    for j in range(n):
        du = np.zeros(n)
        du[j] = h
        f = du.reshape(-1, 5)
        Dp, Tp = update_directors(D1, T1, f[:, 3:])
        Dq, Tq = update_directors(D1, T1, -f[:, 3:])
        rp = integ.residual(start, State(X1 + f[:, :3], Dp, Tp))[0].ravel()
        rq = integ.residual(start, State(X1 - f[:, :3], Dq, Tq))[0].ravel()
        Kfd[:, j] = (rp - rq) / (2 * h)
    # entry-wise relative error (floored at 1e-4 of the largest entry, the finite
    # difference noise), so that the small director couplings count too
    err = np.abs(K - Kfd) / (np.abs(Kfd) + 1e-4 * np.abs(Kfd).max())
    assert err.max() < 1e-3, f"step Jacobian off by {err.max():.2e} (entry-wise)"


def test_brush_law_sticks_as_a_spring_and_slides_at_the_coulomb_force():
    """A flat plate pressed 1 mm into flat ground and moved sideways rigidly: every
    contact point has the same penetration and tangential motion, so the closed forms
    hold exactly.  Normal force N = eps g A.  Sticking, the tread deflects with the
    plate and the friction is the spring's midpoint force kt A (u0 + u1)/2.  Moved
    past the cap mu N/(kt A), the deflection stays at the cap and, from a capped start,
    the friction is mu N (Coulomb)."""
    X, c = rectangle(0.1, 0.1, 2, 2)
    X = np.ascontiguousarray(X[:, [1, 0, 2]])   # C order, as the solver's own arrays (one compile)
    m = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4, density=1000.0)))
    eps, mu, kt, g, A = 1e9, 0.8, 1e8, 1e-3, 0.01
    # the outer surface chi = phi + h/2 d lies 1 mm below the ground
    road = Flat(float((X[:, 2] + 0.002 * m.D0[:, 2])[0]) + g)
    con = Contact(m, road, eps, points=3, friction=mu, tread_stiffness=kt)
    loads = Loads(m).add(con)
    nh = loads.history_size
    N = eps * g * A
    cap = mu * N / (kt * A)
    dt = 1e-3

    def step(u, H0):
        H1 = np.zeros((nh, 3))
        X1 = X + np.array([u, 0.0, 0.0])
        f = loads.force_step(X, m.D0, X1, m.D0, 1.0, dt, H0, H1)
        return f[:, :3].sum(axis=0), H1

    F, H1 = step(0.2 * cap, np.zeros((nh, 3)))
    assert F[2] == pytest.approx(N, rel=1e-12)
    assert F[0] == pytest.approx(-0.5 * kt * A * 0.2 * cap, rel=1e-12)
    assert np.allclose(H1, [0.2 * cap, 0.0, 0.0], rtol=1e-12, atol=0)
    F, H1 = step(0.5 * cap, H1)                    # on from 0.2 cap to 0.7 cap
    assert F[0] == pytest.approx(-0.5 * kt * A * 0.9 * cap, rel=1e-12)
    F, H1 = step(2.0 * cap, H1)                    # past the cap: slides
    assert np.allclose(H1, [cap, 0.0, 0.0], rtol=1e-12, atol=0)
    F, H1 = step(1.0 * cap, H1)                    # sliding on from the cap
    assert F[0] == pytest.approx(-mu * N, rel=1e-12)
    F, H1 = step(-0.5 * cap, H1)                   # reversed: sticks again, unloading
    assert np.allclose(H1, [0.5 * cap, 0.0, 0.0], rtol=1e-12, atol=0)
    assert F[0] == pytest.approx(-0.5 * kt * A * 1.5 * cap, rel=1e-12)
    # lifted off the ground: no force, and the deflection is gone
    Ha = np.ones((nh, 3))
    Fa = loads.force_step(X, m.D0, X + [0, 0, 0.01], m.D0, 1.0, dt, H1, Ha)
    assert np.abs(Fa).max() == 0.0 and np.all(Ha == 0.0)


def test_friction_input_is_checked():
    X, c = rectangle(0.1, 0.1, 1, 1)
    m = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4)))
    with pytest.raises(ModelError, match="friction coefficient"):
        Contact(m, Flat(), 1e9, friction=-0.1)
    with pytest.raises(ModelError, match="v_reg"):
        Contact(m, Flat(), 1e9, friction=0.5, v_reg=0.0)
    with pytest.raises(ModelError, match="friction model 'coulomb' is not one of brush, viscous"):
        Contact(m, Flat(), 1e9, friction=0.5, friction_model="coulomb")
    with pytest.raises(ModelError, match=r"tread stiffness = -1.0 must be finite and > 0 \[N/m\^3\]"):
        Contact(m, Flat(), 1e9, friction=0.5, tread_stiffness=-1.0)


def test_a_state_without_the_tread_deflections_of_the_loads_is_refused():
    """The brush law's tread deflections are part of the state: a state carrying another
    number of them (from another contact set-up) is refused, with both shapes named."""
    from tire_core.dynamics import DynamicState
    X, c = rectangle(0.1, 0.1, 2, 2)
    m = ShellModel(X, c, Section(0.004, Isotropic(1e7, 0.4, density=1000.0)))
    integ = MidpointIntegrator(m, loads=Loads(m).add(Contact(m, Flat(-0.01), 1e9, points=3, friction=0.8)))
    assert integ.n_history == 4 * 9
    st = DynamicState.at_rest(m)
    st.H = np.zeros((5, 3))
    with pytest.raises(ModelError, match=r"load history of shape \(5, 3\), the loads need \(36, 3\)"):
        integ.step(st, 1e-3)
    st.H = None                                  # none: all zero, accepted
    assert integ.step(st, 1e-3)[0] is not None


@pytest.fixture(scope="module")
def tire():
    return build_tire("paper", n_around=32, n_across=8)


def _means(tire, slip):
    s = RollingSetup(tire, 0.02, speed=5.0, slip=slip)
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
    """Rim spinning slower than free rolling: the road pulls the tire back, the force on
    the rim is backwards and the torque on it brakes.  The brush law's slip curve
    (Pacejka 2012, sec. 3.2): under a small slip (5 %) the tread sticks over part of the
    patch and the force stays well below mu Fz; under a large one (30 %) the whole
    patch slides and the force is the Coulomb limit mu Fz (mu = 1)."""
    F, M = _means(tire, -0.05)
    assert -0.9 * F[2] < F[0] < -0.2 * F[2], f"braking force {F[0]:.0f} N at Fz = {F[2]:.0f} N"
    assert M[1] > 0                       # the braking torque on the rim
    F2, M2 = _means(tire, -0.30)
    assert -1.02 * F2[2] < F2[0] < -0.95 * F2[2], f"sliding force {F2[0]:.0f} N at Fz = {F2[2]:.0f} N"
    assert M2[1] > M[1]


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
    iteration to within the Newton tolerance; with the same rule for refreshing the
    factorization, Broyden's updates take fewer iterations than plain modified Newton.
    (Plain modified Newton with the default refresh rule fails a step within max_iter
    here, and the halved step would be another discretization: it refreshes more.)"""
    import copy
    s = RollingSetup(tire, 0.02, speed=5.0, settings=ROLLING_SETTINGS.with_(**{"solver.rtol": 1e-8}))
    plain = copy.deepcopy(s)
    plain.integrator.predictor, plain.integrator.broyden = "velocity", False
    plain.integrator.contraction = 0.2
    no_broyden = copy.deepcopy(s)
    no_broyden.integrator.broyden = False
    r = run(s, 0.004, dt=2e-4)
    r0 = run(plain, 0.004, dt=2e-4)
    r1 = run(no_broyden, 0.004, dt=2e-4)
    scale = np.abs(r0.force).max()
    for other in (r0, r1):
        assert np.abs(r.force - other.force).max() < 1e-6 * scale
        assert np.abs(r.moment - other.moment).max() < 1e-6 * np.abs(r0.moment).max() + 1e-6
    assert r.iterations.sum() < 0.85 * r1.iterations.sum()
