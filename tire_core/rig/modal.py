"""The rig's modal test: natural frequencies and mode shapes of the inflated tire with the
rim clamped (beads fixed, their directors clamped), each mode classified by the motion
of its tread ring.

Classification.  The translations of a mode at the tread's nodes are split into radial,
tangential and axial parts at each node's angle theta around the axle (ISO 8855 rim
frame: a node at theta sits at ``(r sin theta, y, r cos theta)``), and each part,
ring by ring of nodes across the tread, into cylindrical harmonics cos/sin(n theta).
The share of the tread's kinetic energy (lumped masses) in each (part, n) names the
mode:

=====================  ===========================  ==============================
dominant harmonic      rigid motion of the ring      label
=====================  ===========================  ==============================
axial, n = 0           translation along the axle    ``lateral``
axial, n = 1           rotation about x or z         ``yaw/camber``
tangential, n = 0      rotation about the axle       ``wind-up``
radial, n = 0          (none: breathing)             ``breathing n=0``
radial + tangential 1  translation in x or z         ``in-plane translation``
radial + tangential n  (bending of the ring)         ``in-plane ring n=N``, N >= 2
axial, n >= 2          (bending of the ring)         ``out-of-plane ring n=N``
=====================  ===========================  ==============================

``rigid`` is the share of the tread's motion that a rigid-body motion of the tread ring
(least squares, mass-weighted) carries: near 1 for the rigid-ring modes of MF-Swift's
model (real_tires.md), lower where the section bends; a mode of the n <= 1 families
with a rigid share below :data:`RIGID_SHARE` is labelled ``"... (section mode)"``.
"""
from dataclasses import dataclass, field

import numpy as np

from ..loads import Loads
from ..mass import MassMatrix
from ..modes import natural_modes
from ..tire_on_rim import cavity_pressure, rim_constraints
from .context import as_rig

#: the modal test's pressure [Pa] (issue 16: 2.5 bar)
MODES_PRESSURE = 2.5e5
#: modes computed
N_MODES = 24
#: a mode of a rigid-ring family (n <= 1) whose rigid share is below this is a section mode
RIGID_SHARE = 0.5
#: the rigid-ring families and the MF-Swift 6.2 frequencies of the TNO 205/60 R15 at 2.2 bar
#: [Hz] (real_tires.md, "Natural frequencies, rim fixed" [F])
REFERENCE_MODES = {"lateral": 41.5, "yaw/camber": 53.5, "wind-up": 67.7, "in-plane translation": 76.6}


@dataclass
class ModeClass:
    frequency: float                 # [Hz]
    label: str
    harmonic: int                    # n of the dominant harmonic
    share: float                     # share of the tread's energy in the dominant family
    rigid: float                     # share carried by a rigid motion of the tread ring
    tread_share: float               # share of the whole tire's kinetic energy in the tread
    direction: str = ""              # in-plane translation: "x" or "z" (the larger); yaw/camber: "yaw" or "camber"

    def to_dict(self):
        return {"frequency [Hz]": self.frequency, "label": self.label, "n": self.harmonic,
                "share of the tread's energy": self.share, "rigid-ring share": self.rigid,
                "tread share of the kinetic energy": self.tread_share, "direction": self.direction}


