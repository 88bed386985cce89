"""The tire: definition file, size strings, the revolved shell mesh, rim attachment.

A tire definition (TOML, see ``tire_core/data/225_45R17_paper.toml``) gives the
mid-surface cross-section from bead to bead in normalised coordinates, its regions with
thickness, material and fibre angle, and the materials (there: paper Table 1).  A region
may instead be a construction, ``layers = [...]`` of cord-rubber plies (``[plies.NAME]``)
and materials through the thickness (:mod:`tire_core.laminate`), as in the bundled
default ``tire_core/data/225_45R17.toml``, calibrated to real tires (:data:`BUNDLED`).  :func:`build_tire` revolves the
cross-section about the spin axis into a quad mesh:

* rim frame = global frame at the start: spin axis +Y, X forward, Z up (ISO 8855); a
  node at angle theta about +Y and radius r sits at ``(r sin theta, y, r cos theta)``;
* element edge 1 -> 2 runs around the tire (G_1 circumferential, so N_1 of Table 1 is
  circumferential for a fibre angle 0) and edge 1 -> 4 across, from the left bead (-Y)
  to the right one, so that G_1 x G_2 points out of the cavity;
* every element is an isosceles trapezoid: its two circumferential edges are parallel,
  the paper's condition (section 4.3) for one constant fibre angle per element;
* the first and the last ring of nodes are the beads, attached to the rim.
"""
import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from .errors import ModelError
from .laminate import SHEAR_FACTOR, CordRubber, Laminate, Layer
from .material import Isotropic, Orthotropic
from .model import Section, ShellModel
from .settings import TIRE_CORE_MESH

DEFAULT_TIRE = "225_45R17.toml"
#: the bundled tire definitions by name (tire_core/data): what :func:`load_definition`,
#: the rig, the identification and the FMU's ``tire.definition`` take besides a path.
#: "calibrated" is the default: a 225/45 R17 built from its construction and fitted to
#: real tires (issue 16); "paper" the paper's Table 1 tire of smeared materials (the
#: default until 2026-12-18); "layered" an example of the layered format on the paper's
#: profile, not calibrated
BUNDLED = {"calibrated": DEFAULT_TIRE, "paper": "225_45R17_paper.toml", "layered": "225_45R17_layered.toml"}
_SIZE = re.compile(r"^\s*(\d{3})\s*/\s*(\d{2,3})\s*Z?R\s*(\d{2}(?:\.\d)?)\s*$", re.IGNORECASE)
_MAT_KEYS = ("E1", "E2", "E3", "nu12", "nu13", "nu23", "G12", "G13", "G23", "density")
_ISO_KEYS = ("E", "nu", "density")
_PLY_KEYS = ("cord_E", "cord_nu", "cord_density", "rubber_E", "rubber_nu", "rubber_density", "diameter", "spacing")
_REGION_KEYS = ("name", "kind", "points")
_SMEARED_KEYS = ("material", "thickness")
_LAYER_KEYS = ("material", "ply", "angle", "thickness", "z")
#: a layered stack must be centred on the profile's mid-surface to this tolerance [m]
_CENTRE_TOL = 1e-6
KINDS = ("tread", "shoulder", "sidewall")


@dataclass(frozen=True)
class TireSize:
    """Nominal size, e.g. ``TireSize.parse("225/45 R17")``."""
    width: float          # nominal section width SW [m]
    aspect: float         # section height / section width [-]
    rim_diameter: float   # [m]

    @classmethod
    def parse(cls, text):
        m = _SIZE.match(str(text))
        if not m:
            raise ModelError(f"tire size {text!r} is not of the form 'WWW/AA RDD', e.g. '205/55 R16'")
        w, a, d = int(m.group(1)), int(m.group(2)), float(m.group(3))
        if not (100 <= w <= 400 and 20 <= a <= 100 and 10 <= d <= 26):
            raise ModelError(f"tire size {text!r} is outside the passenger/light-truck range "
                             "(width 100-400 mm, aspect 20-100 %, rim 10-26 inch)")
        return cls(w / 1000.0, a / 100.0, d * 0.0254)

    @property
    def section_height(self):
        return self.width * self.aspect

    @property
    def rim_radius(self):
        return 0.5 * self.rim_diameter

    @property
    def outer_radius(self):
        """Nominal unloaded outer radius [m]."""
        return self.rim_radius + self.section_height

    def __str__(self):
        return f"{round(self.width * 1000)}/{round(self.aspect * 100)} R{self.rim_diameter / 0.0254:g}"


