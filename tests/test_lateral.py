"""Lateral mechanics (issue 17 point 1): a rim yawed by a slip angle and cambered, rolling
on flat ground, with the brush friction law.

Conventions (tire_core.rolling.RollingSetup, tire_core.lateral): ISO 8855 axes (x forward,
y left, z up); alpha > 0 turns the wheel heading counter-clockwise seen from above, left
of its travel along +X (Pacejka 2012 sec. 1.2; the strict ISO slip angle is -alpha);
gamma > 0 rolls the rim right-handed about its heading (top to the right).  Loads are
those of the tire on the rim in the W axes (x the heading on the road, z up), moments
about the contact centre.

Coarse meshes (32 x 8, 24 x 6) at 10 m/s, 20 mm deflection, dt 2e-4 s: the runs share
module fixtures, so the file takes about a minute on two cores.
"""
import re
from pathlib import Path

import numpy as np
import pytest

from tire_core.director import update_directors
from tire_core.lateral import brush_cornering_stiffness, patch, rise_distance, steady_point, wheel_axes
from tire_core.newton import State
from tire_core.rolling import ROLLING_SETTINGS, RollingSetup, free_rolling_slip, run
from tire_core.rotation import quat_from_rotvec, quat_multiply
from tire_core.tire import build_tire

SPEED = 10.0
DEFLECTION = 0.02
DT = 2e-4
ALPHA = np.radians(2.0)
T_STEADY = 0.12        # 1.2 m rolled: the lateral force settles to 2 % (checked below)
MU = ROLLING_SETTINGS.contact.friction.coefficient


@pytest.fixture(scope="module")
def tire():
    return build_tire("paper", n_around=32, n_across=8)


@pytest.fixture(scope="module")
def slip0(tire):
    """Free-rolling slip at 10 m/s (the R_e estimate is off by 1.5 % for this tire)."""
    return free_rolling_slip(tire, SPEED, DEFLECTION, window=0.015, dt=DT)


@pytest.fixture(scope="module")
def cornering(tire, slip0):
    """Steady points at alpha = +-2 deg (the same runs, mirrored)."""
    out = {}
    for sign in (1, -1):
        s = RollingSetup(tire, DEFLECTION, SPEED, slip0, slip_angle=sign * ALPHA)
        out[sign] = (s, steady_point(s, T_STEADY, dt=DT))
    return out


