"""Degrees of freedom and the sparse pattern of the reduced tangent, computed once.

The reduced unknowns are 5 per node, numbered ``5 * node + k`` with k = 0, 1, 2 the
translations along global x, y, z and k = 3, 4 the director angles in the nodal basis.
Constrained unknowns are dropped from the matrix; :class:`DofMap` holds the map from
element entries to positions in the CSR data array, so assembly is a scatter with no
Python loop over elements.
"""
import numpy as np
import scipy.sparse as sp

from .element import shell_assemble
from .errors import ModelError


class DofMap:
    """Free unknowns and the CSR pattern of the free-free tangent.

    Parameters
    ----------
    conn : (ne, 4) int64
    free : (nn, 5) bool, True for unknowns that are solved for
    extra : (nx, 4) int64, optional
        More quads that couple nodes (e.g. the pressure closure of a tire cavity); their
        positions are ``extra_pos``.
    """

    def __init__(self, conn, free, extra=None):
        free = np.asarray(free, bool)
        nn = free.shape[0]
        used = np.zeros(nn, bool)
        used[conn.ravel()] = True
        lonely = np.flatnonzero(~used & free.any(axis=1))
        if lonely.size:
            raise ModelError(f"nodes {lonely[:10].tolist()} belong to no element and are not fully constrained")
        fid = np.full(nn * 5, -1, np.int64)
        fid[free.ravel()] = np.arange(int(free.sum()))
        self.free = free
        self.free_flat = free.ravel()
        self.fid = fid
        self.n_free = int(free.sum())
        ne = conn.shape[0]
        allc = conn if extra is None else np.vstack([conn, np.asarray(extra, np.int64).reshape(-1, 4)])
        edof = fid.reshape(nn, 5)[allc].reshape(allc.shape[0], 20)     # (ne, 20)
        rows = np.broadcast_to(edof[:, :, None], (allc.shape[0], 20, 20))
        cols = np.broadcast_to(edof[:, None, :], (allc.shape[0], 20, 20))
        valid = (rows >= 0) & (cols >= 0)
        n = self.n_free
        key = rows[valid] * n + cols[valid]
        ukey, inv = np.unique(key, return_inverse=True)
        pos = np.full(rows.shape, -1, np.int64)
        pos[valid] = inv
        self.pos = pos[:ne]
        self.extra_pos = pos[ne:]
        self.indices = (ukey % n).astype(np.int32) if n else np.zeros(0, np.int32)
        r = ukey // n if n else np.zeros(0, np.int64)
        self.indptr = np.zeros(n + 1, np.int64)
        np.add.at(self.indptr, r + 1, 1)
        self.indptr = np.cumsum(self.indptr)
        self.nnz = ukey.size
        # position of the 2x2 director blocks of each node (for nodal terms), -1 if constrained
        nb = np.full((nn, 2, 2), -1, np.int64)
        ids = fid.reshape(nn, 5)[:, 3:5]
        for i in range(2):
            for j in range(2):
                ok = (ids[:, i] >= 0) & (ids[:, j] >= 0)
                nb[ok, i, j] = self._find(ids[ok, i], ids[ok, j])
        self.dir_block_pos = nb

    def _find(self, r, c):
        """Data positions of entries (r, c), which must be in the pattern."""
        out = np.empty(r.size, np.int64)
        for k, (ri, ci) in enumerate(zip(r, c)):
            lo, hi = self.indptr[ri], self.indptr[ri + 1]
            j = lo + np.searchsorted(self.indices[lo:hi], ci)
            out[k] = j
        return out

    def matrix(self, data):
        """CSR matrix of the free-free tangent from its data array."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_free, self.n_free))


def internal(model, X, D, T, dofs=None, want_tangent=True, noise=None):
    """Internal force (nn, 6), reduced tangent data (or None) and strain energy.

    ``noise``, a (1,) array if given, receives the squared round-off size of the force
    (see :func:`tire_core.element.shell_assemble`).
    """
    f6 = np.zeros((model.n_nodes, 6))
    if want_tangent:
        data = np.zeros(dofs.nnz)
        pos = dofs.pos
    else:
        data = np.zeros(0)
        pos = np.zeros((0, 20, 20), np.int64)
    if noise is None:
        noise = np.zeros(1)
    W = shell_assemble((X, D, T), (X, D, T), (model.conn, model.s0, model.Dw), model.s0, 1.0, 0.0, pos, f6, data,
                       noise, bool(want_tangent), True, model.colors)
    return f6, (data if want_tangent else None), W
