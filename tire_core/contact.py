"""Penalty contact of the outer shell surface with a rigid road, paper eq. (15)-(19).

The outer surface is chi = phi + (h/2) d.  At each contact point the road point nearest
to chi is found by Newton's method (:func:`tire_core.road.closest_point`), the gap is
``g = (chi - X) . n`` and, where g < 0, the penalty energy ``1/2 eps g^2 w`` acts, with w
the reference area the point stands for.  Its gradient is the force ``-eps g w n`` on
chi, and its Hessian

    eps w (n n^T + g dn/dchi)

includes the curvature of the road (the paper's eq. 19 keeps only the first term, exact
on flat ground).

Contact points: the paper evaluates (17) at the nodes only, which misses a narrow cleat
on a coarse mesh.  Here each contact element carries ``n x n`` points of the composite
trapezoidal rule on the parent square; n = 2 is exactly the paper's nodal rule, larger n
adds points inside the element (the paper's outlook).

The penalty ``eps`` is a contact pressure per unit penetration [Pa/m = N/m^3].
"""
import numpy as np
from numba import njit

from .errors import ModelError
from .road import CLEAT, FLAT, GRID, RAMP, SINE, STEP, closest_point, make_road, road_eval
from .shape import shape


#: friction laws of :class:`Contact`
FRICTION_MODELS = ("brush", "viscous")
#: tread stiffness of the brush law [N/m^3]: tread rubber's shear modulus (about 1 MPa)
#: over its depth (about 10 mm)
DEFAULT_TREAD_STIFFNESS = 1.0e8


def trapezoid_points(n):
    """Parent points (n*n, 2) and weights (n*n,) of the composite trapezoidal rule."""
    if n < 2:
        raise ModelError(f"contact points per element edge = {n!r} must be >= 2 (2 = nodes only)")
    t = np.linspace(-1.0, 1.0, n)
    w = np.full(n, 2.0 / (n - 1))
    w[[0, -1]] *= 0.5
    xi = np.array([[a, b] for b in t for a in t])
    wt = np.array([wa * wb for wb in w for wa in w])
    return xi, wt


def road_ceiling(road):
    """An upper bound of the road's height h(x, y) over the whole plane [m] (+inf for a
    road kind not known here): every point of the outer surface above it is out of
    contact."""
    k, p = road.kind, road.params
    if k == FLAT:
        top = p[0]
    elif k in (CLEAT, STEP, RAMP):       # z0 + a profile between 0 and the height
        top = p[-1] + max(p[0], 0.0)
    elif k == SINE:
        top = p[3] + abs(p[0])
    elif k == GRID:                      # B-spline: a convex combination of coefficients
        top = float(np.max(road.grid))
    else:
        return np.inf
    # (a margin far above the round-off of h and of the surface points)
    return float(top) + 1e-6 * (1.0 + abs(float(top)))