def test_wheel_axes_and_orientation_follow_yaw_then_camber():
    """q = yaw(alpha) * camber(gamma): the heading is turned by alpha about Z, the axle
    is the rim's own Y tilted by gamma about the heading (axle z component +sin(gamma),
    so the wheel's top leans to the right, -y, for gamma > 0)."""
    from tire_core.rotation import quat_to_matrix
    a, g = 0.3, 0.1
    q = quat_multiply(quat_from_rotvec([0, 0, a]), quat_from_rotvec([g, 0, 0]))
    R = quat_to_matrix(q)
    assert np.allclose(R[:, 0], [np.cos(a), np.sin(a), 0.0])                  # heading on the road
    assert np.allclose(R[:, 1], [-np.sin(a) * np.cos(g), np.cos(a) * np.cos(g), np.sin(g)])
    assert R[2, 2] == pytest.approx(np.cos(g)) and R[:, 2] @ [-np.sin(a), np.cos(a), 0] < 0   # top leans right
    A = wheel_axes(q)
    assert np.allclose(A, [[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])


def test_mirrored_slip_angles_give_mirrored_loads(cornering):
    """The default tire's mesh is mirror-symmetric about its mid-plane (the profile and
    the layup are symmetric, the nodes across are placed symmetrically), and the contact
    points and the brush law are too: a run at -alpha is the mirror image of one at
    +alpha, so Fy, Mz and Mx change sign and Fx, Fz, My do not, to round-off, at every
    step of the run (the transient included), not only at the steady state."""
    (sp, p), (sm, m) = cornering[1], cornering[-1]
    Fp, Mp = sp.wheel_loads(p.run.force, p.run.moment)
    Fm, Mm = sm.wheel_loads(m.run.force, m.run.moment)
    scale = np.abs(Fp).max()
    mirror = np.array([1, -1, 1])
    assert np.abs(Fp - mirror * Fm).max() < 1e-6 * scale
    assert np.abs(Mp + mirror * Mm).max() < 1e-6 * scale * DEFLECTION     # moments: mirrored with the sign flip
    assert np.abs(Fp[:, 1]).max() > 100.0


def test_a_rim_yawed_left_is_pushed_left_and_turned_back(cornering):
    """alpha = +2 deg (heading left of the travel): Fy > 0 (the tire pushes the rim
    left), Mz < 0 (it turns the rim clockwise, back toward its travel), the pneumatic
    trail between 5 and 60 mm, the steady state settled, and Ky/Fz in 4-25 /rad (the
    coarse 32 x 8 mesh; 48 x 10 in the README)."""
    s, p = cornering[1]
    assert p.settled, f"Fy still drifting by {p.drift:.1f} N over {p.window * SPEED:.2f} m"
    Fx, Fy, Fz = p.force
    assert Fy > 0 and p.moment[2] < 0
    assert 0.005 < p.trail < 0.06, f"pneumatic trail {p.trail * 1e3:.1f} mm"
    assert 4 < Fy / ALPHA / Fz < 25, f"Fy/(alpha Fz) = {Fy / ALPHA / Fz:.2f} /rad"
    assert abs(Fx) < 0.05 * Fz                          # free rolling: no large longitudinal force


def test_lateral_relaxation_length_is_of_the_order_of_the_patch_length(cornering):
    """The run starts with the tread undeflected and the carcass straight: a step in
    alpha.  Fy reaches 63 % of its steady value after rolling sigma, between half and
    five patch lengths (the brush on a rigid carcass alone: 0.39 of the patch length;
    the carcass's lateral compliance adds to it, sigma ~ Ky / lateral stiffness)."""
    s, p = cornering[1]
    FW, _ = s.wheel_loads(p.run.force, p.run.moment)
    rolled = p.run.x - s.centre0[0]
    sigma = rise_distance(rolled, FW[:, 1], p.force[1])
    length = patch(s).length
    assert 0.5 * length < sigma < 5.0 * length, f"sigma = {sigma:.3f} m, patch length {length:.3f} m"


def test_large_slip_angle_slides_at_the_coulomb_force(tire, slip0):
    """alpha = 25 deg: the patch slides sideways (the spin is that of free rolling at the
    wheel-frame speed V cos alpha), and Fy is mu Fz less 0-5 % on the mean (per step
    within -10/+3 %, the normal force and the friction taken at different points of a step): a point entering the
    patch sticks until its tread deflection reaches the cap mu p / kt (3 mm at 0.3 MPa),
    over the first ~6 mm of the patch at tan 25 deg, and there carries less than mu p.
    Checked on the road's friction force on the tire against mu times its normal force,
    at every step after the first 0.15 m: the rim force also carries the inertia of the
    belt, which the onset of sliding sets swinging sideways on the sidewalls (Fy/Fz on
    the rim between 0.4 and 1.8 with a period of about 25 ms at this speed), a
    vibration the fixed-axle rig does not damp within a short run."""
    s = RollingSetup(tire, DEFLECTION, SPEED, slip0, slip_angle=np.radians(25.0))
    r = run(s, 0.03, dt=DT)
    A = s.wheel_axes()
    late = r.t > 0.015                                # 0.15 m rolled: the patch passed
    fr = r.friction[late] @ A.T                       # road on tire, W axes
    ratio = fr[:, 1] / (MU * r.contact[late])
    print(f"sliding: Fy/(mu N) {ratio.mean():.4f} (min {ratio.min():.4f}), Fx/N {np.mean(fr[:, 0] / r.contact[late]):.4f}")
    assert 0.95 < ratio.mean() < 1.0, f"mean contact Fy / (mu N) {ratio.mean():.4f}"
    assert np.all((ratio > 0.9) & (ratio < 1.03)), f"contact Fy / (mu N) in {ratio.min():.3f}-{ratio.max():.3f}"
    assert np.abs(fr[:, 0]).max() < 0.1 * np.abs(fr[:, 1]).min()


def _stiff_definition(tmp_path, factor):
    """The bundled definition with every modulus scaled by ``factor``."""
    import tire_core.data
    text = (Path(tire_core.data.__file__).parent / "225_45R17_paper.toml").read_text()
    out = re.sub(r"^(\s*[EG]\d{1,2}\s*=\s*)([0-9.eE+-]+)",
                 lambda m: f"{m.group(1)}{float(m.group(2)) * factor:.6g}", text, flags=re.M)
    path = tmp_path / "stiff.toml"
    path.write_text(out)
    return path


def test_cornering_stiffness_on_a_stiff_carcass_is_the_brush_closed_form(tmp_path):
    """Moduli x 30 (carcass deflections small against the tread's), 96 x 10 (a patch of
    several contact-point rows), 8 mm deflection: at alpha = 0.5 deg the brush law's
    cornering stiffness Ky = kt b (2a)^2 / 2 (Pacejka 2012 eq. 3.14, c_p = kt b), with
    the patch length 2a and width b measured from the contact points (extent plus one
    point spacing), within 15 %: the patch is not a rectangle, its measured length is
    resolved to a point spacing (8 mm here), and the pressure-governed lateral stiffness
    of the sidewalls is not scaled.  (Measured: 8 % at x 30, 7 % at x 100.)"""
    tire = build_tire(_stiff_definition(tmp_path, 30.0), n_around=96, n_across=10)
    alpha = np.radians(0.5)
    s = RollingSetup(tire, 0.008, SPEED, 0.0, slip_angle=alpha)
    pt = patch(s)
    p = steady_point(s, 0.04, dt=DT, window=0.01)
    kt = ROLLING_SETTINGS.contact.friction.tread_stiffness
    Ky = p.force[1] / alpha
    rect = brush_cornering_stiffness(kt, pt.length, pt.width)
    print(f"stiff: Ky {Ky:.0f}, closed form {rect:.0f}, 2a {pt.length:.3f} b {pt.width:.3f}, "
          f"Fz {p.force[2]:.0f}, drift {p.drift:.1f}")
    assert p.settled
    assert Ky == pytest.approx(rect, rel=0.15)


def test_camber_thrust_points_to_the_side_the_wheel_leans_to(tire, slip0):
    """gamma = +4 deg (top to the right, -y): the camber thrust on the rim points right,
    Fy < 0; mirrored, gamma = -4 deg gives +Fy (checked at the end of the same short run,
    by symmetry to round-off)."""
    out = {}
    for g in (4.0, -4.0):
        s = RollingSetup(tire, DEFLECTION, SPEED, slip0, camber=np.radians(g))
        r = run(s, 0.05, dt=DT)
        FW, MW = s.wheel_loads(r.force, r.moment)
        out[g] = FW[-50:].mean(axis=0), MW[-50:].mean(axis=0)
    assert out[4.0][0][1] < -20.0, f"camber thrust {out[4.0][0][1]:.1f} N"
    assert out[-4.0][0][1] == pytest.approx(-out[4.0][0][1], rel=1e-6)
    assert out[-4.0][1][0] == pytest.approx(-out[4.0][1][0], rel=1e-6)


def test_step_jacobian_with_yaw_and_camber_matches_central_differences():
    """24 x 6 rolling at alpha = 3 deg, gamma = 2 deg, braking 2 %, after 8 steps (tread
    deflected, sticking and sliding): the Jacobian of the midpoint step (shell, inertia,
    projector, contact, brush friction), columns of every node near the ground, against
    central differences of the step residual, with the bead nodes on the yawed, cambered,
    spinning rim."""
    tire = build_tire("paper", n_around=24, n_across=6)
    s = RollingSetup(tire, DEFLECTION, SPEED, -0.02, slip_angle=np.radians(3.0), camber=np.radians(2.0))
    run(s, 8 * DT, dt=DT)
    integ, st = s.integrator, s.state
    assert np.abs(st.H).max() > 1e-5                               # the tread is deflected
    start = integ._start(st, DT)
    x = integ._predict(st, DT, False)
    dofs = integ.dofs
    free = dofs.free_flat
    chi = tire.outer_surface(st.X, st.D)
    near = np.nonzero(chi[:, 2] < s.ground + 0.015)[0]
    assert near.size >= 8 and not np.isin(near, tire.bead).any()
    _, _, data, _, _ = integ.tangent(start, x)
    Ksp = dofs.matrix(data)
    K = Ksp.toarray()
    # the tangent's sparsity pattern: element (and closure) couplings
    pattern = dofs.matrix(np.ones_like(data)).toarray() != 0
    cols_full = (5 * near[:, None] + np.arange(5)).ravel()
    assert free[cols_full].all()                                   # the mask of free unknowns
    cols = dofs.fid[cols_full]
    h = 1e-7
    Kfd = np.empty((dofs.n_free, cols.size))
    for k, j in enumerate(cols_full):
        r = []
        for sgn in (1, -1):
            du = np.zeros(tire.model.n_nodes * 5)
            du[j] = sgn * h
            f = du.reshape(-1, 5)
            D2, T2 = update_directors(x.D, x.T, f[:, 3:])
            r.append(integ.residual(start, State(x.X + f[:, :3], D2, T2))[0].ravel()[free])
        Kfd[:, k] = (r[0] - r[1]) / (2 * h)
    Ks, inside = K[:, cols], pattern[:, cols]
    big = np.abs(Kfd).max()
    err = np.abs(Ks - Kfd) / (np.abs(Kfd) + 1e-4 * big)
    # inside the pattern the tangent is the derivative (to 1e-3 entry-wise, as the plate
    # tests of test_friction_rolling.py); outside it the residual still couples every node
    # a little: the pressure's discrete-gradient correction (Pressure.force_step, a
    # Gonzalez-type term along the non-rigid part of the step, third order small) is a
    # dense term that the sparse tangent leaves out.  Measured at about 2.5e-7 of the
    # largest entry (1.8 N/m against 7.4e6), the same with h = 1e-7 and 1e-8 and in-plane
    assert err[inside].max() < 1e-3, f"step Jacobian off by {err[inside].max():.2e} (entry-wise, in the pattern)"
    assert np.abs(Kfd[~inside]).max() < 1e-6 * big, "a coupling outside the pattern beyond the pressure correction's"


def test_the_fmu_gives_the_lateral_force_of_the_rolling_setup(cornering, unzipdir, md, vr, tire):
    """Through the FMU (fmpy's FMU2Slave, 32 x 8): the rim posed as RollingSetup poses it
    at alpha = +2 deg, q(t) = yaw(alpha) * spin(omega t), moving along +X at 10 m/s, the
    spin vector along the yawed axle.  The lateral force after 0.08 s (0.8 m) has the
    sign of RollingSetup's and its size within 25 % (the FMU's own solver settings, dt
    and contact points differ)."""
    from fmpy.fmi2 import FMU2Slave
    s, p = cornering[1]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="lateral")
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([vr["mesh.n_around"], vr["mesh.n_across"]], [32, 8])
    fmu.setString([vr["tire.definition"]], ["paper"])          # RollingSetup's tire
    z = -s.ground - DEFLECTION
    q0 = s.quaternion0
    w = s.omega * s.axle
    names = ["rim.pos.x", "rim.pos.y", "rim.pos.z", "rim.rot.e0", "rim.rot.e1", "rim.rot.e2", "rim.rot.e3",
             "rim.lin_vel.x", "rim.ang_vel.x", "rim.ang_vel.y", "rim.ang_vel.z"]

    def pose(t):
        q = quat_multiply(quat_from_rotvec(w * t), q0)
        return [SPEED * t, 0.0, z, *q, SPEED, *w]
    fmu.enterInitializationMode()
    fmu.setReal([vr[n] for n in names], pose(0.0))
    fmu.exitInitializationMode()
    h, t, Fy, Mz = 1e-3, 0.0, [], []
    A = s.wheel_axes()
    try:
        for _ in range(80):
            fmu.setReal([vr[n] for n in names], pose(t))
            fmu.doStep(t, h)
            t += h
            F = np.array(fmu.getReal([vr[f"rim.force.{c}"] for c in "xyz"]))
            Fy.append(A[1] @ F)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    FW, _ = s.wheel_loads(p.run.force, p.run.moment)
    ref = FW[(p.run.t > 0.07) & (p.run.t <= 0.08), 1].mean()
    got = float(np.mean(Fy[-10:]))
    print(f"FMU Fy {got:.1f} N, RollingSetup {ref:.1f} N")
    assert got > 0
    assert got == pytest.approx(ref, rel=0.25)
