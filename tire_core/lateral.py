"""Lateral mechanics of the rolling tire: the wheel (ISO 8855 W) axes, the loads in them,
steady-state points with a settling check, the contact patch's size, the brush model's
cornering stiffness in closed form, and the relaxation length of a step in slip angle.

Conventions (tire_core.rolling.RollingSetup states them in full): ISO 8855 axes, x
forward, y left, z up; the slip angle alpha > 0 is the wheel heading turned
counter-clockwise seen from above relative to its travel (Pacejka 2012 sec. 1.2,
``tan alpha = -V_cy / V_cx``; the strict ISO 8855 slip angle is -alpha), so that the
cornering stiffness ``Ky = dFy/dalpha`` is positive and the aligning moment of a
restoring tire is negative, ``Mz = -t Fy`` with the pneumatic trail t > 0; the camber
gamma > 0 is a right-handed roll about the heading (the wheel's top to the right), and
its thrust points to the side the wheel leans to, so ``dFy/dgamma < 0``.
"""
from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .rotation import quat_to_matrix


def wheel_axes(quaternion):
    """W axes of a rim at orientation ``quaternion`` (rim to global, scalar first) over
    flat ground normal to global Z: rows x (the rim's heading, its x axis, projected onto
    the road), y = z x x, z (up)."""
    R = quat_to_matrix(np.asarray(quaternion, float))
    x = R[:, 0].copy()
    x[2] = 0.0
    n = np.linalg.norm(x)
    if n < 1e-12:
        raise ModelError("the rim's heading is vertical: no wheel axes")
    x /= n
    z = np.array([0.0, 0.0, 1.0])
    return np.array([x, np.cross(z, x), z])


def contact_centre(centre, quaternion, ground):
    """ISO 8855 contact centre C of a rim at ``centre`` and ``quaternion`` over flat
    ground at height ``ground``: where the line in the wheel plane through the centre,
    normal to the axle and pointing down, meets the road."""
    R = quat_to_matrix(np.asarray(quaternion, float))
    a = R[:, 1]
    d = np.array([0.0, 0.0, -1.0]) - a[2] * a          # -z projected onto the wheel plane
    d /= np.linalg.norm(d)
    c = np.asarray(centre, float)
    return c + (ground - c[2]) / d[2] * d


def wheel_loads(force, moment, quaternion, offset):
    """Rim loads (global frame, moment about the rim centre) in the W axes, the moment
    about the contact centre: ``M_C = M + (c - C) x F`` with ``offset = c - C``.
    ``force`` and ``moment`` are (3,) or (n, 3); returns ``(F_W, M_W)`` of the same shape."""
    A = wheel_axes(quaternion)
    F, M = np.asarray(force, float), np.asarray(moment, float)
    MC = M + np.cross(np.asarray(offset, float), F)
    return F @ A.T, MC @ A.T


@dataclass
class SteadyPoint:
    """A steady-state point of a rolling run: the mean loads over the last window (W
    axes, about the contact centre), and the settling check."""
    force: np.ndarray          # (3,) Fx, Fy, Fz [N]
    moment: np.ndarray         # (3,) Mx, My, Mz [N m]
    drift: float               # |mean Fy over the last window - over the one before| [N]
    settled: bool              # drift within the tolerance
    run: object                # the RollingRun
    window: float              # [s]

    @property
    def trail(self):
        """Pneumatic trail -Mz / Fy [m] (> 0: the aligning moment restores)."""
        return float(-self.moment[2] / self.force[1])


def steady_point(setup, t_end, dt=2e-4, window=0.02, tol=0.02, floor=5.0):
    """Roll ``setup`` (:class:`~tire_core.rolling.RollingSetup`) for ``t_end`` and average
    its loads in the W axes over the last ``window`` [s].

    The window is rounded to a whole number of element passings (the element length
    around the circumference over the speed), so that the ripple of the mesh passing
    through the patch averages out.  The settling check: the mean Fy over the last
    window differs from that over the window before it by at most ``tol |Fy| + floor``
    [N]; a run still rising (a relaxation not yet done) fails it.  The check is
    reported in ``settled`` and ``drift``, not raised: callers assert it."""
    from .rolling import run as roll
    r = roll(setup, t_end, dt=dt)
    FW, MW = setup.wheel_loads(r.force, r.moment)
    n = len(r.t)
    passing = 2.0 * np.pi * setup.unloaded_radius / setup.tire.n_around / max(setup.speed, 1e-9)
    k = max(1, int(round(window / passing)))
    w = max(2, int(round(k * passing / dt)))
    if 2 * w > n:
        raise ModelError(f"a run of {n} steps is too short for two windows of {w} steps")
    Fw, Mw = FW[n - w:], MW[n - w:]
    drift = float(abs(Fw[:, 1].mean() - FW[n - 2 * w:n - w, 1].mean()))
    F, M = Fw.mean(axis=0), Mw.mean(axis=0)
    return SteadyPoint(F, M, drift, drift <= tol * abs(F[1]) + floor, r, w * dt)


@dataclass
class Patch:
    """Contact patch size at a configuration, in the W axes."""
    length: float              # 2a [m], along the heading
    width: float               # b [m], across
    area: float                # of the contact points' cells [m^2] (estimate)
    points: np.ndarray         # (k, 2) (x, y) of the points in contact, W axes, about the centre


def patch(setup, state=None):
    """The contact patch of ``setup`` (its state by default): the points with pressure,
    their extent along the heading (2a) and across (b), each plus one point spacing."""
    st = setup.state if state is None else state
    p = setup.contact.patch(st.X, st.D)
    on = p[:, 2] > 0
    if on.sum() < 4:
        raise ModelError("fewer than 4 contact points in contact: no patch")
    A = wheel_axes(setup.quaternion0)
    xy = p[on, :2] - np.mean(p[on, :2], axis=0)
    loc = xy @ A[:2, :2].T
    x, y = loc[:, 0], loc[:, 1]
    # point spacings: the median gap between distinct sorted coordinates
    def spacing(v):
        u = np.unique(np.round(v, 5))
        return float(np.median(np.diff(u))) if u.size > 1 else 0.0
    dx, dy = spacing(x), spacing(y)
    length = float(x.max() - x.min() + dx)
    width = float(y.max() - y.min() + dy)
    return Patch(length, width, length * width, loc)


def brush_cornering_stiffness(tread_stiffness, length, width):
    """Cornering stiffness of the brush model on a rigid carcass [N/rad], rectangular
    patch: ``Ky = kt b (2a)^2 / 2 = 2 c_p a^2`` with ``c_p = kt b`` the tread stiffness
    per unit length (Pacejka 2012 eq. 3.14), kt [N/m^3] per unit area, b the width and
    2a the length."""
    return 0.5 * tread_stiffness * width * length ** 2


def rise_distance(distance, value, final, fraction=1.0 - np.exp(-1.0)):
    """Rolled distance at which ``value`` first reaches ``fraction`` of ``final``
    (linearly interpolated between samples; nan if it never does)."""
    d, v = np.asarray(distance, float), np.asarray(value, float) / final
    k = np.nonzero(v >= fraction)[0]
    if k.size == 0:
        return float("nan")
    k = int(k[0])
    if k == 0:
        return float(d[0])
    return float(d[k - 1] + (fraction - v[k - 1]) / (v[k] - v[k - 1]) * (d[k] - d[k - 1]))
