"""Cord-rubber plies and laminated shell sections (classical lamination theory).

A tire is a cord-rubber laminate: steel belt plies at about +-22 deg, a polyester
carcass ply at 90 deg (meridional), rubber.  This module turns such a construction
into the section stiffness of the shell: the membrane, coupling and bending matrices
A, B, D of classical lamination theory and a transverse shear stiffness H.

Frame and conventions
---------------------
* The laminate frame is the element's material frame (N_1, N_2) of
  :func:`tire_core.material.fibre_frame` (in a tire: N_1 circumferential, N_2 lateral
  for a region fibre angle 0).  A ply's angle theta is the angle from N_1 to its cords,
  positive towards N_2 (the sense of the fibre angle aleph of eq. 25).
* Strains are Voigt ``[e11, e22, 2 e12]`` with engineering shear, the vector the element
  uses (membrane ``[E11, E22, 2 E12]``, bending ``[k11, k22, 2 k12]``,
  :mod:`tire_core.material`).  At the distance z along the director from the reference
  surface the in-plane strain is ``e(z) = E + z k`` (the Green strain of
  ``phi + z d`` to first order in z), so z > 0 is the director side (in a tire: the
  outside, the tread).
* A layer's stiffness in the laminate frame is ``Qbar = T^T Q T`` with T the strain
  transformation (engineering shear) from the laminate frame to the ply's axes::

        T = [[ c^2,    s^2,    c s      ],
             [ s^2,    c^2,   -c s      ],
             [-2 c s,  2 c s,  c^2 - s^2]],   c = cos(theta), s = sin(theta)

  the same as the textbook ``Qbar = T_s^-1 Q T_s^-T`` with the stress transformation
  T_s (Jones, Mechanics of Composite Materials, 2nd ed. 1999, eq. 2.84-2.85; Reddy,
  Mechanics of Laminated Composite Plates and Shells, 2nd ed. 2004, eq. 2.3.17), e.g.
  ``Qbar11 = Q11 c^4 + 2 (Q12 + 2 Q66) s^2 c^2 + Q22 s^4``.
* Through the thickness (layer k from z_k - t_k/2 to z_k + t_k/2, Reddy 2004 eq. 3.3.17):

        A = sum_k Qbar_k t_k
        B = sum_k Qbar_k t_k z_k                    (= 1/2 sum Qbar (z_top^2 - z_bot^2))
        D = sum_k Qbar_k (t_k^3 / 12 + t_k z_k^2)   (= 1/3 sum Qbar (z_top^3 - z_bot^3))
        H = kappa sum_k Gbar_k t_k,   Gbar = R^T diag(G13, G23) R,   R = [[c, s], [-s, c]]

  with the resultants ``N = A E + B k``, ``M = B E + D k`` and the transverse shear
  ``Q = H g``.  kappa is the shear correction factor; we keep the homogeneous-section
  value 5/6 (Reissner) by default, an approximation for a laminate (for a strongly
  layered section it depends on the stacking, e.g. Whitney, J. Compos. Mater. 7, 1973).
  A single isotropic layer centred on the reference surface gives ``A = Q h``,
  ``B = 0``, ``D = Q h^3/12``: the smeared section of paper eq. (8).

Cord-rubber ply (:class:`CordRubber`)
-------------------------------------
Cords of diameter d at the spacing s (centre to centre; ends per unit width = 1/s) in a
ply of thickness t fill the volume fraction ``V_f = pi d^2 / (4 s t)`` (one cord's
cross-section pi d^2/4 per cell s x t), which needs ``s >= d`` and ``t >= d``.  The ply's
engineering constants follow from the cord (f) and rubber (m) by the Halpin-Tsai
equations (Halpin & Kardos, "The Halpin-Tsai equations: a review", Polymer Engineering
and Science 16(5), 344-352, 1976):

    M / M_m = (1 + xi eta V_f) / (1 - eta V_f),   eta = (M_f / M_m - 1) / (M_f / M_m + xi)

* E1: xi -> infinity for continuous cords, which is the rule of mixtures
  ``E1 = E_f V_f + E_m (1 - V_f)``;
* E2: xi = 2 (circular fibres in a square array, Halpin & Kardos 1976);
* G12: xi = 1 (idem), with ``G_f = E_f / (2 (1 + nu_f))`` and ``G_m = E_m / (2 (1 + nu_m))``;
* nu12 by the rule of mixtures ``nu12 = nu_f V_f + nu_m (1 - V_f)``;
* out of plane, transverse isotropy about the cord: E3 = E2, nu13 = nu12, G13 = G12,
  and the matrix-dominated ``nu23 = nu_m``, ``G23 = E2 / (2 (1 + nu23))`` (our
  choice: the rules above give no nu23);
* density by the rule of mixtures.

The cord values are the effective tensile properties of the twisted cord (a steel cord
is softer than its wire, a textile cord much softer than its fibre).  Orders of magnitude
(cord-rubber composites in Clark (ed.), Mechanics of Pneumatic Tires, NHTSA/US DOT 1981,
ch. 1 and 7; Walter, Rubber Chem. Technol. 51, 524-576, 1978): steel cord ~ 1.5-2e11 Pa,
polyester cord ~ 3-5e9 Pa, nylon ~ 2-4e9 Pa, rubber compounds ~ 2-10e6 Pa with
nu ~ 0.45-0.5.  These are not values of any one tire.

>>> import numpy as np
>>> from tire_core.material import Isotropic
>>> lam = Laminate([Layer(Isotropic(6e6, 0.45), 0.0, 0.01, 0.0)])
>>> A, B, D, H = lam.abd()
>>> bool(np.allclose(B, 0.0)), round(lam.thickness, 6)
(True, 0.01)
"""
from dataclasses import dataclass

