"""Unit quaternions (e0 scalar first) and rotation matrices.

Interfaces carry rotations as unit quaternions ``q = (e0, e1, e2, e3)`` (DESIGN.md,
conventions); inside, rotation matrices.  ``R(q) x`` rotates x from the body frame into
the global frame; an angular velocity omega in the global frame gives
``q_dot = 1/2 (0, omega) (x) q``.
"""
import numpy as np

from .errors import ModelError


def quat_to_matrix(q):
    """Rotation matrix (3, 3) of a unit quaternion (e0, e1, e2, e3)."""
    e0, e1, e2, e3 = np.asarray(q, float)
    return np.array([
        [1 - 2 * (e2 * e2 + e3 * e3), 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)],
        [2 * (e1 * e2 + e0 * e3), 1 - 2 * (e1 * e1 + e3 * e3), 2 * (e2 * e3 - e0 * e1)],
        [2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), 1 - 2 * (e1 * e1 + e2 * e2)]])


def quat_multiply(a, b):
    """Hamilton product a (x) b."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


def quat_from_rotvec(w):
    """Unit quaternion of the rotation by |w| about w/|w|."""
    w = np.asarray(w, float)
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.r_[1.0, 0.5 * w]
    return np.r_[np.cos(0.5 * th), np.sin(0.5 * th) * w / th]


def check_unit(q, tol=1e-6, name="quaternion"):
    """A unit quaternion as an array; a ModelError names the value if it is off unit length."""
    q = np.asarray(q, float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ModelError(f"{name} {q.tolist()} must be 4 finite numbers (e0, e1, e2, e3)")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > tol:
        raise ModelError(f"{name} {q.tolist()} has norm {n:.9g}; a rotation needs a unit quaternion "
                         f"(|norm - 1| <= {tol:g})")
    return q / n


def quat_conjugate(q):
    """The inverse rotation of a unit quaternion."""
    q = np.asarray(q, float)
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_rotvec(q):
    """Rotation vector (3,) of a unit quaternion, the shortest one (|w| <= pi)."""
    q = np.asarray(q, float)
    if q[0] < 0.0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-12:
        return 2.0 * q[1:]
    return 2.0 * np.arctan2(s, q[0]) * q[1:] / s


def _skew(r):
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def left_jacobian(r):
    """J(r) with ``omega = J(r) r_dot`` for the rotation exp(r(t)) (x) q0 (global frame):
    I + (1 - cos t)/t^2 [r]x + (t - sin t)/t^3 [r]x^2, t = |r|."""
    r = np.asarray(r, float)
    t = float(np.linalg.norm(r))
    S = _skew(r)
    if t < 1e-6:
        return np.eye(3) + 0.5 * S + S @ S / 6.0
    return np.eye(3) + (1.0 - np.cos(t)) / t ** 2 * S + (t - np.sin(t)) / t ** 3 * S @ S


def left_jacobian_inverse(r):
    """The inverse of :func:`left_jacobian`:
    I - [r]x / 2 + (1/t^2 - (1 + cos t)/(2 t sin t)) [r]x^2."""
    r = np.asarray(r, float)
    t = float(np.linalg.norm(r))
    S = _skew(r)
    if t < 1e-6:
        return np.eye(3) - 0.5 * S + S @ S / 12.0
    return np.eye(3) - 0.5 * S + (1.0 / t ** 2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t))) * S @ S
