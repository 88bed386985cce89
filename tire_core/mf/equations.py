"""The Magic Formula 6.1 equations: pure slip Fx0(kappa), Fy0(alpha, gamma), Mz0(alpha, gamma),
and combined slip Fx, Fy, Mz(kappa, alpha, gamma).

Written from Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., Butterworth-Heinemann 2012,
sec. 4.3.2 (the full set of MF 6.1 equations, numbered (4.E1)-(4.E78)); the equation
numbers in the comments are the book's.  Parameter names are those of the MF-Tyre
property file (``PCX1``, ``PKY4``, ``QBZ9`` ...), the scaling factors ``L...`` (all 1 in
the files this package writes), so a dict read from a ``.tir`` file (:mod:`.tir`) is a
parameter set.

Scope: steady state, pure slip and (:func:`fx`, :func:`fy`, :func:`mz`) combined slip
(4.E50-4.E78), free rolling forward
(``sgn(Vcx) = 1``, ``cos' alpha = cos alpha``), no turn slip (every zeta = 1), the
inflation pressure terms (``PPX*``, ``PPY*``, ``PPZ*``) included with ``dpi`` from
``INFLPRES`` and ``NOMPRES``.  The composite scaling factors ``lambda*_mu`` and
``lambda'_mu`` (4.E7, 4.E8) are taken as ``LMUX``/``LMUY`` themselves, which they are
when the scalings are 1.

Sign convention: that of the parameters.  The files this package writes are in the
ISO convention of MF-Tyre (ISO 8855 W axes, x forward, y left, z up; the slip angle
``alpha_ISO`` of ISO 8855, from the wheel's x axis to its velocity, counter-clockwise
positive seen from above, so ``Fy = Ky alpha`` with ``Ky < 0``, ``PKY1 < 0``; kappa
> 0 driving; gamma > 0 the wheel's top to the right).  :mod:`tire_core.lateral`'s
alpha (Pacejka's, ``Ky > 0``) is ``-alpha_ISO``; :func:`from_lateral` converts.

All inputs broadcast (numpy arrays); SI units: N, rad, m.
"""
import numpy as np

#: small numbers that keep the divisions finite (Pacejka 2012 sec. 4.3.2: epsilon_x,
#: epsilon_y, epsilon_K)
EPS = 1e-6

#: the pure-slip coefficients this module evaluates, by section, in .tir order
LONGITUDINAL = ("PCX1", "PDX1", "PDX2", "PDX3", "PEX1", "PEX2", "PEX3", "PEX4", "PKX1", "PKX2", "PKX3", "PHX1",
                "PHX2", "PVX1", "PVX2", "PPX1", "PPX2", "PPX3", "PPX4")
LATERAL = ("PCY1", "PDY1", "PDY2", "PDY3", "PEY1", "PEY2", "PEY3", "PEY4", "PEY5", "PKY1", "PKY2", "PKY3", "PKY4",
           "PKY5", "PKY6", "PKY7", "PHY1", "PHY2", "PVY1", "PVY2", "PVY3", "PVY4", "PPY1", "PPY2", "PPY3", "PPY4",
           "PPY5")
ALIGNING = ("QBZ1", "QBZ2", "QBZ3", "QBZ5", "QBZ6", "QBZ9", "QBZ10", "QCZ1", "QDZ1", "QDZ2", "QDZ3", "QDZ4",
            "QDZ6", "QDZ7", "QDZ8", "QDZ9", "QDZ10", "QDZ11", "QEZ1", "QEZ2", "QEZ3", "QEZ4", "QEZ5", "QHZ1", "QHZ2",
            "QHZ3", "QHZ4", "PPZ1", "PPZ2")
#: the scaling factors of the pure-slip equations (all 1 unless a file says otherwise)
SCALING = ("LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LCY", "LMUY", "LEY", "LKY", "LKYC", "LHY", "LVY",
           "LTR", "LRES", "LKZC")


class MFError(ValueError):
    """A Magic Formula parameter set or input that cannot be evaluated."""


def _p(params, name):
    """A coefficient (0 when absent), a scaling factor (1 when absent)."""
    v = params.get(name)
    if v is None:
        return 1.0 if name in SCALING else 0.0
    return float(v)


def _needed(params, *names):
    for n in names:
        v = params.get(n)
        if v is None or not np.isfinite(float(v)) or float(v) <= 0:
            raise MFError(f"the Magic Formula needs {n} > 0, got {v!r}")


