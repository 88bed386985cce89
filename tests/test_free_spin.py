"""The free-spin fixed-axle rig (issue 15), ``RollingSetup(..., spin="free")`` beside the
default ``spin="prescribed"``: the wheel spins on its bearing with the inertia of rim,
hub and brake, driven by the tire and by a drive or brake torque.

Coarse mesh (32 x 8), 20 mm deflection, 5 m/s, dt = 2e-4 s, the rolling defaults
(friction 1.0, brush law, damping 1.5e-4 s)."""
import inspect

import numpy as np
import pytest

from tire_core import ModelError
from tire_core.road import Flat
from tire_core.rolling import ROLLING_SETTINGS, SPIN_INERTIA, RollingSetup, free_rolling_slip, run
from tire_core.tire import build_tire

SPEED = 5.0
DT = 2e-4
#: the free-rolling slip of this tire, mesh and speed (measured: 1.41 to 1.46 %, see
#: test_on_flat_ground_the_free_wheel_settles_at_the_free_rolling_slip): the driven and
#: braked runs start there
START_SLIP = 0.014
#: drive and brake torque of the driven and braked runs [N m]
TORQUE = 200.0


@pytest.fixture(scope="module")
def tire():
    return build_tire("paper", n_around=32, n_across=8)


def _free_run(tire, t_end, slip=0.0, **kw):
    s = RollingSetup(tire, 0.02, SPEED, slip, spin="free", **kw)
    w0 = s.omega
    return s, w0, run(s, t_end, dt=DT)


@pytest.fixture(scope="module")
def flat_free(tire):
    """Free spin on flat ground, from the spin of the estimate R_e = R0 - d/3, 120 ms."""
    return _free_run(tire, 0.12)


@pytest.fixture(scope="module")
def torqued(tire):
    """Free spin from free rolling with a drive and a brake torque, 60 ms each."""
    return {T: _free_run(tire, 0.06, START_SLIP, drive_torque=T) for T in (TORQUE, -TORQUE)}


def _settled(setup, r, after):
    """Means over t > after [s]: slip of the spin against speed / R_e, My, Fx, Fz."""
    m = r.t > after
    slip = r.omega[m] * setup.effective_radius / SPEED - 1.0
    return slip.mean(), r.moment[m, 1].mean(), r.force[m, 0].mean(), r.force[m, 2].mean()


def test_the_spin_inertia_is_the_quarter_cars():
    """tire_core does not import cosim: the rig's default I_w is a copy of the quarter
    car's estimate for rim, hub and brake disc, and the two must not drift apart."""
    from cosim.vehicle import QuarterCar
    assert SPIN_INERTIA == QuarterCar().spin_inertia == 0.6
    assert inspect.signature(RollingSetup).parameters["spin_inertia"].default == SPIN_INERTIA


def test_on_flat_ground_the_free_wheel_settles_at_the_free_rolling_slip(tire, flat_free):
    """Started at the spin of the estimate R_e = R0 - d/3 (slip 0), the free wheel is
    driven by the tire to the spin at which the rim carries no torque, and it is the one
    that :func:`free_rolling_slip` interpolates from two prescribed-spin runs.

    Tolerance 0.1 % of slip.  The 32-element polygon rolls over the road at 12 ms per
    element, and both figures are means over a few of those periods: free_rolling_slip
    gives 1.46 % with its default window (25 ms averaged), 1.43 % with 60 ms, 1.41 % with
    60 ms and trials 1 and 2 % instead of 0 and 3 %; the free wheel's mean is 1.43 % from
    60 ms on (1.41 % from 80 ms).  On this tire My changes by 10.8 N m per 0.1 % of slip
    (157 N m at slip 0, -165 N m at 3 %), Fx by 33 N.  The start is well off: the R_e
    estimate misses free rolling by 1.4 %, so settling is what is tested."""
    s, w0, r = flat_free
    slip, My, Fx, Fz = _settled(s, r, 0.06)
    assert slip > 0.005, f"the free wheel stayed at its start: slip {slip:.4%}"
    # the mean moment over the window is I_w (omega_b - omega_a) / window: no drift left
    assert abs(My) < 2.0, f"mean rim moment {My:.2f} N m over the settled window"
    reference = free_rolling_slip(tire, SPEED, dt=DT)
    assert abs(slip - reference) < 1e-3, f"free spin settles at {slip:.4%}, free_rolling_slip gives {reference:.4%}"
    # free rolling: only the rolling resistance pulls the rim back
    assert -0.03 * Fz < Fx < 0.0, f"Fx {Fx:.1f} N at Fz {Fz:.0f} N in free rolling"