@dataclass
class Region:
    name: str
    kind: str
    section: object         # Section (smeared) or Laminate (layers, tire_core.laminate)
    fibre_angle: float      # [rad]
    points: np.ndarray      # (k, 2) normalised (eta, zeta)


@dataclass
class TireDefinition:
    """A parsed tire definition file."""
    name: str
    size: TireSize
    regions: list
    source: str = ""
    #: the settings the tire is calibrated with, dotted names of
    #: :meth:`tire_core.settings.Settings.with_` -> value (the file's ``[settings]``):
    #: the base of the rig, the identification and the FMU, under the user's own
    settings: dict = field(default_factory=dict)

    def profile(self):
        """Profile points in metres, (y, r), and the region index of each segment."""
        pts, seg_region = [], []
        for k, reg in enumerate(self.regions):
            p = reg.points if k == 0 else reg.points[1:]
            pts.extend(p)
            seg_region.extend([k] * (len(reg.points) - 1))
        pts = np.array(pts)
        y = pts[:, 0] * 0.5 * self.size.width
        r = self.size.rim_radius + pts[:, 1] * self.size.section_height
        return np.stack([y, r], axis=1), np.array(seg_region)


def _need(table, key, where, kind=(int, float)):
    if key not in table:
        raise ModelError(f"{where}: missing key '{key}'")
    v = table[key]
    if kind is not None and (not isinstance(v, kind) or isinstance(v, bool)):
        raise ModelError(f"{where}: '{key}' = {v!r} must be a {getattr(kind, '__name__', 'number')}")
    return v


def parse_definition(data, source="", size=None):
    """A :class:`TireDefinition` from the dict of a TOML file; ``size`` overrides its size."""
    if not isinstance(data, dict):
        raise ModelError(f"{source}: a tire definition must be a TOML table")
    tire = data.get("tire")
    if not isinstance(tire, dict):
        raise ModelError(f"{source}: missing table [tire]")
    size_text = size if size is not None else _need(tire, "size", f"{source} [tire]", str)
    tsize = size_text if isinstance(size_text, TireSize) else TireSize.parse(size_text)
    mats = data.get("materials")
    if not isinstance(mats, dict) or not mats:
        raise ModelError(f"{source}: missing table [materials] with at least one material")
    materials = {}
    for mname, m in mats.items():
        where = f"{source} [materials.{mname}]"
        iso = isinstance(m, dict) and ("E" in m or "nu" in m)
        vals = _numbers(m, _ISO_KEYS if iso else _MAT_KEYS, where,
                        f"{list(_MAT_KEYS)} (orthotropic) or {list(_ISO_KEYS)} (isotropic)")
        materials[mname] = _made(Isotropic if iso else Orthotropic, vals, where)
    plies = _parse_plies(data.get("plies", {}), source)
    regs = data.get("regions")
    if not isinstance(regs, list) or not regs:
        raise ModelError(f"{source}: missing array of tables [[regions]]")
    regions = []
    for k, r in enumerate(regs):
        where = f"{source} [[regions]] #{k + 1}"
        if not isinstance(r, dict):
            raise ModelError(f"{where}: must be a table")
        for key in _REGION_KEYS:
            if key not in r:
                raise ModelError(f"{where}: missing key '{key}'")
        if r["kind"] not in KINDS:
            raise ModelError(f"{where}: kind = {r['kind']!r} is not one of {list(KINDS)}")
        if "layers" in r:
            both = [k for k in _SMEARED_KEYS if k in r]
            if both:
                raise ModelError(f"{where}: give either 'layers' or {list(_SMEARED_KEYS)}, not both "
                                 f"(found {both}; a layered region's thickness is that of its layers)")
        else:
            for key in _SMEARED_KEYS:
                if key not in r:
                    raise ModelError(f"{where}: missing key '{key}' (or give 'layers')")
            if r["material"] not in materials:
                raise ModelError(f"{where}: material = {r['material']!r} is not defined; have {sorted(materials)}")
        pts = np.asarray(r["points"], float) if isinstance(r["points"], list) else None
        if pts is None or pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise ModelError(f"{where}: points must be a list of at least two [eta, zeta] pairs")
        if regions and not np.allclose(pts[0], regions[-1].points[-1]):
            raise ModelError(f"{where}: the first point {pts[0].tolist()} must repeat the last point "
                             f"{regions[-1].points[-1].tolist()} of region '{regions[-1].name}'")
        ang = float(r.get("fibre_angle", 0.0))
        if "layers" in r:
            sec = _parse_layers(r, materials, plies, where)
            regions.append(Region(str(r["name"]), r["kind"], sec, np.deg2rad(ang), pts))
            continue
        thick = _need(r, "thickness", where)
        try:
            sec = Section(float(thick), materials[r["material"]], float(r.get("shear_factor", 5.0 / 6.0)))
        except ModelError as exc:
            raise ModelError(f"{where}: {exc}") from None
        regions.append(Region(str(r["name"]), r["kind"], sec, np.deg2rad(ang), pts))
    settings = parse_settings(data.get("settings", {}), f"{source} [settings]")
    return TireDefinition(str(tire.get("name", tsize)), tsize, regions, source, settings)