def _common(params, fz, gamma):
    """dfz (4.E2a), dpi (4.E2b), gamma* = sin gamma (4.E4), Fz0' (4.E1)."""
    _needed(params, "FNOMIN")
    fz = np.asarray(fz, float)
    fz0 = _p(params, "FNOMIN") * _p(params, "LFZO")                 # (4.E1)
    dfz = (fz - fz0) / fz0                                           # (4.E2a)
    p0 = params.get("NOMPRES")
    p = params.get("INFLPRES", p0)
    dpi = 0.0 if not p0 else (float(p) - float(p0)) / float(p0)     # (4.E2b)
    gs = np.sin(np.asarray(gamma, float))                            # (4.E4)
    return fz, fz0, dfz, dpi, gs


def _mf(B, C, D, E, x):
    """The Magic Formula sine, ``D sin(C atan(B x - E (B x - atan(B x))))``."""
    Bx = B * x
    return D * np.sin(C * np.arctan(Bx - E * (Bx - np.arctan(Bx))))


def _kxk(params, fz, dfz, dpi):
    """The longitudinal slip stiffness Kxk [N] (4.E15)."""
    g = lambda n: _p(params, n)                                      # noqa: E731
    return (fz * (g("PKX1") + g("PKX2") * dfz) * np.exp(g("PKX3") * dfz)
            * (1 + g("PPX1") * dpi + g("PPX2") * dpi ** 2) * g("LKX"))


def fx0(params, kappa, fz, gamma=0.0):
    """Pure longitudinal force Fx0 [N] at the slip ratio ``kappa`` (> 0 driving), the
    load ``fz`` [N] and the camber ``gamma`` [rad] (4.E9-4.E18)."""
    g = lambda n: _p(params, n)                                      # noqa: E731
    fz, fz0, dfz, dpi, _ = _common(params, fz, gamma)
    gamma = np.asarray(gamma, float)
    SHx = (g("PHX1") + g("PHX2") * dfz) * g("LHX")                   # (4.E17)
    kx = np.asarray(kappa, float) + SHx                              # (4.E10)
    Cx = g("PCX1") * g("LCX")                                        # (4.E11)
    mux = ((g("PDX1") + g("PDX2") * dfz) * (1 + g("PPX3") * dpi + g("PPX4") * dpi ** 2)
           * (1 - g("PDX3") * gamma ** 2) * g("LMUX"))               # (4.E13)
    Dx = mux * fz                                                    # (4.E12), zeta1 = 1
    Ex = np.minimum((g("PEX1") + g("PEX2") * dfz + g("PEX3") * dfz ** 2) * (1 - g("PEX4") * np.sign(kx))
                    * g("LEX"), 1.0)                                 # (4.E14), Ex <= 1
    Kx = _kxk(params, fz, dfz, dpi)                                 # (4.E15)
    Bx = Kx / (Cx * Dx + EPS)                                        # (4.E16)
    SVx = fz * (g("PVX1") + g("PVX2") * dfz) * g("LVX") * g("LMUX")  # (4.E18)
    return _mf(Bx, Cx, Dx, Ex, kx) + SVx                             # (4.E9)


