"""Inflation pressure: a follower load on the mid-surface, paper eq. (20)-(22).

    G_p = int_omega p (a_1 x a_2) . delta phi dxi

The force on node K is ``p int N^K (a_1 x a_2) dxi`` and points along the mesh normal
a_1 x a_2, which by the numbering convention points out of the cavity.  Its derivative
with respect to phi_J is

    p int N^K (N^J_,2 [a_1]x - N^J_,1 [a_2]x) dxi,

not symmetric element by element.  The integrand is at most quadratic in each parent
coordinate, so 2x2 Gauss integrates force and tangent exactly (the constant integrals
of eq. 21-22).
"""
import numpy as np
from numba import njit

from .blocks import solve3
from .errors import ModelError
from .loads import Load
from .shape import XI_GAUSS, shape

#: the largest force that the round-off of the discrete gradient's correction may put on
#: the nodes, as a fraction of the pressure's force scale p V^(2/3) (about 2e4 N for a
#: passenger tire at 2.5 bar; 1e-10 of it is 2e-6 N, far below any Newton tolerance of
#: the rim force): see :meth:`Pressure.force_step`
NOISE_FORCE = 1e-10
_GN = np.array([shape(*x)[0] for x in XI_GAUSS])     # (4 gp, 4 nodes)
_GD1 = np.array([shape(*x)[1] for x in XI_GAUSS])
_GD2 = np.array([shape(*x)[2] for x in XI_GAUSS])


@njit(cache=True)
def assemble_pressure(X, conn, p, GN, GD1, GD2, pos, f6, data, want_tangent):
    """Add the pressure force to f6 (nn, 6) and ``-d f / d u`` to the reduced tangent data.

    Parameters
    ----------
    X : (nn, 3) positions
    conn : (ne, 4)
    p : (ne,) pressure on each element [Pa] (0 where none acts)
    GN, GD1, GD2 : (4, 4) shape functions and derivatives at the Gauss points
    pos : (ne, 20, 20) int64 data positions, -1 to drop
    """
    ne = conn.shape[0]
    a1 = np.empty(3)
    a2 = np.empty(3)
    for e in range(ne):
        pe = p[e]
        if pe == 0.0:
            continue
        nodes = conn[e]
        for g in range(4):
            for c in range(3):
                a1[c] = 0.0
                a2[c] = 0.0
                for I in range(4):
                    a1[c] += GD1[g, I] * X[nodes[I], c]
                    a2[c] += GD2[g, I] * X[nodes[I], c]
            n0 = a1[1] * a2[2] - a1[2] * a2[1]
            n1 = a1[2] * a2[0] - a1[0] * a2[2]
            n2 = a1[0] * a2[1] - a1[1] * a2[0]
            for K in range(4):
                w = pe * GN[g, K]
                f6[nodes[K], 0] += w * n0
                f6[nodes[K], 1] += w * n1
                f6[nodes[K], 2] += w * n2
            if not want_tangent:
                continue
            for K in range(4):
                wK = pe * GN[g, K]
                for J in range(4):
                    c1 = wK * GD2[g, J]     # times [a1]x
                    c2 = -wK * GD1[g, J]    # times [a2]x
                    # M = c1 [a1]x + c2 [a2]x = [v]x with v = c1 a1 + c2 a2
                    v0 = c1 * a1[0] + c2 * a2[0]
                    v1 = c1 * a1[1] + c2 * a2[1]
                    v2 = c1 * a1[2] + c2 * a2[2]
                    # [v]x = [[0, -v2, v1], [v2, 0, -v0], [-v1, v0, 0]]; residual gets -M
                    r0 = 5 * K
                    c0 = 5 * J
                    pp = pos[e]
                    q = pp[r0, c0 + 1]
                    if q >= 0:
                        data[q] += v2
                    q = pp[r0, c0 + 2]
                    if q >= 0:
                        data[q] -= v1
                    q = pp[r0 + 1, c0]
                    if q >= 0:
                        data[q] -= v2
                    q = pp[r0 + 1, c0 + 2]
                    if q >= 0:
                        data[q] += v0
                    q = pp[r0 + 2, c0]
                    if q >= 0:
                        data[q] += v1
                    q = pp[r0 + 2, c0 + 1]
                    if q >= 0:
                        data[q] -= v0


