"""The 4-node geometrically exact shell element: numba kernels over plain arrays.

Formulation (paper eq. 2-3, 8-9; DESIGN.md point 1): bilinear mid-surface phi and director
d, strains written as quadratic forms ``E_k = 1/2 X:(C_k X) - E_k^0`` of the element
slots ``X = [phi_1..4, d_1..4]`` (see :mod:`tire_core.shape`).  With the stress
resultants ``S_k = dW/dE_k`` (thickness-integrated, eq. 8, and already multiplied by the
Gauss weight and the reference area element) the internal force and the exact tangent are

    f = sum_k S_k B_k,        B_k = C_k X                    (strain gradient)
    K = sum_k S_k C_k (x) I3 + sum_{k,l} D_kl B_k B_l^T       (geometric + material)

Array shapes are noted next to each argument: ``ne`` elements, ``nn`` nodes,
``NF = N_GP * N_STRAIN = 32`` strains per element.
"""
import numpy as np
from numba import njit, prange

from .blocks import LOCAL_POS, add_iso_block, clear, scatter
from .coloring import RUN, greedy_colors, threads
from .shape import (FORM_COLS, FORM_PTR, FORM_ROWS, FORM_VALS, N_GP, N_STRAIN,
                    XI_GAUSS, W_GAUSS, shape)

NF = N_GP * N_STRAIN


@njit(cache=True)
def _gather(X, D, nodes, Xe):
    """Element slots from nodal positions and directors.  Xe: (8, 3).

    The positions are taken relative to the element's centroid.  Every strain form is
    invariant under a translation of the phi slots (the rows of C_k sum to zero over
    them), so this changes no value, but it keeps 1/2 X.C_k X from being a small
    difference of large terms: with absolute coordinates the membrane strain of a small
    element far from the origin loses digits to cancellation, and the force noise then
    puts a floor under Newton's residual.
    """
    for c in range(3):
        m = 0.25 * (X[nodes[0], c] + X[nodes[1], c] + X[nodes[2], c] + X[nodes[3], c])
        for I in range(4):
            Xe[I, c] = X[nodes[I], c] - m
            Xe[4 + I, c] = D[nodes[I], c]


def _direct_constants():
    """Shape derivatives at the Gauss points and the shear tying data for the kernels."""
    dN = np.empty((N_GP, 2, 4))
    for g, (x1, x2) in enumerate(XI_GAUSS):
        _, d1, d2 = shape(x1, x2)
        dN[g, 0], dN[g, 1] = d1, d2
    NA, dN1A, _ = shape(0.0, -1.0)
    NC, dN1C, _ = shape(0.0, 1.0)
    ND, _, dN2D = shape(-1.0, 0.0)
    NB, _, dN2B = shape(1.0, 0.0)
    # tying points (A, C for g_1; D, B for g_2): their N and the derivative along the edge
    tyN = np.array([NA, NC, ND, NB])
    tydN = np.array([dN1A, dN1C, dN2D, dN2B])
    # interpolation weights of the tying points at each Gauss point: g_1 from A, C in xi2,
    # g_2 from D, B in xi1
    tyw = np.array([[0.5 * (1.0 - x2), 0.5 * (1.0 + x2), 0.5 * (1.0 - x1), 0.5 * (1.0 + x1)]
                    for x1, x2 in XI_GAUSS])
    return dN, tyN, tydN, tyw


_DN, _TYN, _TYDN, _TYW = _direct_constants()


#: rows of the kinematic vectors kin (N_KIN, 4, 3) of an element: rows g < N_GP hold
#: a_1, a_2, d_,1, d_,2 at Gauss point g; row KIN_A the tangent vectors a = sum dN_t phi
#: at the tying points A, C (along xi_1) and D, B (along xi_2), row KIN_D the directors
#: d = sum N_t d there
KIN_A, KIN_D = N_GP, N_GP + 1
N_KIN = N_GP + 2


@njit(cache=True)
def _kinematics(Xe, kin):
    """The kinematic vectors kin (N_KIN, 4, 3) of the element slots Xe (8, 3)."""
    dN, tyN, tydN = _DN, _TYN, _TYDN
    for t in range(4):
        for c in range(3):
            acc_a = 0.0
            acc_d = 0.0
            for I in range(4):
                acc_a += tydN[t, I] * Xe[I, c]
                acc_d += tyN[t, I] * Xe[4 + I, c]
            kin[KIN_A, t, c] = acc_a
            kin[KIN_D, t, c] = acc_d
    for g in range(N_GP):
        for c in range(3):
            x1 = 0.0
            x2 = 0.0
            y1 = 0.0
            y2 = 0.0
            for I in range(4):
                x1 += dN[g, 0, I] * Xe[I, c]
                x2 += dN[g, 1, I] * Xe[I, c]
                y1 += dN[g, 0, I] * Xe[4 + I, c]
                y2 += dN[g, 1, I] * Xe[4 + I, c]
            kin[g, 0, c] = x1
            kin[g, 1, c] = x2
            kin[g, 2, c] = y1
            kin[g, 3, c] = y2