@njit(cache=True)
def assemble_contact(X, D, T, TR, conn, elems, hhalf, cpN, cpw, eps, kind, prm, grid, pos, f6, data,
                     want_tangent, stats, cp_out, Xa, Da, Xb, Db, inv_dt, mu, v_reg, cn, kt, H0, H1,
                     ceiling=np.inf):
    """Add contact forces to f6 (nn, 6) and the reduced tangent (-d f_ext / d u) to data.

    Normal contact is evaluated at (X, D).  With ``mu > 0`` and ``inv_dt > 0`` regularised
    Coulomb friction acts too: the slip velocity of a point is ``(chi_b - chi_a) inv_dt``
    projected on the road's tangent plane, and the friction force on the point is
    ``-mu f_n s / sqrt(|s|^2 + v_reg^2)`` (a smooth Coulomb law: full sliding friction
    above v_reg, viscous below).  The tangent is taken with respect to (Xb, Db): the
    normal part times ``cn`` (``dX/dXb``: 1 in statics, 1/2 at the midpoint of a step).

    Parameters
    ----------
    elems : (nc,) contact elements;  hhalf : (nc,) half thickness of each
    cpN : (npt, 4) shape functions at the contact points
    cpw : (nc, npt) reference area of each contact point [m^2]
    stats : (4,) output: active points, total normal force [N], max penetration [m],
            points whose closest-point iteration did not converge
    cp_out : (nc, npt, 4) output: x, y of each point of the outer surface, its contact
             pressure eps * max(-g, 0) [Pa], and its gap g [m] (0 above the height field
             where no closest point is sought); or shape (0, 0, 4) for none
    Xa, Da, Xb, Db : start and end configuration of the step (for the slip velocity)
    inv_dt, mu, v_reg : 1/dt [1/s], friction coefficient [-], regularisation velocity [m/s]
    cn : factor of the normal tangent
    stats : also accumulates [4:7], the friction force components [N]
    T, TR : (nn, 3, 2) nodal bases of the director equations (rows) and of the director
        unknowns (columns); the same in statics
    kt : tread stiffness per unit area [N/m^3]; > 0 selects the brush law for friction
        (with ``mu > 0`` and ``inv_dt > 0``): the tread between the outer surface and the
        road is a tangential spring whose deflection u (H0 at the start of the step, H1
        at its end, (nc, npt, 3)) grows with the tangential motion chi_b - chi_a and is
        capped at ``mu f_n / (kt A)`` (return mapping); the force is ``-kt A (u0 + u1)/2``,
        the discrete gradient of the spring energy while the point sticks on a road
        whose normal does not turn (flat ground).  H1 is zero
        for the points out of contact.  With kt = 0 the velocity-regularised law above
        acts, and H0, H1 may be empty.
    ceiling : an upper bound of the road height (:func:`road_ceiling`).  The points of an
        element are convex combinations of its nodal surface points (the shape functions
        are >= 0), so an element whose nodes are all above it has no point in contact and
        is skipped (when no ``cp_out`` is requested): the same result, fewer road
        evaluations.
    """
    friction = mu > 0.0 and inv_dt > 0.0
    brush = friction and kt > 0.0
    if brush:
        H1[:] = 0.0
    yv = np.empty(3)
    uh = np.empty(3)
    sv = np.empty(3)
    vraw = np.empty(3)
    ft = np.empty(3)
    Nm = np.empty((3, 3))
    dsd = np.empty((3, 3))
    keep = cp_out.shape[0] > 0
    npt = cpN.shape[0]
    chi = np.empty(3)
    Kc = np.empty((3, 3))
    KT = np.empty((3, 2))
    for ie in range(elems.shape[0]):
        e = elems[ie]
        nodes = conn[e]
        hh = hhalf[ie]
        if not keep:
            zlow = np.inf
            for I in range(4):
                zlow = min(zlow, X[nodes[I], 2] + hh * D[nodes[I], 2])
            if zlow > ceiling:
                continue
        for k in range(npt):
            for c in range(3):
                acc = 0.0
                for I in range(4):
                    acc += cpN[k, I] * (X[nodes[I], c] + hh * D[nodes[I], c])
                chi[c] = acc
            if keep:
                cp_out[ie, k, 0] = chi[0]
                cp_out[ie, k, 1] = chi[1]
                cp_out[ie, k, 2] = 0.0
                cp_out[ie, k, 3] = 0.0
            # a point above the height field is out of contact: no closest point needed
            if chi[2] > road_eval(kind, prm, grid, chi[0], chi[1])[0]:
                continue
            x, y, g, n, H, ok = closest_point(kind, prm, grid, chi[0], chi[1], chi[2])
            if not ok:
                stats[3] += 1.0
            if keep:
                cp_out[ie, k, 3] = g
            if g >= 0.0:
                continue
            if keep:
                cp_out[ie, k, 2] = -eps * g
            w = eps * cpw[ie, k]
            fn = -w * g
            stats[0] += 1.0
            stats[1] += fn * n[2]
            stats[2] = max(stats[2], -g)
            for c in range(3):
                ft[c] = 0.0
            den = 1.0
            if brush:
                # trial deflection u_tr = P (u0 + chi_b - chi_a), P onto the road's tangent
                # plane; sliding (|u_tr| > cap) maps it back onto the Coulomb cap
                ktw = kt * cpw[ie, k]
                for c in range(3):
                    acc = 0.0
                    for I in range(4):
                        acc += cpN[k, I] * ((Xb[nodes[I], c] + hh * Db[nodes[I], c])
                                            - (Xa[nodes[I], c] + hh * Da[nodes[I], c]))
                    yv[c] = H0[ie, k, c] + acc
                u0n = H0[ie, k, 0] * n[0] + H0[ie, k, 1] * n[1] + H0[ie, k, 2] * n[2]
                yn = yv[0] * n[0] + yv[1] * n[1] + yv[2] * n[2]
                for c in range(3):
                    sv[c] = yv[c] - yn * n[c]
                ul = np.sqrt(sv[0] * sv[0] + sv[1] * sv[1] + sv[2] * sv[2])
                cap = mu * fn / ktw
                sliding = ul > cap
                for c in range(3):
                    uh[c] = sv[c] / ul if ul > 0.0 else 0.0
                    u1 = cap * uh[c] if sliding else sv[c]
                    H1[ie, k, c] = u1
                    ft[c] = -0.5 * ktw * (H0[ie, k, c] - u0n * n[c] + u1)
                    stats[4 + c] += ft[c]
            elif friction:
                for c in range(3):
                    acc = 0.0
                    for I in range(4):
                        acc += cpN[k, I] * ((Xb[nodes[I], c] + hh * Db[nodes[I], c])
                                            - (Xa[nodes[I], c] + hh * Da[nodes[I], c]))
                    sv[c] = acc * inv_dt
                    vraw[c] = sv[c]
                sn = sv[0] * n[0] + sv[1] * n[1] + sv[2] * n[2]
                for c in range(3):
                    sv[c] -= sn * n[c]
                den = np.sqrt(sv[0] * sv[0] + sv[1] * sv[1] + sv[2] * sv[2] + v_reg * v_reg)
                for c in range(3):
                    ft[c] = -mu * fn * sv[c] / den
                    stats[4 + c] += ft[c]
            for I in range(4):
                s = fn * cpN[k, I]
                for c in range(3):
                    fc = s * n[c] + cpN[k, I] * ft[c]
                    f6[nodes[I], c] += fc
                    f6[nodes[I], 3 + c] += hh * fc
            if not want_tangent:
                continue
            # dn/dchi = (I - n n^T)/|m| [dm/dx, dm/dy] H^-1 [[1, 0, hx], [0, 1, hy]]
            _, hx, hy, hxx, hxy, hyy = road_eval(kind, prm, grid, x, y)
            m = np.sqrt(1.0 + hx * hx + hy * hy)
            det = H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]
            Hi00, Hi01, Hi11 = H[1, 1] / det, -H[0, 1] / det, H[0, 0] / det
            # A = [dm/dx, dm/dy] (3x2), dm/dx = (-hxx, -hxy, 0), dm/dy = (-hxy, -hyy, 0)
            A00, A01, A10, A11 = -hxx, -hxy, -hxy, -hyy
            # B = A H^-1 (3x2, third row zero)
            B00 = A00 * Hi00 + A01 * Hi01
            B01 = A00 * Hi01 + A01 * Hi11
            B10 = A10 * Hi00 + A11 * Hi01
            B11 = A10 * Hi01 + A11 * Hi11
            # C = B J, J = [[1, 0, hx], [0, 1, hy]] (3x3, third row zero)
            for c in range(3):
                Jc0 = 1.0 if c == 0 else 0.0
                Jc1 = 1.0 if c == 1 else 0.0
                if c == 2:
                    Jc0, Jc1 = hx, hy
                col0 = B00 * Jc0 + B01 * Jc1
                col1 = B10 * Jc0 + B11 * Jc1
                # (I - n n^T) [col0, col1, 0] / m
                dn = n[0] * col0 + n[1] * col1
                for r in range(3):
                    v = (col0 if r == 0 else (col1 if r == 1 else 0.0)) - n[r] * dn
                    Nm[r, c] = v / m                       # dn/dchi
                    Kc[r, c] = cn * w * (n[r] * n[c] + g * v / m)
            if brush:
                # -d f_t / d chi_b = kt A/2 (d u0p + d u1): u0p = P u0 and u_tr = P yv turn
                # with the tangent plane (dn/dchi_b = cn Nm); sliding, u1 = cap u_tr/|u_tr|
                # with cap proportional to f_n (d f_n / d chi_b = -w cn n)
                for c in range(3):
                    u0N = H0[ie, k, 0] * Nm[0, c] + H0[ie, k, 1] * Nm[1, c] + H0[ie, k, 2] * Nm[2, c]
                    yN = yv[0] * Nm[0, c] + yv[1] * Nm[1, c] + yv[2] * Nm[2, c]
                    for r in range(3):
                        Pt = (1.0 if r == c else 0.0) - n[r] * n[c]
                        du0 = -cn * (u0n * Nm[r, c] + n[r] * u0N)
                        dsd[r, c] = Pt - cn * (yn * Nm[r, c] + n[r] * yN)     # d u_tr / d chi_b
                        Kc[r, c] += 0.5 * ktw * du0
                for r in range(3):
                    for c in range(3):
                        if sliding:
                            acc = 0.0
                            for q in range(3):
                                acc += ((1.0 if r == q else 0.0) - uh[r] * uh[q]) * dsd[q, c]
                            Kc[r, c] += 0.5 * ktw * cap / ul * acc - 0.5 * mu * w * cn * uh[r] * n[c]
                        else:
                            Kc[r, c] += 0.5 * ktw * dsd[r, c]
            elif friction:
                # -d f_t / d chi_b, f_t = -mu f_n s/den with s = (I - n n^T) v:
                # through the slip rate v (1/dt), the turning tangent plane (dn, cn) and
                # f_n (cn)
                vn = vraw[0] * n[0] + vraw[1] * n[1] + vraw[2] * n[2]
                for c in range(3):
                    vN = vraw[0] * Nm[0, c] + vraw[1] * Nm[1, c] + vraw[2] * Nm[2, c]
                    for r in range(3):
                        Pt = (1.0 if r == c else 0.0) - n[r] * n[c]
                        dsd[r, c] = inv_dt * Pt - cn * (vn * Nm[r, c] + n[r] * vN)
                for r in range(3):
                    for c in range(3):
                        acc = 0.0
                        for q in range(3):
                            Jf = ((1.0 if r == q else 0.0) * den * den - sv[r] * sv[q]) / (den * den * den)
                            acc += Jf * dsd[q, c]
                        Kc[r, c] += mu * fn * acc - cn * mu * w * sv[r] / den * n[c]
            pe = pos[e]
            for I in range(4):
                nI = nodes[I]
                for J in range(4):
                    nJ = nodes[J]
                    s = cpN[k, I] * cpN[k, J]
                    # Kc T_J (the unknowns' basis)
                    for r in range(3):
                        for j in range(2):
                            KT[r, j] = Kc[r, 0] * TR[nJ, 0, j] + Kc[r, 1] * TR[nJ, 1, j] + Kc[r, 2] * TR[nJ, 2, j]
                    for r in range(3):
                        for c in range(3):
                            p = pe[5 * I + r, 5 * J + c]
                            if p >= 0:
                                data[p] += s * Kc[r, c]
                        for j in range(2):
                            p = pe[5 * I + r, 5 * J + 3 + j]
                            if p >= 0:
                                data[p] += s * hh * KT[r, j]
                    for i in range(2):
                        for c in range(3):
                            p = pe[5 * I + 3 + i, 5 * J + c]
                            if p >= 0:
                                data[p] += s * hh * (T[nI, 0, i] * Kc[0, c] + T[nI, 1, i] * Kc[1, c]
                                                     + T[nI, 2, i] * Kc[2, c])
                        for j in range(2):
                            p = pe[5 * I + 3 + i, 5 * J + 3 + j]
                            if p >= 0:
                                data[p] += s * hh * hh * (T[nI, 0, i] * KT[0, j] + T[nI, 1, i] * KT[1, j]
                                                          + T[nI, 2, i] * KT[2, j])


