"""The rim as a moving boundary (paper section 4.4, second approach; DESIGN.md point 7).

The bead nodes follow the rim rigidly: ``phi_I = c(t) + R(t) phi_I^rim`` and
``d_I = R(t) d_I^rim`` with the bead positions and directors in rim coordinates taken
from the tire's reference state.  Within one communication step the rim pose is
extrapolated from the inputs at its start: ``c(t) = c0 + v (t - t0)`` and
``q(t) = exp(1/2 omega (t - t0)) (x) q0`` (constant linear and angular velocity, global
frame).
"""
import numpy as np

from .dynamics import Motion
from .errors import ModelError
from .rotation import check_unit, quat_from_rotvec, quat_multiply, quat_to_matrix


class RimMotion(Motion):
    """Prescribed rim pose for the bead nodes of a tire.

    Parameters
    ----------
    tire : Tire
    """

    def __init__(self, tire):
        m = tire.model
        self.nodes = tire.bead
        self.P_rim = m.X0[tire.bead] - tire.rim_centre          # bead positions in rim coordinates
        self.D_rim = m.D0[tire.bead]
        self.set(0.0, tire.rim_centre, [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def set(self, t, position, quaternion, velocity, omega):
        """Rim state at the start of a communication step (global frame, SI units)."""
        for name, v, n in (("rim position", position, 3), ("rim velocity", velocity, 3),
                           ("rim angular velocity", omega, 3)):
            a = np.asarray(v, float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ModelError(f"{name} {np.asarray(v).tolist()} must be {n} finite numbers")
        self.t0 = float(t)
        self.c0 = np.asarray(position, float).copy()
        self.q0 = check_unit(quaternion, name="rim quaternion")
        self.v = np.asarray(velocity, float).copy()
        self.omega = np.asarray(omega, float).copy()
        return self

    #: length of :meth:`get_state`'s array
    STATE_SIZE = 14

    def get_state(self):
        """The rim trajectory as one float64 array (t0, c0, q0, v, omega)."""
        return np.concatenate([[self.t0], self.c0, self.q0, self.v, self.omega])

    def set_state(self, a):
        """Restore :meth:`get_state`'s array."""
        a = np.asarray(a, float)
        if a.shape != (self.STATE_SIZE,):
            raise ModelError(f"a rim state has {self.STATE_SIZE} numbers, got shape {a.shape}")
        return self.set(a[0], a[1:4], a[4:8], a[8:11], a[11:14])

    def centre(self, t):
        return self.c0 + self.v * (t - self.t0)

    def quaternion(self, t):
        return quat_multiply(quat_from_rotvec(self.omega * (t - self.t0)), self.q0)

    def rotation(self, t):
        return quat_to_matrix(self.quaternion(t))

    def pose(self, t):
        R = self.rotation(t)
        return self.centre(t) + self.P_rim @ R.T, self.D_rim @ R.T

    def velocity(self, t):
        R = self.rotation(t)
        r = self.P_rim @ R.T
        return self.v + np.cross(self.omega, r), np.cross(self.omega, self.D_rim @ R.T)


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
