"""Road profiles for the scenarios: ISO 8608 random roads, written as the CSV profile
(x [m], h [m]) that the FMU reads with ``road.type = "profile"``.

ISO 8608:2016 gives the displacement power spectral density of a road class as
``G_d(n) = G_d(n0) (n / n0)^-w`` with n0 = 0.1 cycles/m and w = 2, and the geometric
mean ``G_d(n0)`` of each class (Table 2): A 16, B 64, C 256, D 1024, E 4096, F 16384,
G 65536, H 262144 x 1e-6 m^3.  A profile is drawn as a sum of cosines with random
phases, ``h(x) = sum_i sqrt(2 G_d(n_i) dn) cos(2 pi n_i x + phi_i)``, over the
standard's band 0.011-2.83 cycles/m (wavelengths 0.35-90 m) unless told otherwise.
"""
import numpy as np

ISO8608_GD = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6, "F": 16384e-6,
              "G": 65536e-6, "H": 262144e-6}
N0 = 0.1          # cycles/m
WAVINESS = 2.0


def iso8608_psd(n, iso_class):
    """Displacement PSD G_d(n) [m^3] of an ISO 8608 class at spatial frequencies n [1/m]."""
    c = str(iso_class).upper()
    if c not in ISO8608_GD:
        raise ValueError(f"ISO 8608 road class {iso_class!r} is not one of {sorted(ISO8608_GD)}")
    return ISO8608_GD[c] * (np.asarray(n, float) / N0) ** -WAVINESS


def iso8608_profile(iso_class, length, dx=0.01, band=(0.011, 2.83), dn=None, seed=0, x0=-1.0):
    """Heights (x, h) of a random road of class ``iso_class`` from ``x0`` over ``length``
    [m] at spacing ``dx``, with h(x0) shifted to 0 so the tire starts on level ground."""
    if not (np.isfinite(length) and length > 0 and np.isfinite(dx) and dx > 0):
        raise ValueError(f"length {length!r} and dx {dx!r} must be finite and > 0 [m]")
    lo, hi = band
    if not 0 < lo < hi:
        raise ValueError(f"band {band!r} must be 0 < n_min < n_max [cycles/m]")
    dn = lo if dn is None else dn
    n = np.arange(lo, hi + 0.5 * dn, dn)
    amp = np.sqrt(2.0 * iso8608_psd(n, iso_class) * dn)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, n.size)
    x = x0 + np.arange(int(np.ceil(length / dx)) + 1) * dx
    h = np.zeros_like(x)
    for k in range(0, n.size, 256):       # in blocks: (x, n) at once would be large
        s = slice(k, k + 256)
        h += (amp[s] * np.cos(2 * np.pi * np.outer(x, n[s]) + phase[s])).sum(axis=1)
    return x, h - h[0]


def write_profile(path, x, h):
    np.savetxt(path, np.column_stack([x, h]), delimiter=",", header="x [m],h [m]", fmt="%.9g")
    return path
