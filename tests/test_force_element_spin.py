"""The force element's (and the FMU's) free spin, ``TireForceElement(..., spin="free")``
and the FMU parameter ``rim.spin = free`` (issue 15): the wheel spins on its bearing inside
the element, with the spin inertia of rim, hub and brake, driven by the tire and by the
input ``rim.drive_torque``; the rim inputs give the wheel carrier's motion.

Why it exists: a master that integrates the spin itself from the moment output is an
explicit coupling of the rim's inertia with the tire's, which diverged on the calibrated
tire at 1 ms steps with the quarter car's I_w (test below)."""
import numpy as np
import pytest

from tire_core import ModelError
from tire_core.experiments import lowest_point
from tire_core.force_element import SPIN_INERTIA, TireForceElement, split_spin
from tire_core.rotation import quat_from_rotvec, quat_multiply, quat_to_matrix
from tire_core.settings import COSIM_SETTINGS, Settings, for_tire
from tire_core.state_io import state_from_bytes, state_to_bytes
from tire_core.tire import build_tire

H = 1e-3            # communication step [s]
W0 = 17.8           # spin at 20 km/h [rad/s]
Z_AIR = 1.0         # rim height in the air [m]


def _air(tire, spin="free", rtol=None, **kw):
    ch = {"gravity": 0.0}
    if rtol is not None:
        ch["solver.rtol"] = rtol
    el = TireForceElement(tire, for_tire(tire, COSIM_SETTINGS, ch), spin=spin, **kw)
    el.initialize(position=(0, 0, Z_AIR), quaternion=(1, 0, 0, 0), omega=(0, W0, 0))
    return el


def _axle_momentum(el):
    """The tire's angular momentum about the axle (global y through the rim centre) [kg m^2/s]."""
    st = el.state
    return float(el.mass.angular_momentum(st.X, st.D, st.V, st.W, el.rim.centre(st.t))[1])


def _tire_inertia(el):
    """The tire's moment of inertia about the axle, from its rigid spin field [kg m^2]."""
    st = el.state
    a = np.array([0.0, 1.0, 0.0])
    c = el.rim.centre(st.t)
    V, W = np.cross(a, st.X - c), np.cross(a, st.D)
    return float(el.mass.angular_momentum(st.X, st.D, V, W, c)[1])


@pytest.fixture(scope="module")
def paper():
    return build_tire("paper", n_around=24, n_across=6)


@pytest.fixture(scope="module")
def calibrated():
    return build_tire("calibrated", n_around=48, n_across=10)


def test_split_spin_separates_the_carrier_from_the_spin_about_the_axle():
    rng = np.random.default_rng(3)
    for _ in range(20):
        # a carrier free of turn about its own y axis: a rotation about an axis normal to it
        qc = quat_from_rotvec([rng.uniform(-0.3, 0.3), 0.0, rng.uniform(-0.3, 0.3)])
        theta = rng.uniform(-3.0, 3.0)
        wc = rng.normal(size=3)
        a = quat_to_matrix(qc)[:, 1]
        wc -= (wc @ a) * a
        rate = rng.uniform(-50, 50)
        q = quat_multiply(qc, quat_from_rotvec([0, theta, 0]))
        qs, ws, th, r = split_spin(q, wc + rate * a)
        assert np.allclose(quat_to_matrix(qs), quat_to_matrix(qc), atol=1e-12)
        assert abs(np.angle(np.exp(1j * (th - theta)))) < 1e-12
        assert r == pytest.approx(rate, abs=1e-12)
        assert np.allclose(ws, wc, atol=1e-12)
        # any pose (yaw, then camber, then spin): the carrier keeps the axle and has no twist
        q = quat_multiply(quat_multiply(quat_from_rotvec([0, 0, rng.uniform(-1, 1)]),
                                        quat_from_rotvec([rng.uniform(-0.5, 0.5), 0, 0])),
                          quat_from_rotvec([0, rng.uniform(-3, 3), 0]))
        qs, _, th, _ = split_spin(q, np.zeros(3))
        assert abs(qs[2]) < 1e-15
        assert np.allclose(quat_to_matrix(qs)[:, 1], quat_to_matrix(q)[:, 1], atol=1e-12)
        assert np.allclose(quat_to_matrix(quat_multiply(qs, quat_from_rotvec([0, th, 0]))), quat_to_matrix(q),
                           atol=1e-12)


def test_bad_spin_values_are_refused_naming_them(paper):
    s = for_tire(paper, COSIM_SETTINGS)
    with pytest.raises(ModelError, match=r"'wheel' is not one of input, free"):
        TireForceElement(paper, s, spin="wheel")
    with pytest.raises(ModelError, match=r"spin inertia \(rim.spin_inertia\) -1.0 must be a finite number > 0"):
        TireForceElement(paper, s, spin="free", spin_inertia=-1.0)
    el = _air(paper, spin="input")
    with pytest.raises(ModelError, match=r"drive torque 10.0 N m needs the free spin"):
        el.advance(H, (0, 0, Z_AIR), (1, 0, 0, 0), (0, 0, 0), (0, W0, 0), drive_torque=10.0)
    with pytest.raises(ModelError, match=r"drive torque nan must be a finite number"):
        _air(paper).advance(H, (0, 0, Z_AIR), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), drive_torque=float("nan"))


