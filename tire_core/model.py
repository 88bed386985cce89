"""A shell model built from any quad mesh: geometry, sections, directors.

>>> import numpy as np
>>> from tire_core import ShellModel, Section, Isotropic
>>> from tire_core.meshes import rectangle
>>> X, conn = rectangle(1.0, 0.1, 4, 1)
>>> m = ShellModel(X, conn, Section(0.01, Isotropic(2.1e11, 0.3)))
>>> m.n_nodes, m.n_elements
(10, 4)
"""
from dataclasses import dataclass

import numpy as np

from .coloring import RUN, greedy_colors
from .director import averaged_normals, nodal_bases
from .element import reference_data
from .errors import ModelError
from .laminate import Laminate
from .material import Orthotropic


@dataclass(frozen=True)
class Section:
    """Shell section: thickness, material, shear correction factor.

    Parameters
    ----------
    thickness : float
        Shell thickness h [m], > 0.  Membrane and shear stiffness scale with h, bending
        with h^3/12 (paper eq. 8).
    material : Orthotropic
        See :mod:`tire_core.material`.
    shear_factor : float
        Transverse shear correction factor [-].  The paper gives none; 5/6 is the
        Reissner value for a homogeneous section.
    """
    thickness: float
    material: Orthotropic
    shear_factor: float = 5.0 / 6.0

    def __post_init__(self):
        if not np.isfinite(self.thickness) or self.thickness <= 0.0:
            raise ModelError(f"section thickness = {self.thickness!r} must be finite and > 0 [m]")
        if not np.isfinite(self.shear_factor) or self.shear_factor <= 0.0:
            raise ModelError(f"shear_factor = {self.shear_factor!r} must be finite and > 0")
        if not isinstance(self.material, Orthotropic):
            raise ModelError(f"section material must be an Orthotropic or Isotropic(...), got {type(self.material).__name__}")


