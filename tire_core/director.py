"""Directors: default nodal directors, nodal bases, and the rotation update.

Each director has two unknowns ``beta = (b1, b2)``, the components of its increment in an
orthonormal nodal basis ``(t1, t2)`` with ``t1 x t2 = d`` (DESIGN.md point 3).  The
update is the exponential map of the sphere,

    d' = cos|b| d + sin|b| b/|b|,      b = b1 t1 + b2 t2,

which is the rotation about ``d x b`` by ``|b|`` (Rodrigues).  The basis is rotated by the
same rotation, so it stays orthonormal and orthogonal to d, and ``|d'| = 1`` exactly.
"""
import numpy as np
from numba import njit

from .errors import ModelError


def averaged_normals(X, conn):
    """Unit nodal normals, the average of the normals a1 x a2 of the elements at each corner.

    Parameters
    ----------
    X : (nn, 3)
    conn : (ne, 4)
    """
    nn = X.shape[0]
    acc = np.zeros((nn, 3))
    P = X[conn]
    for I in range(4):
        nxt, prv = (I + 1) % 4, (I + 3) % 4
        # corner normal: edge to the next node crossed with edge to the previous node
        n = np.cross(P[:, nxt] - P[:, I], P[:, prv] - P[:, I])
        nrm = np.linalg.norm(n, axis=1, keepdims=True)
        np.add.at(acc, conn[:, I], n / np.where(nrm > 0, nrm, 1.0))
    nrm = np.linalg.norm(acc, axis=1)
    bad = np.flatnonzero(nrm < 1e-12)
    if bad.size:
        raise ModelError(f"nodes {bad[:10].tolist()} have no element normal (unused or folded elements)")
    return acc / nrm[:, None]


def nodal_bases(D):
    """An orthonormal basis (t1, t2) orthogonal to each unit director.

    Returns
    -------
    T : (nn, 3, 2), ``T[:, :, 0] = t1``, ``T[:, :, 1] = t2 = d x t1``
    """
    D = np.asarray(D, float)
    # start from the global axis least aligned with d
    k = np.argmin(np.abs(D), axis=1)
    e = np.zeros_like(D)
    e[np.arange(D.shape[0]), k] = 1.0
    t1 = e - np.einsum("ij,ij->i", e, D)[:, None] * D
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(D, t1)
    return np.stack([t1, t2], axis=2)


def rotate(v, w):
    """Rotate vectors v (n, 3) by rotation vectors w (n, 3) (Rodrigues' formula)."""
    th = np.linalg.norm(w, axis=1, keepdims=True)
    small = th < 1e-8
    safe = np.where(small, 1.0, th)
    k = w / safe
    c, s = np.cos(th), np.sin(th)
    kxv = np.cross(k, v)
    kdv = np.einsum("ij,ij->i", k, v)[:, None]
    out = v * c + kxv * s + k * kdv * (1.0 - c)
    # second-order series where the angle is tiny
    wxv = np.cross(w, v)
    series = v + wxv + 0.5 * np.cross(w, wxv)
    return np.where(small, series, out)


def update_directors(D, T, beta):
    """Apply director increments ``beta`` (nn, 2); returns new (D, T).

    The rotation vector is ``w = d x b`` with ``b = T beta``, which maps d along the great
    circle towards b.  (A numba loop over the nodes doing what :func:`rotate` does, with
    the same re-orthonormalisation; :func:`_update_directors_numpy` is the array form.)
    """
    D = np.ascontiguousarray(D, dtype=np.float64)
    T = np.ascontiguousarray(T, dtype=np.float64)
    beta = np.ascontiguousarray(beta, dtype=np.float64)
    Dn = np.empty_like(D)
    Tn = np.empty_like(T)
    _update_directors(D, T, beta, Dn, Tn)
    return Dn, Tn


@njit(cache=True)
def _rotate1(v0, v1, v2, w0, w1, w2, th):
    """One vector v rotated by the rotation vector w of length th (as :func:`rotate`)."""
    if th < 1e-8:
        x0 = w1 * v2 - w2 * v1
        x1 = w2 * v0 - w0 * v2
        x2 = w0 * v1 - w1 * v0
        return (v0 + x0 + 0.5 * (w1 * x2 - w2 * x1), v1 + x1 + 0.5 * (w2 * x0 - w0 * x2),
                v2 + x2 + 0.5 * (w0 * x1 - w1 * x0))
    k0, k1, k2 = w0 / th, w1 / th, w2 / th
    c, s = np.cos(th), np.sin(th)
    kv = k0 * v0 + k1 * v1 + k2 * v2
    return (v0 * c + (k1 * v2 - k2 * v1) * s + k0 * kv * (1.0 - c),
            v1 * c + (k2 * v0 - k0 * v2) * s + k1 * kv * (1.0 - c),
            v2 * c + (k0 * v1 - k1 * v0) * s + k2 * kv * (1.0 - c))


@njit(cache=True)
def _update_directors(D, T, beta, Dn, Tn):
    for n in range(D.shape[0]):
        b0 = T[n, 0, 0] * beta[n, 0] + T[n, 0, 1] * beta[n, 1]
        b1 = T[n, 1, 0] * beta[n, 0] + T[n, 1, 1] * beta[n, 1]
        b2 = T[n, 2, 0] * beta[n, 0] + T[n, 2, 1] * beta[n, 1]
        d0, d1, d2 = D[n, 0], D[n, 1], D[n, 2]
        w0 = d1 * b2 - d2 * b1
        w1 = d2 * b0 - d0 * b2
        w2 = d0 * b1 - d1 * b0
        th = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        x0, x1, x2 = _rotate1(d0, d1, d2, w0, w1, w2, th)
        u0, u1, u2 = _rotate1(T[n, 0, 0], T[n, 1, 0], T[n, 2, 0], w0, w1, w2, th)
        # re-orthonormalise against round-off accumulation
        r = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        x0, x1, x2 = x0 / r, x1 / r, x2 / r
        p = u0 * x0 + u1 * x1 + u2 * x2
        u0, u1, u2 = u0 - p * x0, u1 - p * x1, u2 - p * x2
        r = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / r, u1 / r, u2 / r
        Dn[n, 0], Dn[n, 1], Dn[n, 2] = x0, x1, x2
        Tn[n, 0, 0], Tn[n, 1, 0], Tn[n, 2, 0] = u0, u1, u2
        Tn[n, 0, 1] = x1 * u2 - x2 * u1
        Tn[n, 1, 1] = x2 * u0 - x0 * u2
        Tn[n, 2, 1] = x0 * u1 - x1 * u0


def _update_directors_numpy(D, T, beta):
    """Array form of :func:`update_directors` (reference for the tests)."""
    b = np.einsum("ncj,nj->nc", T, beta)
    w = np.cross(D, b)
    Dn = rotate(D, w)
    t1 = rotate(T[:, :, 0], w)
    # re-orthonormalise against round-off accumulation
    Dn /= np.linalg.norm(Dn, axis=1, keepdims=True)
    t1 -= np.einsum("ij,ij->i", t1, Dn)[:, None] * Dn
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(Dn, t1)
    return Dn, np.stack([t1, t2], axis=2)