import numpy as np

from .errors import MaterialError, ModelError
from .material import Orthotropic

#: default transverse shear correction factor of a laminate (Reissner's 5/6)
SHEAR_FACTOR = 5.0 / 6.0


def halpin_tsai(Mf, Mm, Vf, xi):
    """Halpin-Tsai estimate of a composite modulus (Halpin & Kardos 1976).

    ``M = M_m (1 + xi eta V_f) / (1 - eta V_f)``, ``eta = (M_f/M_m - 1) / (M_f/M_m + xi)``;
    ``xi = inf`` gives the rule of mixtures ``M_f V_f + M_m (1 - V_f)``.
    """
    if np.isinf(xi):
        return Mf * Vf + Mm * (1.0 - Vf)
    r = Mf / Mm
    eta = (r - 1.0) / (r + xi)
    return Mm * (1.0 + xi * eta * Vf) / (1.0 - eta * Vf)


def _positive(name, v, unit):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v) or v <= 0.0:
        raise MaterialError(f"{name} = {v!r} must be a finite number > 0 [{unit}]")
    return float(v)


def _poisson(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v) or not -1.0 < v < 0.5:
        raise MaterialError(f"{name} = {v!r} must lie in (-1, 0.5) (isotropic Poisson's ratio)")
    return float(v)