class Pressure(Load):
    """Uniform pressure p [Pa] on a set of elements, pushing along a_1 x a_2.

    Parameters
    ----------
    model : ShellModel
    p : float
        Pressure at load factor 1 [Pa] (gauge pressure for a tire).
    elements : array_like of int or bool, optional
        Elements it acts on (default: all).
    follow_load_factor : bool
        True: the pressure is ``lambda p`` (static inflation from 0 to p).  False: it
        stays at p whatever the load factor (a press-down at constant pressure).
    closure : (k, 4) array of node indices, optional
        Quads that close the cavity without being shell elements (the rim band of a
        tire, :meth:`tire_core.tire.Tire.rim_band`), numbered with their normal out of
        the cavity.  The pressure on them acts on their nodes, as a rigid rim would pass
        it to the beads.  With a closed cavity the load is conservative, with potential
        ``-p V``; the solver's pattern must then include the closure
        (``DofMap(conn, free, extra=closure)``).
    """

    def __init__(self, model, p, elements=None, follow_load_factor=True, closure=None):
        if not np.isfinite(p):
            raise ModelError(f"pressure {p!r} must be finite [Pa]")
        self.model = model
        self.p = float(p)
        mask = np.zeros(model.n_elements, bool)
        if elements is None:
            mask[:] = True
        else:
            mask[np.asarray(elements)] = True
        self.mask = mask
        self.follow = bool(follow_load_factor)
        self.closure = np.zeros((0, 4), np.int64) if closure is None else np.asarray(closure, np.int64).reshape(-1, 4)
        self._surface = np.vstack([model.conn[mask], self.closure])      # the cavity's quads
        self._nodes = np.unique(self._surface)

    def _p(self, lam):
        return (lam if self.follow else 1.0) * self.p

    def _pe(self, lam):
        return np.where(self.mask, self._p(lam), 0.0)

    name = "pressure"

    def force(self, model, X, D, lam, report=None):
        f6 = np.zeros((model.n_nodes, 6))
        none = np.zeros((0, 20, 20), np.int64)
        assemble_pressure(X, model.conn, self._pe(lam), _GN, _GD1, _GD2, none, f6, np.zeros(0), False)
        if self.closure.size:
            pc = np.full(len(self.closure), self._p(lam))
            assemble_pressure(X, self.closure, pc, _GN, _GD1, _GD2, none, f6, np.zeros(0), False)
        return f6

    def tangent(self, model, X, D, T, lam, dofs, data):
        scratch = np.zeros((model.n_nodes, 6))
        assemble_pressure(X, model.conn, self._pe(lam), _GN, _GD1, _GD2, dofs.pos, scratch, data, True)
        if self.closure.size:
            if dofs.extra_pos.shape[0] != len(self.closure):
                raise ModelError("the pressure closure is not in the sparse pattern: build the DofMap with "
                                 "extra=closure")
            pc = np.full(len(self.closure), self._p(lam))
            assemble_pressure(X, self.closure, pc, _GN, _GD1, _GD2, dofs.extra_pos, scratch, data, True)

    def volume(self, X):
        """Volume enclosed by the loaded elements and the closure [m^3]."""
        return enclosed_volume(X, self._surface)

    @property
    def balanced(self):
        """True for a closed cavity: the pressure's resultant force and moment on the
        whole surface vanish, so it moves nothing as a whole (it is left out of the
        motion scale of the time integrator's tolerance)."""
        return bool(self.closure.size)

    def potential(self, X, lam):
        """-p V, the potential of the pressure on a closed cavity [J]."""
        return -self._p(lam) * self.volume(X)

    def force_step(self, model, X0, D0, X1, D1, lam, dt=None, H0=None, H1=None, report=None):
        """Force for a time step from X0 to X1 that keeps energy and momenta.

        ``p grad V(X_mid)`` misses ``p (V1 - V0)`` by a term of third order.  A correction
        along the part of ``Delta = X1 - X0`` orthogonal to the rigid motions at the
        midpoint (Gonzalez-type discrete gradient) makes ``f . Delta = p (V1 - V0)``
        exactly, and keeps the zero resultant and zero moment about the midpoint that the
        pressure on a closed surface has, so that linear and angular momentum are kept too.
        """
        p = self._p(lam)
        f6 = np.zeros((model.n_nodes, 6))
        if p == 0.0:
            return f6
        # one pass: the force at the midpoint and the volumes at both ends
        V0, V1, work, work_abs = _pressure_step(X0, X1, self._surface, p, _GN, _GD1, _GD2, f6)
        miss = p * (V1 - V0) - work
        # below the round-off of p (V1 - V0) and of f . Delta the miss is noise, and
        # dividing it by |Delta|^2 would amplify it without bound as Delta -> 0
        eps = np.finfo(float).eps
        noise = 8.0 * eps * (abs(p) * (abs(V1) + abs(V0)) + work_abs)
        if abs(miss) <= noise:
            return f6
        # rigid motions at the midpoint: 3 translations, 3 rotations about the centroid.
        # About the centroid the two sets are orthogonal, so the projection is the mean
        # translation plus the rotation omega x r with J omega = sum r x d (J the
        # point-inertia tensor of the nodes).  The correction miss q / (|q|^2 + delta^2),
        # q that part of Delta: where the motion is nearly rigid, |q| -> 0, the miss is
        # round-off of the size of ``noise`` and miss / |q| would amplify it without bound
        # (a residual that jumped from 6e-7 to 87 N between iterates 6e-14 m apart, a
        # Newton step accepted there, on one CPU and not another).  delta caps that at
        # NOISE_FORCE of the pressure's force p V^(2/3): noise / (2 delta).  Then
        # f . Delta = p (V1 - V0) - miss delta^2 / (|q|^2 + delta^2), a shortfall that is
        # a fraction delta^2 / |q|^2 of a third-order term
        delta = noise / (2.0 * NOISE_FORCE * abs(p) * abs(0.5 * (V0 + V1)) ** (2.0 / 3.0))
        _add_nonrigid_correction(0.5 * (X0 + X1), X1 - X0, self._nodes, miss, delta * delta, f6)
        return f6