def _balance(setup, w0, r):
    """I_w (omega_k - omega_k-1) - (My_k + T(t_k - h/2)) h for every step, and the sum of
    |My + T| h (the scale)."""
    h = np.diff(np.r_[0.0, r.t])
    T = np.array([setup.torque(t - 0.5 * dk) for t, dk in zip(r.t, h)])
    impulse = (r.moment[:, 1] + T) * h
    dw = np.diff(np.r_[w0, r.omega])
    return setup.spin_inertia * dw - impulse, np.abs(impulse).sum()


def test_the_rims_angular_momentum_balance_holds_to_round_off(flat_free, torqued):
    """Over each step the spin rate changes by the impulse of the recorded rim moment and
    the torque (the corrector is the midpoint quadrature of I_w d(omega)/dt = My + T), so
    over a run I_w (omega_end - omega_start) = sum (My + T) h to round-off: free rolling,
    driven and braked."""
    for s, w0, r in [flat_free, *torqued.values()]:
        per_step, scale = _balance(s, w0, r)
        assert scale > 1e-3
        assert np.abs(per_step).max() < 1e-13 * scale
        assert abs(per_step.sum()) < 1e-12 * scale
        assert s.spin_inertia * (r.omega[-1] - w0) != 0.0


def _in_the_air(tire, dt, t_end=0.008, torque=None):
    """The pressed setup with the road lowered 0.5 m: a wheel at rest in the air, the axle
    held, spun up by the torque (default 20 N m sin^2(pi t / 8 ms), smooth, 0 at both
    ends).  Newton tolerance 1e-8, so that the momenta are those of the scheme.  Returns
    the setup, the run, and per step the angular momentum about the axle of the tire
    and the impulse of the torque since the start."""
    T = (lambda t: 20.0 * np.sin(np.pi * t / 0.008) ** 2) if torque is None else torque
    s = RollingSetup(tire, 0.02, 0.0, 0.0, settings=ROLLING_SETTINGS.with_(**{"solver.rtol": 1e-8}), spin="free",
                     drive_torque=T)
    s.set_road(Flat(s.ground - 0.5))
    L = []
    r = run(s, t_end, dt=dt, callback=lambda st, info: L.append(s.integrator.momenta(st, about=s.centre0)[1][1]))
    h = np.diff(np.r_[0.0, r.t])
    impulse = np.cumsum([s.torque(t - 0.5 * dk) * dk for t, dk in zip(r.t, h)])
    return s, r, np.array(L), impulse


def test_a_wheel_in_the_air_spun_up_keeps_the_angular_momentum_of_rim_and_tire(tire):
    """No road, the axle held: the torque spins up rim and tire together.  The angular
    momentum about the axle of the tire (the shell's own momenta, with the bead nodes at
    the rim's velocity) plus I_w omega of the rim is the impulse of the torque, to the
    Newton tolerance, at every step: the corrector shares each step's momentum between
    rim and tire.  The rim's spin converges with the time step at second order."""
    ends = {}
    for dt in (4e-4, 2e-4, 1e-4):
        s, r, L, impulse = _in_the_air(tire, dt)
        err = L + s.spin_inertia * r.omega - impulse
        assert np.abs(err).max() < 1e-8 * impulse[-1], f"dt {dt:g}: momentum off by {np.abs(err).max():.3g} N m s"
        # the tire turns with the rim: some of the impulse is in the tire
        assert 0.2 * impulse[-1] < L[-1] < 0.9 * impulse[-1]
        ends[dt] = r.omega[-1]
    d1, d2 = ends[4e-4] - ends[2e-4], ends[2e-4] - ends[1e-4]
    assert abs(d2) < abs(d1) / 3.0, f"spin at the end {ends}: not second order"