def lateral_terms(params, alpha, fz, gamma=0.0):
    """The pure lateral force and its terms (4.E19-4.E30): a dict with ``Fy0``, ``By``,
    ``Cy``, ``Dy``, ``Ey``, ``Kya`` (the cornering stiffness), ``Kyg0`` (the camber
    stiffness), ``SHy``, ``SVy`` (the aligning moment needs them)."""
    g = lambda n: _p(params, n)                                      # noqa: E731
    fz, fz0, dfz, dpi, gs = _common(params, fz, gamma)
    a_star = np.tan(np.asarray(alpha, float))                        # (4.E3), Vcx > 0
    Kya = (g("PKY1") * fz0 * (1 + g("PPY1") * dpi) * (1 - g("PKY3") * np.abs(gs))
           * np.sin(g("PKY4") * np.arctan(fz / ((g("PKY2") + g("PKY5") * gs ** 2) * (1 + g("PPY2") * dpi) * fz0)))
           * g("LKY"))                                               # (4.E25), zeta3 = 1
    Kyg0 = fz * (g("PKY6") + g("PKY7") * dfz) * (1 + g("PPY5") * dpi) * g("LKYC")     # (4.E30)
    SVyg = fz * (g("PVY3") + g("PVY4") * dfz) * gs * g("LKYC") * g("LMUY")           # (4.E28), zeta2 = 1
    SVy = fz * (g("PVY1") + g("PVY2") * dfz) * g("LVY") * g("LMUY") + SVyg           # (4.E29)
    Kya_e = Kya + EPS * np.where(Kya < 0, -1.0, 1.0)
    SHy = (g("PHY1") + g("PHY2") * dfz) * g("LHY") + (Kyg0 * gs - SVyg) / Kya_e       # (4.E27), zeta0 = zeta4 = 1
    ay = a_star + SHy                                                # (4.E20)
    Cy = g("PCY1") * g("LCY")                                        # (4.E21)
    muy = ((g("PDY1") + g("PDY2") * dfz) * (1 + g("PPY3") * dpi + g("PPY4") * dpi ** 2)
           * (1 - g("PDY3") * gs ** 2) * g("LMUY"))                  # (4.E23)
    Dy = muy * fz                                                    # (4.E22)
    Ey = np.minimum((g("PEY1") + g("PEY2") * dfz) * (1 + g("PEY5") * gs ** 2 - (g("PEY3") + g("PEY4") * gs)
                                                      * np.sign(ay)) * g("LEY"), 1.0)   # (4.E24), Ey <= 1
    By = Kya / (Cy * Dy + EPS)                                       # (4.E26)
    Fy = _mf(By, Cy, Dy, Ey, ay) + SVy                               # (4.E19)
    return {"Fy0": Fy, "By": By, "Cy": Cy, "Dy": Dy, "Ey": Ey, "Kya": Kya, "Kyg0": Kyg0, "SHy": SHy, "SVy": SVy}


def fy0(params, alpha, fz, gamma=0.0):
    """Pure lateral force Fy0 [N] at the slip angle ``alpha`` [rad] (the parameters'
    convention), the load ``fz`` [N] and the camber ``gamma`` [rad] (4.E19)."""
    return lateral_terms(params, alpha, fz, gamma)["Fy0"]


def mz0(params, alpha, fz, gamma=0.0):
    """Pure aligning moment Mz0 [N m] (4.E31-4.E47): ``-t0 Fy0 + Mzr0``, the pneumatic
    trail ``t0`` times the pure lateral force plus the residual moment."""
    return _aligning(params, alpha, fz, gamma)


def mz(params, kappa, alpha, fz, gamma=0.0):
    """Aligning moment Mz [N m] under combined slip (4.E71-4.E78): ``-t F'y + Mzr + s Fx``,
    the trail and the residual moment at the equivalent slip angles ``alpha_eq =
    sqrt(alpha^2 + (Kxk / Kya)^2 kappa^2) sgn(alpha)``, ``F'y`` the combined lateral force
    at zero camber (Gyk Fy0(gamma = 0), 4.E74), the lever of Fx ``s = R0 (SSZ1 + SSZ2 Fy /
    Fz0 + (SSZ3 + SSZ4 dfz) gamma*)`` (4.E76).  At kappa = 0 and gamma = 0 it is
    :func:`mz0`."""
    return _aligning(params, alpha, fz, gamma, kappa)