class Contact:
    """Penalty contact of a shell with a rigid road (a load for the solvers).

    Parameters
    ----------
    model : ShellModel
    road : Road or dict
        See :mod:`tire_core.road`.
    penalty : float
        eps, contact pressure per unit penetration [N/m^3].
    elements : array_like, optional
        Elements that can touch the road (default all).
    points : int
        Contact points per element edge, >= 2; 2 is the paper's nodal rule.
    friction : float
        Coulomb friction coefficient mu (0: frictionless).  Friction needs the motion
        over a step, so it acts in dynamics (:meth:`force_step`) only; static analyses
        are frictionless.  A dry road gives about 1.0 (Pacejka 2012, ch. 1: peak friction
        coefficients of 0.8-1.2 on dry asphalt).
    friction_model : {"brush", "viscous"}
        How Coulomb's law is regularised at stick.
        "brush" (default): the tread rubber, which the shell's mid-surface does not
        carry, is a tangential spring of ``tread_stiffness`` per unit area between the
        outer surface and the road, as in the brush model of tire mechanics (Pacejka
        2012, ch. 3).  A point sticks while its spring force is below ``mu f_n`` and
        slides on the road at that force otherwise; the spring deflections are state
        (``DynamicState.H``), reset when a point leaves the road.
        "viscous": the friction force is ``-mu f_n s/sqrt(|s|^2 + v_reg^2)`` for the slip
        velocity s, without state.  At stick it is a damper ``mu f_n / v_reg``, which
        makes the rolling tire's longitudinal slip stiffness ``mu F_z V / v_reg`` grow
        with the speed V (at 20 km/h and v_reg = 0.05 m/s: 110 F_z) and the step's
        tangent stiff as ``1/dt``.
    tread_stiffness : float
        kt [N/m^3] of the brush law: the shear modulus of tread rubber, about 1 MPa,
        over a tread depth of about 10 mm gives 1e8 (default).  The brush model's
        longitudinal slip stiffness is ``kt b (2a)^2 / 2`` for a patch of length 2a and
        width b (Pacejka 2012, section 3.2, with c_px = kt b).
    v_reg : float
        Regularisation velocity of the "viscous" law [m/s]: below it the friction is
        viscous, which smooths stick into a steep slope (default 0.05 m/s).
    """

    def __init__(self, model, road, penalty, elements=None, points=2, friction=0.0, v_reg=0.05,
                 friction_model="brush", tread_stiffness=DEFAULT_TREAD_STIFFNESS):
        if not np.isfinite(penalty) or penalty <= 0:
            raise ModelError(f"contact penalty = {penalty!r} must be finite and > 0 [N/m^3]")
        if not np.isfinite(friction) or friction < 0:
            raise ModelError(f"friction coefficient = {friction!r} must be finite and >= 0")
        if not np.isfinite(v_reg) or v_reg <= 0:
            raise ModelError(f"regularisation velocity v_reg = {v_reg!r} must be finite and > 0 [m/s]")
        if friction_model not in FRICTION_MODELS:
            raise ModelError(f"friction model {friction_model!r} is not one of {', '.join(FRICTION_MODELS)}")
        if not np.isfinite(tread_stiffness) or tread_stiffness <= 0:
            raise ModelError(f"tread stiffness = {tread_stiffness!r} must be finite and > 0 [N/m^3]")
        self.mu, self.v_reg = float(friction), float(v_reg)
        self.friction_model, self.tread_stiffness = friction_model, float(tread_stiffness)
        self.model = model
        self.road = make_road(road)
        self.penalty = float(penalty)
        elems = np.arange(model.n_elements) if elements is None else np.atleast_1d(np.asarray(elements))
        if elems.dtype == bool:
            elems = np.flatnonzero(elems)
        self.elements = elems.astype(np.int64)
        self.hhalf = 0.5 * model.thickness[self.elements]
        xi, wt = trapezoid_points(int(points))
        self.points = int(points)
        self.cpN = np.array([shape(*p)[0] for p in xi])
        # reference area element at each point
        P = model.X0[model.conn[self.elements]]
        w = np.empty((self.elements.size, xi.shape[0]))
        for k, p in enumerate(xi):
            _, d1, d2 = shape(*p)
            a1 = np.einsum("i,eic->ec", d1, P)
            a2 = np.einsum("i,eic->ec", d2, P)
            w[:, k] = wt[k] * np.linalg.norm(np.cross(a1, a2), axis=1)
        self.cpw = w
        self.stats = np.zeros(7)

    @property
    def history_size(self):
        """Rows of state (3 each) this load carries over steps: the brush law's tread
        deflection at each contact point, in the order of the elements and their points;
        0 without friction or with the viscous law."""
        return self.elements.size * self.cpN.shape[0] if self.mu > 0 and self.friction_model == "brush" else 0

    def _run(self, X, D, T, pos, f6, data, want_tangent, cp_out=None, step=None, cn=1.0, TR=None, H0=None, H1=None):
        self.stats = np.zeros(7)
        r = self.road
        if cp_out is None:
            cp_out = np.zeros((0, 0, 4))
        kt = 0.0
        shape = (self.elements.size, self.cpN.shape[0], 3)
        if step is None:
            Xa = Da = Xb = Db = X
            inv_dt, mu = 0.0, 0.0
        else:
            Xa, Da, Xb, Db, dt = step
            inv_dt, mu = 1.0 / dt, self.mu
            if self.history_size:
                kt = self.tread_stiffness
                H0 = np.zeros(shape) if H0 is None else np.asarray(H0, float).reshape(shape)
                H1 = np.zeros(shape) if H1 is None else H1.reshape(shape)
        if kt == 0.0:
            H0 = H1 = np.zeros((0, 0, 3))
        assemble_contact(X, D, T, T if TR is None else TR, self.model.conn, self.elements, self.hhalf, self.cpN,
                         self.cpw, self.penalty, r.kind, r.params, r.grid, pos, f6, data, want_tangent, self.stats,
                         cp_out, Xa, Da, Xb, Db, inv_dt, mu, self.v_reg, cn, kt, H0, H1, road_ceiling(r))

    def patch(self, X, D):
        """Contact points at a configuration: (x, y, pressure [Pa], gap [m]) of each, (n, 4).

        The gap is 0 for points above the height field (not searched)."""
        out = np.zeros((self.elements.size, self.cpN.shape[0], 4))
        self._run(X, D, np.zeros((X.shape[0], 3, 2)), np.zeros((0, 20, 20), np.int64),
                  np.zeros((X.shape[0], 6)), np.zeros(0), False, out)
        return out.reshape(-1, 4)

    def force(self, model, X, D, lam):
        f6 = np.zeros((model.n_nodes, 6))
        T = np.zeros((model.n_nodes, 3, 2))
        self._run(X, D, T, np.zeros((0, 20, 20), np.int64), f6, np.zeros(0), False)
        return f6

    def tangent(self, model, X, D, T, lam, dofs, data):
        scratch = np.zeros((model.n_nodes, 6))
        self._run(X, D, T, dofs.pos, scratch, data, True)

    def force_step(self, model, X0, D0, X1, D1, lam, dt, H0=None, H1=None):
        """Contact over a time step: normal force at the midpoint, friction from the
        tangential motion.  The brush law's deflections: H0 (history_size, 3) at the start
        (None: zero), H1 receives those at the end (when given)."""
        f6 = np.zeros((model.n_nodes, 6))
        T = np.zeros((model.n_nodes, 3, 2))
        self._run(0.5 * (X0 + X1), 0.5 * (D0 + D1), T, np.zeros((0, 20, 20), np.int64), f6, np.zeros(0), False,
                  step=(X0, D0, X1, D1, dt), H0=H0, H1=H1)
        return f6

    def tangent_step(self, model, X0, D0, X1, D1, TL, TR, lam, dt, dofs, data, H0=None):
        """-d f / d q_{n+1} of :meth:`force_step`, reduced with the midpoint basis."""
        scratch = np.zeros((model.n_nodes, 6))
        self._run(0.5 * (X0 + X1), 0.5 * (D0 + D1), TL, dofs.pos, scratch, data, True, step=(X0, D0, X1, D1, dt),
                  cn=0.5, TR=TR, H0=H0)

    @property
    def active_points(self):
        return int(self.stats[0])

    @property
    def normal_force(self):
        """Total vertical contact force at the last evaluation [N]."""
        return float(self.stats[1])

    @property
    def max_penetration(self):
        return float(self.stats[2])

    @property
    def friction_force(self):
        """Total friction force at the last evaluation [N] (3,)."""
        return self.stats[4:7].copy()