def test_a_halved_step_gives_the_spin_the_impulse_of_both_halves(tire, monkeypatch):
    """A step that Newton cannot take whole is taken in halves; the rim load of the step
    is the mean over them, so the rim's balance and the momentum of rim and tire still
    hold to round-off and the Newton tolerance."""
    from tire_core.dynamics import StepInfo
    torque = 20.0
    _, r0, _, _ = _in_the_air(tire, 2e-4, t_end=0.002, torque=torque)
    halves = []
    s = RollingSetup(tire, 0.02, 0.0, 0.0, settings=ROLLING_SETTINGS.with_(**{"solver.rtol": 1e-8}), spin="free",
                     drive_torque=torque)
    s.set_road(Flat(s.ground - 0.5))
    whole = s.integrator.step

    def step(state, dt):
        if 0.0007 < state.t < 0.0013 and dt > 1.5e-4:      # steps 5 to 7 fail whole
            return None, StepInfo(False, 0, 0, reason="refused by the test")
        halves.append(dt < 1.5e-4)
        return whole(state, dt)

    monkeypatch.setattr(s.integrator, "step", step)
    L = []
    r = run(s, 0.002, dt=2e-4, callback=lambda st, info: L.append(s.integrator.momenta(st, about=s.centre0)[1][1]))
    assert sum(halves) == 6
    assert np.allclose(r.t, r0.t, rtol=0, atol=1e-15)
    err = np.array(L) + s.spin_inertia * r.omega - torque * r.t
    assert np.abs(err).max() < 1e-8 * torque * r.t[-1]
    per_step, scale = _balance(s, 0.0, r)
    assert np.abs(per_step).max() < 1e-13 * scale
    # the halved steps are another discretization of the same motion
    assert r.omega[-1] == pytest.approx(r0.omega[-1], rel=0.02)


def test_a_free_wheel_of_huge_inertia_is_the_prescribed_rig(tire):
    """With I_w -> infinity the free spin is the prescribed one: a constant spin and the
    same rim loads, up to the bead velocities, which the prescribed rig leaves to the
    midpoint recursion and the free one sets to the rim's at each step's end, a
    chord-against-arc difference of order (omega h)^2 (measured: 3e-7 of the force,
    6e-5 of the moment, over the first 4 ms of braking)."""
    p = RollingSetup(tire, 0.02, SPEED, -0.02)
    f = RollingSetup(tire, 0.02, SPEED, -0.02, spin="free", spin_inertia=1e12)
    rp, rf = run(p, 0.004, dt=DT), run(f, 0.004, dt=DT)
    assert rp.spin == "prescribed" and rf.spin == "free"
    assert np.all(rp.omega == p.omega)
    assert np.abs(rf.omega - p.omega).max() < 1e-9 * p.omega
    scale = np.abs(rp.force).max()
    assert rp.force[-1, 0] < -200.0                 # the braking force builds up
    assert np.abs(rf.force - rp.force).max() < 1e-5 * scale
    assert np.abs(rf.moment - rp.moment).max() < 1e-3 * np.abs(rp.moment).max()