def _aligning(params, alpha, fz, gamma=0.0, kappa=None):
    """Mz0 (``kappa`` None) or the combined Mz (4.E31-4.E47, 4.E71-4.E78)."""
    g = lambda n: _p(params, n)                                      # noqa: E731
    _needed(params, "UNLOADED_RADIUS")
    fz, fz0, dfz, dpi, gs = _common(params, fz, gamma)
    R0 = g("UNLOADED_RADIUS")
    alpha = np.asarray(alpha, float)
    a_star = np.tan(alpha)
    cos_a = np.cos(alpha)                                            # cos' alpha, pure slip
    lat = lateral_terms(params, alpha, fz, gamma)
    Kya_e = lat["Kya"] + EPS * np.where(lat["Kya"] < 0, -1.0, 1.0)   # (4.E39)
    SHt = g("QHZ1") + g("QHZ2") * dfz + (g("QHZ3") + g("QHZ4") * dfz) * gs             # (4.E35)
    at = a_star + SHt                                                # (4.E34)
    SHf = lat["SHy"] + lat["SVy"] / Kya_e                            # (4.E38)
    ar = a_star + SHf                                                # (4.E37)
    Bt = ((g("QBZ1") + g("QBZ2") * dfz + g("QBZ3") * dfz ** 2) * (1 + g("QBZ5") * np.abs(gs) + g("QBZ6") * gs ** 2)
          * g("LKY") / g("LMUY"))                                    # (4.E40)
    Ct = g("QCZ1")                                                   # (4.E41)
    Dt0 = fz * (R0 / fz0) * (g("QDZ1") + g("QDZ2") * dfz) * (1 - g("PPZ1") * dpi) * g("LTR")   # (4.E42)
    Dt = Dt0 * (1 + g("QDZ3") * np.abs(gs) + g("QDZ4") * gs ** 2)    # (4.E43), zeta5 = 1
    Et = np.minimum((g("QEZ1") + g("QEZ2") * dfz + g("QEZ3") * dfz ** 2)
                    * (1 + (g("QEZ4") + g("QEZ5") * gs) * (2 / np.pi) * np.arctan(Bt * Ct * at)), 1.0)  # (4.E44)
    fyp, sfx = lat["Fy0"], 0.0
    if kappa is not None:
        kappa = np.asarray(kappa, float)
        ratio = _kxk(params, fz, dfz, dpi) / Kya_e                   # Kxk / K'ya
        at = np.sqrt(at ** 2 + ratio ** 2 * kappa ** 2) * np.sign(at)    # (4.E77)
        ar = np.sqrt(ar ** 2 + ratio ** 2 * kappa ** 2) * np.sign(ar)    # (4.E78)
        fyp = gyk(params, kappa, alpha, fz, gamma)[0] * fy0(params, alpha, fz, 0.0)          # F'y (4.E74)
        s_lever = R0 * (_s(params, "SSZ1") + _s(params, "SSZ2") * fy(params, kappa, alpha, fz, gamma) / fz0
                        + (_s(params, "SSZ3") + _s(params, "SSZ4") * dfz) * gs) * _s(params, "LS")  # (4.E76)
        sfx = s_lever * fx(params, kappa, alpha, fz, gamma)
    Btx = Bt * at
    t0 = Dt * np.cos(Ct * np.arctan(Btx - Et * (Btx - np.arctan(Btx)))) * cos_a      # (4.E33), (4.E72)
    Br = g("QBZ9") * g("LKY") / g("LMUY") + g("QBZ10") * lat["By"] * lat["Cy"]      # (4.E45), zeta6 = 1
    Dr = fz * R0 * ((g("QDZ6") + g("QDZ7") * dfz) * g("LRES")
                    + ((g("QDZ8") + g("QDZ9") * dfz) * (1 + g("PPZ2") * dpi)
                       + (g("QDZ10") + g("QDZ11") * dfz) * np.abs(gs)) * gs * g("LKZC")) * g("LMUY") * cos_a  # (4.E47)
    Mzr = Dr * np.cos(np.arctan(Br * ar))                            # (4.E36), (4.E75), Cr = zeta7 = 1
    return -t0 * fyp + Mzr + sfx                                     # (4.E31, 4.E32), (4.E71)


def trail(params, alpha, fz, gamma=0.0):
    """Pneumatic trail t0 [m] (4.E33) at ``alpha`` (without the residual moment)."""
    lat = lateral_terms(params, alpha, fz, gamma)
    mzr_free = mz0({**params, "QDZ6": 0.0, "QDZ7": 0.0, "QDZ8": 0.0, "QDZ9": 0.0, "QDZ10": 0.0, "QDZ11": 0.0},
                   alpha, fz, gamma)
    return -mzr_free / lat["Fy0"]


def from_lateral(alpha, fy, mz):
    """The slip angle and loads of :mod:`tire_core.lateral` (Pacejka's alpha, ``Ky > 0``,
    ISO 8855 W axes) in the ISO convention of MF-Tyre: ``alpha_ISO = -alpha``, Fy and Mz
    unchanged (the same axes; the two conventions differ in the slip angle's sign only)."""
    return -np.asarray(alpha, float), np.asarray(fy, float), np.asarray(mz, float)


# -- combined slip (Pacejka 2012 sec. 4.3.2, 4.E50-4.E67) ----------------------------------------
#: the combined-slip coefficients :func:`fx` and :func:`fy` evaluate, and their scalings
COMBINED_X = ("RBX1", "RBX2", "RBX3", "RCX1", "REX1", "REX2", "RHX1")
COMBINED_Y = ("RBY1", "RBY2", "RBY3", "RBY4", "RCY1", "REY1", "REY2", "RHY1", "RHY2", "RVY1", "RVY2", "RVY3",
              "RVY4", "RVY5", "RVY6")