@dataclass
class ModesResult:
    pressure: float
    modes: list                      # ModeClass per mode, lowest first
    first: dict                      # label -> lowest frequency of the family [Hz]
    asymmetry: float
    n_free: int
    zero_modes: int
    shapes: np.ndarray = None        # (k, n_around, 3) radial, tangential, axial translation of the tread's centre ring
    angle: np.ndarray = None         # (n_around,) theta of the centre ring [rad]
    modes_raw: object = field(default=None, repr=False)

    def to_dict(self):
        ref = {k: {"ShellTire [Hz]": self.first.get(k), "MF-Swift TNO 205/60 R15 [Hz]": v}
               for k, v in REFERENCE_MODES.items()}
        return {"pressure [Pa]": self.pressure, "unknowns": self.n_free, "zero-frequency modes": self.zero_modes,
                "tangent asymmetry ||K-K^T||/||K||": self.asymmetry,
                "lowest mode of each family [Hz]": self.first, "against MF-Swift (real_tires.md)": ref,
                "modes": [m.to_dict() for m in self.modes]}

    def curves(self):
        cols = {"mode": np.arange(len(self.modes)) + 1,
                "frequency [Hz]": np.array([m.frequency for m in self.modes]),
                "n": np.array([m.harmonic for m in self.modes]),
                "share": np.array([m.share for m in self.modes]),
                "rigid share": np.array([m.rigid for m in self.modes]),
                "tread share": np.array([m.tread_share for m in self.modes])}
        out = {"modes": cols, "_labels": {"modes": {"label": [m.label for m in self.modes]}}}
        if self.shapes is not None:
            k, na, _ = self.shapes.shape
            out["mode_shapes"] = {"mode": np.repeat(np.arange(k) + 1, na), "theta [rad]": np.tile(self.angle, k),
                                  "radial": self.shapes[:, :, 0].ravel(), "tangential": self.shapes[:, :, 1].ravel(),
                                  "axial": self.shapes[:, :, 2].ravel()}
        return out


def _cylindrical(X, u):
    """Radial, tangential (towards increasing theta) and axial parts of u at X."""
    th = np.arctan2(X[..., 0], X[..., 2])
    s, c = np.sin(th), np.cos(th)
    ur = u[..., 0] * s + u[..., 2] * c
    ut = u[..., 0] * c - u[..., 2] * s
    return np.stack([ur, ut, u[..., 1]], axis=-1), th


def classify(tire, X, u, lumped, tread_rows):
    """The :class:`ModeClass` fields (without the frequency) of a mode u (nn, 3) of the
    tire at configuration X: see the module docstring."""
    na = tire.n_around
    rows = np.arange(tread_rows[0], tread_rows[1] + 1)
    nodes = (rows[:, None] * na + np.arange(na)[None, :])            # (rows, na)
    cyl, th = _cylindrical(X[nodes], u[nodes])                        # (rows, na, 3)
    m = lumped[nodes]                                                 # (rows, na)
    total_tire = float(np.sum(lumped[:, None] * u * u))
    e_tread = float(np.sum(m[..., None] * cyl * cyl))
    if e_tread <= 0:
        return "none", 0, 0.0, 0.0, 0.0, ""
    # harmonics around: |FFT|^2 per ring, n and na - n together, weighted by the ring's mass
    F = np.fft.rfft(cyl, axis=1)                                      # (rows, na//2+1, 3)
    P = np.abs(F) ** 2 * 2.0 / na
    P[:, 0] *= 0.5
    if na % 2 == 0:
        P[:, -1] *= 0.5
    P = np.sum(P * m.mean(axis=1)[:, None, None], axis=0)            # (na//2+1, 3)
    P /= P.sum()
    fam = {"lateral": P[0, 2], "yaw/camber": P[1, 2] if P.shape[0] > 1 else 0.0, "wind-up": P[0, 1],
           "breathing n=0": P[0, 0], "in-plane translation": P[1, 0] + P[1, 1] if P.shape[0] > 1 else 0.0}
    harmonic = {"lateral": 0, "yaw/camber": 1, "wind-up": 0, "breathing n=0": 0, "in-plane translation": 1}
    for n in range(2, P.shape[0]):
        fam[f"in-plane ring n={n}"] = P[n, 0] + P[n, 1]
        fam[f"out-of-plane ring n={n}"] = P[n, 2]
        harmonic[f"in-plane ring n={n}"] = harmonic[f"out-of-plane ring n={n}"] = n
    label = max(fam, key=fam.get)
    # rigid motion of the tread ring: u = a + w x X, mass-weighted least squares
    Xn, un, wn = X[nodes].reshape(-1, 3), u[nodes].reshape(-1, 3), m.reshape(-1)
    A = np.zeros((Xn.shape[0], 3, 6))
    A[:, :, :3] = np.eye(3)
    A[:, 0, 4], A[:, 0, 5] = Xn[:, 2], -Xn[:, 1]
    A[:, 1, 3], A[:, 1, 5] = -Xn[:, 2], Xn[:, 0]
    A[:, 2, 3], A[:, 2, 4] = Xn[:, 1], -Xn[:, 0]
    sw = np.sqrt(wn)[:, None, None]
    coef, *_ = np.linalg.lstsq((A * sw).reshape(-1, 6), (un * sw[:, :, 0]).reshape(-1), rcond=None)
    fit = np.einsum("nij,j->ni", A, coef)
    rigid = float(np.sum(wn[:, None] * fit * fit) / np.sum(wn[:, None] * un * un))
    direction = ""
    if harmonic[label] <= 1 and label != "breathing n=0" and rigid < RIGID_SHARE:
        # the ring's rigid-body family, but its section bends: a higher mode of the family
        return (f"{label} (section mode)", harmonic[label], float(fam[label]), rigid,
                e_tread / total_tire if total_tire > 0 else 0.0, "")
    if label == "in-plane translation":
        direction = "x" if abs(coef[0]) >= abs(coef[2]) else "z"
    elif label == "yaw/camber":
        direction = "camber" if abs(coef[3]) >= abs(coef[5]) else "yaw"
    return label, harmonic[label], float(fam[label]), rigid, e_tread / total_tire if total_tire > 0 else 0.0, direction