def _flatten(table, prefix=""):
    """``{dotted name: value}`` of a (possibly nested) TOML table: a key written
    ``contact.friction.tread_stiffness = 2e8`` (bare dotted: nested tables) or
    ``"contact.friction.tread_stiffness" = 2e8`` (quoted) gives the same name."""
    out = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def parse_settings(table, where="[settings]"):
    """The ``[settings]`` table of a tire definition as ``{dotted name: value}``,
    checked against :class:`~tire_core.settings.Settings`: a name that is not a setting
    is refused naming it and listing the valid names, a bad value naming the setting
    (the check of :meth:`Settings.with_`)."""
    from .settings import Settings, describe
    if not isinstance(table, dict):
        raise ModelError(f"{where}: must be a table of dotted settings, e.g. "
                         "'contact.friction.tread_stiffness' = 2e8")
    flat = _flatten(table)
    valid = [row[0] for row in describe(Settings())]
    bad = [k for k in flat if k not in valid]
    if bad:
        raise ModelError(f"{where}: {', '.join(repr(k) for k in bad)} {'is not a setting' if len(bad) == 1 else 'are not settings'}; "
                         f"valid names: {', '.join(valid)}")
    for k, v in flat.items():
        if isinstance(v, (list, dict)):
            raise ModelError(f"{where}: {k} = {v!r} must be a number or a string")
    try:
        Settings().with_(**flat)
    except ModelError as exc:
        raise ModelError(f"{where}: {exc}") from None
    return flat


def _table(table, keys, where, expected):
    """Refuse a ``table`` that is not a table or has keys other than ``keys``."""
    if not isinstance(table, dict):
        raise ModelError(f"{where}: must be a table")
    unknown = set(table) - set(keys)
    if unknown:
        raise ModelError(f"{where}: unknown keys {sorted(unknown)}; expected {expected}")


def _numbers(table, keys, where, expected):
    """``{key: float}`` of a material table that must hold exactly ``keys``."""
    _table(table, keys, where, expected)
    return {k: float(_need(table, k, where)) for k in keys}


def _made(kind, values, where):
    """``kind(**values)``, a ValueError of it a ModelError that says where."""
    try:
        return kind(**values)
    except ModelError:
        raise
    except ValueError as exc:
        raise ModelError(f"{where}: {exc}") from None


def _parse_plies(plies, source):
    """The ``[plies.NAME]`` tables: cord-rubber ply materials (:class:`~tire_core.laminate.CordRubber`)."""
    if not isinstance(plies, dict):
        raise ModelError(f"{source}: 'plies' must be a table of [plies.NAME] tables")
    out = {}
    for pname, p in plies.items():
        where = f"{source} [plies.{pname}]"
        out[pname] = _made(CordRubber, _numbers(p, _PLY_KEYS, where, list(_PLY_KEYS)), where)
    return out


