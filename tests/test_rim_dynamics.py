"""The rim as a moving boundary: quaternion kinematics, extrapolated rim pose, rim loads
in a dynamic run, and material damping."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tire_core import ModelError
from tire_core.contact import Contact
from tire_core.dynamics import DynamicState, MidpointIntegrator, simulate
from tire_core.experiments import inflate, lowest_point
from tire_core.loads import Loads
from tire_core.pressure import Pressure
from tire_core.rim import RimMotion, rim_load
from tire_core.road import Flat
from tire_core.rotation import check_unit, quat_from_rotvec, quat_multiply, quat_to_matrix
from tire_core.settings import Settings
from tire_core.tire import build_tire


def test_quaternion_conventions_match_scipy():
    """e0 scalar first; R(q) x rotates body into global (scipy's as_matrix, which takes
    the scalar last)."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        w = rng.normal(size=3)
        q = quat_from_rotvec(w)
        R = Rotation.from_rotvec(w).as_matrix()
        assert np.allclose(quat_to_matrix(q), R, atol=1e-14)
        w2 = rng.normal(size=3)
        R2 = Rotation.from_rotvec(w2).as_matrix()
        assert np.allclose(quat_to_matrix(quat_multiply(quat_from_rotvec(w2), q)), R2 @ R, atol=1e-14)
    with pytest.raises(ModelError, match="norm 1.1"):
        check_unit([1.1, 0, 0, 0])
    with pytest.raises(ModelError, match="finite"):
        check_unit([np.nan, 0, 0, 1])


def test_rim_pose_is_extrapolated_with_constant_velocities():
    tire = build_tire("paper", n_around=16, n_across=6)
    rim = RimMotion(tire)
    q0 = quat_from_rotvec([0.1, 0.2, -0.3])
    rim.set(1.0, [0.5, 0.0, 0.3], q0, [10.0, 0.0, -1.0], [0.0, 30.0, 0.0])
    X, D = rim.pose(1.02)
    R = Rotation.from_rotvec([0.0, 0.6, 0.0]).as_matrix() @ quat_to_matrix(q0)
    assert np.allclose(X, [0.7, 0.0, 0.28] + rim.P_rim @ R.T, atol=1e-12)
    assert np.allclose(D, rim.D_rim @ R.T, atol=1e-12)
    # velocity = time derivative of the pose
    h = 1e-6
    Xp, Dp = rim.pose(1.02 + h)
    Xm, Dm = rim.pose(1.02 - h)
    V, W = rim.velocity(1.02)
    assert np.allclose(V, (Xp - Xm) / (2 * h), atol=1e-7) and np.allclose(W, (Dp - Dm) / (2 * h), atol=1e-7)
    with pytest.raises(ModelError, match="rim quaternion"):
        rim.set(0.0, [0, 0, 0], [0.9, 0, 0, 0], [0, 0, 0], [0, 0, 0])


def test_spinning_rim_balances_the_tire_momenta():
    """Rim spinning at 60 rad/s about its axis, tire starting as a rigid spin: the
    centrifugal load makes the tire grow and lag in torsion, so the rim carries a moment
    about the axis, but no net force (symmetry), and the angular impulse the rim gives
    equals the change of the tire's angular momentum (the discrete balance of the
    midpoint rule)."""
    tire = build_tire("paper", n_around=24, n_across=6)
    rim = RimMotion(tire)
    om = np.array([0.0, 60.0, 0.0])
    rim.set(0.0, [0.0, 0.0, 0.0], [1, 0, 0, 0], [0.0, 0.0, 0.0], om)
    integ = MidpointIntegrator(tire.model, motion=rim)
    st = DynamicState.rigid(tire.model, [0, 0, 0], om)
    _, J0 = integ.momenta(st)
    dt = 2e-4
    loads_seen = []
    prev = [st]

    def record(s, info):
        loads_seen.append(rim_load(tire, rim, prev[0], s, info))
        prev[0] = s
    end = simulate(integ, st, dt, 0.02, callback=record)
    F = np.array([f for f, _ in loads_seen])
    M = np.array([m for _, m in loads_seen])
    _, J1 = integ.momenta(end)
    # centripetal force of one bead ring, m r w^2, is about 1e3 N: the net is orders below
    assert np.abs(F).max() < 1e-6 and np.abs(M[:, [0, 2]]).max() < 1e-6
    # the moment on the rim is real, and it is what turns the tire: dJ = -sum M dt
    assert np.abs(M[:, 1]).max() > 1.0
    assert np.allclose(J1 - J0, -dt * M.sum(axis=0), rtol=1e-8, atol=1e-10 * np.linalg.norm(J0))
    # and the tire grew under the centrifugal load
    r = np.hypot(end.X[:, 0], end.X[:, 2]) - np.hypot(tire.model.X0[:, 0], tire.model.X0[:, 2])
    assert r.max() > 1e-5