@dataclass(frozen=True)
class CordRubber:
    """A cord-rubber ply material: cords of one kind in rubber (see the module docstring).

    Parameters
    ----------
    cord_E, cord_nu, cord_density : cord tensile modulus [Pa], Poisson's ratio [-],
        density [kg/m^3]
    rubber_E, rubber_nu, rubber_density : the same for the rubber
    diameter : cord diameter d [m]
    spacing : cord spacing s, centre to centre [m] (1 / ends per metre)
    """
    cord_E: float
    cord_nu: float
    cord_density: float
    rubber_E: float
    rubber_nu: float
    rubber_density: float
    diameter: float
    spacing: float

    def __post_init__(self):
        _positive("cord_E", self.cord_E, "Pa")
        _positive("rubber_E", self.rubber_E, "Pa")
        _poisson("cord_nu", self.cord_nu)
        _poisson("rubber_nu", self.rubber_nu)
        _positive("cord_density", self.cord_density, "kg/m^3")
        _positive("rubber_density", self.rubber_density, "kg/m^3")
        _positive("diameter", self.diameter, "m")
        _positive("spacing", self.spacing, "m")
        if self.spacing < self.diameter:
            raise MaterialError(f"cord spacing = {self.spacing!r} m is less than the cord diameter "
                                f"{self.diameter!r} m: the cords would overlap")

    def volume_fraction(self, thickness):
        """``V_f = pi d^2 / (4 s t)`` in a ply of the given thickness t >= d [-]."""
        t = _positive("ply thickness", thickness, "m")
        if t < self.diameter * (1.0 - 1e-12):
            raise MaterialError(f"ply thickness = {t!r} m is less than the cord diameter {self.diameter!r} m")
        return np.pi * self.diameter ** 2 / (4.0 * self.spacing * t)

    def engineering(self, thickness):
        """The ply's constants (E1, E2, E3, nu12, nu13, nu23, G12, G13, G23, density) as a dict."""
        Vf = self.volume_fraction(thickness)
        Ef, Em, nf, nm = self.cord_E, self.rubber_E, self.cord_nu, self.rubber_nu
        Gf, Gm = Ef / (2.0 * (1.0 + nf)), Em / (2.0 * (1.0 + nm))
        E1 = halpin_tsai(Ef, Em, Vf, np.inf)
        E2 = halpin_tsai(Ef, Em, Vf, 2.0)
        G12 = halpin_tsai(Gf, Gm, Vf, 1.0)
        nu12 = nf * Vf + nm * (1.0 - Vf)
        rho = self.cord_density * Vf + self.rubber_density * (1.0 - Vf)
        return dict(E1=E1, E2=E2, E3=E2, nu12=nu12, nu13=nu12, nu23=nm, G12=G12, G13=G12,
                    G23=E2 / (2.0 * (1.0 + nm)), density=rho)

    def lamina(self, thickness):
        """The ply of this thickness as an :class:`~tire_core.material.Orthotropic` (N_1 along the cords)."""
        return Orthotropic(**self.engineering(thickness))


def rotation_strain(theta):
    """The strain transformation T (3, 3) from the laminate frame to axes turned by theta
    (engineering shear, see the module docstring): ``e_ply = T e``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c * c, s * s, c * s],
                     [s * s, c * c, -c * s],
                     [-2.0 * c * s, 2.0 * c * s, c * c - s * s]])


def rotate_plane_stress(Q, theta):
    """``Qbar = T^T Q T``: the ply stiffness Q (3, 3) of a ply at angle theta in the laminate
    frame (symmetrised, so that it is symmetric bit for bit)."""
    T = rotation_strain(theta)
    Qb = T.T @ Q @ T
    return 0.5 * (Qb + Qb.T)


def rotate_shear(Gs, theta):
    """``Gbar = R^T diag(Gs) R``, R = [[c, s], [-s, c]]: transverse shear (G13, G23) of a
    ply at angle theta in the laminate frame, for ``[g_1, g_2]``."""
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, s], [-s, c]])
    G = R.T @ np.diag(Gs) @ R
    return 0.5 * (G + G.T)


@dataclass(frozen=True)
class Layer:
    """One layer of a laminate.

    Parameters
    ----------
    material : Orthotropic (a rubber: :func:`~tire_core.material.Isotropic`) or CordRubber
    angle : angle from N_1 of the laminate frame to the layer's N_1 (its cords) [rad]
    thickness : t [m], > 0 (for a CordRubber ply also the t of its volume fraction)
    z : position of the layer's mid-plane along the director from the shell's reference
        surface [m]
    """
    material: object
    angle: float
    thickness: float
    z: float

    def __post_init__(self):
        if not isinstance(self.material, (Orthotropic, CordRubber)):
            raise ModelError(f"layer material must be an Orthotropic, Isotropic(...) or CordRubber, "
                             f"got {type(self.material).__name__}")
        for name in ("angle", "z"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v):
                raise ModelError(f"layer {name} = {v!r} must be a finite number")
        if isinstance(self.thickness, bool) or not isinstance(self.thickness, (int, float, np.floating)) \
                or not np.isfinite(self.thickness) or self.thickness <= 0.0:
            raise ModelError(f"layer thickness = {self.thickness!r} must be a finite number > 0 [m]")

    def lamina(self):
        """The layer's material as an Orthotropic in its own axes."""
        if isinstance(self.material, CordRubber):
            return self.material.lamina(self.thickness)
        return self.material

    @property
    def bottom(self):
        return self.z - 0.5 * self.thickness

    @property
    def top(self):
        return self.z + 0.5 * self.thickness