def modes(rig, pressure=MODES_PRESSURE, n_modes=N_MODES, progress=None):
    """Natural modes of the tire inflated to ``pressure`` [Pa] with the rim clamped.

    K is the static tangent at the inflated state (shell material and pre-stress, the
    cavity pressure's follower-load tangent), M the consistent mass
    (:func:`tire_core.modes.natural_modes`); each mode classified (:func:`classify`).
    ``first`` gives the lowest frequency of each family, against MF-Swift's rigid-ring
    frequencies (:data:`REFERENCE_MODES`).
    """
    rig = as_rig(rig)
    tire = rig.tire
    inf = rig.inflated(pressure)
    if progress is not None:
        progress(0.2)
    loads = Loads(tire.model).add(cavity_pressure(tire, pressure))
    md = natural_modes(tire.model, inf.state, rim_constraints(tire), loads, n_modes=int(n_modes))
    if progress is not None:
        progress(0.8)
    lumped = np.asarray(MassMatrix(tire.model).M_phi.sum(axis=1)).ravel()
    kinds = tire.kind.reshape(tire.n_across, tire.n_around)[:, 0]
    j = np.flatnonzero(kinds == "tread")
    rows = (int(j.min()), int(j.max()) + 1)
    X = inf.state.X
    out, first = [], {}
    centre = (tire.n_across // 2) * tire.n_around + np.arange(tire.n_around)
    shapes = np.zeros((len(md), tire.n_around, 3))
    for k in range(len(md)):
        u = md.translation[k]
        label, n, share, rigid, tshare, direction = classify(tire, X, u, lumped, rows)
        f = float(md.frequency[k])
        out.append(ModeClass(f, label, n, share, rigid, tshare, direction))
        if f > 0 and label not in first:
            first[label] = f
        cyl, _ = _cylindrical(X[centre], u[centre])
        shapes[k] = cyl / max(np.abs(cyl).max(), 1e-300)
    th = np.arctan2(X[centre, 0], X[centre, 2])
    if progress is not None:
        progress(1.0)
    return ModesResult(float(pressure), out, first, md.asymmetry, md.n_free, int(np.sum(md.frequency == 0)),
                       shapes, th, md)
