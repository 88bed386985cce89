"""The saved state of a :class:`~tire_core.force_element.TireForceElement` and its
serialized form: magic, format, a JSON header and raw little-endian float64 arrays
(never pickle)."""
import json
import struct
from dataclasses import dataclass, field

import numpy as np

from .dynamics import DynamicState
from .errors import ModelError
from .rim import RimMotion

_MAGIC = b"SHELLTIRE-STATE\x00"
_FORMAT = 3


@dataclass
class ForceElementState:
    """Everything a step depends on: the shell state, the rim inputs, the last outputs."""
    dynamic: DynamicState
    rim: np.ndarray            # (RimMotion.STATE_SIZE,) the rim trajectory (RimMotion.get_state)
    outputs: dict = field(default_factory=dict)
    fingerprint: str = ""


_ARRAYS = ("X", "D", "V", "W", "T", "H", "R")     # R: the rim trajectory (RimMotion.get_state)


def state_to_bytes(s):
    """Serialize a :class:`ForceElementState`: magic, format, a JSON header, float64 data."""
    d = s.dynamic
    H = np.zeros((0, 3)) if d.H is None else d.H
    arrays = [np.ascontiguousarray(H, "<f8") if k == "H" else np.ascontiguousarray(s.rim, "<f8") if k == "R"
              else np.ascontiguousarray(getattr(d, k), "<f8") for k in _ARRAYS]
    out = {k: (val.tolist() if isinstance(val, np.ndarray) else val) for k, val in (s.outputs or {}).items()}
    header = {"format": _FORMAT, "fingerprint": s.fingerprint, "t": float(d.t),
              "outputs": out, "arrays": [[k, list(a.shape)] for k, a in zip(_ARRAYS, arrays)]}
    hb = json.dumps(header).encode("utf-8")
    return b"".join([_MAGIC, struct.pack("<I", len(hb)), hb] + [a.tobytes() for a in arrays])


def state_from_bytes(blob, n_nodes=None):
    """Parse :func:`state_to_bytes` output; ModelError says what is wrong with a blob."""
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise ModelError(f"a serialized state must be bytes, not {type(blob).__name__}")
    blob = bytes(blob)
    if len(blob) < len(_MAGIC) + 4 or not blob.startswith(_MAGIC):
        raise ModelError(f"not a ShellTire state: {len(blob)} bytes without the {_MAGIC[:-1].decode()} header")
    (hl,) = struct.unpack_from("<I", blob, len(_MAGIC))
    start = len(_MAGIC) + 4
    if hl > len(blob) - start:
        raise ModelError(f"truncated ShellTire state: header of {hl} bytes, {len(blob) - start} present")
    try:
        header = json.loads(blob[start:start + hl].decode("utf-8"))
        if header["format"] != _FORMAT:
            raise ModelError(f"ShellTire state format {header['format']!r}; this version reads {_FORMAT}")
        shapes = header["arrays"]
        fp, t, outputs = str(header["fingerprint"]), float(header["t"]), dict(header["outputs"])
    except ModelError:
        raise
    except (ValueError, KeyError, TypeError) as exc:
        raise ModelError(f"malformed ShellTire state header: {exc}") from None
    pos = start + hl
    arrays = {}
    for entry in shapes:
        if (not isinstance(entry, list) or len(entry) != 2 or entry[0] not in _ARRAYS
                or not all(isinstance(n, int) and n >= 0 for n in entry[1])):
            raise ModelError(f"malformed ShellTire state array entry {entry!r}")
        name, shape = entry
        nbytes = 8 * int(np.prod(shape))
        if pos + nbytes > len(blob):
            raise ModelError(f"truncated ShellTire state: array {name} needs {nbytes} bytes, "
                             f"{len(blob) - pos} present")
        arrays[name] = np.frombuffer(blob, "<f8", int(np.prod(shape)), pos).reshape(shape).astype(float)
        pos += nbytes
    if pos != len(blob) or set(arrays) != set(_ARRAYS):
        raise ModelError(f"malformed ShellTire state: {len(blob) - pos} trailing bytes, arrays {sorted(arrays)}")
    nn = arrays["X"].shape[0]
    want = {"X": (nn, 3), "D": (nn, 3), "V": (nn, 3), "W": (nn, 3), "T": (nn, 3, 2), "H": (arrays["H"].shape[0], 3),
            "R": (RimMotion.STATE_SIZE,)}
    if any(arrays[k].shape != want[k] for k in want) or (n_nodes is not None and nn != n_nodes):
        raise ModelError(f"ShellTire state arrays of shapes {[arrays[k].shape for k in _ARRAYS]} do not fit a "
                         f"model of {n_nodes if n_nodes is not None else nn} nodes")
    for k in ("force", "moment", "contact_force"):
        if k in outputs:
            outputs[k] = np.asarray(outputs[k], float)
    H = arrays["H"]
    dyn = DynamicState(t, arrays["X"], arrays["D"], arrays["V"], arrays["W"], arrays["T"], H if H.size else None)
    return ForceElementState(dyn, arrays["R"], outputs, fp)
