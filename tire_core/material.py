"""Linear elastic materials for the shell, paper eq. (4)-(6) and (23)-(26).

A material gives the plane-stress stiffness of the shell layer in its own orthonormal
frame (N_1, N_2, N_3 = normal).  :func:`convected_stiffness` turns it into the
components in the convected basis of an element, which is what the kernels use.

Conventions
-----------
* Poisson's ratios: ``nu_ij = -eps_j / eps_i`` under uniaxial stress along N_i, so
  that ``nu_ij / E_i = nu_ji / E_j``.  The paper's Table 1 gives nu_12, nu_13, nu_23.
* Voigt order in the plane: ``[11, 22, 12]`` with engineering shear strain ``2 eps_12``.
* Units: moduli in Pa.
"""
from dataclasses import dataclass

import numpy as np

from .errors import MaterialError


@dataclass(frozen=True)
class Orthotropic:
    """Orthotropic material with N_3 normal to the shell (paper section 4.3).

    Parameters
    ----------
    E1, E2, E3 : float
        Young's moduli along N_1, N_2, N_3 [Pa].
    nu12, nu13, nu23 : float
        Poisson's ratios (major, see module docstring) [-].
    G12, G13, G23 : float
        Shear moduli [Pa].
    density : float
        Mass density [kg/m^3]; used by dynamics.
    """
    E1: float
    E2: float
    E3: float
    nu12: float
    nu13: float
    nu23: float
    G12: float
    G13: float
    G23: float
    density: float = 0.0

    def __post_init__(self):
        for name in ("E1", "E2", "E3", "G12", "G13", "G23"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise MaterialError(f"{name} = {v!r} is not physical: moduli must be finite and > 0 [Pa]")
        for name in ("nu12", "nu13", "nu23", "density"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise MaterialError(f"{name} = {v!r} must be finite")
        if self.density < 0.0:
            raise MaterialError(f"density = {self.density!r} must be >= 0 [kg/m^3]")
        S = self.compliance()
        eig = np.linalg.eigvalsh(S)
        if eig.min() <= 0.0:
            raise MaterialError(
                "the compliance matrix (paper eq. 23) is not positive definite "
                f"(smallest eigenvalue {eig.min():.3e}) for E=({self.E1:g}, {self.E2:g}, {self.E3:g}), "
                f"nu12={self.nu12:g}, nu13={self.nu13:g}, nu23={self.nu23:g}: "
                "valid ratios need 1 - nu12 nu21 - nu23 nu32 - nu13 nu31 - 2 nu21 nu32 nu13 > 0 "
                "and nu_ij^2 < E_i/E_j")

    def compliance(self):
        """3D compliance in Voigt notation [11, 22, 33, 23, 13, 12] (engineering shear), eq. (23)."""
        E1, E2, E3 = self.E1, self.E2, self.E3
        S = np.zeros((6, 6))
        S[0, 0], S[1, 1], S[2, 2] = 1 / E1, 1 / E2, 1 / E3
        S[0, 1] = S[1, 0] = -self.nu12 / E1
        S[0, 2] = S[2, 0] = -self.nu13 / E1
        S[1, 2] = S[2, 1] = -self.nu23 / E2
        S[3, 3], S[4, 4], S[5, 5] = 1 / self.G23, 1 / self.G13, 1 / self.G12
        return S

    def stiffness3d(self):
        """3D stiffness, the inverse of :meth:`compliance`, symmetrised: LAPACK's inverse
        of the symmetric compliance is symmetric only to round-off, and which way the last
        bit falls depends on the CPU (on an AMD EPYC C12 and C21 of the rubber differed by
        one ulp, so that a single centred layer no longer gave A = Q h bit for bit)."""
        C = np.linalg.inv(self.compliance())
        return 0.5 * (C + C.T)

    def plane_stress(self):
        """In-plane stiffness after the condensation S^33 = 0, eq. (6).

        Returns
        -------
        Q : ndarray, shape (3, 3)
            Voigt ``[11, 22, 12]`` with engineering shear [Pa].
        Gs : ndarray, shape (2,)
            Transverse shear moduli ``(G13, G23)`` from the second part of (6) [Pa].
        """
        C = self.stiffness3d()
        ip = [0, 1, 5]
        Q = C[np.ix_(ip, ip)] - np.outer(C[ip, 2], C[2, ip]) / C[2, 2]
        Gs = np.array([C[4, 4], C[3, 3]])
        return Q, Gs


def Isotropic(E, nu, density=0.0):
    """Isotropic material (Lame form of the paper's section 2), as an :class:`Orthotropic`.

    Parameters
    ----------
    E : float
        Young's modulus [Pa], > 0.
    nu : float
        Poisson's ratio, -1 < nu < 0.5.
    """
    if not np.isfinite(nu) or not -1.0 < nu < 0.5:
        raise MaterialError(f"nu = {nu!r} is not physical: an isotropic Poisson's ratio must lie in (-1, 0.5)")
    if not np.isfinite(E) or E <= 0.0:
        raise MaterialError(f"E = {E!r} is not physical: Young's modulus must be finite and > 0 [Pa]")
    G = E / (2.0 * (1.0 + nu))
    return Orthotropic(E, E, E, nu, nu, nu, G, G, G, density)


def fibre_frame(A1, A2, angle):
    """Material frame in the tangent plane, eq. (25), and the matrix B of eq. (24).

    Parameters
    ----------
    A1, A2 : ndarray, shape (..., 3)
        Reference tangent vectors G_1, G_2 at the point.
    angle : ndarray, shape (...)
        Fibre angle aleph between G_1 and N_1 [rad].

    Returns
    -------
    B : ndarray, shape (..., 2, 2)
        ``B[..., a, alpha] = N_a . G^alpha``.
    """
    A11 = np.einsum("...i,...i->...", A1, A1)
    A12 = np.einsum("...i,...i->...", A1, A2)
    A22 = np.einsum("...i,...i->...", A2, A2)
    det = A11 * A22 - A12 ** 2
    # contravariant metric and basis G^alpha = A^{alpha beta} G_beta
    Ai11, Ai12, Ai22 = A22 / det, -A12 / det, A11 / det
    G1c = Ai11[..., None] * A1 + Ai12[..., None] * A2
    G2c = Ai12[..., None] * A1 + Ai22[..., None] * A2
    e1 = A1 / np.sqrt(A11)[..., None]
    e2 = G2c / np.sqrt(Ai22)[..., None]
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    N1 = c * e1 + s * e2
    N2 = -s * e1 + c * e2
    B = np.empty(A1.shape[:-1] + (2, 2))
    for a, Na in enumerate((N1, N2)):
        for al, Gc in enumerate((G1c, G2c)):
            B[..., a, al] = np.einsum("...i,...i->...", Na, Gc)
    return B


def convected_stiffness(Q, Gs, B):
    """Material matrices in the convected basis.

    Local strains follow from convected ones by ``eps_ab = B_a^alpha B_b^beta E_alpha beta``
    (shear ``g_a = B_a^alpha g_alpha``), so ``D = T^T Q T``.

    Parameters
    ----------
    Q : ndarray, shape (..., 3, 3)
    Gs : ndarray, shape (..., 2)
        Transverse shear stiffness per direction (already times the correction factor).
    B : ndarray, shape (..., 2, 2)

    Returns
    -------
    Dm : ndarray, shape (..., 3, 3)
        In-plane stiffness for convected Voigt strains ``[E11, E22, 2E12]``.
    Ds : ndarray, shape (..., 2, 2)
        Transverse shear stiffness for ``[g_1, g_2]``.
    """
    T = _strain_map(B)
    Dm = np.einsum("...ki,...kl,...lj->...ij", T, Q, T)
    Ds = np.einsum("...a,...ai,...aj->...ij", Gs, B, B)
    return Dm, Ds


def _strain_map(B):
    """T (..., 3, 3) with local Voigt strains ``[e11, e22, 2 e12] = T [E11, E22, 2 E12]``."""
    b11, b12 = B[..., 0, 0], B[..., 0, 1]
    b21, b22 = B[..., 1, 0], B[..., 1, 1]
    T = np.empty(B.shape[:-2] + (3, 3))
    T[..., 0, :] = np.stack([b11 ** 2, b12 ** 2, b11 * b12], -1)
    T[..., 1, :] = np.stack([b21 ** 2, b22 ** 2, b21 * b22], -1)
    T[..., 2, :] = np.stack([2 * b11 * b21, 2 * b12 * b22, b11 * b22 + b12 * b21], -1)
    return T


def convected_section(A, Bc, D, H, B):
    """A laminate's section matrices in the convected basis (see :mod:`tire_core.laminate`).

    The map ``Q -> T^T Q T`` of :func:`convected_stiffness` is linear in Q, and the
    membrane and bending strains transform alike (both are Voigt ``[11, 22, 2 12]`` of
    symmetric surface tensors), so A, B and D each go through it; the shear stiffness, a
    full 2 x 2 for plies at an angle, goes to ``B^T H B``.

    Parameters
    ----------
    A, Bc, D : ndarray, shape (..., 3, 3)
        Membrane, coupling and bending stiffness in the material frame (N_1, N_2).
    H : ndarray, shape (..., 2, 2)
        Transverse shear stiffness in the material frame (correction factor included).
    B : ndarray, shape (..., 2, 2)
        The matrix of :func:`fibre_frame`.

    Returns
    -------
    Ac, Bcc, Dc : ndarray, shape (..., 3, 3);  Hc : ndarray, shape (..., 2, 2)
    """
    T = _strain_map(B)
    conv = lambda M: np.einsum("...ki,...kl,...lj->...ij", T, M, T)     # noqa: E731
    Hc = np.einsum("...ai,...ab,...bj->...ij", B, H, B)
    return conv(A), conv(Bc), conv(D), Hc
