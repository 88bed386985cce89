"""Colouring of the elements for the parallel assembly, and the kernels' thread count.

The assembly kernels (:func:`tire_core.element.shell_assemble`, ``shell_force``,
:func:`tire_core.contact.assemble_contact`, the mass tangent) add each element's force
into the rows of its four nodes and its tangent into the sparse entries between them.
Two elements that share no node touch disjoint rows and entries, so the elements of one
*colour* (a set in which no two share a node) can be evaluated at once, on any number of
threads, with no race and no lock.  The kernels go through the colours one after the
other and split each colour among the threads.  Every row and entry then receives its
elements' contributions in the same order whatever the thread count: the force and the
tangent are the same bit for bit on 1 thread and on 2 (the FMU's state rollback relies
on a step being repeatable).  Scalar sums (the strain energy, the force's round-off
size, the contact statistics) are kept per element and added up serially in element
order after the parallel loop, for the same reason.

The colouring is greedy, and of *runs* of consecutive elements rather than of single
elements: the lowest colour that no run sharing a node with it has taken.  A run is
evaluated by one thread, in element order.  With single elements (``block=1``) a
structured quad mesh gets 4 colours, each element's neighbours are in the other three,
and a thread reads each node's data once per colour: the serial kernels ran 10 %
(force) and 15 % (force and tangent) slower than in plain element order.  Runs of
:data:`RUN` elements keep the neighbours along a mesh row together and cost nothing
(bench/bench_assembly.py).  The shell's and the mass's colouring is computed once per
model (:attr:`tire_core.model.ShellModel.colors`); the contact colours its elements
singly (:class:`tire_core.contact.Contact`), since its work lies in the few elements in
contact, which the threads must share.

Threads: ``SHELLTIRE_THREADS`` (read once, at the first kernel call), or
:func:`set_threads`; default 1, and one thread runs the kernels without starting a
parallel region or a thread.  The count is capped at numba's ``NUMBA_NUM_THREADS``
(default: the cores).  More than one sets ``OMP_WAIT_POLICY=PASSIVE`` unless it is set
(see :func:`_cap`).  See the README's performance notes for when 2 pay.
"""
import os

import numpy as np

THREADS_ENV = "SHELLTIRE_THREADS"
#: elements per run of the shell's and the mass's colouring (see the module's text)
RUN = 16
DEFAULT_THREADS = 1

_threads = []       # [n] once read or set


def greedy_colors(conn, block=1):
    """Greedy colouring of runs of ``block`` consecutive elements (ne, k) so that no two
    runs of one colour share a node (block = 1: of the elements themselves).

    Returns
    -------
    (cptr, bptr, order) : int64 arrays (ncolors + 1,), (nblocks + 1,) and (ne,): the
        runs of colour c are ``cptr[c]`` to ``cptr[c + 1] - 1``, run b holds the
        elements ``order[bptr[b]:bptr[b + 1]]`` (in increasing element number), and the
        runs of a colour follow one another in ``order``
    """
    conn = np.asarray(conn, np.int64)
    ne = conn.shape[0]
    block = max(1, int(block))
    nb = -(-ne // block)
    color = np.empty(nb, np.int64)
    if ne:
        used = [0] * (int(conn.max()) + 1)      # per node: bit mask of the colours at it
        for b in range(nb):
            nodes = set(conn[b * block:(b + 1) * block].ravel().tolist())
            taken = 0
            for n in nodes:
                taken |= used[n]
            c = (~taken & (taken + 1)).bit_length() - 1     # lowest colour not taken
            color[b] = c
            bit = 1 << c
            for n in nodes:
                used[n] |= bit
    runs = np.argsort(color, kind="stable")
    sizes = np.minimum(block, ne - runs * block)
    order = np.concatenate([np.arange(b * block, b * block + m) for b, m in zip(runs, sizes)]) if ne \
        else np.zeros(0, np.int64)
    bptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    cptr = np.zeros((color.max() + 2) if ne else 1, np.int64)
    np.add.at(cptr, color + 1, 1)
    return np.cumsum(cptr), bptr, order.astype(np.int64)


def check_colors(conn, colors):
    """True if ``colors`` (cptr, bptr, order) covers every element of conn once and no
    two runs of one colour share a node."""
    cptr, bptr, order = colors
    conn = np.asarray(conn)
    if cptr[0] != 0 or cptr[-1] != bptr.size - 1 or bptr[0] != 0 or bptr[-1] != conn.shape[0]:
        return False
    if np.any(np.diff(cptr) < 0) or np.any(np.diff(bptr) < 1):
        return False
    if not np.array_equal(np.sort(order), np.arange(conn.shape[0])):
        return False
    for c in range(cptr.size - 1):
        nodes = np.concatenate([np.unique(conn[order[bptr[r]:bptr[r + 1]]]) for r in range(cptr[c], cptr[c + 1])]
                               or [np.zeros(0, np.int64)])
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
    # numba's OpenMP layer (GNU libgomp) reads this when numba first loads it, at the
    # first parallel kernel: its threads then sleep between parallel loops instead of
    # spinning.  Spinning, a thread held up by another process stalls the whole loop: on
    # this 2-core machine with other jobs running, the cleat run was 4x slower on 2
    # threads than on 1, and about as fast as on 1 with the passive policy.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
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
