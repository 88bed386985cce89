"""Colouring of the elements for the parallel assembly, and the kernels' thread count.

The assembly kernels (:func:`tire_core.element.shell_assemble`, ``shell_force``,
:func:`tire_core.contact.assemble_contact`, the mass tangent) add each element's force
into the rows of its four nodes and its tangent into the sparse entries between them.
Two elements that share no node touch disjoint rows and entries, so the elements of one
*colour* (a set in which no two share a node) can be evaluated at once, on any number of
threads, with no race and no lock.  The kernels go through the colours one after the
other and split each colour among the threads.  Every row and entry then receives its
elements' contributions in the colour order, whatever the thread count: the force and
the tangent are the same bit for bit on 1 thread and on 2 (the FMU's state rollback
relies on a step being repeatable).  Scalar sums (the strain energy, the force's
round-off size, the contact statistics) are kept per element and added up serially in
element order after the parallel loop, for the same reason.

The colouring is greedy, element by element: the lowest colour that none of the
elements sharing a node with it has taken.  A structured quad mesh gets 4 colours (5 or
6 where a ring closes on an odd count), about a quarter of the elements each.  It is
computed once per model (:attr:`tire_core.model.ShellModel.colors`) and per contact.

Threads: ``SHELLTIRE_THREADS`` (read once, at the first kernel call), or
:func:`set_threads`; default 1.  One thread runs the kernels without starting a parallel
region.  The count is capped at numba's ``NUMBA_NUM_THREADS`` (default: the cores).
"""
import os

import numpy as np

THREADS_ENV = "SHELLTIRE_THREADS"
DEFAULT_THREADS = 1

_threads = []       # [n] once read or set


def greedy_colors(conn):
    """Greedy colouring of the elements (ne, k) so that no two of one colour share a node.

    Returns
    -------
    (ptr, order) : int64 arrays (ncolors + 1,) and (ne,): the elements of colour c are
        ``order[ptr[c]:ptr[c + 1]]``, in increasing element number
    """
    conn = np.asarray(conn, np.int64)
    ne = conn.shape[0]
    color = np.empty(ne, np.int64)
    if ne:
        used = [0] * (int(conn.max()) + 1)      # per node: bit mask of the colours at it
        for e, nodes in enumerate(conn.tolist()):
            taken = 0
            for n in nodes:
                taken |= used[n]
            c = (~taken & (taken + 1)).bit_length() - 1     # lowest colour not taken
            color[e] = c
            bit = 1 << c
            for n in nodes:
                used[n] |= bit
    order = np.argsort(color, kind="stable").astype(np.int64)
    ptr = np.zeros((color.max() + 2) if ne else 1, np.int64)
    np.add.at(ptr, color + 1, 1)
    return np.cumsum(ptr), order


def check_colors(conn, colors):
    """True if ``colors`` (ptr, order) covers every element of conn once and no two
    elements of a colour share a node."""
    ptr, order = colors
    conn = np.asarray(conn)
    if ptr[0] != 0 or ptr[-1] != conn.shape[0] or np.any(np.diff(ptr) < 0):
        return False
    if not np.array_equal(np.sort(order), np.arange(conn.shape[0])):
        return False
    for c in range(ptr.size - 1):
        nodes = conn[order[ptr[c]:ptr[c + 1]]].ravel()
        if np.unique(nodes).size != nodes.size:
            return False
    return True


def _parse(text):
    try:
        n = int(text)
    except (TypeError, ValueError):
        n = 0
    if n < 1:
        from .errors import ModelError
        raise ModelError(f"{THREADS_ENV}={text!r} must be a whole number >= 1")
    return n


def _cap(n):
    if n == 1:
        return 1
    from numba import config
    return max(1, min(int(n), int(config.NUMBA_NUM_THREADS)))


def threads():
    """The number of threads of the assembly kernels (see the module's text)."""
    if not _threads:
        text = os.environ.get(THREADS_ENV)
        _threads.append(_cap(DEFAULT_THREADS if text in (None, "") else _parse(text)))
    return _threads[0]


def set_threads(n):
    """Set the assembly kernels' thread count for this process (capped at numba's
    ``NUMBA_NUM_THREADS``); returns the count in force before."""
    old = threads()
    _threads[0] = _cap(_parse(n))
    return old