@njit(cache=True)
def _pressure_step(X0, X1, quads, p, GN, GD1, GD2, f6):
    """Pressure p on ``quads`` at the midpoint of X0 and X1, added to f6; returns the
    enclosed volumes V(X0), V(X1) (as :func:`enclosed_volume`), the work of the force on
    X1 - X0 and the sum of its absolute terms."""
    V0 = 0.0
    V1 = 0.0
    for e in range(quads.shape[0]):
        i0, i1, i2, i3 = quads[e, 0], quads[e, 1], quads[e, 2], quads[e, 3]
        for g in range(4):
            N0, N1, N2, N3 = GN[g, 0], GN[g, 1], GN[g, 2], GN[g, 3]
            P0, P1, P2, P3 = GD1[g, 0], GD1[g, 1], GD1[g, 2], GD1[g, 3]
            Q0, Q1, Q2, Q3 = GD2[g, 0], GD2[g, 1], GD2[g, 2], GD2[g, 3]
            for which in range(2):
                X = X0 if which == 0 else X1
                x0 = N0 * X[i0, 0] + N1 * X[i1, 0] + N2 * X[i2, 0] + N3 * X[i3, 0]
                x1 = N0 * X[i0, 1] + N1 * X[i1, 1] + N2 * X[i2, 1] + N3 * X[i3, 1]
                x2 = N0 * X[i0, 2] + N1 * X[i1, 2] + N2 * X[i2, 2] + N3 * X[i3, 2]
                a0 = P0 * X[i0, 0] + P1 * X[i1, 0] + P2 * X[i2, 0] + P3 * X[i3, 0]
                a1 = P0 * X[i0, 1] + P1 * X[i1, 1] + P2 * X[i2, 1] + P3 * X[i3, 1]
                a2 = P0 * X[i0, 2] + P1 * X[i1, 2] + P2 * X[i2, 2] + P3 * X[i3, 2]
                b0 = Q0 * X[i0, 0] + Q1 * X[i1, 0] + Q2 * X[i2, 0] + Q3 * X[i3, 0]
                b1 = Q0 * X[i0, 1] + Q1 * X[i1, 1] + Q2 * X[i2, 1] + Q3 * X[i3, 1]
                b2 = Q0 * X[i0, 2] + Q1 * X[i1, 2] + Q2 * X[i2, 2] + Q3 * X[i3, 2]
                v = x0 * (a1 * b2 - a2 * b1) + x1 * (a2 * b0 - a0 * b2) + x2 * (a0 * b1 - a1 * b0)
                if which == 0:
                    V0 += v
                    m0, m1, m2, k0, k1, k2 = a0, a1, a2, b0, b1, b2
                else:
                    V1 += v
                    m0, m1, m2 = 0.5 * (m0 + a0), 0.5 * (m1 + a1), 0.5 * (m2 + a2)
                    k0, k1, k2 = 0.5 * (k0 + b0), 0.5 * (k1 + b1), 0.5 * (k2 + b2)
            n0 = p * (m1 * k2 - m2 * k1)
            n1 = p * (m2 * k0 - m0 * k2)
            n2 = p * (m0 * k1 - m1 * k0)
            for K in range(4):
                n = quads[e, K]
                f6[n, 0] += GN[g, K] * n0
                f6[n, 1] += GN[g, K] * n1
                f6[n, 2] += GN[g, K] * n2
    work = 0.0
    work_abs = 0.0
    for n in range(X0.shape[0]):
        for c in range(3):
            t = f6[n, c] * (X1[n, c] - X0[n, c])
            work += t
            work_abs += abs(t)
    return V0 / 3.0, V1 / 3.0, work, work_abs