def test_impulse_of_the_rim_force_balances_momentum_and_contact():
    """Rim lowered at 0.5 m/s onto flat ground from just above it, pressure on: the
    impulse of the force of the rim on the tire plus the contact impulse equals the
    change of the tire's momentum (discrete balance of the midpoint rule)."""
    tire = build_tire("paper", n_around=32, n_across=8)
    m = tire.model
    inf = inflate(tire, 2.0e5)
    low = lowest_point(tire, inf.state)
    contact = Contact(m, Flat(low[2] - 0.001), 2e9, elements=tire.contact_elements, points=3)
    loads = Loads(m).add(Pressure(m, 2.0e5, closure=tire.rim_band(), follow_load_factor=False)).add(contact)
    rim = RimMotion(tire)
    v = np.array([0.0, 0.0, -0.5])
    rim.set(0.0, [0, 0, 0], [1, 0, 0, 0], v, [0, 0, 0])
    integ = MidpointIntegrator(m, loads=loads, motion=rim, damping=1e-4)
    st = DynamicState(0.0, inf.state.X.copy(), inf.state.D.copy(), np.tile(v, (m.n_nodes, 1)), np.zeros((m.n_nodes, 3)))
    P0 = integ.mass.linear_momentum(st.V)
    dt = 2e-4

    def step(s, h, halvings=6):
        """s advanced by h, halved where Newton fails (as dynamics.advance), with the
        impulses of the rim and of the contact on the tire over each step taken."""
        new, info = integ.step(s, h)
        if new is not None:
            return new, h * info.reaction[tire.bead, :3].sum(axis=0), h * info.loads["contact"].normal_force
        assert halvings > 0, info.reason
        mid, r1, c1 = step(s, 0.5 * h, halvings - 1)
        end, r2, c2 = step(mid, 0.5 * h, halvings - 1)
        return end, r1 + r2, c1 + c2

    imp_rim, imp_contact = np.zeros(3), np.zeros(3)
    end = st
    for _ in range(50):
        end, r, c = step(end, dt)
        imp_rim += r
        imp_contact[2] += c
    P1 = integ.mass.linear_momentum(end.V)
    assert imp_contact[2] > 1.0, "the tire must really hit the ground"
    err = np.abs(P1 - P0 - imp_rim - imp_contact)
    assert err.max() < 1e-6 * np.abs(imp_contact).max(), f"momentum balance off by {err}"


def test_material_damping_gives_the_rayleigh_damping_ratio():
    """Kelvin-Voigt damping with time beta damps mode i with zeta_i = beta omega_i / 2
    (stiffness-proportional Rayleigh damping, e.g. Chopra, Dynamics of Structures, 2012,
    eq. 11.4.5); the energy falls monotonically."""
    from conftest import released_strip
    integ, s, f1, tip, dt = released_strip()
    zeta_target = 0.01
    beta = 2 * zeta_target / (2 * np.pi * f1)
    integ, s, f1, tip, dt = released_strip(damping=beta)
    w, E = [], []
    simulate(integ, s, dt, 400 * dt, callback=lambda st, i: (w.append(st.X[tip, 2].mean()), E.append(sum(integ.energy(st)))))
    w = np.array(w)
    peaks = [w[k] for k in range(1, len(w) - 1) if w[k] > w[k - 1] and w[k] >= w[k + 1] and w[k] > 0]
    zeta = np.log(peaks[0] / peaks[-1]) / (2 * np.pi * (len(peaks) - 1))
    assert abs(zeta / zeta_target - 1) < 0.05, f"damping ratio {zeta:.5f} vs {zeta_target}"
    assert np.all(np.diff(E) <= 1e-12 * E[0]), "energy must not grow with damping"


def test_rim_moment_of_a_spin_up_in_the_air_is_the_tire_inertia_torque():
    """A rim spun up at a constant angular acceleration alpha, its angle and spin rate
    sampled at each 1 ms communication step (as a vehicle master does): the moment of the tire on
    the rim is -I alpha, with I the tire's moment of inertia about the axle from its
    mass matrix (quasi-rigid: the first torsional mode is far above 1/(1 ms)).  Before
    the prescribed nodes took the rim's own velocity, the midpoint recursion made their
    velocities ring and the moment came out with the wrong sign."""
    from tire_core.force_element import TireForceElement
    from tire_core.mass import MassMatrix
    tire = build_tire("paper", n_around=24, n_across=6)
    fe = TireForceElement(tire, Settings().with_(gravity=0.0)).initialize([0.0, 0.0, 2.0])
    st = fe.state
    mm = MassMatrix(tire.model)
    V = np.cross([0.0, 1.0, 0.0], st.X - [0.0, 0.0, 2.0])
    W = np.cross([0.0, 1.0, 0.0], st.D)
    I = mm.angular_momentum(st.X, st.D, V, W, about=(0.0, 0.0, 2.0))[1]
    alpha, H = 500.0, 1e-3
    th = om = 0.0
    My = []
    for k in range(12):
        # the rim's state at t_k, as a master samples it
        t = k * H
        th, om = 0.5 * alpha * t * t, alpha * t
        out = fe.advance(H, [0.0, 0.0, 2.0], [np.cos(th / 2), 0.0, np.sin(th / 2), 0.0], [0, 0, 0], [0.0, om, 0.0])
        My.append(out["moment"][1])
    assert np.mean(My[4:]) == pytest.approx(-I * alpha, rel=0.05)
