"""Boundary conditions on any node: fixed or prescribed translations, clamped directors,
directors held in a symmetry plane.

>>> import numpy as np
>>> from tire_core.constraints import Constraints
>>> c = Constraints(4)
>>> c.fix([0, 1], "xyz").clamp_director([0, 1]).prescribe(3, "z", -0.01)
Constraints(4 nodes: 6 fixed, 1 prescribed, 2 clamped, 0 in symmetry planes)
"""
import numpy as np

from .errors import ModelError

_COMP = {"x": 0, "y": 1, "z": 2}


def _components(comps):
    if isinstance(comps, (int, np.integer)):
        comps = [int(comps)]
    out = []
    for c in comps:
        if isinstance(c, str) and c in _COMP:
            out.append(_COMP[c])
        elif isinstance(c, (int, np.integer)) and 0 <= c < 3:
            out.append(int(c))
        else:
            raise ModelError(f"translation component {c!r} is not one of 'x', 'y', 'z' or 0, 1, 2")
    return out


class Constraints:
    """Constraints of a model with ``n_nodes`` nodes.

    The methods return ``self`` so they chain.
    """

    def __init__(self, n_nodes):
        self.n_nodes = int(n_nodes)
        self.fixed = np.zeros((self.n_nodes, 3), bool)        # translation held at its start value
        self.prescribed = {}                                  # (node, comp) -> displacement at load factor 1
        self.clamped = np.zeros(self.n_nodes, bool)           # director held
        self.sym_normal = np.zeros((self.n_nodes, 3))         # director kept orthogonal to this normal
        self.sym_normal2 = np.zeros((self.n_nodes, 3))        # ... and to this one, on a second plane

    def _nodes(self, nodes):
        idx = np.atleast_1d(np.asarray(nodes))
        if idx.dtype == bool:
            if idx.shape != (self.n_nodes,):
                raise ModelError(f"a boolean node mask must have shape ({self.n_nodes},), got {idx.shape}")
            idx = np.flatnonzero(idx)
        if not np.issubdtype(idx.dtype, np.integer):
            raise ModelError(f"node indices must be integers, got dtype {idx.dtype}")
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_nodes):
            raise ModelError(f"node indices {idx[(idx < 0) | (idx >= self.n_nodes)][:10].tolist()} "
                             f"are outside 0..{self.n_nodes - 1}")
        return idx

    def fix(self, nodes, comps="xyz"):
        """Hold translation components (``'x'``, ``'y'``, ``'z'``) of nodes at their current value."""
        idx = self._nodes(nodes)
        for c in _components(comps):
            self.fixed[idx, c] = True
        return self

    def prescribe(self, node, comp, displacement):
        """Displacement control: the component moves by ``lambda * displacement`` [m] from
        where the solve starts.

        Its reaction is reported in the static result.
        """
        idx = self._nodes(node)
        if not np.isfinite(displacement):
            raise ModelError(f"prescribed displacement {displacement!r} must be finite")
        for c in _components(comp):
            for n in idx:
                self.prescribed[(int(n), c)] = float(displacement)
        return self

    def clamp_director(self, nodes):
        """Hold the director of nodes at its current value (a clamped edge)."""
        self.clamped[self._nodes(nodes)] = True
        return self

    def symmetry(self, nodes, normal):
        """Symmetry plane with the given normal: the director stays in the plane.

        The translation along the normal is fixed too; the normal must be a coordinate
        axis for that.  A node on two symmetry planes (an edge of the symmetric part) has
        its director on their intersection line, so both director unknowns are held.
        The reference directors of these nodes must lie in the plane (see
        :meth:`tire_core.model.ShellModel.project_directors`).
        """
        n = np.asarray(normal, float)
        if n.shape != (3,) or not np.isfinite(n).all() or np.linalg.norm(n) == 0:
            raise ModelError(f"symmetry normal {normal!r} must be a non-zero 3-vector")
        n = n / np.linalg.norm(n)
        ax = np.flatnonzero(np.isclose(np.abs(n), 1.0))
        if ax.size != 1:
            raise ModelError(f"symmetry normal {normal!r} must be a coordinate axis (translations are global)")
        idx = self._nodes(nodes)
        has = np.linalg.norm(self.sym_normal[idx], axis=1) > 0
        same = np.abs(np.einsum("ij,j->i", self.sym_normal[idx], n)) > 1 - 1e-12
        second = idx[has & ~same]
        self.sym_normal2[second] = n
        self.sym_normal[idx[~has]] = n
        self.fixed[idx, ax[0]] = True
        return self

    def symmetry_nodes(self):
        """Nodes with a symmetry condition, and their (first) plane normals."""
        sym = np.flatnonzero(np.linalg.norm(self.sym_normal, axis=1) > 0)
        return sym, self.sym_normal[sym]

    def free_mask(self):
        """(nn, 5) bool: unknowns that the solver solves for."""
        free = np.ones((self.n_nodes, 5), bool)
        free[:, :3] = ~self.fixed
        for (n, c) in self.prescribed:
            free[n, c] = False
        free[self.clamped, 3:] = False
        sym = np.linalg.norm(self.sym_normal, axis=1) > 0
        free[sym & ~self.clamped, 3] = False    # t1 = plane normal; beta_1 held
        two = np.linalg.norm(self.sym_normal2, axis=1) > 0
        free[two, 3:] = False                   # on the intersection of two planes
        return free

    def apply_to_directors(self, D, T):
        """Project symmetry-plane directors into their plane(s) and align t1 with the normal."""
        D, T = D.copy(), T.copy()
        sym = np.flatnonzero(np.linalg.norm(self.sym_normal, axis=1) > 0)
        if sym.size:
            n = self.sym_normal[sym]
            d = D[sym] - np.einsum("ij,ij->i", D[sym], n)[:, None] * n
            n2 = self.sym_normal2[sym]
            two = np.linalg.norm(n2, axis=1) > 0
            if two.any():
                line = np.cross(n[two], n2[two])
                line /= np.linalg.norm(line, axis=1, keepdims=True)
                d[two] = np.sign(np.einsum("ij,ij->i", line, D[sym[two]]))[:, None] * line
            nrm = np.linalg.norm(d, axis=1)
            if np.any(nrm < 1e-8):
                bad = sym[nrm < 1e-8]
                raise ModelError(f"nodes {bad[:10].tolist()} have a director along their symmetry normal")
            d /= nrm[:, None]
            D[sym] = d
            T[sym, :, 0] = n
            T[sym, :, 1] = np.cross(d, n)
        return D, T

    def __repr__(self):
        sym = int((np.linalg.norm(self.sym_normal, axis=1) > 0).sum())
        return (f"Constraints({self.n_nodes} nodes: {int(self.fixed.sum())} fixed, {len(self.prescribed)} prescribed, "
                f"{int(self.clamped.sum())} clamped, {sym} in symmetry planes)")