@njit(cache=True)
def _strains(kin, s0e, s):
    """Strains s (NF,) from the kinematic vectors: membrane 1/2 a_a.a_b, bending
    a_a.d_,b (symmetrised), transverse shear a.d interpolated from the tying points
    (the ordering of :mod:`tire_core.shape`)."""
    tyw = _TYW
    at, dt = kin[KIN_A], kin[KIN_D]
    sh0 = at[0, 0] * dt[0, 0] + at[0, 1] * dt[0, 1] + at[0, 2] * dt[0, 2]
    sh1 = at[1, 0] * dt[1, 0] + at[1, 1] * dt[1, 1] + at[1, 2] * dt[1, 2]
    sh2 = at[2, 0] * dt[2, 0] + at[2, 1] * dt[2, 1] + at[2, 2] * dt[2, 2]
    sh3 = at[3, 0] * dt[3, 0] + at[3, 1] * dt[3, 1] + at[3, 2] * dt[3, 2]
    for g in range(N_GP):
        o = N_STRAIN * g
        a1 = kin[g, 0]
        a2 = kin[g, 1]
        d1 = kin[g, 2]
        d2 = kin[g, 3]
        a11 = a1[0] * a1[0] + a1[1] * a1[1] + a1[2] * a1[2]
        a22 = a2[0] * a2[0] + a2[1] * a2[1] + a2[2] * a2[2]
        a12 = a1[0] * a2[0] + a1[1] * a2[1] + a1[2] * a2[2]
        k11 = a1[0] * d1[0] + a1[1] * d1[1] + a1[2] * d1[2]
        k22 = a2[0] * d2[0] + a2[1] * d2[1] + a2[2] * d2[2]
        k12 = (a1[0] * d2[0] + a1[1] * d2[1] + a1[2] * d2[2]) + (a2[0] * d1[0] + a2[1] * d1[1] + a2[2] * d1[2])
        s[o] = 0.5 * a11 - s0e[o]
        s[o + 1] = 0.5 * a22 - s0e[o + 1]
        s[o + 2] = a12 - s0e[o + 2]
        s[o + 3] = k11 - s0e[o + 3]
        s[o + 4] = k22 - s0e[o + 4]
        s[o + 5] = k12 - s0e[o + 5]
        s[o + 6] = tyw[g, 0] * sh0 + tyw[g, 1] * sh1 - s0e[o + 6]
        s[o + 7] = tyw[g, 2] * sh2 + tyw[g, 3] * sh3 - s0e[o + 7]


@njit(cache=True)
def _gradient_entries(kin, g, I, c):
    """The entries of the strain gradients ``B_k = C_k X`` at Gauss point g for node I,
    component c: B_0..7 along phi_I, then B_3..7 along d_I (B_0..2 do not depend on d).

    The forms C_k of :mod:`tire_core.shape` are outer products of shape-function vectors
    (membrane ``1/2 a_a.a_b``, bending ``a_a.d_,b``, tying-point shear ``a.d``), so
    B_k are those vectors times the base vectors a_1, a_2, d_,1, d_,2 (and a, d at the
    tying points): no sparse loop over the 704 form entries.
    """
    dN, tyN, tydN, tyw = _DN, _TYN, _TYDN, _TYW
    u1 = dN[g, 0, I]
    u2 = dN[g, 1, I]
    a1, a2, d1, d2 = kin[g, 0, c], kin[g, 1, c], kin[g, 2, c], kin[g, 3, c]
    wA, wC, wD, wB = tyw[g, 0], tyw[g, 1], tyw[g, 2], tyw[g, 3]
    at, dt = KIN_A, KIN_D
    return (u1 * a1, u2 * a2, u1 * a2 + u2 * a1, u1 * d1, u2 * d2, u1 * d2 + u2 * d1,
            wA * tydN[0, I] * kin[dt, 0, c] + wC * tydN[1, I] * kin[dt, 1, c],
            wD * tydN[2, I] * kin[dt, 2, c] + wB * tydN[3, I] * kin[dt, 3, c],
            u1 * a1, u2 * a2, u2 * a1 + u1 * a2,
            wA * tyN[0, I] * kin[at, 0, c] + wC * tyN[1, I] * kin[at, 1, c],
            wD * tyN[2, I] * kin[at, 2, c] + wB * tyN[3, I] * kin[at, 3, c])


@njit(cache=True)
def _gradients(kin, B):
    """Strain gradients B (NF, 8, 3) from the kinematic vectors (:func:`_gradient_entries`)."""
    for g in range(N_GP):
        o = N_STRAIN * g
        for I in range(4):
            for c in range(3):
                b0, b1, b2, b3, b4, b5, b6, b7, e3, e4, e5, e6, e7 = _gradient_entries(kin, g, I, c)
                B[o, I, c], B[o + 1, I, c], B[o + 2, I, c], B[o + 3, I, c] = b0, b1, b2, b3
                B[o + 4, I, c], B[o + 5, I, c], B[o + 6, I, c], B[o + 7, I, c] = b4, b5, b6, b7
                B[o, 4 + I, c], B[o + 1, 4 + I, c], B[o + 2, 4 + I, c] = 0.0, 0.0, 0.0
                B[o + 3, 4 + I, c], B[o + 4, 4 + I, c], B[o + 5, 4 + I, c] = e3, e4, e5
                B[o + 6, 4 + I, c], B[o + 7, 4 + I, c] = e6, e7


