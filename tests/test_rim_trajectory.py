"""The rim's motion over a communication step (issue 13, point 4): a C1 blend from where
the beads are to where the inputs extrapolate the rim, so a master's inputs that do not
quite match the last extrapolation give a sound force, and a jump beyond any plausible
motion is refused."""
import numpy as np
import pytest

from tire_core.errors import ModelError
from tire_core.rim import RimMotion
from tire_core.rotation import quat_from_rotvec, quat_multiply, quat_to_matrix
from tire_core.tire import build_tire


@pytest.fixture(scope="module")
def tire():
    return build_tire("paper", n_around=32, n_across=8)


def _omega_fd(rim, t, e=1e-7):
    """Angular velocity from central differences of the rotation matrix."""
    Rd = (rim.rotation(t + e) - rim.rotation(t - e)) / (2 * e)
    W = Rd @ rim.rotation(t).T
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def test_the_blend_is_c1_and_its_velocities_are_the_derivatives_of_its_pose(tire):
    """Start: the pose and velocity the last motion had at t0; end: the inputs'
    extrapolation; in between, the velocities are the derivatives of the pose (central
    differences, 1e-6)."""
    rng = np.random.default_rng(7)
    rim = RimMotion(tire).set(0.0, [0.0, 0.0, 0.3], [1, 0, 0, 0], [5.0, 0.1, -0.2], [0.3, 17.0, -0.1])
    t0, h = 2e-3, 1e-3
    ca, qa = rim.centre(t0), rim.quaternion(t0)
    va, wa = rim.rim_velocity(t0)
    c = ca + 1e-5 * rng.normal(size=3)
    q = quat_multiply(quat_from_rotvec(1e-4 * rng.normal(size=3)), qa)
    v, w = va + 0.01 * rng.normal(size=3), wa + 0.1 * rng.normal(size=3)
    rim.blend(t0, h, c, q, v, w)
    assert np.allclose(rim.centre(t0), ca, atol=1e-15) and np.allclose(rim.quaternion(t0), qa, atol=1e-15)
    va1, wa1 = rim.rim_velocity(t0)
    assert np.allclose(va1, va, atol=1e-12) and np.allclose(wa1, wa, atol=1e-12)
    # no history within [t0 - 2 ms, t0]: the end is the first-order extrapolation
    # (the last inputs were those of set() at t = 0)
    acc = (v - [5.0, 0.1, -0.2]) / t0
    alpha = (w - [0.3, 17.0, -0.1]) / t0
    assert np.allclose(rim.centre(t0 + h), c + v * h + 0.5 * acc * h * h, atol=1e-14)
    qb = quat_multiply(quat_from_rotvec(w * h + 0.5 * alpha * h * h), q)
    assert np.allclose(quat_to_matrix(rim.quaternion(t0 + h)), quat_to_matrix(qb), atol=1e-13)
    vb, wb = rim.rim_velocity(t0 + h)
    assert np.allclose(vb, v + acc * h, atol=1e-12) and np.allclose(wb, w + alpha * h, atol=1e-10)
    for s in (0.1, 0.5, 0.9):
        t, e = t0 + s * h, 1e-8
        v_fd = (rim.centre(t + e) - rim.centre(t - e)) / (2 * e)
        v_t, w_t = rim.rim_velocity(t)
        assert np.allclose(v_t, v_fd, rtol=1e-6, atol=1e-8)
        assert np.allclose(w_t, _omega_fd(rim, t), rtol=1e-6, atol=1e-6)
        X, D = rim.pose(t)
        X1, D1 = rim.pose(t + e)
        X0, D0 = rim.pose(t - e)
        V, W = rim.velocity(t)
        assert np.allclose(V, (X1 - X0) / (2 * e), atol=1e-6) and np.allclose(W, (D1 - D0) / (2 * e), atol=1e-6)


def test_inputs_sampled_from_a_constant_acceleration_give_that_motion(tire):
    """A rim accelerating at a and spinning up at alpha, sampled at each communication
    point: from the second step on, the blend is the motion itself (the acceleration
    estimated from the last two velocity inputs), so the rim is where the samples say at
    every point of the step."""
    a, alpha, v0, w0 = np.array([3.0, 0.0, -9.8]), np.array([0.0, 400.0, 0.0]), np.array([5.0, 0, 0]), \
        np.array([0.0, 16.0, 0.0])
    c0 = np.array([0.0, 0.0, 0.3])

    def truth(t):
        return c0 + v0 * t + 0.5 * a * t * t, quat_from_rotvec(w0 * t + 0.5 * alpha * t * t), v0 + a * t, w0 + alpha * t

    rim = RimMotion(tire).set(0.0, c0, [1, 0, 0, 0], v0, w0)
    h = 1e-3
    for k in range(4):
        c, q, v, w = truth(k * h)
        rim.blend(k * h, h, c, q, v, w)
    for s in (0.0, 0.3, 0.7, 1.0):
        t = 3 * h + s * h
        c, q, v, w = truth(t)
        assert np.allclose(rim.centre(t), c, atol=1e-12)
        assert np.allclose(rim.rim_velocity(t)[0], v, atol=1e-9)
        assert np.allclose(rim.rim_velocity(t)[1], w, rtol=1e-9)
        assert np.allclose(rim.rotation(t), quat_to_matrix(q), atol=1e-12)