@dataclass(frozen=True)
class Laminate:
    """A laminated shell section: layers through the thickness (classical lamination theory).

    Parameters
    ----------
    layers : sequence of Layer, in any order; they may not overlap (gaps are allowed)
    shear_factor : transverse shear correction factor kappa [-] (module docstring)

    ``thickness`` is the extent of the stack, top of the highest layer minus bottom of the
    lowest; ``density`` the mass per area over that thickness, so that ``density *
    thickness`` is the mass per area ``sum rho_k t_k``.
    """
    layers: tuple
    shear_factor: float = SHEAR_FACTOR

    def __post_init__(self):
        layers = tuple(self.layers)
        object.__setattr__(self, "layers", layers)
        if not layers or not all(isinstance(l, Layer) for l in layers):
            raise ModelError("a laminate needs a non-empty list of Layer")
        if isinstance(self.shear_factor, bool) or not np.isfinite(self.shear_factor) or self.shear_factor <= 0.0:
            raise ModelError(f"shear_factor = {self.shear_factor!r} must be finite and > 0")
        order = sorted(range(len(layers)), key=lambda k: layers[k].z)
        for a, b in zip(order, order[1:]):
            la, lb = layers[a], layers[b]
            if la.top > lb.bottom + 1e-12 * max(la.thickness, lb.thickness):
                raise ModelError(f"layers {a + 1} (z = {la.z:g} m, t = {la.thickness:g} m) and {b + 1} "
                                 f"(z = {lb.z:g} m, t = {lb.thickness:g} m) overlap: a layer spans "
                                 "[z - t/2, z + t/2]")
        for l in layers:
            l.lamina()              # a bad ply (t < d, ...) fails here, not at the first use

    @property
    def bottom(self):
        return min(l.bottom for l in self.layers)

    @property
    def top(self):
        return max(l.top for l in self.layers)

    @property
    def thickness(self):
        return self.top - self.bottom

    @property
    def areal_density(self):
        """Mass per reference area, ``sum rho_k t_k`` [kg/m^2]."""
        return float(sum(l.lamina().density * l.thickness for l in self.layers))

    @property
    def density(self):
        return self.areal_density / self.thickness

    def abd(self):
        """A, B, D (3, 3) [N/m, N, N m] and the transverse shear H (2, 2) [N/m] in the laminate frame."""
        A, B, D, H = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((2, 2))
        for l in self.layers:
            Q, Gs = l.lamina().plane_stress()
            Qb = rotate_plane_stress(Q, l.angle)
            t, z = l.thickness, l.z
            A += Qb * t
            B += Qb * (t * z)
            D += Qb * (t ** 3 / 12.0 + t * z * z)
            H += rotate_shear(Gs, l.angle) * t
        return A, B, D, self.shear_factor * H

    def plate_compliance(self):
        """The 6 x 6 inverse of [[A, B], [B, D]]: (E, k) of a free plate under (N, M)."""
        A, B, D, _ = self.abd()
        return np.linalg.inv(np.block([[A, B], [B, D]]))