def _parse_layers(r, materials, plies, where):
    """The :class:`~tire_core.laminate.Laminate` of a region's ``layers``.

    Each layer is a table with ``ply = NAME`` (from [plies]) or ``material = NAME`` (from
    [materials]), ``thickness`` [m], ``angle`` [deg, default 0, from the region's N_1:
    0 circumferential, 90 meridional] and ``z`` [m], the position of its mid-plane
    outwards from the profile's mid-surface.  Without ``z`` in every layer, the layers are
    stacked in the order given from the inside (the cavity) out, centred.  The stack must
    be centred on the mid-surface (the outer surface of the contact is phi + h/2 d)."""
    layers = r["layers"]
    if not isinstance(layers, list) or not layers:
        raise ModelError(f"{where}: 'layers' must be a non-empty array of tables "
                         "{ ply = NAME or material = NAME, thickness = [m], angle = [deg], z = [m] }")
    has_z = ["z" in l for l in layers if isinstance(l, dict)]
    if any(has_z) and not all(has_z):
        raise ModelError(f"{where}: give 'z' in every layer or in none (then they are stacked from the inside out)")
    specs = []
    for k, l in enumerate(layers):
        lw = f"{where} layer {k + 1}"
        _table(l, _LAYER_KEYS, lw, list(_LAYER_KEYS))
        if ("ply" in l) == ("material" in l):
            raise ModelError(f"{lw}: give exactly one of 'ply' (a [plies] name: {sorted(plies)}) "
                             f"and 'material' (a [materials] name: {sorted(materials)})")
        if "ply" in l:
            mat = plies.get(l["ply"]) if isinstance(l["ply"], str) else None
            if mat is None:
                raise ModelError(f"{lw}: ply = {l['ply']!r} is not defined; have {sorted(plies)}")
        else:
            mat = materials.get(l["material"]) if isinstance(l["material"], str) else None
            if mat is None:
                raise ModelError(f"{lw}: material = {l['material']!r} is not defined; have {sorted(materials)}")
        t = float(_need(l, "thickness", lw))
        if not np.isfinite(t) or t <= 0.0:
            raise ModelError(f"{lw}: thickness = {t!r} must be > 0 [m]")
        ang = float(l["angle"]) if "angle" in l else 0.0
        if "angle" in l and (isinstance(l["angle"], bool) or not isinstance(l["angle"], (int, float))
                             or not np.isfinite(ang)):
            raise ModelError(f"{lw}: angle = {l['angle']!r} must be a finite number [deg]")
        z = float(_need(l, "z", lw)) if "z" in l else None
        specs.append((mat, np.deg2rad(ang), t, z))
    if not any(has_z):
        total = sum(t for _, _, t, _ in specs)
        bottom, placed = -0.5 * total, []
        for mat, ang, t, _ in specs:
            placed.append((mat, ang, t, bottom + 0.5 * t))
            bottom += t
        specs = placed
    try:
        lam = Laminate([Layer(*s) for s in specs], float(r.get("shear_factor", SHEAR_FACTOR)))
    except ValueError as exc:
        raise ModelError(f"{where}: {exc}") from None
    if abs(lam.top + lam.bottom) > _CENTRE_TOL:
        raise ModelError(f"{where}: the layers span z = [{lam.bottom:.6g}, {lam.top:.6g}] m; they must be centred "
                         "on the profile's mid-surface (the outer surface is phi + h/2 d): shift every z by "
                         f"{-0.5 * (lam.top + lam.bottom):.6g} m, or leave z out to stack them")
    return lam


def bundled_name(path):
    """The file name in tire_core/data of a bundled tire named ``path`` (a key of
    :data:`BUNDLED`; None: the default), else None (a path)."""
    if path is None:
        return DEFAULT_TIRE
    p = str(path)
    return BUNDLED.get(p) if p in BUNDLED and not os.path.exists(p) else None


def load_definition(path=None, size=None):
    """Read a tire definition: a bundled one by name (:data:`BUNDLED`: ``"calibrated"``,
    the default when ``path`` is None, ``"paper"``, ``"layered"``) or a TOML file path."""
    name = bundled_name(path)
    if name is not None:
        text = resources.files("tire_core.data").joinpath(name).read_text()
        source = f"<bundled {name}>"
    else:
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as exc:
            raise ModelError(f"cannot read tire definition {path!r}: {exc.strerror}; give a TOML file's path or "
                             f"a bundled tire by name: {', '.join(BUNDLED)}") from None
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{source}: not valid TOML ({exc})") from None
    return parse_definition(data, source, size)


