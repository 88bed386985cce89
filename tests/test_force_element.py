"""The tire as a force element driven by the rim pose (tire_core.force_element): static
start, communication steps, state copy and serialization, failures (issue 5, the part
below the FMU)."""
import numpy as np
import pytest

from tire_core.errors import ConvergenceError, ModelError
from tire_core.experiments import inflate, lowest_point, press
from tire_core.force_element import TireForceElement, state_from_bytes, state_to_bytes
from tire_core.rolling import DEFAULT_DYNAMIC_CONTACT_POINTS
from tire_core.rotation import quat_from_rotvec
from tire_core.settings import Settings
from tire_core.tire import build_tire

DEFLECTION = 0.02


@pytest.fixture(scope="module")
def tire():
    return build_tire("paper", n_around=32, n_across=8)


@pytest.fixture(scope="module")
def first_contact(tire):
    """Rim height at which the inflated tire first touches flat ground at z = 0."""
    return -float(lowest_point(tire, inflate(tire, 2.5e5).state)[2])


def rolling(R0, z, v=2.0):
    """Rim inputs for rolling at speed v with the spin of an effective radius R0 - d/3."""
    omega = v / (R0 - DEFLECTION / 3)
    return [0.0, 0.0, z], [1.0, 0.0, 0.0, 0.0], [v, 0.0, 0.0], [0.0, omega, 0.0]


