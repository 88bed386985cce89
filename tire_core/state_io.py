"""The saved state of a :class:`~tire_core.force_element.TireForceElement` and its
serialized form (never pickle).

One framing, used by the force element and by the FMU alike::

    magic "SHELLTIRE-STATE\\0" (16 bytes)
    header length (u32, little-endian)
    header: JSON, with "format", "solver" (whether a solver state follows), "t",
            "fingerprint", "outputs", "arrays" ([name, shape] in the order stored)
            and any further keys of the caller (the FMU's inputs and parameters)
    the arrays: raw little-endian float64, C order
    sha256 of everything above (32 bytes)

Restoring checks the checksum first, so a blob damaged in storage or transit is refused
as such; then (for a blob whose checksum holds but whose content is wrong: forged, or
written by a bug) the shapes, the finiteness of every array and output, and that the
directors and nodal bases are orthonormal.  Every refusal is a ModelError that names the
array and index, or the header entry, that is wrong.
"""
import hashlib
import json
import struct
from dataclasses import dataclass, field

import numpy as np

from .dynamics import DynamicState, FactorRecipe, StepStart
from .newton import State
from .errors import ModelError
from .rim import RimMotion

_MAGIC = b"SHELLTIRE-STATE\x00"
#: 5: with the viscoelastic branch strains Z (4: one framing with a sha256; 3 had no
#: checksum, and the FMU wrapped it in its own framing)
_FORMAT = 5
_DIGEST = 32
#: largest deviation from unit length (and from orthogonality) accepted for the directors
#: and nodal bases: they are rotated, never rescaled, so they stay unit to round-off
UNIT_TOLERANCE = 1e-6


#: length of a free-spinning wheel's rim state (:class:`~tire_core.force_element.TireForceElement`
#: with ``spin="free"``): the rim's and the carrier's trajectories, then the spin angle [rad],
#: rate [rad/s] and the last step's moment about the axle [N m]
FREE_SPIN_STATE_SIZE = 2 * RimMotion.STATE_SIZE + 3


@dataclass
class ForceElementState:
    """Everything a step depends on: the shell state, the rim inputs, the last outputs."""
    dynamic: DynamicState
    rim: np.ndarray            # (RimMotion.STATE_SIZE,) the rim trajectory (RimMotion.get_state); with a
                               # free spin (FREE_SPIN_STATE_SIZE,): the rim's, the wheel carrier's, and the
                               # spin's angle, rate and last moment
    outputs: dict = field(default_factory=dict)
    fingerprint: str = ""
    factor: FactorRecipe = None   # where the factorization in use was formed (None: factorize anew)


# R: the rim trajectory (RimMotion.get_state); Z: the viscoelastic branch strains
# (branches, ne, NF), (0, 0, 0) without them
_ARRAYS = ("X", "D", "V", "W", "T", "H", "R", "Z")
# the factorization's recipe (dynamics.FactorRecipe), when the state has one: its step
# start (F*: X, D, V, W, E, H, Z, offset) and iterate (K*: X, D, T); header "factor" has
# its dt, lam and visc
_FACTOR = ("FX", "FD", "FV", "FW", "FE", "FH", "FZ", "FO", "KX", "KD", "KT")
_RESERVED = ("format", "solver", "t", "fingerprint", "outputs", "arrays", "factor")