def _resample(points, seg_region, n_regions, n_across, names=None):
    """Points along the spline through ``points`` with element counts per region by arc
    length, and the region of each element.

    With at least one element per region, each region gets its share of ``n_across``
    by arc length (at least one) and the region boundaries are nodes.  A mesh coarser
    than that (fewer elements across than regions, a quick look at a many-layered
    construction) is laid out evenly by arc length instead, each element taking the
    region at its middle; the regions that then get no element are named in a
    :class:`CoarseMeshWarning`."""
    from scipy.interpolate import CubicSpline
    d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    spl = CubicSpline(d, points, bc_type="natural")
    # arc length of the spline, finely sampled
    tt = np.linspace(0.0, d[-1], 4000)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(spl(tt), axis=0), axis=1))]
    # region end parameters: the knots where the region index changes
    ends = [0.0]
    for k in range(n_regions):
        last = np.flatnonzero(seg_region == k).max() + 1
        ends.append(d[last])
    s_end = np.interp(ends, tt, arc)
    lengths = np.diff(s_end)
    if n_across < n_regions:
        s_nodes = np.linspace(s_end[0], s_end[-1], n_across + 1)
        mid = 0.5 * (s_nodes[1:] + s_nodes[:-1])
        elem_region = np.clip(np.searchsorted(s_end, mid, side="right") - 1, 0, n_regions - 1)
        lost = sorted(set(range(n_regions)) - set(elem_region.tolist()))
        if lost:
            import warnings
            named = ", ".join(repr(names[k]) if names else str(k) for k in lost)
            warnings.warn(f"n_across = {n_across} is fewer elements across than the {n_regions} regions: the mesh "
                          f"is laid out evenly and the regions {named} (of {np.round(lengths[lost] * 1e3, 1).tolist()} "
                          f"mm) get no element, so their construction is left out; n_across >= {n_regions} "
                          f"resolves every region", CoarseMeshWarning, stacklevel=3)
        return spl(np.interp(s_nodes, arc, tt)), elem_region
    counts = np.maximum(1, np.round(n_across * lengths / lengths.sum()).astype(int))
    # the remainder goes to the longest region (the tread), so a symmetric profile stays symmetric
    counts[np.argmax(lengths)] += n_across - counts.sum()
    if counts.min() < 1:
        raise ModelError(f"n_across = {n_across} is too small for {n_regions} regions of lengths {np.round(lengths, 4).tolist()} m")
    s_nodes, elem_region = [s_end[0]], []
    for k in range(n_regions):
        s_nodes.extend(np.linspace(s_end[k], s_end[k + 1], counts[k] + 1)[1:])
        elem_region.extend([k] * counts[k])
    t_nodes = np.interp(s_nodes, arc, tt)
    return spl(t_nodes), np.array(elem_region)


class CoarseMeshWarning(UserWarning):
    """A mesh too coarse across the section to give every region of the tire definition
    an element (:class:`Tire`)."""