class ShellModel:
    """Mesh, sections and reference directors of a shell.

    Parameters
    ----------
    nodes : array_like, shape (nn, 3)
        Reference mid-surface node coordinates [m].
    elements : array_like of int, shape (ne, 4)
        Quad connectivity, counter-clockwise seen from the side the normal points to.
    sections : Section, Laminate or a sequence of them
        One section for all elements, or a list indexed by ``section_index``.  A
        :class:`~tire_core.laminate.Laminate` (layers through the thickness) gives its
        own membrane, coupling, bending and shear stiffness (A, B, D, H); its layer
        angles are measured from the element's N_1, that is, on top of ``fibre_angle``.
    section_index : array_like of int, shape (ne,), optional
        Section of each element (default 0).
    fibre_angle : float or array_like, shape (ne,)
        Angle aleph between the element's first edge direction G_1 and the material
        direction N_1 [rad] (paper eq. 25).
    directors : array_like, shape (nn, 3), optional
        Reference directors; default: averaged element normals.  Normalised here.
    """

    def __init__(self, nodes, elements, sections, section_index=None, fibre_angle=0.0, directors=None):
        X0 = np.array(nodes, dtype=float)
        conn = np.array(elements)
        if X0.ndim != 2 or X0.shape[1] != 3:
            raise ModelError(f"nodes must have shape (n, 3), got {X0.shape}")
        if not np.all(np.isfinite(X0)):
            bad = np.flatnonzero(~np.all(np.isfinite(X0), axis=1))
            raise ModelError(f"nodes {bad[:10].tolist()} have non-finite coordinates")
        if conn.ndim != 2 or conn.shape[1] != 4:
            raise ModelError(f"elements must have shape (ne, 4), got {conn.shape}")
        if not np.issubdtype(conn.dtype, np.integer):
            raise ModelError(f"elements must be integer node indices, got dtype {conn.dtype}")
        conn = conn.astype(np.int64)
        nn = X0.shape[0]
        if conn.min() < 0 or conn.max() >= nn:
            bad = np.flatnonzero((conn < 0).any(1) | (conn >= nn).any(1))
            raise ModelError(f"elements {bad[:10].tolist()} refer to nodes outside 0..{nn - 1}")
        for e in np.flatnonzero([len(set(r)) < 4 for r in conn[: min(len(conn), 10 ** 6)]])[:1]:
            raise ModelError(f"element {e} repeats a node: {conn[e].tolist()}")
        ne = conn.shape[0]
        if isinstance(sections, (Section, Laminate)):
            sections = [sections]
        sections = list(sections)
        if not sections or not all(isinstance(s, (Section, Laminate)) for s in sections):
            raise ModelError("sections must be a Section or Laminate, or a non-empty list of them")
        sidx = np.zeros(ne, np.int64) if section_index is None else np.asarray(section_index, np.int64)
        if sidx.shape != (ne,) or sidx.min() < 0 or sidx.max() >= len(sections):
            raise ModelError(f"section_index must have shape ({ne},) with values in 0..{len(sections) - 1}")
        angle = np.broadcast_to(np.asarray(fibre_angle, float), (ne,)).copy()
        if not np.all(np.isfinite(angle)):
            raise ModelError("fibre_angle must be finite")

        if directors is None:
            D0 = averaged_normals(X0, conn)
        else:
            D0 = np.array(directors, dtype=float)
            if D0.shape != X0.shape:
                raise ModelError(f"directors must have shape {X0.shape}, got {D0.shape}")
            nrm = np.linalg.norm(D0, axis=1)
            if np.any(nrm < 1e-12) or not np.all(np.isfinite(nrm)):
                raise ModelError("directors must be finite and non-zero")
            D0 = D0 / nrm[:, None]

        # element areas must be positive: the mesh orientation must be consistent
        P = X0[conn]
        a3 = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
        dn = np.einsum("ec,ec->e", a3, D0[conn].mean(axis=1))
        bad = np.flatnonzero(dn <= 0.0)
        if bad.size:
            raise ModelError(f"elements {bad[:10].tolist()} are degenerate or oriented against the directors "
                             "(number nodes counter-clockwise seen from the director side)")

        self.X0, self.D0, self.conn = X0, D0, conn
        self.sections, self.section_index, self.fibre_angle = sections, sidx, angle
        self.thickness = np.array([sections[i].thickness for i in sidx])
        Qs, Gss, abd = [], [], []
        for s in sections:
            if isinstance(s, Laminate):
                Qs.append(np.zeros((3, 3)))         # not used: reference_data takes its A, B, D, H
                Gss.append(np.zeros(2))
                abd.append(s.abd())
                continue
            Q, Gs = s.material.plane_stress()
            Qs.append(Q)
            Gss.append(s.shear_factor * Gs)
            abd.append(None)
        Q = np.array(Qs)[sidx]
        Gs = np.array(Gss)[sidx]
        self.density = np.array([sections[i].density if isinstance(sections[i], Laminate)
                                 else sections[i].material.density for i in sidx])
        self._laminate = self._laminate_data(abd, sidx)
        self.s0, self.Dw, self.dA = reference_data(X0, D0, conn, self.thickness, Q, Gs, angle, self._laminate)
        if np.any(self.dA <= 0.0):
            bad = np.flatnonzero((self.dA <= 0.0).any(1))
            raise ModelError(f"elements {bad[:10].tolist()} have a non-positive area at a Gauss point (distorted)")
        self.T0 = nodal_bases(D0)
        self._Q, self._Gs = Q, Gs
        self._colors = None

    @staticmethod
    def _laminate_data(abd, sidx):
        """(idx, A, B, D, H) of the elements with a Laminate section, or None if there are none."""
        lam = [k for k, v in enumerate(abd) if v is not None]
        if not lam:
            return None
        idx = np.flatnonzero(np.isin(sidx, lam))
        return (idx,) + tuple(np.array([abd[k][i] for k in sidx[idx]]) for i in range(4))

    @property
    def coupled(self):
        """True when some section couples membrane and bending (a laminate with B != 0)."""
        return self._laminate is not None and bool(np.any(self._laminate[2] != 0.0))

    def project_directors(self, nodes, normal):
        """Turn the reference directors of nodes into the plane with the given normal.

        Use it for the nodes on a symmetry plane: the averaged normals at the edge of a
        symmetric part lean out of the plane by half an element angle, and the director
        of a symmetric solution lies in it.  The reference strains are recomputed, so the
        projected state is stress free.  Returns self.
        """
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        idx = np.atleast_1d(np.asarray(nodes))
        D0 = self.D0.copy()
        d = D0[idx] - np.einsum("ij,j->i", D0[idx], n)[:, None] * n
        nrm = np.linalg.norm(d, axis=1)
        if np.any(nrm < 1e-8):
            raise ModelError(f"nodes {idx[nrm < 1e-8][:10].tolist()} have a director along the normal {normal!r}")
        D0[idx] = d / nrm[:, None]
        self.D0 = D0
        self.s0, self.Dw, self.dA = reference_data(self.X0, D0, self.conn, self.thickness, self._Q, self._Gs,
                                                   self.fibre_angle, self._laminate)
        self.T0 = nodal_bases(D0)
        return self

    @property
    def colors(self):
        """The colouring of the elements for the parallel assembly, (cptr, bptr, order)
        of :func:`tire_core.coloring.greedy_colors` in runs of
        :data:`tire_core.coloring.RUN`, computed at the first use."""
        if getattr(self, "_colors", None) is None:
            self._colors = greedy_colors(self.conn, RUN)
        return self._colors

    @property
    def n_nodes(self):
        return self.X0.shape[0]

    @property
    def n_elements(self):
        return self.conn.shape[0]

    @property
    def n_dof(self):
        """Unknowns in the reduced parametrisation: 3 translations + 2 director angles per node."""
        return 5 * self.n_nodes

    def area(self):
        """Reference mid-surface area [m^2]."""
        return float(self.dA.sum())

    def thickness_at_nodes(self):
        """Average thickness of the elements at each node [m]."""
        acc = np.zeros(self.n_nodes)
        cnt = np.zeros(self.n_nodes)
        for I in range(4):
            np.add.at(acc, self.conn[:, I], self.thickness)
            np.add.at(cnt, self.conn[:, I], 1.0)
        return acc / np.maximum(cnt, 1.0)
