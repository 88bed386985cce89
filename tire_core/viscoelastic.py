"""Rubber damping whose loss does not grow with frequency: a Prony series (generalized
Maxwell model) on the shell's section stiffness, integrated by the midpoint rule so that
it dissipates, and never creates, energy (issue 16).

The law
    Every Maxwell branch k is a spring ``g_k D`` (a fraction g_k of the section
    stiffness D, the same for all strains of the section) in series with a dashpot of
    relaxation time tau_k.  Its elastic strain z_k relaxes as
    ``dz_k/dt = dE/dt - z_k / tau_k`` and carries the stress ``g_k D z_k``, so the
    section's stress is ``D (E + sum_k g_k z_k)``.  Under a harmonic strain at angular
    frequency omega the stiffness is the complex modulus (Ferry, *Viscoelastic
    Properties of Polymers*, 3rd ed., 1980, eq. 3.36-3.37)::

        D* = D (1 + sum_k g_k i omega tau_k / (1 + i omega tau_k)),

    whose loss factor ``eta = Im / Re`` the branches can hold near a constant over a
    band of frequencies (:meth:`Prony.constant_loss`): the hysteretic damping of rubber,
    where Kelvin-Voigt damping ``D beta dE/dt`` gives ``eta = beta omega``, which grows
    without bound.  The relaxed stiffness (omega -> 0) is D itself, so statics are
    unchanged; the dynamic stiffness rises by ``sum_k g_k`` at most (rubber's storage
    modulus rises with frequency too).

The step
    Over a step dt, with E0, E1 the strains at its start and end, the branch strain at
    the midpoint is ``zm = (z0 + z1) / 2`` and ``z1 - z0 = (E1 - E0) - dt / tau zm``, so
    ``z1 = ((1 - r) z0 + E1 - E0) / (1 + r)`` with ``r = dt / (2 tau)``.  The stress
    ``g D zm`` then does the work ``g zm.D.(E1 - E0)`` over the step, of which
    ``g zm.D.(z1 - z0)`` is stored in the branch spring and
    ``dt / tau g zm.D.zm >= 0`` is dissipated: exactly, for any dt, since D is positive
    definite.  The midpoint rule's internal force is ``S(E_blend) B(q_mid)`` with
    ``E_blend = (E0 + E1) / 2 + sum_k g_k zm_k``, and ``zm_k`` is linear in E1::

        E_blend = w E1 + (1 - w) E0 + sum_k g_k z0_k / (1 + r_k),
        w = 1/2 + sum_k g_k / (2 (1 + r_k)),

    so the shell kernels take it as a heavier weight w of the end strains (the material
    tangent's factor, as for Kelvin-Voigt's ``beta / dt``) and a constant offset per
    element (:func:`tire_core.element.shell_force`'s ``offset``).
"""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

from .errors import ModelError