def test_static_start_matches_the_standalone_press_down(tire, first_contact):
    """The rim force after initialization at a rim height equals the static press-down
    of tire_core.experiments.press to the same deflection, and stays there at rest."""
    ref = press(tire, 2.5e5, "flat", DEFLECTION, steps=4, contact_points=DEFAULT_DYNAMIC_CONTACT_POINTS)
    fe = TireForceElement(tire, Settings().with_(gravity=0.0)).initialize([0.0, 0.0, first_contact - DEFLECTION])
    Fz = fe.outputs["force"][2]
    assert Fz == pytest.approx(ref.force[-1, 2], rel=1e-4)
    assert fe.outputs["contact_force"][2] == pytest.approx(Fz, rel=1e-6)
    # the geometric deflection: rim travel less the contact penetration (below 1 mm)
    d = fe.outputs["deflection"] - (fe.unloaded_radius - first_contact + DEFLECTION)
    assert -1e-3 < d < 0.0
    for _ in range(3):
        out = fe.advance(1e-3, [0.0, 0.0, first_contact - DEFLECTION], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert out["force"][2] == pytest.approx(Fz, rel=1e-6)
    assert abs(out["force"][0]) < 1e-6 * Fz


def test_a_rim_above_the_road_starts_in_the_air_and_falls(tire, first_contact):
    """No contact: no rim force at the start; with gravity the free tire pulls the rim
    down by its weight once the beads are held (here the rim is held still)."""
    fe = TireForceElement(tire).initialize([0.0, 0.0, first_contact + 0.05])
    assert fe.outputs["contact_points"] == 0
    assert np.all(fe.outputs["force"] == 0.0)
    out = fe.advance(2e-3, [0.0, 0.0, first_contact + 0.05], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    weight = tire.mass() * 9.80665
    # the tire hangs on the rim: the rim carries (part of) its weight, pointing down
    assert -1.5 * weight < out["force"][2] < 0.0


def rolling_at(R0, z, t, v=2.0):
    """The inputs of :func:`rolling` at time t: the rim moved on by v t, turned by omega t."""
    c, q, vel, w = rolling(R0, z, v)
    return [v * t, 0.0, z], quat_from_rotvec(np.array(w) * t), vel, w


VISCOELASTIC = Settings().with_(**{"viscoelastic.loss_factor": 0.15, "damping": 0.0})


@pytest.mark.parametrize("settings", [None, VISCOELASTIC], ids=["kelvin-voigt", "viscoelastic"])
def test_state_round_trip_gives_identical_outputs(tire, first_contact, settings):
    fe = TireForceElement(tire, settings)
    z = first_contact - DEFLECTION
    fe.initialize(*rolling(first_contact, z))
    fe.advance(1e-3, *rolling_at(first_contact, z, 0.0))
    saved = fe.get_state()
    # the state carries the brush friction's tread deflections (and the viscoelastic
    # branches' strains), and they travel with it
    assert np.abs(saved.dynamic.H).max() > 1e-6
    blob = state_to_bytes(saved)
    back = state_from_bytes(blob, tire.model.n_nodes).dynamic
    assert np.array_equal(back.H, saved.dynamic.H)
    if settings is None:
        assert saved.dynamic.Z is None and back.Z is None
    else:
        assert np.abs(saved.dynamic.Z).max() > 1e-6 and np.array_equal(back.Z, saved.dynamic.Z)
        with pytest.raises(ModelError, match="fingerprint"):      # not into an element without the branches
            TireForceElement(tire).set_state(saved)
    a = [fe.advance(1e-3, *rolling_at(first_contact, z, k * 1e-3))["force"].copy() for k in (1, 2)]
    fe.set_state(saved)
    b = [fe.advance(1e-3, *rolling_at(first_contact, z, k * 1e-3))["force"].copy() for k in (1, 2)]
    fe2 = TireForceElement(tire, settings)
    fe2.initialize(*rolling(first_contact, z))
    fe2.set_state(state_from_bytes(blob, tire.model.n_nodes))
    c = [fe2.advance(1e-3, *rolling_at(first_contact, z, k * 1e-3))["force"].copy() for k in (1, 2)]
    assert np.array_equal(np.array(a), np.array(b))
    assert np.array_equal(np.array(a), np.array(c))
    assert abs(a[-1][2]) > 1e3


def test_serialized_states_are_checked(tire, first_contact):
    fe = TireForceElement(tire).initialize([0.0, 0.0, first_contact - 0.01])
    blob = state_to_bytes(fe.get_state())
    with pytest.raises(ModelError, match="not a ShellTire state"):
        state_from_bytes(b"\x80\x04cos\nsystem\n" + blob[:40])
    with pytest.raises(ModelError, match="truncated"):
        state_from_bytes(blob[:len(blob) // 2])
    with pytest.raises(ModelError, match="trailing"):
        state_from_bytes(blob + b"\x00" * 8)
    with pytest.raises(ModelError, match="fit a model"):
        state_from_bytes(blob, n_nodes=tire.model.n_nodes + 1)
    # a state of another set-up (other pressure) is refused by the element
    other = TireForceElement(tire, Settings().with_(**{"pressure.inflation": 2.0e5}))
    other.initialize([0.0, 0.0, first_contact - 0.01])
    with pytest.raises(ModelError, match="another model"):
        other.set_state(state_from_bytes(blob))


def test_bad_inputs_are_refused_with_the_value_named(tire, first_contact):
    fe = TireForceElement(tire).initialize([0.0, 0.0, first_contact - 0.01])
    z = first_contact - 0.01
    with pytest.raises(ModelError, match="rim position .*nan"):
        fe.advance(1e-3, [0.0, 0.0, np.nan], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ModelError, match="length 1.01"):
        fe.advance(1e-3, [0.0, 0.0, z], [1.01, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ModelError, match="below the rim radius"):
        fe.advance(1e-3, [0.0, 0.0, 0.1], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ModelError, match="communication step"):
        fe.advance(-1e-3, [0.0, 0.0, z], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    # a quaternion within the tolerance is normalised and accepted
    q = np.array([1.0, 0.0, 0.0, 0.0]) * (1 + 1e-8)
    fe.advance(1e-4, [0.0, 0.0, z], q, [0, 0, 0], [0, 0, 0])


def test_a_failed_step_leaves_the_state_as_it_was(tire, first_contact):
    """Newton limited to one iteration and no halving cannot follow a rim that moves
    2 m/s down into the road to a tolerance of 1e-8 (one iteration reaches the default
    1e-4): the step is refused, says where, and nothing changed."""
    strict = Settings().with_(**{"solver.max_iterations": 1, "solver.max_halvings": 0, "solver.rtol": 1e-8})
    fe = TireForceElement(tire, strict).initialize([0.0, 0.0, first_contact - 0.01], velocity=[0.0, 0.0, -2.0])
    before = fe.get_state()
    with pytest.raises(ConvergenceError, match=r"substep 1 of 10"):
        fe.advance(1e-3, [0.0, 0.0, first_contact - 0.01], [1, 0, 0, 0], [0, 0, -2.0], [0, 0, 0])
    after = fe.get_state()
    assert after.dynamic.t == before.dynamic.t
    assert np.array_equal(after.dynamic.X, before.dynamic.X)
    assert np.array_equal(after.dynamic.V, before.dynamic.V)
    assert np.array_equal(after.rim, before.rim)
    assert np.array_equal(fe.outputs["force"], before.outputs["force"])


def test_variable_communication_steps_reach_the_same_state(tire, first_contact):
    """Three steps of 0.35 ms (4 substeps each) and one of 1.05 ms (11 substeps) end at
    the same time with the same rim pose; the rim force differs only by the time
    discretization (both substeps are below the 1e-4 s internal step)."""
    fe = TireForceElement(tire)
    c, q, v, w = rolling(first_contact, first_contact - DEFLECTION)
    fe.initialize(c, q, v, w)
    s0 = fe.get_state()
    t = 0.0
    for _ in range(3):
        a = fe.advance(0.35e-3, [v[0] * t, 0.0, c[2]], quat_from_rotvec(np.array(w) * t), v, w)
        t += 0.35e-3
    assert a["time"] == pytest.approx(1.05e-3, abs=1e-15)
    fe.set_state(s0)
    b = fe.advance(1.05e-3, c, q, v, w)
    assert b["time"] == pytest.approx(1.05e-3, abs=1e-15)
    assert b["force"][2] == pytest.approx(a["force"][2], rel=5e-3)
    assert b["force"][0] == pytest.approx(a["force"][0], abs=5e-3 * a["force"][2])


def test_initialization_at_a_vertical_load_finds_the_rim_height(tire, first_contact):
    """With a vertical load, the rim is lowered until the static rim force equals it; a
    second initialization at the height found gives the same force (standalone
    press-down of the same element)."""
    W = 4500.0
    fe = TireForceElement(tire).initialize([0.1, 0.0, 0.5], vertical_load=W)
    assert fe.outputs["force"][2] == pytest.approx(W, rel=2e-4)
    z = fe.initial_position[2]
    assert first_contact - 0.03 < z < first_contact - 0.005
    again = TireForceElement(tire).initialize([0.1, 0.0, z])
    assert again.outputs["force"][2] == pytest.approx(W, rel=1e-3)
    with pytest.raises(ModelError, match="vertical load"):
        TireForceElement(tire).initialize([0.0, 0.0, 0.5], vertical_load=-1.0)


def test_an_unreachable_vertical_load_is_refused_naming_it(tire):
    """1 MN is beyond what the tire can carry: the press-down stops at half the section
    height and says the load cannot be reached, naming it and what the tire carries
    there (before issue 13: a press-down to 4000 mm that stalled after 27 s)."""
    with pytest.raises(ModelError, match=r"vertical load 1e\+06 N cannot be reached: pressed .* mm, 50% of the "
                                         r"section height, the tire carries \d+ N"):
        TireForceElement(tire).initialize([0.0, 0.0, 0.5], vertical_load=1e6)


def test_the_factorization_is_kept_across_steps_and_travels_with_the_state(tire, first_contact):
    """Communication steps reuse the factorized Newton matrix (fewer factorizations than
    steps), and a state saved several steps after the last factorization, restored into
    a new element from its bytes, forms that factorization again where it was formed (its
    recipe) and steps on bit for bit as the original run."""
    fe = TireForceElement(tire)
    z = first_contact - DEFLECTION
    fe.initialize(*rolling(first_contact, z))
    count = []
    factorize = fe.integrator.linear.factorize
    fe.integrator.linear.factorize = lambda K: count.append(1) or factorize(K)
    for k in range(6):
        fe.advance(1e-3, *rolling_at(first_contact, z, k * 1e-3))
    assert 1 <= len(count) < 6
    saved = fe.get_state()
    assert saved.factor is not None
    blob = state_to_bytes(saved)
    a = [fe.advance(1e-3, *rolling_at(first_contact, z, k * 1e-3))["force"].copy() for k in (6, 7, 8)]
    fe2 = TireForceElement(tire)
    fe2.initialize(*rolling(first_contact, z))
    fe2.set_state(state_from_bytes(blob, tire.model.n_nodes))
    b = [fe2.advance(1e-3, *rolling_at(first_contact, z, k * 1e-3))["force"].copy() for k in (6, 7, 8)]
    assert np.array_equal(np.array(a), np.array(b))
    # a state without its recipe factorizes anew: the same step to the Newton tolerance only
    fe2.set_state(saved.__class__(saved.dynamic, saved.rim, saved.outputs, saved.fingerprint, None))
    c = fe2.advance(1e-3, *rolling_at(first_contact, z, 6e-3))["force"]
    assert np.allclose(c, a[0], rtol=0, atol=1e-2 * np.abs(a[0]).max())


def test_a_halved_step_gives_the_mean_rim_load_of_its_substeps(tire, first_contact):
    """When Newton fails on a step and it is halved, the rim load of the step is the mean
    of its two halves' (each from its own start and end), not the last half's paired with
    the whole step's start: the impulse the rim gets is that of the whole step."""
    from tire_core.rim import rim_load
    fe = TireForceElement(tire)
    z = first_contact - DEFLECTION
    fe.initialize(*rolling(first_contact, z))
    fe.advance(1e-3, *rolling_at(first_contact, z, 0.0))
    s0, dt = fe.state.copy(), 2e-4
    integ = fe.integrator
    step = integ.step
    calls = []

    def flaky(state, h):
        calls.append(h)
        return (None, step(state, h)[1]) if len(calls) == 1 else step(state, h)
    integ.forget_factorization()
    integ.step = flaky
    new, info, F, M = fe.step_to(s0, s0.t + dt)
    integ.step = step
    assert np.allclose(calls[:3], [dt, dt / 2, dt / 2], rtol=1e-12) and len(calls) == 3
    dt = calls[0]               # the step as step_to took it (t - state.t), bit for bit
    integ.forget_factorization()
    step(s0, dt)                # the failed attempt's factorization, as in the halved run
    a, _ = step(s0, dt / 2)
    b, ib = step(a, dt / 2)
    Fa, Ma = rim_load(tire, fe.rim, s0, a, _)
    Fb, Mb = rim_load(tire, fe.rim, a, b, ib)
    assert np.allclose(F, 0.5 * (Fa + Fb), rtol=1e-12, atol=1e-9) and np.allclose(M, 0.5 * (Ma + Mb), atol=1e-9)
    assert np.array_equal(new.X, b.X)
    assert not np.allclose(F, Fb, rtol=1e-3)        # the halves differ: the mean is not the last half's


def test_the_calibrated_tire_is_pressed_to_its_vertical_load_along_the_loading_path():
    """The calibrated default's steel belt has a second static equilibrium with the middle
    of the patch lifted off (on 48 x 10 a press to 18 mm in 4.5 mm steps lands there:
    4880 N on 290 contact points, against 5361 N on 596 pressed gradually).  The
    initialization at a vertical load must stay on the loading path: its rim height is
    where a press in 1 mm steps carries the load (to 0.15 mm: the brush friction makes
    the static state depend a little on the path, 20 N at 15 mm), with the patch's full
    count of contact points (gravity on, the FMU's default: without it the 4.5 mm steps
    happen to stay on the path)."""
    from tire_core.interface import build_element
    from tire_core.road import Flat
    from tire_core.tire_on_rim import TireOnRim
    el = build_element({"mesh.n_around": 48, "mesh.n_across": 10, "init.vertical_load": 4500.0})   # gravity on
    el.initialize(position=(0.0, 0.0, 0.5), vertical_load=4500.0)
    inf = el.inflated
    ground = float(lowest_point(el.tire, inf.state)[2])     # in the rim frame
    travel = -ground - el.initial_position[2]                 # below first contact (road at z = 0)
    rig = TireOnRim(el.tire, el.config)
    rig.use_inflated(inf)
    rig.set_road(Flat(ground))
    gradual = rig.press(inf.state, 0.020, 20)
    want = float(np.interp(4500.0, gradual.force[:, 2], gradual.deflection))
    assert travel == pytest.approx(want, abs=1.5e-4), (travel, want)
    k = int(np.searchsorted(gradual.deflection, travel))
    assert el.outputs["contact_points"] >= 0.9 * gradual.contact_points[k]