COMBINED_Z = ("SSZ1", "SSZ2", "SSZ3", "SSZ4")
SCALING_COMBINED = ("LXAL", "LYKA", "LVYKA", "LS")


def _weight(B, C, E, x, shift):
    """The combined-slip weighting cos(C atan(B x - E (B x - atan(B x)))) over its value at
    the shift (4.E51-4.E52, 4.E59-4.E60)."""
    def g(s):
        Bs = B * s
        return np.cos(C * np.arctan(Bs - E * (Bs - np.arctan(Bs))))
    return g(x) / g(shift)


def _s(params, name):
    v = params.get(name)
    return (1.0 if name in SCALING_COMBINED else 0.0) if v is None else float(v)


def gxa(params, kappa, alpha, fz, gamma=0.0):
    """The weighting Gxa of the longitudinal force by the slip angle (4.E51-4.E57);
    1 with RBX1 = RBX3 = 0 (the pure-slip file)."""
    _, fz0, dfz, _, gs = _common(params, fz, gamma)
    g = lambda n: _s(params, n)                                      # noqa: E731
    a_star = np.tan(np.asarray(alpha, float))                        # (4.E3), Vcx > 0
    Bxa = np.maximum((g("RBX1") + g("RBX3") * gs ** 2) * np.cos(np.arctan(g("RBX2") * np.asarray(kappa, float)))
                     * g("LXAL"), 0.0)                               # (4.E54), Bxa >= 0
    Cxa = g("RCX1")                                                  # (4.E55)
    Exa = np.minimum(g("REX1") + g("REX2") * dfz, 1.0)               # (4.E56), Exa <= 1
    SHxa = g("RHX1")                                                 # (4.E57)
    return _weight(Bxa, Cxa, Exa, a_star + SHxa, SHxa)               # (4.E51-4.E53)


def fx(params, kappa, alpha, fz, gamma=0.0):
    """Longitudinal force Fx [N] under combined slip: Gxa Fx0 (4.E50)."""
    return gxa(params, kappa, alpha, fz, gamma) * fx0(params, kappa, fz, gamma)


def gyk(params, kappa, alpha, fz, gamma=0.0):
    """The weighting Gyk of the lateral force by the slip ratio (4.E59-4.E65) and the
    kappa-induced side force SVyk (4.E66-4.E67); returns (Gyk, SVyk).  Gyk is 1 and
    SVyk 0 with RBY1 = RBY4 = 0 and RVY1-3 = 0 (the pure-slip file)."""
    fz, fz0, dfz, dpi, gs = _common(params, fz, gamma)
    g = lambda n: _s(params, n)                                      # noqa: E731
    p = lambda n: _p(params, n)                                      # noqa: E731
    kappa = np.asarray(kappa, float)
    a_star = np.tan(np.asarray(alpha, float))
    Byk = np.maximum((g("RBY1") + g("RBY4") * gs ** 2) * np.cos(np.arctan(g("RBY2") * (a_star - g("RBY3"))))
                     * g("LYKA"), 0.0)                               # (4.E62), Byk >= 0
    Cyk = g("RCY1")                                                  # (4.E63)
    Eyk = np.minimum(g("REY1") + g("REY2") * dfz, 1.0)               # (4.E64), Eyk <= 1
    SHyk = g("RHY1") + g("RHY2") * dfz                               # (4.E65)
    G = _weight(Byk, Cyk, Eyk, kappa + SHyk, SHyk)                   # (4.E59-4.E61)
    muy = ((p("PDY1") + p("PDY2") * dfz) * (1 + p("PPY3") * dpi + p("PPY4") * dpi ** 2)
           * (1 - p("PDY3") * gs ** 2) * p("LMUY"))                  # (4.E23)
    DVyk = muy * fz * (g("RVY1") + g("RVY2") * dfz + g("RVY3") * gs) * np.cos(np.arctan(g("RVY4") * a_star))  # (4.E67)
    SVyk = DVyk * np.sin(g("RVY5") * np.arctan(g("RVY6") * kappa)) * g("LVYKA")                                # (4.E66)
    return G, SVyk


def fy(params, kappa, alpha, fz, gamma=0.0):
    """Lateral force Fy [N] under combined slip: Gyk Fy0 + SVyk (4.E58)."""
    G, SVyk = gyk(params, kappa, alpha, fz, gamma)
    return G * fy0(params, alpha, fz, gamma) + SVyk
