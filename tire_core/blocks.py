"""Small kernels shared by the assembly of the shell, the mass and the contact.

The tangents are taken in 5 unknowns per node (DESIGN.md point 3): the position phi_I and
two rotations of the director about the nodal basis T_I (3, 2).  A nodal 6x6 block ``M``
of a matrix in (phi, d) reduces to ``P_I^T M P_J`` with ``P_I = diag(I3, T_I)`` (6x5),
the left basis for the equations (rows), the right one for the unknowns (columns).
:func:`add_block` (a full 3x3-block matrix, the contact's) and :func:`add_iso_block`
(blocks of scalars times I3: the shell's geometric stiffness, the mass) add that
reduction into the sparse data through the element's positions (20, 20), node-major
``[phi_1, beta_1, ..., phi_4, beta_4]``, or into a dense element matrix through
:data:`LOCAL_POS`; :func:`scatter` adds a dense element matrix into the sparse data.

The kernels in the loops over elements and points are inlined where they are called
(``inline='always'``): a call that numba leaves to LLVM keeps the caller from holding the
arrays' data pointers and strides in registers, and costs 10-20 % of a contact or
tangent evaluation.
"""
import numpy as np
from numba import njit


@njit(cache=True, inline='always')
def add_block(data, pe, I, J, TL, nI, TR, nJ, s, M):
    """Add ``s P_I^T M P_J`` into the sparse data: a full 3x3-block nodal matrix.

    Parameters
    ----------
    data : (nnz,) accumulated;  pe : (20, 20) int64 the element's positions in data
        (-1: dropped)
    I, J : element nodes of the rows and of the columns (0-3)
    TL, nI, TR, nJ : nodal bases (nn, 3, 2) of the rows and of the columns, and the
        global node numbers of I and J
    s : float, factor
    M : (6, 6) the block in (phi, d) of the rows' and the columns' node
    """
    r0 = 5 * I
    c0 = 5 * J
    for r in range(3):
        for c in range(3):
            _add(data, pe[r0 + r, c0 + c], s * M[r, c])
    for i in range(2):
        for c in range(3):
            _add(data, pe[r0 + 3 + i, c0 + c],
                 s * (TL[nI, 0, i] * M[3, c] + TL[nI, 1, i] * M[4, c] + TL[nI, 2, i] * M[5, c]))
    for j in range(2):
        t0, t1, t2 = TR[nJ, 0, j], TR[nJ, 1, j], TR[nJ, 2, j]
        for r in range(3):
            _add(data, pe[r0 + r, c0 + 3 + j], s * (M[r, 3] * t0 + M[r, 4] * t1 + M[r, 5] * t2))
        m0 = M[3, 3] * t0 + M[3, 4] * t1 + M[3, 5] * t2
        m1 = M[4, 3] * t0 + M[4, 4] * t1 + M[4, 5] * t2
        m2 = M[5, 3] * t0 + M[5, 4] * t1 + M[5, 5] * t2
        for i in range(2):
            _add(data, pe[r0 + 3 + i, c0 + 3 + j], s * (TL[nI, 0, i] * m0 + TL[nI, 1, i] * m1 + TL[nI, 2, i] * m2))


@njit(cache=True, inline='always')
def add_iso_block(data, pe, I, J, TL, nI, TR, nJ, g):
    """Add ``P_I^T M P_J`` into the sparse data for a block of scalars times I3,
    ``M = [[g_pp I3, g_pd I3], [g_dp I3, g_dd I3]]`` with g = (g_pp, g_pd, g_dp, g_dd);
    the other arguments as for :func:`add_block`.  (The shell's geometric stiffness and
    the mass have blocks of this form: a third of the work of the full block.)"""
    gpp, gpd, gdp, gdd = g
    r0 = 5 * I
    c0 = 5 * J
    for c in range(3):
        _add(data, pe[r0 + c, c0 + c], gpp)
    if gpd != 0.0 or gdp != 0.0:        # (zero for the mass)
        for c in range(3):
            for j in range(2):
                _add(data, pe[r0 + c, c0 + 3 + j], gpd * TR[nJ, c, j])
                _add(data, pe[r0 + 3 + j, c0 + c], gdp * TL[nI, c, j])
    for i in range(2):
        for j in range(2):
            tt = TL[nI, 0, i] * TR[nJ, 0, j] + TL[nI, 1, i] * TR[nJ, 1, j] + TL[nI, 2, i] * TR[nJ, 2, j]
            _add(data, pe[r0 + 3 + i, c0 + 3 + j], gdd * tt)


@njit(cache=True, inline='always')
def _add(data, p, v):
    """data[p] += v unless p < 0 (a dropped entry)."""
    if p >= 0:
        data[p] += v


#: positions of a dense (20, 20) element matrix in itself, flattened: lets the block
#: kernels add into an element matrix ``Ke.reshape(400)`` as into sparse data
LOCAL_POS = np.arange(400).reshape(20, 20)


@njit(cache=True, inline='always')
def scatter(Ke, pe, data):
    """Add the element matrix Ke (20, 20) into the sparse data at the positions pe
    (20, 20) int64 (-1: dropped, a constrained unknown)."""
    for i in range(20):
        for j in range(20):
            p = pe[i, j]
            if p >= 0:
                data[p] += Ke[i, j]


@njit(cache=True, inline='always')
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
