"""Natural frequencies and mode shapes about a static equilibrium: K phi = omega^2 M phi.

The stiffness is the static solver's exact tangent at the equilibrium
(:class:`~tire_core.static.NewtonSolver`): the shell's material and geometric
(pre-stress) parts, the loads' tangent (a follower pressure's included) and the nodal
term ``-(r_d . d) I_2`` of the director parametrisation.  The mass is the consistent
mass of :mod:`tire_core.mass`, reduced to the same unknowns, ``P^T M P`` with
``P_I = diag(I3, T_I)``: 5 unknowns per node, the translations along global x, y, z and
the two director rotations about the nodal basis T (:mod:`tire_core.assembly`).
Constrained unknowns are dropped, so a clamped edge is built in.

The pressure on a cavity closed by the constraints (the rim band of a tire) is
conservative (potential -p V), so its tangent is symmetric on the free unknowns up to
the closure of the cavity; the remaining skew part is reported (:attr:`Modes.asymmetry`)
and the symmetric part is what the eigensolver takes.

The eigenproblem is solved by ARPACK in shift-invert mode about ``sigma`` [rad^2/s^2]
(:func:`scipy.sparse.linalg.eigsh`), which finds the eigenvalues nearest the shift:
the lowest ones for a shift at or below zero.  A free structure has rigid-body modes
at omega = 0; a small negative shift keeps ``K - sigma M`` non-singular for them.

>>> import numpy as np
>>> from tire_core.modes import generalized_modes
>>> import scipy.sparse as sp
>>> K = sp.diags([2.0, 8.0, 18.0]).tocsr(); M = sp.identity(3, format="csr")
>>> w2, _ = generalized_modes(K, M, 2, sigma=-1.0)
>>> np.round(w2, 6)
array([2., 8.])
"""
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import eigsh, norm as sparse_norm

from .errors import ModelError
from .mass import MassMatrix
from .static import NewtonSolver


#: omega^2 [rad^2/s^2] below which a mode counts as a rigid-body (zero-frequency) mode:
#: (2 pi 1 mHz)^2
ZERO_FREQUENCY_FLOOR_W2 = (2 * np.pi * 1e-3) ** 2


@dataclass
class Modes:
    """Natural modes about an equilibrium, lowest first."""
    frequency: np.ndarray       # (k,) natural frequencies [Hz]; 0 for rigid-body modes (|omega^2| below round-off)
    omega2: np.ndarray          # (k,) eigenvalues omega^2 [rad^2/s^2] (may be slightly negative for rigid modes)
    translation: np.ndarray     # (k, nn, 3) the mode's nodal translations, mass-normalised (phi^T M phi = 1) [m kg^-1/2]
    director: np.ndarray        # (k, nn, 3) the mode's director changes T beta [kg^-1/2]
    vectors: np.ndarray         # (n_free, k) the eigenvectors in the free unknowns
    asymmetry: float            # ||K - K^T||_F / ||K||_F of the tangent (the skew part dropped)
    n_free: int                 # unknowns of the eigenproblem
    sigma: float                # shift [rad^2/s^2]

    def __len__(self):
        return int(self.frequency.size)


def tangent_and_mass(model, loads, constraints, state, lam=1.0):
    """The reduced tangent K and mass M (CSR, on the free unknowns) at ``state``
    (:class:`~tire_core.newton.State` with its nodal bases), and the
    :class:`~tire_core.assembly.DofMap` they are numbered by."""
    solver = NewtonSolver(model, loads, constraints)
    if solver.pre_rows.size:
        raise ModelError("modes about a state with prescribed displacements: fix those components instead")
    _, _, data, _, _, _ = solver.residual(state, lam, want_tangent=True)
    dofs = solver.dofs
    K = dofs.matrix(data)
    mdata = np.zeros(dofs.nnz)
    MassMatrix(model).add_tangent(1.0, state.T, state.T, dofs.pos, mdata)
    M = dofs.matrix(mdata)
    return K, M, dofs


def generalized_modes(K, M, k, sigma=0.0, tol=0.0):
    """The ``k`` eigenpairs of ``K x = w2 M x`` nearest ``sigma`` (ARPACK shift-invert),
    sorted by w2; K is symmetrised, ``(K + K^T)/2``.  Returns (w2 (k,), X (n, k))."""
    n = K.shape[0]
    if not 1 <= k < n:
        raise ModelError(f"modes wanted: {k!r}, must be between 1 and {n - 1} (the unknowns less one)")
    Ks = (0.5 * (K + K.T)).tocsc()
    Ms = (0.5 * (M + M.T)).tocsc()
    w2, X = eigsh(Ks, k=int(k), M=Ms, sigma=float(sigma), which="LM", tol=tol)
    order = np.argsort(w2)
    return w2[order], X[:, order]


def natural_modes(model, state, constraints, loads=None, n_modes=12, sigma=None, lam=1.0):
    """The lowest ``n_modes`` natural modes of ``model`` about the equilibrium ``state``.

    Parameters
    ----------
    model : ShellModel
    state : State
        The static equilibrium (its X, D and nodal bases T), e.g. an inflated tire.
    constraints : Constraints
        Fixed translations and clamped directors (no prescribed ones).
    loads : Loads, optional
        The loads of the equilibrium (their tangent enters K: a follower pressure's).
    n_modes : int
    sigma : float, optional
        Shift [rad^2/s^2]; default ``-(2 pi 0.1 Hz)^2``, just below zero, so that rigid-body
        modes (a free structure) are found and ``K - sigma M`` stays non-singular.
    lam : float
        Load factor of the loads (1: as given).

    Returns
    -------
    Modes
    """
    K, M, dofs = tangent_and_mass(model, loads, constraints, state, lam)
    if sigma is None:
        sigma = -(2 * np.pi * 0.1) ** 2
    nk = sparse_norm(K)
    asym = float(sparse_norm(K - K.T) / nk) if nk > 0 else 0.0
    w2, V = generalized_modes(K, M, int(n_modes), sigma)
    # a rigid-body mode's w2 is round-off (about 1e-6 rad^2/s^2 for a free steel strip,
    # against 1e5 for its first elastic mode): below 1 mHz, or 1e-10 of the largest w2
    floor = max(ZERO_FREQUENCY_FLOOR_W2, 1e-10 * float(np.max(np.abs(w2))))
    f = np.where(np.abs(w2) < floor, 0.0, np.sqrt(np.abs(w2)) / (2 * np.pi))
    nn = model.n_nodes
    full = np.zeros((V.shape[1], nn * 5))
    full[:, dofs.free_flat] = V.T
    full = full.reshape(-1, nn, 5)
    trans = full[:, :, :3].copy()
    director = np.einsum("ncj,knj->knc", state.T, full[:, :, 3:])
    return Modes(f, w2, trans, director, V, asym, dofs.n_free, float(sigma))
