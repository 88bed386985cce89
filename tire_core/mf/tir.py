"""The Magic Formula property file (``.tir``, the TeimOrbit format of MF-Tyre / Adams):
a writer and a reader of our own.

A file is ``[SECTION]`` headers and ``NAME = value`` lines; ``$`` starts a comment to the
end of the line, ``!`` a comment line; strings are quoted with ``'``; tables in ``{...}``
blocks (``[SHAPE]``) are kept as lines and not evaluated.  :func:`write_tir` writes the
standard sections and names ([MDI_HEADER], [UNITS], [MODEL] with ``FITTYP = 61`` for MF
6.1, [DIMENSION], [OPERATING_CONDITIONS], [INERTIA], [VERTICAL], the slip, camber and
load ranges of the fit, [SCALING_COEFFICIENTS] all 1, [LONGITUDINAL_COEFFICIENTS],
[OVERTURNING_COEFFICIENTS], [LATERAL_COEFFICIENTS], [ROLLING_COEFFICIENTS],
[ALIGNING_COEFFICIENTS]), with the units and the source in its header; :func:`read_tir`
reads any such file into ``{section: {name: value}}``, and :func:`parameters` flattens
it into the parameter dict that :mod:`.equations` evaluates (:class:`MagicFormula`).
"""
import datetime
import re

import numpy as np

from . import equations as E

#: the sections of a written file and the coefficients in each (those not given are 0)
COMBINED_LONGITUDINAL = ("RBX1", "RBX2", "RBX3", "RCX1", "REX1", "REX2", "RHX1")
COMBINED_LATERAL = ("RBY1", "RBY2", "RBY3", "RBY4", "RCY1", "REY1", "REY2", "RHY1", "RHY2", "RVY1", "RVY2", "RVY3",
                    "RVY4", "RVY5", "RVY6")
OVERTURNING = ("QSX1", "QSX2", "QSX3", "QSX4", "QSX5", "QSX6", "QSX7", "QSX8", "QSX9", "QSX10", "QSX11")
ROLLING = ("QSY1", "QSY2", "QSY3", "QSY4", "QSY5", "QSY6", "QSY7", "QSY8")
COMBINED_ALIGNING = ("SSZ1", "SSZ2", "SSZ3", "SSZ4")
#: the scaling coefficients of MF 6.1 (all written as 1)
SCALING_ALL = ("LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LCY", "LMUY", "LEY", "LKY", "LKYC", "LKZC",
               "LHY", "LVY", "LTR", "LRES", "LXAL", "LYKA", "LVYKA", "LS", "LMX", "LVMX", "LMY", "LMP")
#: what the file says about its sign convention (header and [MODEL] comment)
CONVENTION = ("ISO sign convention of MF-Tyre: ISO 8855 W axes (x forward, y left, z up); slip angle alpha "
              "from the wheel's x axis to its velocity, counter-clockwise positive seen from above (Fy = Ky alpha, "
              "Ky < 0); kappa > 0 driving; camber gamma > 0 the wheel's top to the right")


class TirError(ValueError):
    """A .tir file that cannot be read (the message names the line)."""


def _fmt(v):
    if isinstance(v, str):
        return f"'{v}'"
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v): .10e}"