def encode(state=None, extra=None):
    """Serialize a :class:`ForceElementState` (or none, ``state=None``) with the JSON-able
    entries of ``extra`` in the header.

    Parameters
    ----------
    state : ForceElementState or None
        The solver state; None for a header alone (an FMU before initialization).
    extra : dict, optional
        Further header entries; their keys must not be one of the format's own.

    Returns
    -------
    bytes
    """
    extra = dict(extra or {})
    clash = sorted(set(extra) & set(_RESERVED))
    if clash:
        raise ModelError(f"header entries {clash} are the state format's own; use other names")
    header = {"format": _FORMAT, "solver": state is not None}
    arrays = []
    if state is not None:
        d = state.dynamic
        H = np.zeros((0, 3)) if d.H is None else d.H
        Z = np.zeros((0, 0, 0)) if d.Z is None else d.Z
        data = {"X": d.X, "D": d.D, "V": d.V, "W": d.W, "T": d.T, "H": H, "R": state.rim, "Z": Z}
        names = list(_ARRAYS)
        f = state.factor
        if f is not None:
            st, x = f.start, f.x
            data.update(FX=st.X, FD=st.D, FV=st.V, FW=st.W, FE=st.E, FH=st.H,
                        FZ=np.zeros((0, 0, 0)) if st.Z is None else st.Z,
                        FO=np.zeros((0, 0)) if st.offset is None else st.offset, KX=x.X, KD=x.D, KT=x.T)
            names += _FACTOR
            header["factor"] = {"dt": st.dt, "lam": st.lam, "visc": st.visc}
        arrays = [np.ascontiguousarray(data[k], "<f8") for k in names]
        header.update(t=float(d.t), fingerprint=state.fingerprint,
                      outputs={k: (v.tolist() if isinstance(v, np.ndarray) else v)
                               for k, v in (state.outputs or {}).items()})
    header["arrays"] = [[k, list(a.shape)] for k, a in zip(names if state is not None else [], arrays)]
    header.update(extra)
    hb = json.dumps(header).encode("utf-8")
    body = b"".join([_MAGIC, struct.pack("<I", len(hb)), hb] + [a.tobytes() for a in arrays])
    return body + hashlib.sha256(body).digest()