@njit(cache=True)
def _stresses(s, Dwe, S):
    """Stress resultants S (NF,) from strains s (NF,) with Dwe (N_GP, 8, 8); returns energy.

    Dwe couples no membrane (strains 0-2) or bending (3-5) strain with the shear (6-7),
    as :func:`reference_data` builds it, and membrane with bending only in an element
    with a laminated section (its B matrix in the blocks 0:3 x 3:6 and 3:6 x 0:3).  So
    the diagonal blocks are read, and the coupling blocks only if the element has them:
    the convected coupling block of each Gauss point is ``w T^T B T`` with T invertible,
    so it is zero at all of them when it is zero at the first (the skipped products
    would be exact zeros; reading them anyway cost 3-10 % of a force-only assembly in
    bench/bench_assembly.py).
    """
    coupled = False
    for i in range(3):
        for j in range(3, 6):
            if Dwe[0, i, j] != 0.0:
                coupled = True
    cm = 6 if coupled else 3        # end of the columns of a membrane row
    cb = 0 if coupled else 3        # start of the columns of a bending row
    W = 0.0
    for g in range(N_GP):
        o = N_STRAIN * g
        for i in range(N_STRAIN):
            lo = 0 if i < 3 else (cb if i < 6 else 6)
            hi = cm if i < 3 else (6 if i < 6 else 8)
            acc = 0.0
            for j in range(lo, hi):
                acc += Dwe[g, i, j] * s[o + j]
            S[o + i] = acc
            W += 0.5 * acc * s[o + i]
    return W


@njit(cache=True)
def _slot_dof(a, c):
    """Element 6-dof index of slot a, component c (node-major: phi_I then d_I)."""
    if a < 4:
        return 6 * a + c
    return 6 * (a - 4) + 3 + c


@njit(cache=True)
def element_strains(X, D, conn, s0):
    """Strains of every element at the given configuration.

    Parameters
    ----------
    X, D : (nn, 3) positions and directors
    conn : (ne, 4) int64
    s0 : (ne, NF) reference strains

    Returns
    -------
    s : (ne, NF), ordering of :mod:`tire_core.shape`
    """
    ne = conn.shape[0]
    out = np.empty((ne, NF))
    Xe = np.empty((8, 3))
    kin = np.empty((N_KIN, 4, 3))
    for e in range(ne):
        _gather(X, D, conn[e], Xe)
        _kinematics(Xe, kin)
        _strains(kin, s0[e], out[e])
    return out


@njit(cache=True)
def strain_energy(X, D, conn, s0, Dw):
    """Strain energy [J] of the configuration (X, D): the W that :func:`shell_assemble`
    returns there (``same = True``), bit for bit (the same strains and stresses of each
    element, summed in element order), without the force or the tangent (a tenth of the
    cost of an assembly on the default tire).

    Parameters
    ----------
    X, D : (nn, 3) positions and directors
    conn : (ne, 4) int64;  s0 : (ne, NF) reference strains;  Dw : (ne, N_GP, 8, 8)
    """
    ne = conn.shape[0]
    We = np.empty(ne)
    Xe = np.empty((8, 3))
    kin = np.empty((N_KIN, 4, 3))
    s = np.empty(NF)
    S = np.empty(NF)
    for e in range(ne):
        _gather(X, D, conn[e], Xe)
        _kinematics(Xe, kin)
        _strains(kin, s0[e], s)
        We[e] = _stresses(s, Dw[e], S)
    W = 0.0
    for e in range(ne):
        W += We[e]
    return W


@njit(cache=True)
def section_energy(s, Dw):
    """``sum_e 1/2 s_e.D_e.s_e`` [J] of strains s (ne, NF) with the section stiffness Dw
    (ne, N_GP, 8, 8), summed in element order: the strain energy of strains s (those of
    :func:`element_strains` give :func:`strain_energy`)."""
    ne = s.shape[0]
    S = np.empty(NF)
    se = np.empty(NF)
    W = 0.0
    for e in range(ne):
        for k in range(NF):
            se[k] = s[e, k]
        W += _stresses(se, Dw[e], S)
    return W


@njit(cache=True)
def element_force_tangent(Xe, s0e, Dwe):
    """Internal force and exact tangent of one element in its 24 unconstrained unknowns.

    Parameters
    ----------
    Xe : (8, 3) slots ``[phi_1..4, d_1..4]``
    s0e : (NF,) reference strains
    Dwe : (N_GP, 8, 8) weighted section stiffness

    Returns
    -------
    W : float, strain energy
    f : (24,) node-major ``[phi_1, d_1, phi_2, d_2, ...]``
    K : (24, 24)
    """
    s = np.empty(NF)
    S = np.empty(NF)
    B = np.empty((NF, 8, 3))
    kin = np.empty((N_KIN, 4, 3))
    _kinematics(Xe, kin)
    _strains(kin, s0e, s)
    _gradients(kin, B)
    W = _stresses(s, Dwe, S)
    f = np.zeros(24)
    K = np.zeros((24, 24))
    Bf = np.empty((NF, 24))
    for k in range(NF):
        for a in range(8):
            for c in range(3):
                Bf[k, _slot_dof(a, c)] = B[k, a, c]
    for k in range(NF):
        for i in range(24):
            f[i] += S[k] * Bf[k, i]
        for p in range(FORM_PTR[k], FORM_PTR[k + 1]):
            a, b, v = FORM_ROWS[p], FORM_COLS[p], FORM_VALS[p]
            for c in range(3):
                K[_slot_dof(a, c), _slot_dof(b, c)] += S[k] * v
    for g in range(N_GP):
        o = N_STRAIN * g
        for i in range(N_STRAIN):
            for j in range(N_STRAIN):
                dij = Dwe[g, i, j]
                if dij != 0.0:
                    for p in range(24):
                        for q in range(24):
                            K[p, q] += dij * (Bf[o + i, p] * Bf[o + j, q])
    return W, f, K