def write_tir(path, params, header=(), dimension=None, ranges=None, vertical=None, inertia=None, model=None,
              comments=None):
    """Write a Magic Formula 6.1 property file.

    Parameters
    ----------
    path : str or Path
    params : dict
        The coefficients by their .tir names (:data:`~tire_core.mf.equations.LONGITUDINAL`,
        ``LATERAL``, ``ALIGNING``; those absent are written as 0) and ``FNOMIN``,
        ``UNLOADED_RADIUS``, ``INFLPRES``, ``NOMPRES``, ``LONGVL``.
    header : sequence of str
        Lines of the header (the source: tire, mesh, settings, date, commit), written as
        ``!`` comments in [MDI_HEADER].
    dimension : dict
        [DIMENSION] beyond UNLOADED_RADIUS: ``WIDTH``, ``ASPECT_RATIO``, ``RIM_RADIUS``,
        ``RIM_WIDTH`` [m, -].
    ranges : dict
        ``KPUMIN``, ``KPUMAX``, ``ALPMIN``, ``ALPMAX``, ``CAMMIN``, ``CAMMAX``, ``FZMIN``,
        ``FZMAX``: the range of the fitted data (written in the ISO convention).
    vertical : dict
        [VERTICAL] beyond FNOMIN: ``VERTICAL_STIFFNESS`` [N/m], ...
    inertia : dict
        [INERTIA]: ``MASS`` [kg], ...
    comments : dict
        A comment (``$ ...``) after a coefficient's value, by name (e.g. "fitted",
        "not fitted").
    """
    comments = comments or {}
    lines = []

    def section(name, rule=True):
        lines.append("$" + "-" * 70 + name.lower())
        lines.append(f"[{name}]")

    def put(name, value, note=None):
        note = comments.get(name) if note is None else note
        lines.append(f"{name:<25s}= {_fmt(value):<20s}" + (f" $ {note}" if note else ""))

    section("MDI_HEADER")
    put("FILE_TYPE", "tir")
    put("FILE_VERSION", 3.0)
    put("FILE_FORMAT", "ASCII")
    for h in header:
        lines.append(f"! {h}")
    lines.append(f"! {CONVENTION}")
    section("UNITS")
    for k, v in (("LENGTH", "meter"), ("FORCE", "newton"), ("ANGLE", "radian"), ("MASS", "kg"), ("TIME", "second")):
        put(k, v)
    section("MODEL")
    put("FITTYP", 61, "Magic Formula 6.1")
    put("TYRESIDE", "LEFT", "mounted side at the test bench (the tire is symmetric)")
    put("LONGVL", float(params.get("LONGVL", 10.0)), "measurement speed [m/s]")
    put("VXLOW", 1.0)
    for k, v in (model or {}).items():
        put(k, v)
    lines.append("$ sign convention: ISO (MF-Tyre), see the header")
    section("DIMENSION")
    put("UNLOADED_RADIUS", float(params["UNLOADED_RADIUS"]), "free tire radius at the inflation pressure [m]")
    for k in ("WIDTH", "ASPECT_RATIO", "RIM_RADIUS", "RIM_WIDTH"):
        if dimension and k in dimension:
            put(k, float(dimension[k]))
    section("OPERATING_CONDITIONS")
    put("INFLPRES", float(params["INFLPRES"]), "[Pa]")
    put("NOMPRES", float(params.get("NOMPRES", params["INFLPRES"])), "[Pa]")
    if inertia:
        section("INERTIA")
        for k, v in inertia.items():
            put(k, float(v))
    section("VERTICAL")
    put("FNOMIN", float(params["FNOMIN"]), "nominal load [N]")
    for k, v in (vertical or {}).items():
        put(k, float(v))
    if ranges:
        for name, keys in (("LONG_SLIP_RANGE", ("KPUMIN", "KPUMAX")), ("SLIP_ANGLE_RANGE", ("ALPMIN", "ALPMAX")),
                           ("INCLINATION_ANGLE_RANGE", ("CAMMIN", "CAMMAX")),
                           ("VERTICAL_FORCE_RANGE", ("FZMIN", "FZMAX"))):
            if all(k in ranges for k in keys):
                section(name)
                for k in keys:
                    put(k, float(ranges[k]))
    section("SCALING_COEFFICIENTS")
    for k in SCALING_ALL:
        put(k, 1.0)
    for name, keys in (("LONGITUDINAL_COEFFICIENTS", E.LONGITUDINAL + COMBINED_LONGITUDINAL),
                       ("OVERTURNING_COEFFICIENTS", OVERTURNING),
                       ("LATERAL_COEFFICIENTS", E.LATERAL + COMBINED_LATERAL),
                       ("ROLLING_COEFFICIENTS", ROLLING),
                       ("ALIGNING_COEFFICIENTS", E.ALIGNING + COMBINED_ALIGNING)):
        section(name)
        for k in keys:
            v = params.get(k)
            if v is None:
                # RCX1 / RCY1 = 1 (the combined-slip shape factors' usual value; with
                # RBX1 = RBY1 = 0 the weighting is 1 whatever they are)
                v = 1.0 if k in ("RCX1", "RCY1") else 0.0
            put(k, float(v))
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(x.rstrip() for x in lines) + "\n")
    return path


_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$")


