"""The rim as a moving boundary (paper section 4.4, second approach; DESIGN.md point 7).

The bead nodes follow the rim rigidly: ``phi_I = c(t) + R(t) phi_I^rim`` and
``d_I = R(t) d_I^rim`` with the bead positions and directors in rim coordinates taken
from the tire's reference state.  Within one communication step the rim moves from where
the last step left it to where the inputs at the step's start extrapolate it at its
end, ``c + v h`` and ``exp(omega h) (x) q`` (constant linear and angular velocity, global
frame), on a C1 blend (:class:`RimMotion`): a master's inputs that do not quite match
the last extrapolation (a zero-order hold of position and velocity never does) move the
rim smoothly instead of by a jump within one internal step.
"""
import numpy as np

from .dynamics import Motion
from .errors import ModelError
from .rotation import (check_unit, left_jacobian, left_jacobian_inverse, quat_conjugate, quat_from_rotvec,
                       quat_multiply, quat_to_matrix, quat_to_rotvec)


class RimMotion(Motion):
    """Prescribed rim pose for the bead nodes of a tire.

    Over a communication step ``[t0, t0 + h]`` the rim follows a C1 blend
    (:meth:`blend`): it starts where the last step left it, with that step's end
    velocity, and ends where the new inputs, the rim's state at t0, extrapolate it at
    ``t0 + h``.  The extrapolation is of second order: the acceleration is estimated
    from the last two velocity inputs, ``a = (v - v_prev) / (t0 - t_prev)`` (the same
    for the angular velocity), and the end is ``c + v h + a h^2 / 2`` with velocity
    ``v + a h``.  For inputs sampled from a smooth motion (a master's zero-order hold)
    the blend then joins the steps without a kink: with a first-order extrapolation
    (``c + v h``, velocity v) each step would have to make up a velocity lag of a h and
    a position lag of a h^2 / 2, and the cubic that does so accelerates the rim at 7a
    at the start of every step and at -5a at its end, a shaking at the communication
    frequency.  The centre is a cubic Hermite curve; the rotation is
    ``exp(r(t)) (x) q_a`` with a cubic Hermite rotation vector r.  Outside the step,
    and after :meth:`set`, the motion is extrapolated at constant linear and angular
    velocity.

    Parameters
    ----------
    tire : Tire
    extrapolation : {"second", "end"}
        "second" (default): the inputs are the rim's state at t0, sampled from its motion,
        extrapolated to second order as above.  "end": the inputs are the rim's state at
        ``t0 + h``, the end of the step, as a Gauss-Seidel master gives them once it has
        advanced the vehicle over the step; the blend then ends there, with no
        extrapolation.
    """

    EXTRAPOLATIONS = ("second", "end")

    #: length of :meth:`get_state`'s array: t0, h, then start and end of the step, each
    #: centre (3), quaternion (4), velocity (3), angular velocity (3), then the last
    #: inputs' time, velocity and angular velocity (for the acceleration estimate)
    STATE_SIZE = 35

    def __init__(self, tire, extrapolation="second"):
        if extrapolation not in self.EXTRAPOLATIONS:
            raise ModelError(f"rim extrapolation {extrapolation!r} must be one of {', '.join(self.EXTRAPOLATIONS)}")
        self.extrapolation = extrapolation
        m = tire.model
        self.nodes = tire.bead
        self.P_rim = m.X0[tire.bead] - tire.rim_centre          # bead positions in rim coordinates
        self.D_rim = m.D0[tire.bead]
        self.set(0.0, tire.rim_centre, [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    @staticmethod
    def _checked(position, quaternion, velocity, omega):
        for name, v, n in (("rim position", position, 3), ("rim velocity", velocity, 3),
                           ("rim angular velocity", omega, 3)):
            a = np.asarray(v, float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ModelError(f"{name} {np.asarray(v).tolist()} must be {n} finite numbers")
        return (np.asarray(position, float).copy(), check_unit(quaternion, name="rim quaternion"),
                np.asarray(velocity, float).copy(), np.asarray(omega, float).copy())

    def set(self, t, position, quaternion, velocity, omega):
        """Rim pose and velocities at time t, extrapolated at constant velocity from
        there (global frame, SI units): a start, with no blend."""
        c, q, v, w = self._checked(position, quaternion, velocity, omega)
        self.t0, self.h = float(t), 0.0
        self.a = self.b = (c, q, v, w)
        self.last_input = (float(t), v.copy(), w.copy())
        self._prepare()
        return self

    def blend(self, t0, h, position, quaternion, velocity, omega):
        """Start a communication step ``[t0, t0 + h]`` from the current motion's pose and
        velocity at t0 to the pose that the inputs (the rim state at t0) extrapolate to
        at ``t0 + h``.

        Returns
        -------
        jump : float
            Distance between the input position and the current motion's centre at the
            time the inputs are for (t0, or ``t0 + h`` with "end") [m].
        turn : float
            The same for the orientation [rad].
        dv, dw : float
            The change of the linear [m/s] and angular [rad/s] velocity over the step
            that the inputs ask for: its end velocity ("end") or its input velocity
            against the velocity at t0.
        """
        c, q, v, w = self._checked(position, quaternion, velocity, omega)
        if not np.isfinite(h) or h <= 0:
            raise ModelError(f"communication step {h!r} must be finite and > 0 [s]")
        t0 = float(t0)
        ca, qa = self.centre(t0), self.quaternion(t0)
        va, wa = self.rim_velocity(t0)
        # the inputs against where the current motion puts the rim when they apply
        ti = t0 + h if self.extrapolation == "end" else t0
        jump = float(np.linalg.norm(c - self.centre(ti)))
        turn = float(np.linalg.norm(quat_to_rotvec(quat_multiply(q, quat_conjugate(self.quaternion(ti))))))
        if self.extrapolation == "end":
            end = (c, q, v, w)
        else:
            # accelerations estimated from the last inputs (none right after a start)
            tp, vp, wp = self.last_input
            acc, alpha = np.zeros(3), np.zeros(3)
            if t0 > tp:
                acc, alpha = (v - vp) / (t0 - tp), (w - wp) / (t0 - tp)
            qb = quat_multiply(quat_from_rotvec(w * h + 0.5 * alpha * h * h), q)
            end = (c + v * h + 0.5 * acc * h * h, qb / np.linalg.norm(qb), v + acc * h, w + alpha * h)
        self.t0, self.h = t0, float(h)
        self.a = (ca, qa / np.linalg.norm(qa), va, wa)
        self.b = end
        self.last_input = (t0, v.copy(), w.copy())
        self._prepare()
        dv = float(np.linalg.norm(end[2] - va)) if self.extrapolation == "end" else float(np.linalg.norm(v - va))
        dw = float(np.linalg.norm(end[3] - wa)) if self.extrapolation == "end" else float(np.linalg.norm(w - wa))
        return jump, turn, dv, dw

    def _prepare(self):
        """The blend's rotation vector at the end and its rate there."""
        if self.h > 0:
            self.r_b = quat_to_rotvec(quat_multiply(self.b[1], quat_conjugate(self.a[1])))
            self.rdot_b = left_jacobian_inverse(self.r_b) @ self.b[3]

    def get_state(self):
        """The rim trajectory as one float64 array (:data:`STATE_SIZE` numbers)."""
        tp, vp, wp = self.last_input
        return np.concatenate([[self.t0, self.h], *self.a, *self.b, [tp], vp, wp])

    def set_state(self, a):
        """Restore :meth:`get_state`'s array."""
        a = np.asarray(a, float)
        if a.shape != (self.STATE_SIZE,):
            raise ModelError(f"a rim state has {self.STATE_SIZE} numbers, got shape {a.shape}")
        parts = []
        for k in (2, 15):
            parts.append(self._checked(a[k:k + 3], a[k + 3:k + 7], a[k + 7:k + 10], a[k + 10:k + 13]))
        if not np.isfinite(a[1]) or a[1] < 0 or not np.all(np.isfinite(a[28:])):
            raise ModelError(f"a rim state's step length {a[1]!r} must be finite and >= 0 [s], and its last inputs "
                             f"{a[28:].tolist()} finite")
        self.t0, self.h = float(a[0]), float(a[1])
        self.a, self.b = parts
        self.last_input = (float(a[28]), a[29:32].copy(), a[32:35].copy())
        self._prepare()
        return self

    # -- the motion --------------------------------------------------------------------
    def _where(self, t):
        """(segment, local time): 'a' before t0 or without a blend, 'b' after t0 + h,
        else the blend with s = (t - t0)/h in [0, 1]."""
        tau = t - self.t0
        if self.h == 0.0 or tau <= 0.0:
            return "a", tau
        if tau >= self.h:
            return "b", tau - self.h
        return "blend", tau / self.h

    def _hermite(self, s):
        s2, s3 = s * s, s * s * s
        return (2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2), \
               (6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s)

    def centre(self, t):
        seg, x = self._where(t)
        if seg != "blend":
            c, _, v, _ = self.a if seg == "a" else self.b
            return c + v * x
        (h00, h10, h01, h11), _ = self._hermite(x)
        return h00 * self.a[0] + h10 * self.h * self.a[2] + h01 * self.b[0] + h11 * self.h * self.b[2]

    def _rotvec(self, s):
        """Blend rotation vector r(s) and its time rate."""
        (_, h10, h01, h11), (_, d10, d01, d11) = self._hermite(s)
        h = self.h
        r = h10 * h * self.a[3] + h01 * self.r_b + h11 * h * self.rdot_b
        rdot = d10 * self.a[3] + d01 * self.r_b / h + d11 * self.rdot_b
        return r, rdot

    def quaternion(self, t):
        seg, x = self._where(t)
        if seg != "blend":
            _, q, _, w = self.a if seg == "a" else self.b
            return quat_multiply(quat_from_rotvec(w * x), q)
        return quat_multiply(quat_from_rotvec(self._rotvec(x)[0]), self.a[1])

    def rim_velocity(self, t):
        """Linear velocity of the centre and angular velocity of the rim at t."""
        seg, x = self._where(t)
        if seg != "blend":
            _, _, v, w = self.a if seg == "a" else self.b
            return v.copy(), w.copy()
        _, (d00, d10, d01, d11) = self._hermite(x)
        v = (d00 * self.a[0] + d01 * self.b[0]) / self.h + d10 * self.a[2] + d11 * self.b[2]
        r, rdot = self._rotvec(x)
        return v, left_jacobian(r) @ rdot

    def rotation(self, t):
        return quat_to_matrix(self.quaternion(t))

    def pose(self, t):
        R = self.rotation(t)
        return self.centre(t) + self.P_rim @ R.T, self.D_rim @ R.T

    def velocity(self, t):
        R = self.rotation(t)
        v, w = self.rim_velocity(t)
        r = self.P_rim @ R.T
        return v + np.cross(w, r), np.cross(w, self.D_rim @ R.T)


def rim_load(tire, motion, before, after, info):
    """Force and moment the tire puts on the rim over a step [N, N m], global frame.

    The residual at the bead nodes (inertia of the beads included) is the force of the
    rim on the tire averaged over the step; the tire puts the opposite on the rim.  The
    moment is taken about the rim centre at the midpoint of the step, with the midpoint
    positions and directors (the configuration the step's forces act in).
    """
    b = tire.bead
    r6 = info.reaction
    tm = 0.5 * (before.t + after.t)
    c = motion.centre(tm)
    Xm = 0.5 * (before.X[b] + after.X[b])
    Dm = 0.5 * (before.D[b] + after.D[b])
    f = -r6[b, :3]
    fd = -r6[b, 3:]
    return f.sum(axis=0), np.cross(Xm - c, f).sum(axis=0) + np.cross(Dm, fd).sum(axis=0)