@njit(cache=True)
def _force_noise(kin, s, s0e, Dwe):
    """The round-off size of one element's force, ``sum_k |D| |1/2 X.C_k X| |B_k|``
    (before the factor eps), with |B_k| the largest entry of the strain gradient at the
    kinematic vectors kin (:func:`_gradient_entries`) and s (NF,) the strains of the
    stress (see :func:`shell_assemble`)."""
    ne2 = 0.0
    for g in range(N_GP):
        o = N_STRAIN * g
        m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = 0.0
        for I in range(4):
            for c in range(3):
                b0, b1, b2, b3, b4, b5, b6, b7, e3, e4, e5, e6, e7 = _gradient_entries(kin, g, I, c)
                m0, m1, m2 = max(m0, abs(b0)), max(m1, abs(b1)), max(m2, abs(b2))
                m3, m4, m5 = max(m3, abs(b3), abs(e3)), max(m4, abs(b4), abs(e4)), max(m5, abs(b5), abs(e5))
                m6, m7 = max(m6, abs(b6), abs(e6)), max(m7, abs(b7), abs(e7))
        bk = (m0, m1, m2, m3, m4, m5, m6, m7)
        for i in range(N_STRAIN):
            sa = 0.0
            for j in range(N_STRAIN):
                sa += abs(Dwe[g, i, j]) * abs(s[o + j] + s0e[o + j])
            ne2 += sa * bk[i]
    return ne2


@njit(cache=True, inline='always')
def _blend(s, s_prev_e, aa, bb):
    """The strains of the stress in place: ``s = aa s + bb s_prev`` (see
    :func:`shell_assemble`: aa = a + visc, bb = 1 - a - visc)."""
    for k in range(NF):
        s[k] = aa * s[k] + bb * s_prev_e[k]


@njit(cache=True, inline='always')
def _add_force(kin, S, nodes, P, f6):
    """Add the element force ``f = sum_k S_k B_k`` to f6 (nn, 6), with the stress
    resultants S (NF,) and the kinematic vectors kin of the strain gradients.

    B is not formed.  Its entries are shape-function values times the kinematic vectors,
    so the force is gathered per Gauss point into four stress vectors P (N_GP, 4, 3),
    e.g. ``P_1 = S_11 a_1 + S_12 a_2 + M_11 d_,1 + M_12 d_,2`` for the phi slots along
    dN/dxi_1, and the tying-point shear into four scalars, before the shape functions
    spread them to the nodes: a quarter of the multiplications of ``S_k B_k``."""
    dN, tyN, tydN, tyw = _DN, _TYN, _TYDN, _TYW
    at, dtv = kin[KIN_A], kin[KIN_D]
    sA = 0.0
    sC = 0.0
    sD = 0.0
    sB = 0.0
    for g in range(N_GP):
        o = N_STRAIN * g
        n11, n22, n12 = S[o], S[o + 1], S[o + 2]
        m11, m22, m12 = S[o + 3], S[o + 4], S[o + 5]
        for c in range(3):
            a1 = kin[g, 0, c]
            a2 = kin[g, 1, c]
            d1 = kin[g, 2, c]
            d2 = kin[g, 3, c]
            P[g, 0, c] = n11 * a1 + n12 * a2 + m11 * d1 + m12 * d2
            P[g, 1, c] = n22 * a2 + n12 * a1 + m22 * d2 + m12 * d1
            P[g, 2, c] = m11 * a1 + m12 * a2
            P[g, 3, c] = m22 * a2 + m12 * a1
        sA += tyw[g, 0] * S[o + 6]
        sC += tyw[g, 1] * S[o + 6]
        sD += tyw[g, 2] * S[o + 7]
        sB += tyw[g, 3] * S[o + 7]
    for I in range(4):
        n = nodes[I]
        tA, tC, tD, tB = sA * tydN[0, I], sC * tydN[1, I], sD * tydN[2, I], sB * tydN[3, I]
        uA, uC, uD, uB = sA * tyN[0, I], sC * tyN[1, I], sD * tyN[2, I], sB * tyN[3, I]
        for c in range(3):
            fp = tA * dtv[0, c] + tC * dtv[1, c] + tD * dtv[2, c] + tB * dtv[3, c]
            fd = uA * at[0, c] + uC * at[1, c] + uD * at[2, c] + uB * at[3, c]
            for g in range(N_GP):
                u1 = dN[g, 0, I]
                u2 = dN[g, 1, I]
                fp += u1 * P[g, 0, c] + u2 * P[g, 1, c]
                fd += u1 * P[g, 2, c] + u2 * P[g, 3, c]
            f6[n, c] += fp
            f6[n, 3 + c] += fd


