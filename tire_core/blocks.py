"""Small kernels shared by the assembly of the shell, the mass and the contact.

The tangents are taken in 5 unknowns per node (DESIGN.md point 3): the position phi_I and
two rotations of the director about the nodal basis T_I (3, 2).  A nodal 6x6 block ``M``
of a matrix in (phi, d) reduces to ``P_I^T M P_J`` with ``P_I = diag(I3, T_I)`` (6x5),
the left basis for the equations (rows), the right one for the unknowns (columns).
:func:`add_block` does that reduction into an element matrix (20, 20), node-major
``[phi_1, beta_1, ..., phi_4, beta_4]``; :func:`scatter` adds the element matrix into the
sparse data.
"""
import numpy as np
from numba import njit


@njit(cache=True)
def add_block(Ke, I, J, TI, TJ, s, M):
    """``Ke[5I:5I+5, 5J:5J+5] += s P_I^T M P_J``.

    Parameters
    ----------
    Ke : (20, 20) element matrix, accumulated
    I, J : element nodes of the rows and of the columns (0-3)
    TI, TJ : (3, 2) nodal bases of the director of node I (rows) and node J (columns)
    s : float, factor
    M : (6, 6) the block in (phi, d) of the rows' and the columns' node
    """
    r0 = 5 * I
    c0 = 5 * J
    for r in range(3):
        for c in range(3):
            Ke[r0 + r, c0 + c] += s * M[r, c]
    for i in range(2):
        for c in range(3):
            Ke[r0 + 3 + i, c0 + c] += s * (TI[0, i] * M[3, c] + TI[1, i] * M[4, c] + TI[2, i] * M[5, c])
    for j in range(2):
        t0, t1, t2 = TJ[0, j], TJ[1, j], TJ[2, j]
        for r in range(3):
            Ke[r0 + r, c0 + 3 + j] += s * (M[r, 3] * t0 + M[r, 4] * t1 + M[r, 5] * t2)
        m0 = M[3, 3] * t0 + M[3, 4] * t1 + M[3, 5] * t2
        m1 = M[4, 3] * t0 + M[4, 4] * t1 + M[4, 5] * t2
        m2 = M[5, 3] * t0 + M[5, 4] * t1 + M[5, 5] * t2
        for i in range(2):
            Ke[r0 + 3 + i, c0 + 3 + j] += s * (TI[0, i] * m0 + TI[1, i] * m1 + TI[2, i] * m2)


@njit(cache=True)
def scatter(Ke, pe, data):
    """Add the element matrix Ke (20, 20) into the sparse data at the positions pe
    (20, 20) int64 (-1: dropped, a constrained unknown)."""
    for i in range(20):
        for j in range(20):
            p = pe[i, j]
            if p >= 0:
                data[p] += Ke[i, j]


@njit(cache=True)
def clear(A):
    """Zero a 2-d scratch array in place (a loop: no array expression to compile)."""
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            A[i, j] = 0.0


@njit(cache=True)
def solve3(A, b, x):
    """Solve the 3x3 system A x = b (Gaussian elimination with partial pivoting, as
    LAPACK's gesv; A and b are left unchanged).  A hand-written solve: numba's
    ``np.linalg.solve`` costs seconds of compilation for a 3x3 system."""
    M = np.empty((3, 4))
    for i in range(3):
        for j in range(3):
            M[i, j] = A[i, j]
        M[i, 3] = b[i]
    for k in range(3):
        p = k
        for i in range(k + 1, 3):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if M[p, k] == 0.0:
            raise ValueError("solve3: singular matrix")
        if p != k:
            for j in range(4):
                M[k, j], M[p, j] = M[p, j], M[k, j]
        for i in range(k + 1, 3):
            f = M[i, k] / M[k, k]
            for j in range(k, 4):
                M[i, j] -= f * M[k, j]
    for i in range(2, -1, -1):
        acc = M[i, 3]
        for j in range(i + 1, 3):
            acc -= M[i, j] * x[j]
        x[i] = acc / M[i, i]