def test_a_drive_torque_speeds_the_wheel_up_and_a_brake_torque_slows_it(tire, flat_free, torqued):
    """From free rolling, a drive torque of 200 N m spins the wheel faster than free
    rolling and the road pushes the rim forward (Fx > 0, ISO 8855: X forward); a brake
    torque of -200 N m spins it slower and the road pulls the rim back (Fx < 0).  Once
    settled the tire's moment on the rim balances the torque, and the longitudinal force
    changes by the torque over a lever between the loaded and the unloaded radius: the
    road pushes at the contact patch, below the axle."""
    s0, _, r0 = flat_free
    slip0, _, Fx0, _ = _settled(s0, r0, 0.06)
    (sd, _, rd), (sb, _, rb) = torqued[TORQUE], torqued[-TORQUE]
    slip_d, My_d, Fx_d, Fz_d = _settled(sd, rd, 0.03)
    slip_b, My_b, Fx_b, Fz_b = _settled(sb, rb, 0.03)
    assert slip_d > slip0 + 0.005 and slip_b < slip0 - 0.001, f"slips {slip_b:.3%}, {slip0:.3%}, {slip_d:.3%}"
    assert rd.omega[-1] > r0.omega[-1] > rb.omega[-1]
    assert Fx_d > 0.05 * Fz_d and Fx_b < -0.05 * Fz_b, f"Fx {Fx_b:.0f} N braked, {Fx_d:.0f} N driven"
    assert Fx_b < Fx0 < Fx_d
    # settled: the tire holds the torque
    assert My_d == pytest.approx(-TORQUE, rel=0.05) and My_b == pytest.approx(TORQUE, rel=0.05)
    lever = 2.0 * TORQUE / (Fx_d - Fx_b)
    R0 = sd.unloaded_radius
    assert R0 - 0.02 - 0.01 < lever < R0, f"lever {lever * 1e3:.1f} mm, R0 = {R0 * 1e3:.1f} mm"


@pytest.mark.parametrize("kw, message", [
    (dict(spin="drum"), r"rig spin 'drum' is not one of prescribed, free"),
    (dict(spin="free", spin_inertia=-0.6), r"spin inertia -0.6 must be a finite number > 0 \[kg m\^2\]"),
    (dict(spin="free", spin_inertia=float("nan")), r"spin inertia nan must be a finite number > 0"),
    (dict(spin="free", spin_inertia=float("inf")), r"spin inertia inf must be a finite number > 0"),
    (dict(spin="free", spin_inertia="0.6"), r"spin inertia '0.6' must be a finite number > 0"),
    (dict(spin="free", drive_torque=float("nan")), r"drive torque nan must be a finite number \[N m\] or a function"),
])
def test_bad_rig_input_is_refused_naming_the_value_and_what_is_valid(tire, kw, message):
    with pytest.raises(ModelError, match=message):
        RollingSetup(tire, 0.02, SPEED, **kw)


def test_a_light_rim_is_as_stable_and_a_bad_torque_is_refused_at_the_step(tire):
    """The corrector updates rim and bead rows as one rigid body, so the bead nodes'
    inertia in the reactions does not feed the predictor's error back: a rim of 0.01
    kg m^2, a fifth of the bead rows' inertia (0.048 kg m^2 on this mesh), brakes with
    a smooth moment, no alternation from step to step.  A torque function that gives
    nan is refused at the step, with the time, and nothing is stepped."""
    s, w0, r = _free_run(tire, 0.02, -0.02, spin_inertia=0.01)
    My = r.moment[len(r.t) // 2:, 1]
    assert np.all(np.isfinite(r.force)) and r.omega[-1] > w0      # the road spins the braked wheel up
    # unstable, the alternation grows to hundreds of N m within a few ms (as a rim of
    # 0.03 kg m^2 did on 24 x 6 with a corrector from the rim's balance alone)
    assert np.abs(np.diff(My, 2)).max() < 0.5, "M_y alternates from step to step"
    s = RollingSetup(tire, 0.02, SPEED, spin="free", drive_torque=lambda t: float("nan"))
    w0 = s.omega
    with pytest.raises(ModelError, match=r"drive torque nan at t = 0.0001 s must be finite"):
        run(s, DT, dt=DT)
    assert s.omega == w0 and s.state.t == 0.0       # nothing stepped