def decode(blob, n_nodes=None):
    """Parse and check :func:`encode`'s output.

    Parameters
    ----------
    blob : bytes
    n_nodes : int, optional
        The node count the state must have (the model it is restored into).

    Returns
    -------
    state : ForceElementState or None
        None if the blob holds no solver state.
    extra : dict
        The header entries that are not the format's own.

    Raises
    ------
    ModelError
        Naming what is wrong: the checksum, the format, a header entry, or the array
        and index of a non-finite or off-unit entry.
    """
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise ModelError(f"a serialized state must be bytes, not {type(blob).__name__}")
    blob = bytes(blob)
    start = len(_MAGIC) + 4
    if len(blob) < start + _DIGEST or not blob.startswith(_MAGIC):
        raise ModelError(f"not a ShellTire state: {len(blob)} bytes without the {_MAGIC[:-1].decode()} header")
    (hl,) = struct.unpack_from("<I", blob, len(_MAGIC))
    intact = hashlib.sha256(blob[:-_DIGEST]).digest() == blob[-_DIGEST:]
    header, problem = _parse_header(blob, start, hl)
    if not intact:
        # say what an honest reader can: an old format, a cut or padded blob, else damage
        if header is not None and header.get("format") != _FORMAT:
            raise ModelError(f"ShellTire state format {header.get('format')!r}; this version reads {_FORMAT}")
        size = _expected_size(header, start + hl) if header is not None else None
        if size is not None and size > len(blob):
            raise ModelError(f"truncated ShellTire state: {size} bytes expected, {len(blob)} present")
        if size is not None and size < len(blob):
            raise ModelError(f"malformed ShellTire state: {len(blob) - size} trailing bytes after the checksum")
        raise ModelError(f"ShellTire state checksum mismatch: the sha256 of its {len(blob) - _DIGEST} bytes is "
                         f"{hashlib.sha256(blob[:-_DIGEST]).hexdigest()[:16]}..., the state says "
                         f"{blob[-_DIGEST:].hex()[:16]}...: it was changed or damaged after it was written")
    if header is None:
        raise ModelError(f"malformed ShellTire state header: {problem}")
    if header.get("format") != _FORMAT:
        raise ModelError(f"ShellTire state format {header.get('format')!r}; this version reads {_FORMAT}")
    if _expected_size(header, start + hl) != len(blob):
        raise ModelError(f"malformed ShellTire state: {len(blob)} bytes, the header describes "
                         f"{_expected_size(header, start + hl)}")
    extra = {k: v for k, v in header.items() if k not in _RESERVED}
    if not header.get("solver"):
        if header["arrays"]:
            raise ModelError(f"ShellTire state without a solver state lists arrays {header['arrays']}")
        return None, extra
    arrays, pos = {}, start + hl
    for name, shape in header["arrays"]:
        n = int(np.prod(shape))
        arrays[name] = np.frombuffer(blob, "<f8", n, pos).reshape(shape).astype(float)
        pos += 8 * n
    expected = sorted(_ARRAYS + (_FACTOR if "factor" in header else ()))
    if sorted(arrays) != expected:
        raise ModelError(f"ShellTire state arrays {sorted(arrays)}; expected {expected}")
    _check_arrays(arrays, n_nodes)
    factor = _factor(header.get("factor"), arrays) if "factor" in header else None
    try:
        t, fp, outputs = float(header["t"]), str(header["fingerprint"]), dict(header["outputs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"malformed ShellTire state header: t, fingerprint or outputs: {exc}") from None
    if not np.isfinite(t):
        raise ModelError(f"ShellTire state time t = {t!r} is not finite")
    outputs = _check_outputs(outputs)
    H = arrays["H"]
    Z = arrays["Z"]
    dyn = DynamicState(t, arrays["X"], arrays["D"], arrays["V"], arrays["W"], arrays["T"], H if H.size else None,
                       None, Z if Z.size else None)
    return ForceElementState(dyn, arrays["R"], outputs, fp, factor), extra


def state_to_bytes(s):
    """Serialize a :class:`ForceElementState` (:func:`encode` without further entries)."""
    return encode(s)


def state_from_bytes(blob, n_nodes=None):
    """Parse :func:`state_to_bytes` output; ModelError says what is wrong with a blob."""
    state, _ = decode(blob, n_nodes)
    if state is None:
        raise ModelError("the serialized ShellTire state holds no solver state (taken before initialization)")
    return state


# -- checks ------------------------------------------------------------------------------------
def _parse_header(blob, start, hl):
    """(header, None), or (None, why) if the header cannot be read."""
    if hl > len(blob) - start - _DIGEST:
        return None, f"header of {hl} bytes, {len(blob) - start - _DIGEST} present"
    try:
        header = json.loads(blob[start:start + hl].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        return None, str(exc)
    if not isinstance(header, dict) or not isinstance(header.get("arrays"), list):
        return None, "no list of arrays"
    for entry in header["arrays"]:
        if (not isinstance(entry, list) or len(entry) != 2 or entry[0] not in _ARRAYS + _FACTOR
                or not isinstance(entry[1], list)
                or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in entry[1])):
            return None, f"array entry {entry!r} is not [name, shape] with a name of {list(_ARRAYS + _FACTOR)}"
    return header, None


def _expected_size(header, pos):
    return pos + sum(8 * int(np.prod(shape)) for _, shape in header["arrays"]) + _DIGEST


def _first_bad(name, a, bad):
    """'X[5, 2] = nan (3 entries)' for the first True entry of ``bad``."""
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    where = ", ".join(map(str, idx))
    return f"{name}[{where}] = {float(a[idx])!r}" + (f" ({int(bad.sum())} entries)" if bad.sum() > 1 else "")


def _check_arrays(arrays, n_nodes):
    nn = arrays["X"].shape[0] if arrays["X"].ndim == 2 else -1
    want = {"X": (nn, 3), "D": (nn, 3), "V": (nn, 3), "W": (nn, 3), "T": (nn, 3, 2),
            "H": (arrays["H"].shape[0] if arrays["H"].ndim == 2 else -1, 3), "R": (arrays["R"].shape if arrays["R"].shape == (FREE_SPIN_STATE_SIZE,)
                                                              else (RimMotion.STATE_SIZE,)),
            "Z": arrays["Z"].shape if arrays["Z"].ndim == 3 else (-1, -1, -1)}
    for k in _ARRAYS:
        if arrays[k].shape != want[k]:
            what = (f"the rim trajectory of this version has RimMotion.STATE_SIZE = {RimMotion.STATE_SIZE} numbers "
                    f"({FREE_SPIN_STATE_SIZE} with a free spin)"
                    if k == "R" else f"expected {want[k]}")
            raise ModelError(f"ShellTire state array {k} has shape {arrays[k].shape}: {what}")
    if n_nodes is not None and nn != n_nodes:
        raise ModelError(f"ShellTire state arrays of {nn} nodes do not fit a model of {n_nodes} nodes")
    for k in _ARRAYS:
        bad = ~np.isfinite(arrays[k])
        if bad.any():
            raise ModelError(f"ShellTire state array {_first_bad(k, arrays[k], bad)}: every entry must be finite")
    D, T = arrays["D"], arrays["T"]
    length = np.linalg.norm(D, axis=1)
    bad = np.abs(length - 1.0) > UNIT_TOLERANCE
    if bad.any():
        i = int(np.argmax(bad))
        raise ModelError(f"ShellTire state array D[{i}] = {D[i].tolist()} has length {length[i]:.9g}: directors "
                         f"are unit vectors, |d| - 1 within {UNIT_TOLERANCE:g}")
    # nodal bases: two unit vectors orthogonal to each other and to the director
    gram = np.einsum("nik,nil->nkl", np.concatenate([T, D[:, :, None]], axis=2),
                     np.concatenate([T, D[:, :, None]], axis=2))
    err = np.abs(gram - np.eye(3)).max(axis=(1, 2))
    bad = err > UNIT_TOLERANCE
    if bad.any():
        i = int(np.argmax(bad))
        raise ModelError(f"ShellTire state array T[{i}] = {T[i].tolist()} is not an orthonormal basis with the "
                         f"director {D[i].tolist()} (off by {err[i]:.3g}; tolerance {UNIT_TOLERANCE:g})")


def _factor(head, arrays):
    """The :class:`~tire_core.dynamics.FactorRecipe` of a decoded state."""
    try:
        dt, lam, visc = float(head["dt"]), float(head["lam"]), float(head["visc"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"malformed ShellTire state header: factor {head!r}: {exc}") from None
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(lam) and np.isfinite(visc)):
        raise ModelError(f"ShellTire state header factor {head!r}: dt must be finite and > 0, lam and visc finite")
    nn = arrays["X"].shape[0]
    for k in _FACTOR:
        a = arrays[k]
        want = {"KT": (nn, 3, 2), "FE": None, "FH": None, "FZ": None, "FO": None}.get(k, (nn, 3))
        if want is not None and a.shape != want:
            raise ModelError(f"ShellTire state array {k} has shape {a.shape}: expected {want}")
        bad = ~np.isfinite(a)
        if bad.any():
            raise ModelError(f"ShellTire state array {_first_bad(k, a, bad)}: every entry must be finite")
    A = arrays
    start = StepStart(A["FX"], A["FD"], A["FV"], A["FW"], A["FE"], A["FH"], dt, lam,
                      A["FZ"] if A["FZ"].size else None, visc, A["FO"] if A["FO"].size else None)
    return FactorRecipe(start, State(A["KX"], A["KD"], A["KT"]))


def _check_outputs(outputs):
    out = {}
    for k, v in outputs.items():
        a = np.asarray(v, float) if isinstance(v, (list, int, float)) and not isinstance(v, bool) else None
        if a is None or not np.all(np.isfinite(a)):
            raise ModelError(f"ShellTire state output {k} = {v!r} is not a finite number or list of numbers")
        out[k] = a if isinstance(v, list) else v
    return out