@njit(cache=True)
def _element_strains(X, D, nodes, s0e, Xe, kin, s):
    """Kinematic vectors kin and strains s of one element in the configuration (X, D)."""
    _gather(X, D, nodes, Xe)
    _kinematics(Xe, kin)
    _strains(kin, s0e, s)


@njit(cache=True)
def _midpoint_stresses(XL, DL, nodes, s, s_prev_e, w, off_e, Dwe, S, Xe, kinL):
    """The midpoint rule's stresses and left kinematics of one element: the strains s
    blended in place to ``w s + (1 - w) s_prev + off`` (w = a + visc,
    :func:`shell_assemble`; off_e (NF,) or empty for none), their stresses S, and the
    kinematic vectors kinL at the configuration (XL, DL) of the strain gradients."""
    _blend(s, s_prev_e, w, 1.0 - w)
    if off_e.shape[0] > 0:
        for k in range(NF):
            s[k] += off_e[k]
    _stresses(s, Dwe, S)
    _gather(XL, DL, nodes, Xe)
    _kinematics(Xe, kinL)


@njit(cache=True)
def _force_chunk(order, span, L, R, ref, mid, f6, wants, s_out, We, Ne):
    """The elements ``order[lo:hi]``, span = (lo, hi), of :func:`shell_force`: the force
    into f6, the energy and the squared round-off size of each element into We[e], Ne[e]
    (when wanted: wants = (want_energy, want_noise)), its strains at q_R into s_out[e]
    (when s_out is not empty); mid = (s_prev, a, visc, offset)."""
    lo, hi = span
    XL, DL = L
    XR, DR = R
    conn, s0, Dw = ref
    s_prev, a, visc, off = mid
    want_energy, want_noise = wants
    keep = s_out.shape[0] == conn.shape[0]
    has_off = off.shape[0] == conn.shape[0]
    none = np.empty(0)
    Xe = np.empty((8, 3))
    s = np.empty(NF)
    S = np.empty(NF)
    kin = np.empty((N_KIN, 4, 3))
    P = np.empty((N_GP, 4, 3))
    for i in range(lo, hi):
        e = order[i]
        nodes = conn[e]
        _element_strains(XR, DR, nodes, s0[e], Xe, kin, s)
        if keep:
            for k in range(NF):
                s_out[e, k] = s[k]
        if want_energy:
            We[e] = _stresses(s, Dw[e], S)
        _midpoint_stresses(XL, DL, nodes, s, s_prev[e], a + visc, off[e] if has_off else none, Dw[e], S, Xe, kin)
        if want_noise:
            Ne[e] = (2.2e-16 * _force_noise(kin, s, s0[e], Dw[e])) ** 2
        _add_force(kin, S, nodes, P, f6)


@njit(cache=True)
def _force_sums(We, Ne, wants, noise):
    """The energy (returned) and the round-off size (added to noise) of
    :func:`shell_force`, summed in element order from their values per element."""
    want_energy, want_noise = wants
    Wtot = 0.0
    if want_energy:
        for e in range(We.shape[0]):
            Wtot += We[e]
    if want_noise:
        for e in range(Ne.shape[0]):
            noise[0] += Ne[e]
    return Wtot


@njit(cache=True)
def _shell_force_1(L, R, ref, colors, mid, f6, noise, wants, s_out):
    """:func:`shell_force` on one thread: the elements in the colours' order, as
    :func:`_shell_force` takes them (mid = (s_prev, a, visc, offset), wants = (want_energy,
    want_noise))."""
    ne = ref[0].shape[0]
    We = np.empty(ne if wants[0] else 0)
    Ne = np.empty(ne if wants[1] else 0)
    _force_chunk(colors[2], (0, ne), L, R, ref, mid, f6, wants, s_out, We, Ne)
    return _force_sums(We, Ne, wants, noise)