@dataclass(frozen=True)
class Prony:
    """A Prony series: relative branch stiffnesses ``moduli`` (g_k > 0, fractions of the
    section stiffness) and relaxation times ``times`` (tau_k > 0) [s].

    >>> p = Prony((0.2,), (1e-3,))
    >>> round(float(p.loss_factor(1 / (2 * np.pi * 1e-3))), 4)      # eta at omega tau = 1
    0.0909
    """
    moduli: tuple
    times: tuple

    def __post_init__(self):
        g = np.asarray(self.moduli, float).ravel()
        tau = np.asarray(self.times, float).ravel()
        if g.size != tau.size or g.size == 0:
            raise ModelError(f"a Prony series needs as many moduli as times, at least one: {g.size} moduli "
                             f"{list(g)}, {tau.size} times {list(tau)}")
        for name, a in (("modulus", g), ("relaxation time", tau)):
            bad = ~(np.isfinite(a) & (a > 0))
            if bad.any():
                i = int(np.argmax(bad))
                raise ModelError(f"Prony {name} {i} = {float(a[i])!r} must be finite and > 0"
                                 + (" [s]" if name != "modulus" else " (a fraction of the section stiffness)"))
        object.__setattr__(self, "moduli", tuple(float(x) for x in g))
        object.__setattr__(self, "times", tuple(float(x) for x in tau))

    @property
    def size(self):
        return len(self.moduli)

    # -- frequency domain ----------------------------------------------------------------
    def complex_modulus(self, frequency):
        """``D* / D`` at ``frequency`` [Hz] (scalar or array)."""
        w = 2.0 * np.pi * np.asarray(frequency, float)[..., None]
        g, tau = np.asarray(self.moduli), np.asarray(self.times)
        iwt = 1j * w * tau
        return 1.0 + np.sum(g * iwt / (1.0 + iwt), axis=-1)

    def loss_factor(self, frequency):
        """``eta = Im D* / Re D*`` at ``frequency`` [Hz]."""
        c = self.complex_modulus(frequency)
        return c.imag / c.real

    def storage_ratio(self, frequency):
        """``Re D* / D``: the dynamic stiffening at ``frequency`` [Hz]."""
        return self.complex_modulus(frequency).real

    @classmethod
    def constant_loss(cls, eta, f_low, f_high, per_decade=2):
        """The series whose loss factor is closest to ``eta`` over [f_low, f_high] [Hz]:
        relaxation times ``1 / (2 pi f_k)`` at ``per_decade`` frequencies a decade from
        half a decade below f_low to half a decade above f_high, and moduli g_k >= 0 by
        non-negative least squares on ``Im D* - eta Re D* = 0`` at 20 frequencies a
        decade across the band (linear in g).  Branches whose modulus comes out 0 are
        dropped.

        >>> p = Prony.constant_loss(0.1, 10.0, 1000.0)
        >>> bool(np.all(np.abs(p.loss_factor(np.geomspace(10.0, 1000.0, 50)) - 0.1) < 0.01))
        True
        """
        if not (np.isfinite(eta) and 0.0 < eta < 1.0):
            raise ModelError(f"loss factor {eta!r} must be in (0, 1) (rubber: 0.05-0.3)")
        if not (np.isfinite(f_low) and np.isfinite(f_high) and 0.0 < f_low < f_high):
            raise ModelError(f"frequency band [{f_low!r}, {f_high!r}] Hz must have 0 < f_low < f_high")
        if int(per_decade) < 1:
            raise ModelError(f"per_decade {per_decade!r} must be a whole number >= 1")
        lo, hi = np.log10(f_low) - 0.5, np.log10(f_high) + 0.5
        fk = np.logspace(lo, hi, int(np.ceil((hi - lo) * int(per_decade))) + 1)
        tau = 1.0 / (2.0 * np.pi * fk)
        f = np.logspace(np.log10(f_low), np.log10(f_high), int(np.ceil(20 * np.log10(f_high / f_low))) + 1)
        wt = 2.0 * np.pi * f[:, None] * tau
        A = wt / (1.0 + wt ** 2) - eta * wt ** 2 / (1.0 + wt ** 2)     # Im - eta Re, per unit g_k
        g, _ = nnls(A, np.full(f.size, eta))
        keep = g > 1e-12 * g.max()
        return cls(tuple(g[keep]), tuple(tau[keep]))

    # -- time stepping -----------------------------------------------------------------------
    def step_weights(self, dt):
        """For a step dt: the extra weight of the end strains ``sum_k g_k / (2 (1 + r_k))``
        (added to 1/2) and, per branch, the factors of z0 in the offset ``g_k / (1 + r_k)``
        and in the update of z1: ``(1 - r_k) / (1 + r_k)`` and ``1 / (1 + r_k)``, with
        ``r_k = dt / (2 tau_k)``."""
        g, tau = np.asarray(self.moduli), np.asarray(self.times)
        r = dt / (2.0 * tau)
        return float(np.sum(g / (2.0 * (1.0 + r)))), g / (1.0 + r), (1.0 - r) / (1.0 + r), 1.0 / (1.0 + r)

    def offset(self, Z0, dt):
        """The constant part of the blended strains, ``sum_k g_k z0_k / (1 + r_k)``, (ne, NF)."""
        _, a, _, _ = self.step_weights(dt)
        return np.tensordot(a, Z0, axes=1)

    def update(self, Z0, E0, E1, dt):
        """The branch strains at the step's end, (k, ne, NF)."""
        _, _, b, c = self.step_weights(dt)
        dE = E1 - E0
        Z1 = np.empty_like(Z0)
        for k in range(self.size):
            np.multiply(Z0[k], b[k], out=Z1[k])
            Z1[k] += c[k] * dE
        return Z1

    def midpoint(self, Z0, E0, E1, dt):
        """The branch strains at the step's midpoint, ``(z0 + z1) / 2``, (k, ne, NF)."""
        return 0.5 * (Z0 + self.update(Z0, E0, E1, dt))


def make_prony(loss_factor=0.0, f_low=1.0, f_high=1000.0, per_decade=2):
    """The :class:`Prony` series of a constant loss factor over a band, or None for
    ``loss_factor = 0`` (no viscoelastic branches)."""
    if loss_factor == 0.0:
        return None
    return Prony.constant_loss(loss_factor, f_low, f_high, per_decade)