class Tire:
    """A tire shell model with its rim attachment.

    Attributes
    ----------
    model : ShellModel
    definition : TireDefinition
    n_around, n_across : int
    bead : (2 * n_around,) node indices of both bead rings (left ring first)
    region : (ne,) region index of each element;  kind : (ne,) 'tread'/'shoulder'/'sidewall'
    contact_elements : indices of tread and shoulder elements
    rim_centre : (3,) the rim centre in the reference configuration (the origin)
    """

    def __init__(self, definition, n_around=TIRE_CORE_MESH.n_around, n_across=TIRE_CORE_MESH.n_across):
        if int(n_around) < 8:
            raise ModelError(f"n_around = {n_around!r} must be >= 8")
        if int(n_across) < 2:
            raise ModelError(f"n_across = {n_across!r} must be >= 2 (elements across the section, bead to bead)")
        self.definition = definition
        self.n_around, self.n_across = int(n_around), int(n_across)
        prof, seg_region = definition.profile()
        pts, elem_region = _resample(prof, seg_region, len(definition.regions), self.n_across,
                                     [r.name for r in definition.regions])
        y, r = pts[:, 0], pts[:, 1]
        th = 2 * np.pi * np.arange(self.n_around) / self.n_around
        m1, m2 = self.n_around, self.n_across + 1
        # node (i around, j across) -> i + m1 * j
        nodes = np.empty((m2, m1, 3))
        nodes[..., 0] = r[:, None] * np.sin(th)[None, :]
        nodes[..., 1] = y[:, None]
        nodes[..., 2] = r[:, None] * np.cos(th)[None, :]
        nodes = nodes.reshape(-1, 3)
        i, j = np.meshgrid(np.arange(m1), np.arange(self.n_across), indexing="xy")
        i, j = i.ravel(), j.ravel()
        ip = (i + 1) % m1
        conn = np.stack([i + m1 * j, ip + m1 * j, ip + m1 * (j + 1), i + m1 * (j + 1)], axis=1)
        self.region = elem_region[j]
        self.kind = np.array([definition.regions[k].kind for k in self.region])
        sections = [reg.section for reg in definition.regions]
        angles = np.array([definition.regions[k].fibre_angle for k in self.region])
        self.model = ShellModel(nodes, conn, sections, section_index=self.region, fibre_angle=angles)
        self.bead = np.r_[np.arange(m1), np.arange(m1) + m1 * self.n_across]
        self.contact_elements = np.flatnonzero(np.isin(self.kind, ("tread", "shoulder")))
        self.rim_centre = np.zeros(3)
        self.profile = pts

    @property
    def settings(self):
        """The settings the tire is calibrated with, ``{dotted name: value}`` (its
        definition's ``[settings]``; empty if none): a copy."""
        return dict(self.definition.settings)

    def outer_surface(self, X, D):
        """The outer (tread) surface chi = phi + (h/2) d at the nodes, (nn, 3) [m] (paper eq. 15)."""
        return X + 0.5 * self.model.thickness_at_nodes()[:, None] * D

    def outer_radius_at(self, X, D):
        """Largest distance of the outer surface from the spin axis of the reference rim
        pose (the Y axis) [m]: the unloaded radius of an inflated state."""
        chi = self.outer_surface(X, D)
        return float(np.hypot(chi[:, 0], chi[:, 2]).max())

    @property
    def outer_radius(self):
        """Largest radius of the outer surface phi + h/2 d in the reference state [m]."""
        return self.outer_radius_at(self.model.X0, self.model.D0)

    def rim_band(self):
        """Quads from the left bead ring to the right one that close the cavity on the rim
        side, numbered with their normal towards the axle (out of the cavity)."""
        n = self.n_around
        i = np.arange(n)
        L = self.bead[:n]
        R = self.bead[n:]
        return np.stack([L[i], R[i], R[(i + 1) % n], L[(i + 1) % n]], axis=1)

    def mass(self):
        """Mass of the shell [kg]: density times thickness times area."""
        m = self.model
        return float((m.density * m.thickness * m.dA.sum(axis=1)).sum())

    def rim_load(self, X, D, r6, centre=None):
        """Force and moment that the tire puts on the rim [N, N m], about the rim centre.

        ``r6`` is the residual f_int - f_ext, whose value at the bead nodes is the force of
        the rim on the tire; the tire puts the opposite on the rim.  The moment includes
        the moments on the clamped bead directors, ``d x f_d``.
        """
        c = self.rim_centre if centre is None else np.asarray(centre, float)
        b = self.bead
        f = -r6[b, :3]
        fd = -r6[b, 3:]
        F = f.sum(axis=0)
        M = np.cross(X[b] - c, f).sum(axis=0) + np.cross(D[b], fd).sum(axis=0)
        return F, M


def build_tire(definition=None, size=None, n_around=TIRE_CORE_MESH.n_around, n_across=TIRE_CORE_MESH.n_across):
    """A :class:`Tire` from a definition (path, parsed definition, or None for the
    bundled 225/45 R17), optionally at another size string such as ``"205/55 R16"``."""
    if isinstance(definition, TireDefinition):
        d = definition if size is None else TireDefinition(definition.name, TireSize.parse(size),
                                                              definition.regions, definition.source,
                                                              dict(definition.settings))
    else:
        d = load_definition(definition, size)
    return Tire(d, n_around, n_across)