def test_the_rim_state_round_trips_and_refuses_a_bad_array(tire):
    rim = RimMotion(tire).set(0.0, [0.0, 0.0, 0.3], [1, 0, 0, 0], [5.0, 0, 0], [0, 17.0, 0])
    rim.blend(1e-3, 1e-3, [5e-3, 0, 0.3], quat_from_rotvec([0, 0.017, 0]), [5.0, 0, 0.1], [0, 17.2, 0])
    other = RimMotion(tire).set_state(rim.get_state())
    for t in (1.2e-3, 1.9e-3, 2.5e-3):
        assert np.array_equal(other.pose(t)[0], rim.pose(t)[0]) and np.array_equal(other.velocity(t)[1],
                                                                                   rim.velocity(t)[1])
    bad = rim.get_state()
    bad[5] = np.nan
    with pytest.raises(ModelError):
        RimMotion(tire).set_state(bad)
    with pytest.raises(ModelError, match="numbers"):
        RimMotion(tire).set_state(bad[:-1])


# -- the force element under a master's inputs -------------------------------------------------
A, FREQ = 0.005, 10.0


def _vertical_sine(tire, H, T=0.1):
    """The rim pressed to 3 kN, then moved vertically by A sin(2 pi f t), its position and
    velocity sampled at each communication point and held over the step (zero-order
    hold).  Returns (t, Fz) at the communication points."""
    from tire_core.force_element import TireForceElement
    om = 2 * np.pi * FREQ
    fe = TireForceElement(tire).initialize([0.0, 0.0, 0.3], velocity=[0.0, 0.0, -A * om], vertical_load=3000.0)
    z0 = fe.initial_position[2]
    n = int(round(T / H))
    out = np.empty((n, 2))
    for k in range(n):
        t = k * H
        o = fe.advance(H, [0.0, 0.0, z0 - A * np.sin(om * t)], [1, 0, 0, 0], [0.0, 0.0, -A * om * np.cos(om * t)],
                       [0, 0, 0])
        out[k] = (k + 1) * H, o["force"][2]
    return out


@pytest.fixture(scope="module")
def coarse_tire():
    return build_tire("paper", n_around=24, n_across=6)


def test_a_zero_order_hold_master_at_1_ms_agrees_with_one_at_a_tenth_of_that(coarse_tire):
    """The 5 mm, 10 Hz vertical motion at H = 1 ms against H = 0.1 ms (one internal step
    per communication step): within 5 % of the Fz range, RMS over 75 ms (the deepest
    and the highest rim position).  Before issue 13 the beads jumped to each new input
    within the first internal step: 1405 N RMS, 40 % of the range on this 24 x 6 mesh
    (1427 N, 38 % on 32 x 8); now 16 N, 0.5 % (25 N, 0.8 %)."""
    ref = _vertical_sine(coarse_tire, 1e-4, T=0.075)
    coarse = _vertical_sine(coarse_tire, 1e-3, T=0.075)
    Fr = np.interp(coarse[:, 0], ref[:, 0], ref[:, 1])
    rng = np.ptp(ref[:, 1])
    assert rng > 2000.0, f"Fz range {rng:.0f} N: the motion did not load the tire"
    rms = float(np.sqrt(np.mean((coarse[:, 1] - Fr) ** 2)))
    assert rms < 0.05 * rng, f"RMS difference {rms:.0f} N against a range of {rng:.0f} N"


def test_a_small_mismatch_gives_a_sound_force_and_a_jump_is_refused(tire):
    """After one step, the rim input 0.1 mm lower than the last extrapolation (200 m/s^2
    to absorb in 1 ms, plausible): the force changes by what 0.1 mm and that motion of
    the beads give (the blend ends the step decelerating them at 600 m/s^2: some
    100 N), under 1 kN, not by the 19 kN of a jump within one internal step.  2 mm (4000 m/s^2) is refused, the element unchanged, the message
    naming the jump."""
    from tire_core.force_element import TireForceElement
    fe = TireForceElement(tire).initialize([0.0, 0.0, 0.3], vertical_load=3000.0)
    z0 = fe.initial_position[2]
    F0 = fe.advance(1e-3, [0.0, 0.0, z0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])["force"][2]
    saved = fe.get_state()
    F1 = fe.advance(1e-3, [0.0, 0.0, z0 - 1e-4], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])["force"][2]
    assert abs(F1 - F0) < 1000.0, f"Fz {F0:.0f} -> {F1:.0f} N for a 0.1 mm mismatch"
    fe.set_state(saved)
    with pytest.raises(ModelError, match=r"2 mm .* off the pose .* 4e\+03 m/s\^2"):
        fe.advance(1e-3, [0.0, 0.0, z0 - 2e-3], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert np.array_equal(fe.get_state().dynamic.X, saved.dynamic.X)
    assert fe.advance(1e-3, [0.0, 0.0, z0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])["force"][2] == pytest.approx(F0, rel=1e-3)