@njit(cache=True)
def _add_nonrigid_correction(Xm, Dx, nodes, miss, delta2, f6):
    """Add ``miss/(|p|^2 + delta2) p`` to the forces of ``nodes``, p the part of the
    increment Dx orthogonal to the rigid motions at Xm (see :meth:`Pressure.force_step`);
    nothing when the increment is rigid to round-off."""
    k = nodes.size
    c = np.zeros(3)
    dmean = np.zeros(3)
    for i in range(k):
        for a in range(3):
            c[a] += Xm[nodes[i], a]
            dmean[a] += Dx[nodes[i], a]
    for a in range(3):
        c[a] /= k
        dmean[a] /= k
    J = np.zeros((3, 3))
    L = np.zeros(3)
    dd = 0.0
    for i in range(k):
        n = nodes[i]
        r0, r1, r2 = Xm[n, 0] - c[0], Xm[n, 1] - c[1], Xm[n, 2] - c[2]
        d0, d1, d2 = Dx[n, 0], Dx[n, 1], Dx[n, 2]
        rr = r0 * r0 + r1 * r1 + r2 * r2
        J[0, 0] += rr - r0 * r0
        J[1, 1] += rr - r1 * r1
        J[2, 2] += rr - r2 * r2
        J[0, 1] -= r0 * r1
        J[0, 2] -= r0 * r2
        J[1, 2] -= r1 * r2
        L[0] += r1 * d2 - r2 * d1
        L[1] += r2 * d0 - r0 * d2
        L[2] += r0 * d1 - r1 * d0
        dd += d0 * d0 + d1 * d1 + d2 * d2
    J[1, 0], J[2, 0], J[2, 1] = J[0, 1], J[0, 2], J[1, 2]
    om = np.empty(3)
    solve3(J, L, om)
    pd = np.empty((k, 3))
    nrm2 = 0.0
    for i in range(k):
        n = nodes[i]
        r0, r1, r2 = Xm[n, 0] - c[0], Xm[n, 1] - c[1], Xm[n, 2] - c[2]
        pd[i, 0] = Dx[n, 0] - dmean[0] - (om[1] * r2 - om[2] * r1)
        pd[i, 1] = Dx[n, 1] - dmean[1] - (om[2] * r0 - om[0] * r2)
        pd[i, 2] = Dx[n, 2] - dmean[2] - (om[0] * r1 - om[1] * r0)
        nrm2 += pd[i, 0] ** 2 + pd[i, 1] ** 2 + pd[i, 2] ** 2
    if nrm2 > 1e-24 * max(dd, 1e-300):
        s = miss / (nrm2 + delta2)
        for i in range(k):
            for a in range(3):
                f6[nodes[i], a] += s * pd[i, a]


def enclosed_volume(X, conn):
    """Volume enclosed by a closed, outward-numbered quad surface, (1/3) int x . n dA [m^3].

    Exact for the bilinear surface: the integrand is of degree <= 2 in each parent
    coordinate, which 2x2 Gauss integrates exactly.
    """
    return _volume(X, np.asarray(conn, np.int64), _GN, _GD1, _GD2)


@njit(cache=True)
def _volume(X, conn, GN, GD1, GD2):
    V = 0.0
    for e in range(conn.shape[0]):
        for g in range(4):
            x0 = x1 = x2 = 0.0
            a0 = a1 = a2 = 0.0
            b0 = b1 = b2 = 0.0
            for I in range(4):
                n = conn[e, I]
                x0 += GN[g, I] * X[n, 0]
                x1 += GN[g, I] * X[n, 1]
                x2 += GN[g, I] * X[n, 2]
                a0 += GD1[g, I] * X[n, 0]
                a1 += GD1[g, I] * X[n, 1]
                a2 += GD1[g, I] * X[n, 2]
                b0 += GD2[g, I] * X[n, 0]
                b1 += GD2[g, I] * X[n, 1]
                b2 += GD2[g, I] * X[n, 2]
            V += x0 * (a1 * b2 - a2 * b1) + x1 * (a2 * b0 - a0 * b2) + x2 * (a0 * b1 - a1 * b0)
    return V / 3.0