def _value(text, where):
    text = text.strip()
    if text.startswith("'") or text.startswith('"'):
        q = text[0]
        end = text.find(q, 1)
        if end < 0:
            raise TirError(f"{where}: unterminated string {text!r}")
        return text[1:end]
    text = text.split("$", 1)[0].split("!", 1)[0].strip()
    try:
        return float(text.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise TirError(f"{where}: {text!r} is neither a number nor a quoted string") from None


def read_tir(path):
    """Read a .tir file: ``{SECTION: {NAME: value}}`` (numbers as float, strings as str;
    a ``{...}`` table as its list of lines under the key ``"_table"``)."""
    out, sec, table = {}, None, None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for no, raw in enumerate(fh, 1):
            line = raw.rstrip("\r\n")
            s = line.strip()
            if not s or s.startswith("$") or s.startswith("!"):
                continue
            if s.startswith("["):
                end = s.find("]")
                if end < 0:
                    raise TirError(f"{path}:{no}: section header without ']': {s!r}")
                sec = s[1:end].strip().upper()
                out.setdefault(sec, {})
                table = None
                continue
            if sec is None:
                raise TirError(f"{path}:{no}: {s!r} before the first [SECTION]")
            if s.startswith("{") or table is not None:
                table = out[sec].setdefault("_table", [])
                table.append(s)
                continue
            m = _LINE.match(s)
            if not m:
                raise TirError(f"{path}:{no}: {s!r} is not NAME = value")
            out[sec][m.group(1).upper()] = _value(m.group(2), f"{path}:{no}")
    if "MODEL" not in out:
        raise TirError(f"{path}: no [MODEL] section: not a tire property file")
    return out


def parameters(doc):
    """The flat parameter dict of a read file (every numeric entry of every section)."""
    p = {}
    for sec, entries in doc.items():
        for k, v in entries.items():
            if k != "_table":
                p[k] = v
    return p


class MagicFormula:
    """The Magic Formula of a .tir file (or a parameter dict), in its own (the file's)
    sign convention: pure slip ``fx0(kappa, fz, gamma)``, ``fy0(alpha, fz, gamma)``,
    ``mz0(alpha, fz, gamma)``, and the combined-slip forces ``fx(kappa, alpha, fz,
    gamma)``, ``fy(kappa, alpha, fz, gamma)`` (:mod:`.equations`)."""

    def __init__(self, source):
        if isinstance(source, dict):
            self.doc = None
            self.params = dict(source)
        else:
            self.doc = read_tir(source)
            self.params = parameters(self.doc)
        fit = self.params.get("FITTYP")
        if fit is not None and int(fit) not in (6, 61, 62):
            raise TirError(f"FITTYP = {fit!r}: this reader evaluates the MF 6.1 equations (FITTYP 61; PAC2002 6 and "
                           f"MF 6.2 62 share its pure-slip form)")

    def fx0(self, kappa, fz, gamma=0.0):
        return E.fx0(self.params, kappa, fz, gamma)

    def fy0(self, alpha, fz, gamma=0.0):
        return E.fy0(self.params, alpha, fz, gamma)

    def mz0(self, alpha, fz, gamma=0.0):
        return E.mz0(self.params, alpha, fz, gamma)

    def fx(self, kappa, alpha, fz, gamma=0.0):
        """Fx under combined slip (4.E50): Gxa Fx0."""
        return E.fx(self.params, kappa, alpha, fz, gamma)

    def fy(self, kappa, alpha, fz, gamma=0.0):
        """Fy under combined slip (4.E58): Gyk Fy0 + SVyk."""
        return E.fy(self.params, kappa, alpha, fz, gamma)

    def mz(self, kappa, alpha, fz, gamma=0.0):
        """Mz under combined slip (4.E71)."""
        return E.mz(self.params, kappa, alpha, fz, gamma)


def source_header(tire=None, mesh=None, settings=None, extra=()):
    """Header lines naming the source: tire, mesh, settings, date (UTC) and git commit."""
    lines = ["Magic Formula 6.1 fitted by tire_core.mf to ShellTire's virtual flat-track rig (tire_core.rig.flattrack)"]
    if tire is not None:
        d = tire.definition
        lines.append(f"tire: {d.name} ({d.size}), definition {d.source}")
    if mesh is not None:
        lines.append(f"mesh: {mesh[0]} x {mesh[1]} elements (around x across)")
    for k, v in (settings or {}).items():
        lines.append(f"{k}: {v}")
    lines.extend(extra)
    lines.append(f"date: {datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")
    lines.append(f"git commit: {git_commit()}")
    lines.append("units: SI (meter, newton, radian, kg, second)")
    return lines


def git_commit():
    """The working tree's commit (``git rev-parse HEAD``, with ``-dirty`` when it has
    changes), or ``unknown`` outside a git checkout."""
    import os
    import subprocess
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