def test_in_the_air_the_drive_torque_turns_rim_and_tire_together(paper):
    """Angular momentum about the axle: I_w omega + L_tire changes by the torque's impulse
    T t alone (the corrector shares it between rim and tire), to the Newton tolerance; the
    spin ends near T t / (I_w + I_tire), the tire's inertia from its rigid spin field."""
    T, n = 100.0, 60
    el = _air(paper, rtol=1e-7)
    L0 = SPIN_INERTIA * el.spin_rate + _axle_momentum(el)
    I_t = _tire_inertia(el)
    for _ in range(n):
        o = el.advance(H, (0, 0, Z_AIR), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), drive_torque=T)
    L1 = SPIN_INERTIA * el.spin_rate + _axle_momentum(el)
    assert L1 - L0 == pytest.approx(T * n * H, rel=1e-6)
    assert o["spin_rate"] == el.spin_rate
    # the spin rate: rigid spin-up, less what the sidewalls' wind-up holds back (a few %)
    assert el.spin_rate - W0 == pytest.approx(T * n * H / (SPIN_INERTIA + I_t), rel=0.05)
    # the spin angle: the integral of the rate (trapezoidal rule), from the initial pose's 0
    assert el.spin_angle == pytest.approx(W0 * n * H + 0.5 * (el.spin_rate - W0) * n * H, rel=0.01)
    # the carrier stays put: the rim's pose is the carrier's turned by the spin angle about y
    R = quat_to_matrix(el.rim.quaternion(el.state.t))
    assert np.allclose(R, quat_to_matrix(quat_from_rotvec([0, el.spin_angle, 0])), atol=1e-9)


def test_the_free_spin_is_stable_where_a_masters_explicit_spin_diverges(calibrated):
    """The calibrated tire in the air, 1 ms steps, a 100 N m torque step, I_w 0.6 kg m^2:
    a master's own spin integration from the moment output (semi-implicit Euler, the
    inputs held over the step) grows without bound; the element's free spin spins up at
    T / (I_w + I_tire) per second."""
    T, n = 100.0, 40
    el = _air(calibrated, spin="input")
    w, th, rates = W0, 0.0, []
    for k in range(n):
        o = el.advance(H, (0, 0, Z_AIR), (np.cos(th / 2), 0, np.sin(th / 2), 0), (0, 0, 0), (0, w, 0))
        w += H * (o["moment"][1] + T) / SPIN_INERTIA
        th += H * w
        rates.append(w)
    expected = T * H / (SPIN_INERTIA + _tire_inertia(el))          # spin gain per step [rad/s]
    assert np.abs(np.diff(rates)).max() > 20 * expected           # the explicit coupling diverges
    el = _air(calibrated)
    rates = [el.advance(H, (0, 0, Z_AIR), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), drive_torque=T)["spin_rate"]
             for _ in range(n)]
    d = np.diff(rates)
    assert np.abs(d).max() < 2.5 * expected                        # bounded: the wind-up's ripple only
    assert d[-20:].mean() == pytest.approx(expected, rel=0.15)


def test_rolling_on_flat_ground_the_free_spin_carries_the_drive_torque_to_the_road(paper):
    """At 5 m/s on flat ground with the carrier moving along X, a drive torque T and a
    brake torque -T: over the second 100 ms (whole element passings of this coarse mesh,
    whose forces swing with them), the spin is steady, so the tire's moment on the rim
    about the axle is -T, and the road reacts it at the rim height z: Fx z = T - e Fz, with
    e Fz the moment of the rolling resistance, a few per cent of T.  The mean of the driven
    and the braked Fx is then the rolling resistance, backwards: -(e/z) Fz, for the paper
    tire 0.0017 Fz at 5 m/s on 96 x 20 (README, issue 16's table)."""
    v, d, T, n = 5.0, 0.02, 150.0, 200
    s = for_tire(paper, COSIM_SETTINGS, {"gravity": 0.0})
    rates, Fx, Fz = {}, {}, {}
    for sign in (1.0, -1.0):
        el = TireForceElement(paper, s, spin="free")
        z = -float(lowest_point(paper, el.inflate().state)[2]) - d     # d below first contact with z = 0
        el.initialize(position=(0, 0, z), velocity=(v, 0, 0), omega=(0, v / (el.unloaded_radius - d / 3), 0))
        out = [el.advance(H, (v * k * H, 0, z), (1, 0, 0, 0), (v, 0, 0), (0, 0, 0), drive_torque=sign * T)
               for k in range(n)]
        My = np.mean([o["moment"][1] for o in out[n // 2:]])
        Fx[sign] = np.mean([o["force"][0] for o in out[n // 2:]])
        Fz[sign] = np.mean([o["force"][2] for o in out[n // 2:]])
        assert My == pytest.approx(-sign * T, rel=0.03)
        assert Fx[sign] * z == pytest.approx(sign * T, rel=0.06)
        rates[sign] = np.mean([o["spin_rate"] for o in out[n // 2:]])
    rolling_resistance = -0.5 * (Fx[1.0] + Fx[-1.0]) / (0.5 * (Fz[1.0] + Fz[-1.0]))
    assert 0.0 < rolling_resistance < 0.005
    # a driven wheel turns faster than a braked one at the same speed (longitudinal slip)
    assert rates[1.0] > rates[-1.0]


def test_a_restored_free_spin_state_steps_bit_identically(paper):
    el = _air(paper)
    for _ in range(3):
        el.advance(H, (0, 0, Z_AIR), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), drive_torque=50.0)
    saved = el.get_state()
    blob = state_to_bytes(saved)

    def three():
        return [el.advance(H, (0, 0, Z_AIR), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), drive_torque=80.0)
                for _ in range(3)]
    a = three()
    el.set_state(saved)
    b = three()
    el.set_state(state_from_bytes(blob))
    c = three()
    for x, y, z in zip(a, b, c):
        for key in ("force", "moment", "spin_rate", "spin_angle"):
            assert np.array_equal(x[key], y[key]) and np.array_equal(x[key], z[key]), key
    # a state of the input spin does not fit a free-spinning element
    other = _air(paper, spin="input")
    with pytest.raises(ModelError, match="fingerprint"):
        el.set_state(other.get_state())