@njit(cache=True, parallel=True)
def _shell_force(L, R, ref, split, mid, f6, noise, wants, s_out):
    """:func:`shell_force` on ``nthreads`` >= 2 threads, split = (colors, nthreads):
    colour by colour, the runs of each colour split in nthreads parts; the energy and
    the round-off size added up in element order afterwards.  (A kernel of its own, not
    a branch of :func:`_shell_force_1`: a parallel kernel takes twice as long to compile,
    and one thread needs none.)"""
    colors, nthreads = split
    cptr, bptr, order = colors
    ne = ref[0].shape[0]
    We = np.empty(ne if wants[0] else 0)
    Ne = np.empty(ne if wants[1] else 0)
    for c in range(cptr.shape[0] - 1):
        r0 = cptr[c]
        m = cptr[c + 1] - r0
        for t in prange(nthreads):
            _force_chunk(order, (bptr[r0 + t * m // nthreads], bptr[r0 + (t + 1) * m // nthreads]), L, R, ref, mid,
                         f6, wants, s_out, We, Ne)
    return _force_sums(We, Ne, wants, noise)


def _offset(offset):
    """The offset of the blended strains as the kernels take it: (ne, NF), or (0, NF)."""
    return np.zeros((0, NF)) if offset is None else np.ascontiguousarray(offset, float)


def shell_force(L, R, ref, s_prev, a, visc, f6, noise, want_energy, want_noise, s_out, colors=None, offset=None):
    """The force-only path of :func:`shell_assemble` with ``same = False`` (the midpoint
    rule's residual): the same force, energy and round-off size bit for bit, without the
    tangent work and with no allocation per element.

    Parameters
    ----------
    L, R : (X, D) the configurations of the strain gradients and of the strains
    ref, s_prev, a, visc, f6, noise, colors : as for :func:`shell_assemble`
    offset : as for :func:`shell_assemble`
    want_energy : bool, False: return 0 (the strain energy is not evaluated)
    want_noise : bool, False: the round-off size is not added to ``noise`` (the Newton
        loop estimates it once per step)
    s_out : (ne, NF), or empty: if not empty, receives the strains at q_R (those of
        :func:`element_strains`, bit for bit)

    Returns
    -------
    W : float, strain energy at q_R (or 0)
    """
    if colors is None:
        colors = greedy_colors(ref[0], RUN)
    n, mid, wants = threads(), (s_prev, a, visc, _offset(offset)), (bool(want_energy), bool(want_noise))
    if n == 1:
        return _shell_force_1(L, R, ref, colors, mid, f6, noise, wants, s_out)
    return _shell_force(L, R, ref, (colors, n), mid, f6, noise, wants, s_out)


@njit(cache=True)
def _reduce_gradients(B, nodes, T, Br):
    """Strain gradients in the reduced unknowns: Br (NF, 20) = B P with P_I = diag(I3, T_I)."""
    for k in range(NF):
        for I in range(4):
            n = nodes[I]
            Br[k, 5 * I] = B[k, I, 0]
            Br[k, 5 * I + 1] = B[k, I, 1]
            Br[k, 5 * I + 2] = B[k, I, 2]
            for j in range(2):
                Br[k, 5 * I + 3 + j] = (B[k, 4 + I, 0] * T[n, 0, j] + B[k, 4 + I, 1] * T[n, 1, j]
                                        + B[k, 4 + I, 2] * T[n, 2, j])


@njit(cache=True, inline='always')
def _material_tangent(Br, BrL, Dwe, c, same, DB, K):
    """K (20, 20) = c sum_g BrL_g^T Dwe_g Br_g, the material part of the reduced tangent
    (symmetric when ``same``, BrL = Br: its upper triangle is computed and mirrored)."""
    clear(K)
    for g in range(N_GP):
        o = N_STRAIN * g
        for i in range(N_STRAIN):
            for j in range(20):
                acc = 0.0
                for l in range(N_STRAIN):
                    acc += Dwe[g, i, l] * Br[o + l, j]
                DB[i, j] = c * acc
        if same:        # upper triangle only (a loop bound that varies defeats vectorisation)
            for i in range(20):
                for j in range(i, 20):
                    acc = 0.0
                    for l in range(N_STRAIN):
                        acc += Br[o + l, i] * DB[l, j]
                    K[i, j] += acc
        else:
            for i in range(20):
                for j in range(20):
                    acc = 0.0
                    for l in range(N_STRAIN):
                        acc += BrL[o + l, i] * DB[l, j]
                    K[i, j] += acc
    if same:
        for i in range(20):
            for j in range(i + 1, 20):
                K[j, i] = K[i, j]


@njit(cache=True)
def _geometric_tangent(S, a, nodes, TL, TR, G, K):
    """Add the geometric part ``a sum_k S_k C_k (x) I3`` of the tangent to K (20, 20),
    reduced with the left and right nodal bases; G (8, 8) is scratch."""
    clear(G)
    for k in range(NF):
        for p in range(FORM_PTR[k], FORM_PTR[k + 1]):
            G[FORM_ROWS[p], FORM_COLS[p]] += a * S[k] * FORM_VALS[p]
    Kf = K.reshape(400)
    for I in range(4):
        for J in range(4):
            g = (G[I, J], G[I, 4 + J], G[4 + I, J], G[4 + I, 4 + J])
            add_iso_block(Kf, LOCAL_POS, I, J, TL, nodes[I], TR, nodes[J], g)


@njit(cache=True)
def _assemble_chunk(order, span, L, R, ref, mid, pos, out, wants, We, Ne):
    """The elements ``order[lo:hi]``, span = (lo, hi), of :func:`shell_assemble`: force
    into f6 and tangent into data, out = (f6, data), the energy and the squared round-off
    size of each element into We[e], Ne[e]; mid = (s_prev, a, visc, offset), wants =
    (want_tangent, same)."""
    lo, hi = span
    XL, DL, TL = L
    XR, DR, TR = R
    conn, s0, Dw = ref
    s_prev, a, visc, off = mid
    f6, data = out
    want_tangent, same = wants
    has_off = off.shape[0] == conn.shape[0]
    none = np.empty(0)
    Xe = np.empty((8, 3))
    s = np.empty(NF)
    S = np.empty(NF)
    kin, kinL = np.empty((N_KIN, 4, 3)), np.empty((N_KIN, 4, 3))
    B, BL = np.empty((NF, 8, 3)), np.empty((NF, 8, 3))
    P = np.empty((N_GP, 4, 3))
    Br, BrL, DB = np.empty((NF, 20)), np.empty((NF, 20)), np.empty((N_STRAIN, 20))
    G, K = np.empty((8, 8)), np.empty((20, 20))
    for i in range(lo, hi):
        e = order[i]
        nodes = conn[e]
        _element_strains(XR, DR, nodes, s0[e], Xe, kin, s)
        We[e] = _stresses(s, Dw[e], S)
        kL = kin
        if not same:
            _midpoint_stresses(XL, DL, nodes, s, s_prev[e], a + visc, off[e] if has_off else none, Dw[e], S, Xe,
                               kinL)
            kL = kinL
        Ne[e] = (2.2e-16 * _force_noise(kL, s, s0[e], Dw[e])) ** 2
        _add_force(kL, S, nodes, P, f6)
        if not want_tangent:
            continue
        # material part (a + visc) BrL^T D Br and geometric part a sum_k S_k C_k
        _gradients(kin, B)
        _reduce_gradients(B, nodes, TR, Br)
        if not same:
            _gradients(kL, BL)
            _reduce_gradients(BL, nodes, TL, BrL)
        _material_tangent(Br, Br if same else BrL, Dw[e], a + visc, same, DB, K)
        _geometric_tangent(S, a, nodes, TL, TR, G, K)
        scatter(K, pos[e], data)


@njit(cache=True)
def _assemble_sums(We, Ne, noise):
    """The energy (returned) and the round-off size (added to noise) of
    :func:`shell_assemble`, summed in element order."""
    Wtot = 0.0
    for e in range(We.shape[0]):
        Wtot += We[e]
    for e in range(Ne.shape[0]):
        noise[0] += Ne[e]
    return Wtot


@njit(cache=True)
def _shell_assemble_1(L, R, ref, colors, mid, pos, out, noise, wants):
    """:func:`shell_assemble` on one thread, the elements in the colours' order; out =
    (f6, data), wants = (want_tangent, same)."""
    ne = ref[0].shape[0]
    We = np.empty(ne)
    Ne = np.empty(ne)
    _assemble_chunk(colors[2], (0, ne), L, R, ref, mid, pos, out, wants, We, Ne)
    return _assemble_sums(We, Ne, noise)


@njit(cache=True, parallel=True)
def _shell_assemble(L, R, ref, split, mid, pos, out, noise, wants):
    """:func:`shell_assemble` on ``nthreads`` >= 2 threads (as :func:`_shell_force`)."""
    colors, nthreads = split
    cptr, bptr, order = colors
    ne = ref[0].shape[0]
    We = np.empty(ne)
    Ne = np.empty(ne)
    for c in range(cptr.shape[0] - 1):
        r0 = cptr[c]
        m = cptr[c + 1] - r0
        for t in prange(nthreads):
            _assemble_chunk(order, (bptr[r0 + t * m // nthreads], bptr[r0 + (t + 1) * m // nthreads]), L, R, ref,
                            mid, pos, out, wants, We, Ne)
    return _assemble_sums(We, Ne, noise)


def shell_assemble(L, R, ref, s_prev, a, visc, pos, f6, data, noise, want_tangent, same, colors=None,
                   offset=None):
    """Assemble internal force (6 unknowns per node) and the reduced tangent.

    One kernel for statics and for the modified midpoint rule (DESIGN.md points 1, 6):

    * the strains for the stress are ``E = a E(q_R) + (1 - a) E_prev + visc (E(q_R) - E_prev)``,
      where ``visc = beta / dt`` adds Kelvin-Voigt damping, a stress ``D beta dE/dt``;
    * the force is ``f = sum_k S_k(E) B_k(q_L)``;
    * the tangent is its derivative with respect to q_R when ``dq_L/dq_R = a``:
      ``a sum_k S_k C_k (x) I3 + (a + visc) B(q_L)^T D B(q_R)``.

    Statics: L = R = the current state, a = 1, visc = 0 (``s_prev`` unused).  Midpoint rule:
    L = q_{n+1/2}, R = q_{n+1}, E_prev = E(q_n), a = 1/2.  Because the strains are
    quadratic, ``E(q_{n+1}) - E(q_n) = B(q_{n+1/2}) (q_{n+1} - q_n)`` exactly, which makes
    the step conserve energy.

    The tangent is taken in the 5 unknowns per node of the director parametrisation
    (DESIGN.md point 3): ``P_L^T K P_R`` with ``P_I = diag(I3, T_I)``, the left basis
    (equations) TL and the right one (unknowns) TR.  The term of the second derivative
    of the parametrisation is nodal and is added by the caller.

    Parameters
    ----------
    L, R : (X, D, T) with X, D (nn, 3) and T (nn, 3, 2): the configuration of the strain
        gradients, and the one solved for
    ref : (conn, s0, Dw): connectivity (ne, 4) int64, reference strains (ne, NF), section
        stiffness (ne, N_GP, 8, 8)
    s_prev : (ne, NF) strains E_prev (unused if a == 1);  a, visc : floats
    offset : (ne, NF) or None: a constant added to the blended strains of each element,
        ``E = a E(q_R) + (1 - a) E_prev + visc (E(q_R) - E_prev) + offset`` (the
        viscoelastic branches' start strains, :mod:`tire_core.viscoelastic`, which also
        add their weight to visc); None: zero
    pos : (ne, 20, 20) int64, index into ``data`` of each reduced element entry, -1 to drop
    f6 : (nn, 6) output, accumulated (caller zeroes it)
    data : (nnz,) output, accumulated (caller zeroes it)
    noise : (1,) output, accumulated: the sum over elements of the squared round-off
        size of the element force, eps * sum_k |D| |1/2 X.C_k X| |B_k|.  The strains are
        small differences of quadratic forms of the positions, so the force cannot be
        computed more accurately than this; Newton's test uses it as a floor.
    want_tangent : bool
    same : bool, True when L and R are the same arrays and a == 1 (statics): the strains
        are computed once and the symmetric material product is used
    colors : (cptr, bptr, order) a colouring of conn,
        :func:`tire_core.coloring.greedy_colors` (the model's
        :attr:`~tire_core.model.ShellModel.colors`); None: computed here.  The
        elements are evaluated colour by colour on :func:`tire_core.coloring.threads`
        threads, and the result is the same bit for bit on any number of them.

    Returns
    -------
    W : float, strain energy at q_R
    """
    if colors is None:
        colors = greedy_colors(ref[0], RUN)
    n, mid, out, wants = threads(), (s_prev, a, visc, _offset(offset)), (f6, data), (bool(want_tangent), bool(same))
    if n == 1:
        return _shell_assemble_1(L, R, ref, colors, mid, pos, out, noise, wants)
    return _shell_assemble(L, R, ref, (colors, n), mid, pos, out, noise, wants)


def reference_data(X0, D0, conn, thickness, Q, Gs, angle, laminate=None):
    """Per-element reference strains and weighted section stiffness.

    Parameters
    ----------
    X0, D0 : (nn, 3) reference positions and directors
    conn : (ne, 4)
    thickness : (ne,) [m]
    Q : (ne, 3, 3) plane-stress stiffness in the material frame [Pa]
    Gs : (ne, 2) transverse shear stiffness (G13, G23) times the correction factor [Pa]
    angle : (ne,) fibre angle aleph [rad]
    laminate : None, or (idx, A, B, D, H): the elements idx (m,) have a laminated section
        (:mod:`tire_core.laminate`) with A, B, D (m, 3, 3) and the shear stiffness H
        (m, 2, 2) in the material frame; their Q, Gs and thickness are not used.  Their
        Dw holds A in the membrane block, B in the membrane-bending blocks (0:3 x 3:6
        and its transpose), D in the bending block and H in the shear block, each
        carried to the convected basis by :func:`~tire_core.material.convected_section`

    Returns
    -------
    s0 : (ne, NF) reference strains (so the reference configuration is stress free)
    Dw : (ne, N_GP, 8, 8) section stiffness, thickness-integrated (eq. 8), times the
         Gauss weight and the reference area element sqrt(det A)
    dA : (ne, N_GP) reference area per Gauss point (weight included) [m^2]
    """
    from .material import convected_section, convected_stiffness, fibre_frame

    zeros = np.zeros(NF)
    s0 = element_strains(X0, D0, conn, np.broadcast_to(zeros, (conn.shape[0], NF)).copy())
    ne = conn.shape[0]
    Dw = np.zeros((ne, N_GP, 8, 8))
    dA = np.empty((ne, N_GP))
    P = X0[conn]                                   # (ne, 4, 3)
    h = np.asarray(thickness, float)
    for g, (x1, x2) in enumerate(XI_GAUSS):
        _, dN1, dN2 = shape(x1, x2)
        A1 = np.einsum("i,eic->ec", dN1, P)
        A2 = np.einsum("i,eic->ec", dN2, P)
        n = np.cross(A1, A2)
        J = np.linalg.norm(n, axis=1)
        dA[:, g] = W_GAUSS[g] * J
        Bm = fibre_frame(A1, A2, angle)
        Dm, Ds = convected_stiffness(Q, Gs, Bm)
        w = dA[:, g][:, None, None]
        Dw[:, g, 0:3, 0:3] = w * h[:, None, None] * Dm
        Dw[:, g, 3:6, 3:6] = w * (h ** 3 / 12.0)[:, None, None] * Dm
        Dw[:, g, 6:8, 6:8] = w * h[:, None, None] * Ds
        if laminate is not None:
            idx, LA, LB, LD, LH = laminate
            Ac, Bc, Dc, Hc = convected_section(LA, LB, LD, LH, Bm[idx])
            wl = w[idx]
            Dw[idx, g] = 0.0
            Dw[idx, g, 0:3, 0:3] = wl * Ac
            Dw[idx, g, 0:3, 3:6] = wl * Bc
            Dw[idx, g, 3:6, 0:3] = wl * np.swapaxes(Bc, -1, -2)
            Dw[idx, g, 3:6, 3:6] = wl * Dc
            Dw[idx, g, 6:8, 6:8] = wl * Hc
    return s0, Dw, dA
