"""Consistent mass of the shell, from G_dyn (paper eq. 7, 12-13).

With phi(zeta) = phi + zeta d and the thickness integration of eq. (8), the kinetic
energy is

    T = 1/2 int rho h |phi_dot|^2 dA + 1/2 int rho h^3/12 |d_dot|^2 dA,

so the mass matrix is ``M_phi (x) I3`` for the mid-surface and ``M_d (x) I3`` for the
director, with the scalar consistent matrices ``M_phi,IJ = int rho h N^I N^J dA`` and
``M_d,IJ = int rho h^3/12 N^I N^J dA`` (2x2 Gauss).
"""
import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .blocks import add_iso_block
from .coloring import threads
from .shape import XI_GAUSS, shape

_GN = np.array([shape(*x)[0] for x in XI_GAUSS])     # (4 gp, 4 nodes)


def element_masses(model):
    """Element matrices (ne, 4, 4) for the mid-surface and for the director [kg, kg m^2]."""
    rho_h = model.density * model.thickness
    rho_h3 = model.density * model.thickness ** 3 / 12.0
    NN = np.einsum("gi,gj->gij", _GN, _GN)                     # (4, 4, 4)
    base = np.einsum("eg,gij->eij", model.dA, NN)
    return rho_h[:, None, None] * base, rho_h3[:, None, None] * base


class MassMatrix:
    """Global scalar mass matrices and the products the integrators need."""

    def __init__(self, model):
        self.model = model
        self.me_phi, self.me_d = element_masses(model)
        nn = model.n_nodes
        rows = np.repeat(model.conn, 4, axis=1).ravel()
        cols = np.tile(model.conn, (1, 4)).ravel()
        self.M_phi = sp.csr_matrix((self.me_phi.ravel(), (rows, cols)), shape=(nn, nn))
        self.M_d = sp.csr_matrix((self.me_d.ravel(), (rows, cols)), shape=(nn, nn))

    @property
    def total(self):
        """Total mass [kg]."""
        return float(self.M_phi.sum())

    def times(self, V, W):
        """Generalised momentum (nn, 6): ``[M_phi V, M_d W]`` for velocities V, director rates W."""
        return np.hstack([self.M_phi @ V, self.M_d @ W])

    def kinetic_energy(self, V, W):
        return 0.5 * float(np.sum(V * (self.M_phi @ V)) + np.sum(W * (self.M_d @ W)))

    def linear_momentum(self, V):
        return np.asarray(self.M_phi @ V).sum(axis=0)

    def angular_momentum(self, X, D, V, W, about=(0.0, 0.0, 0.0)):
        """Angular momentum about a point: sum phi x p_phi + d x p_d [kg m^2/s]."""
        c = np.asarray(about, float)
        return (np.cross(X - c, self.M_phi @ V).sum(axis=0) + np.cross(D, self.M_d @ W).sum(axis=0))

    def add_tangent(self, c, TL, TR, pos, data):
        """Add ``c P_L^T M P_R`` into the reduced tangent data (colour by colour on
        :func:`tire_core.coloring.threads` threads, as the shell's tangent)."""
        colors, n = self.model.colors, threads()
        if n == 1:          # (the elements in the colours' order, as on more threads)
            _mass_chunk(colors[2], 0, colors[2].shape[0], self.model.conn, self.me_phi, self.me_d, c, TL, TR, pos,
                        data)
        else:
            _mass_tangent(self.model.conn, (self.me_phi, self.me_d), c, TL, TR, pos, data, (colors, n))


@njit(cache=True)
def _mass_chunk(order, lo, hi, conn, me_phi, me_d, c, TL, TR, pos, data):
    """The elements ``order[lo:hi]`` of :func:`_mass_tangent`."""
    for i in range(lo, hi):
        e = order[i]
        pe = pos[e]
        for I in range(4):
            for J in range(4):
                add_iso_block(data, pe, I, J, TL, conn[e, I], TR, conn[e, J],
                              (c * me_phi[e, I, J], 0.0, 0.0, c * me_d[e, I, J]))


@njit(cache=True, parallel=True)
def _mass_tangent(conn, me, c, TL, TR, pos, data, split):
    """Add ``c P_L^T M P_R`` element by element on nthreads >= 2 threads, me = (me_phi,
    me_d): the nodal block of M is ``diag(M_phi,IJ I3, M_d,IJ I3)``; the elements colour
    by colour, split = (colors, nthreads) (:func:`tire_core.coloring.greedy_colors`),
    the runs of each colour split among the threads."""
    colors, nthreads = split
    cptr, bptr, order = colors
    me_phi, me_d = me
    for k in range(cptr.shape[0] - 1):
        r0 = cptr[k]
        m = cptr[k + 1] - r0
        for t in prange(nthreads):
            _mass_chunk(order, bptr[r0 + t * m // nthreads], bptr[r0 + (t + 1) * m // nthreads], conn, me_phi, me_d,
                        c, TL, TR, pos, data)
