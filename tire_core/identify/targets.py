"""The targets file of an identification: which tire to start from, the mesh, the
parameters to fit with their bounds, and the targets with their values, units and
weights (a TOML file; ``tire_core/data/targets_example.toml`` is an example).

::

    [identify]
    tire = "bundled"                 # or a tire definition TOML, relative to this file
    mesh = [32, 8]                   # elements around x across
    settings = { damping = 1.5e-4 }  # fixed dotted settings of the rig (optional), over the tire's own [settings]
    rig = { dt = 2e-4 }              # RigSettings fields (optional): dt, press_depth, ...

    [parameters."materials.tread.E1"]
    bounds = [1.5e8, 2.0e10]         # [lower, upper] in the parameter's unit (SI; degrees for angles)
    initial = "definition"           # or a number
    scale = "log"                    # optional: "log" (default for moduli and stiffnesses) or "linear"

    [[targets]]
    name = "radius growth"
    measure = "radius_growth"        # MEASURES below
    value = 2.0
    unit = "mm/bar"
    weight = 1.0                     # optional, default 1
    scale = 2.0                      # optional: the residual is weight (model - value) / scale, default |value|
    fit = true                       # false: a hold-out, evaluated for the report only
    pressures = [1.0e5, 2.0e5, 3.0e5]   # the measurement's conditions (SI), see MEASURES

Parameter names (:data:`PARAMETER_HELP`): ``materials.NAME.KEY`` (a material of the
definition, KEY one of its keys: E1 ... G23, density, or E, nu for an isotropic one; every
region of that material moves), ``plies.NAME.KEY`` (a cord-rubber ply: cord_E, ...),
``regions.PATTERN.KEY`` (the regions whose names match the shell-style PATTERN, e.g.
``sidewall_*``: KEY thickness [m], fibre_angle [deg], shear_factor, or a material key,
which then moves those regions only: their material is copied, named after the first
region), ``regions.PATTERN.layers.K.thickness`` / ``.angle`` (layer K, from 1, of a
layered region), and any numeric setting of :class:`~tire_core.settings.Settings` by its
dotted name (``contact.friction.tread_stiffness``, ``damping``, ``viscoelastic.loss_factor``).

Errors are :class:`~tire_core.errors.ModelError` naming the entry and what is valid.
"""
import copy
import fnmatch
import math
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources

from ..errors import ModelError
from ..rig import modal, rolling_tests, static_tests
from ..rig.context import RigSettings
from ..rolling import ROLLING_SETTINGS
from ..settings import describe
from ..tire import BUNDLED, DEFAULT_TIRE, bundled_name, parse_definition, parse_settings

#: material keys a region parameter may name (orthotropic, isotropic)
MATERIAL_KEYS = ("E1", "E2", "E3", "nu12", "nu13", "nu23", "G12", "G13", "G23", "density", "E", "nu")
PLY_KEYS = ("cord_E", "cord_nu", "cord_density", "rubber_E", "rubber_nu", "rubber_density", "diameter", "spacing")
REGION_KEYS = ("thickness", "fibre_angle", "shear_factor")
LAYER_KEYS = ("thickness", "angle")
#: keys whose parameters default to a log scale: moduli and stiffnesses
_LOG = ("E1", "E2", "E3", "G12", "G13", "G23", "E", "cord_E", "rubber_E", "tread_stiffness", "penalty")
PARAMETER_HELP = ("materials.NAME.KEY (KEY: E1, E2, E3, nu12, nu13, nu23, G12, G13, G23, density; E, nu of an "
                  "isotropic material), plies.NAME.KEY (KEY: " + ", ".join(PLY_KEYS) + "), regions.PATTERN.KEY "
                  "(KEY: thickness, fibre_angle, shear_factor or a material key), "
                  "regions.PATTERN.layers.K.thickness|angle, or a numeric setting such as "
                  "contact.friction.tread_stiffness, damping, viscoelastic.loss_factor")

_STIFF = "stiffness"
_ROLL = {"load": rolling_tests.ROLLING_LOAD, "speed": rolling_tests.ROLLING_SPEED,
         "pressure": rolling_tests.ROLLING_PRESSURE}


@dataclass(frozen=True)
class Measure:
    """A kind of target: its rig measurement, units (unit -> factor to SI), the
    conditions it takes with their defaults (None: required), and what it returns."""
    call: str                   # the rig measurement that gives it (tire_core.rig.MEASUREMENTS name)
    units: dict                 # unit -> factor: value [SI] = value [unit] * factor
    options: dict               # condition -> default (None: required)
    what: str
    choices: dict = field(default_factory=dict)     # condition -> allowed values


_LEN = {"mm": 1e-3, "m": 1.0}
#: the kinds of targets.  Conditions are SI (Pa, N, m, m/s), as in tire_core.rig
MEASURES = {
    "radius_growth": Measure("radius", {"mm/bar": 1e-8, "m/Pa": 1.0},
                             {"pressures": list(static_tests.RADIUS_PRESSURES)},
                             "least-squares slope of the unloaded radius over the pressures >= 1 bar"),
    "width_growth": Measure("radius", {"mm/bar": 1e-8, "m/Pa": 1.0},
                            {"pressures": list(static_tests.RADIUS_PRESSURES)},
                            "the same for the section width"),
    "load_deflection": Measure(_STIFF, {"N": 1.0, "kN": 1e3}, {"pressure": 2.5e5, "deflection": None},
                               "Fz on flat ground at a rim travel from first contact (deflection [m])"),
    "vertical_stiffness": Measure(_STIFF, {"N/mm": 1e3, "kN/mm": 1e6, "N/m": 1.0},
                                  {"pressure": 2.5e5, "load_range": list(static_tests.STIFFNESS_RANGE),
                                   "kind": "secant"},
                                  "vertical stiffness over load_range [N]: secant, or tangent at its middle",
                                  {"kind": ("secant", "tangent")}),
    "footprint_length": Measure("footprint", dict(_LEN), {"load": None, "pressure": static_tests.FOOTPRINT_PRESSURE},
                                "contact length 2a along the tread's centre line at a load [N]"),
    "footprint_width": Measure("footprint", dict(_LEN), {"load": None, "pressure": static_tests.FOOTPRINT_PRESSURE},
                               "contact width 2b at a load [N]"),
    "mode_frequency": Measure("modes", {"Hz": 1.0}, {"mode": None, "pressure": modal.MODES_PRESSURE,
                                                     "n_modes": modal.N_MODES},
                              "lowest natural frequency of a mode class, rim clamped (mode: e.g. 'wind-up', "
                              "'in-plane translation', 'lateral', 'yaw/camber', 'in-plane ring n=2')"),
    "kx_fz": Measure("kx", {"-": 1.0}, dict(_ROLL, distance=rolling_tests.KX_DISTANCE),
                     "longitudinal slip stiffness over the vertical load, Kx/Fz"),
    "kx": Measure("kx", {"N": 1.0, "kN": 1e3}, dict(_ROLL, distance=rolling_tests.KX_DISTANCE),
                  "longitudinal slip stiffness Kx [per unit slip]"),
    "rolling_resistance": Measure("rolling", {"-": 1.0, "N/kN": 1e-3, "kg/t": 1e-3},
                                  dict(_ROLL, distance=rolling_tests.RR_DISTANCE, by="power"),
                                  "rolling resistance coefficient at zero rim torque: by the power balance "
                                  "(dissipation / v Fz) or by the force (-Fx/Fz)", {"by": ("power", "force")}),
}
_TARGET_KEYS = ("name", "measure", "value", "unit", "weight", "scale", "fit")
_PARAM_KEYS = ("bounds", "initial", "scale")
_IDENTIFY_KEYS = ("tire", "size", "mesh", "settings", "rig", "fd_step", "max_evaluations", "ftol", "xtol", "gtol",
                  "workers", "sensitivity")
_RIG_KEYS = ("dt", "inflation_steps", "press_depth", "press_steps")


@dataclass
class Parameter:
    name: str
    kind: str                   # "definition" or "setting"
    slots: list                 # paths into the definition dict (kind "definition") or [dotted setting name]
    lower: float
    upper: float
    initial: float
    log: bool
    unit: str = ""

    def to_unit(self, value):
        """Normalised coordinate z in [0, 1] of a value."""
        if self.log:
            return (math.log(value) - math.log(self.lower)) / (math.log(self.upper) - math.log(self.lower))
        return (value - self.lower) / (self.upper - self.lower)

    def from_unit(self, z):
        z = min(max(float(z), 0.0), 1.0)
        if self.log:
            return math.exp(math.log(self.lower) + z * (math.log(self.upper) - math.log(self.lower)))
        return self.lower + z * (self.upper - self.lower)

    @property
    def span(self):
        """d(ln p)/dz for a log parameter, dp/dz for a linear one."""
        return math.log(self.upper / self.lower) if self.log else self.upper - self.lower


@dataclass
class Target:
    name: str
    measure: str
    value: float                # in ``unit``
    unit: str
    weight: float
    scale: float                # in ``unit``
    fit: bool
    options: dict               # the measurement's conditions (SI)

    @property
    def factor(self):
        return MEASURES[self.measure].units[self.unit]

    def call_key(self):
        """The rig measurement (name, conditions) this target reads; targets with the same
        key share one run per evaluation (footprints at one pressure share one run over
        all their loads)."""
        m, o = self.measure, self.options
        call = MEASURES[m].call
        if call == "radius":
            return ("radius", tuple(sorted(o["pressures"])))
        if call == _STIFF:
            return (_STIFF, o["pressure"])
        if call == "footprint":
            return ("footprint", o["pressure"])
        if call == "modes":
            return ("modes", o["pressure"], o["n_modes"])
        return (call, o["load"], o["speed"], o["pressure"], o["distance"])


@dataclass
class Problem:
    """A parsed targets file: everything an evaluation needs (plain data: it is sent to
    the worker processes)."""
    source: str
    definition: dict            # the tire definition's TOML dict (region materials copied where needed)
    definition_source: str
    size: object
    mesh: tuple
    settings: dict              # fixed dotted settings of the rig
    rig: dict                   # RigSettings fields
    parameters: list
    targets: list
    fd_step: float = 0.02
    max_evaluations: int = 60
    ftol: float = 1e-8
    xtol: float = 1e-6
    gtol: float = 1e-8
    workers: int = 1
    sensitivity: bool = True

    @property
    def fit_targets(self):
        return [t for t in self.targets if t.fit]

    def rig_settings(self, values):
        """RigSettings with the fixed settings and the setting parameters at ``values``
        (the tire's own settings, its definition's ``[settings]``, go under them when the
        rig is made: :meth:`~tire_core.rig.context.RigSettings.over_tire`)."""
        changes = dict(self.settings)
        for p, v in zip(self.parameters, values):
            if p.kind == "setting":
                changes[p.slots[0]] = float(v)
        return RigSettings.with_settings(changes, **self.rig)

    def definition_at(self, values):
        """The tire definition dict with the definition parameters at ``values``."""
        data = copy.deepcopy(self.definition)
        for p, v in zip(self.parameters, values):
            if p.kind == "definition":
                for path in p.slots:
                    _set(data, path, float(v))
        return data

    @property
    def initial(self):
        return [p.initial for p in self.parameters]


def _get(data, path):
    for k in path:
        data = data[k]
    return data


def _set(data, path, v):
    _get(data, path[:-1])[path[-1]] = v


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def load_targets(path):
    """A :class:`Problem` from a targets file."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise ModelError(f"cannot read targets file {path!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: not valid TOML ({exc})") from None
    return parse_targets(data, str(path))


def parse_targets(data, source="<targets>"):
    """A :class:`Problem` from the dict of a targets file (paths relative to ``source``'s folder)."""
    if not isinstance(data, dict):
        raise ModelError(f"{source}: a targets file must be a TOML table")
    unknown = sorted(set(data) - {"identify", "parameters", "targets"})
    if unknown:
        raise ModelError(f"{source}: unknown tables {unknown}; expected [identify], [parameters.NAME], [[targets]]")
    ident = data.get("identify", {})
    if not isinstance(ident, dict):
        raise ModelError(f"{source}: [identify] must be a table")
    bad = sorted(set(ident) - set(_IDENTIFY_KEYS))
    if bad:
        raise ModelError(f"{source} [identify]: unknown keys {bad}; expected {list(_IDENTIFY_KEYS)}")
    where = f"{source} [identify]"
    # the tire definition
    tire = ident.get("tire", "bundled")
    if not isinstance(tire, str):
        raise ModelError(f"{where}: tire = {tire!r} must be 'bundled', the name of a bundled tire "
                         f"({', '.join(BUNDLED)}) or a path to a tire definition TOML")
    name = DEFAULT_TIRE if tire == "bundled" else bundled_name(tire)
    if name is not None:
        text = resources.files("tire_core.data").joinpath(name).read_text()
        dsource = f"<bundled {name}>"
    else:
        tpath = tire if os.path.isabs(tire) else os.path.join(os.path.dirname(os.path.abspath(source)), tire)
        try:
            with open(tpath, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as exc:
            raise ModelError(f"{where}: tire = {tire!r}: cannot read {tpath!r} ({exc.strerror})") from None
        dsource = tpath
    try:
        definition = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{where}: tire {dsource}: not valid TOML ({exc})") from None
    size = ident.get("size")
    parse_definition(definition, dsource, size)          # the starting definition must be valid
    mesh = ident.get("mesh", [32, 8])
    if not (isinstance(mesh, list) and len(mesh) == 2 and all(isinstance(m, int) and not isinstance(m, bool)
                                                              for m in mesh) and mesh[0] >= 8 and mesh[1] >= 2):
        raise ModelError(f"{where}: mesh = {mesh!r} must be [n_around, n_across], integers, n_around >= 8, "
                         "e.g. [32, 8]")
    settings = ident.get("settings", {})
    if not isinstance(settings, dict):
        raise ModelError(f"{where}: settings must be a table of dotted settings, e.g. {{ damping = 1.5e-4 }}")
    try:
        ROLLING_SETTINGS.with_(**settings)
    except ModelError as exc:
        raise ModelError(f"{where}: settings: {exc}") from None
    rig = ident.get("rig", {})
    if not isinstance(rig, dict) or set(rig) - set(_RIG_KEYS):
        raise ModelError(f"{where}: rig = {rig!r} must be a table with keys from {list(_RIG_KEYS)}")
    for k, v in rig.items():
        steps = k.endswith("_steps")
        if not _number(v) or v <= 0 or (steps and (not isinstance(v, int) or v < 1)):
            raise ModelError(f"{where}: rig.{k} = {v!r} must be {'an integer >= 1' if steps else 'a number > 0'} "
                             f"({'load steps' if steps else '[s]' if k == 'dt' else '[m]'})")
    opts = {}
    for k, lo, kind in (("fd_step", 0.0, float), ("ftol", 0.0, float), ("xtol", 0.0, float), ("gtol", 0.0, float),
                        ("max_evaluations", 1, int), ("workers", 1, int)):
        if k in ident:
            v = ident[k]
            if not _number(v) or (kind is int and v != int(v)) or v < lo or (kind is float and v <= 0):
                raise ModelError(f"{where}: {k} = {v!r} must be a {'positive integer' if kind is int else 'number > 0'}")
            opts[k] = kind(v)
    if "fd_step" in opts and opts["fd_step"] >= 0.5:
        raise ModelError(f"{where}: fd_step = {opts['fd_step']!r} is a share of each parameter's normalised range: "
                         "it must be below 0.5 (default 0.02)")
    if "sensitivity" in ident:
        if not isinstance(ident["sensitivity"], bool):
            raise ModelError(f"{where}: sensitivity = {ident['sensitivity']!r} must be true or false")
        opts["sensitivity"] = ident["sensitivity"]
    parameters = _parse_parameters(data.get("parameters"), definition, settings, source)
    targets = _parse_targets(data.get("targets"), source, rig)
    if not any(t.fit for t in targets):
        raise ModelError(f"{source}: every target has fit = false: at least one target must be fitted")
    if sum(t.fit for t in targets) < 1:
        raise ModelError(f"{source}: no targets to fit")
    return Problem(str(source), definition, dsource, size, (int(mesh[0]), int(mesh[1])), dict(settings), dict(rig),
                   parameters, targets, **opts)


# -- parameters -------------------------------------------------------------------------------
def _parse_parameters(table, definition, fixed_settings, source):
    if not isinstance(table, dict) or not table:
        raise ModelError(f"{source}: no [parameters.NAME] tables: give at least one parameter to fit, e.g. "
                         f"[parameters.\"materials.tread.E1\"] with bounds = [lower, upper]; names: {PARAMETER_HELP}")
    out = []
    taken = {}
    for name, spec in table.items():
        where = f"{source} [parameters.\"{name}\"]"
        if not isinstance(spec, dict):
            raise ModelError(f"{where}: must be a table with bounds = [lower, upper] and optionally initial, scale")
        bad = sorted(set(spec) - set(_PARAM_KEYS))
        if bad:
            raise ModelError(f"{where}: unknown keys {bad}; expected {list(_PARAM_KEYS)}")
        kind, slots, current, unit, leaf = _resolve(name, definition, where)
        if kind == "setting":       # the targets' fixed value, else the tire's own ([settings]), else the rig's
            own = parse_settings(definition.get("settings", {}), f"{source}: the tire's [settings]")
            if name in fixed_settings:
                current = [fixed_settings[name]]
            elif name in own:
                current = [own[name]]
        for s in slots:
            key = tuple(s)
            if key in taken:
                raise ModelError(f"{where}: sets the same value as [parameters.\"{taken[key]}\"] "
                                 f"({'.'.join(str(x) for x in s)})")
            taken[key] = name
        b = spec.get("bounds")
        if not (isinstance(b, list) and len(b) == 2 and all(_number(x) for x in b) and b[0] < b[1]):
            raise ModelError(f"{where}: bounds = {b!r} must be [lower, upper] with lower < upper [{unit}]")
        lo, hi = float(b[0]), float(b[1])
        scale = spec.get("scale", "log" if leaf in _LOG else "linear")
        if scale not in ("log", "linear"):
            raise ModelError(f"{where}: scale = {scale!r} is not one of 'log', 'linear'")
        if scale == "log" and lo <= 0:
            raise ModelError(f"{where}: a log-scale parameter needs bounds > 0, got {b!r}; "
                             "give scale = \"linear\" or a positive lower bound")
        init = spec.get("initial", "definition")
        if init == "definition":
            values = sorted(set(float(v) for v in current))
            if len(values) != 1:
                raise ModelError(f"{where}: initial = 'definition' is ambiguous: the matched entries hold {values}; "
                                 "give a number")
            init = values[0]
        elif not _number(init):
            raise ModelError(f"{where}: initial = {init!r} must be a number or \"definition\"")
        init = float(init)
        if not lo <= init <= hi:
            raise ModelError(f"{where}: initial value {init:g} is outside bounds [{lo:g}, {hi:g}]")
        out.append(Parameter(name, kind, slots, lo, hi, init, scale == "log", unit))
    return out


def _units_of(leaf):
    if leaf in ("thickness", "diameter", "spacing"):
        return "m"
    if leaf in ("fibre_angle", "angle"):
        return "deg"
    if leaf.startswith(("density", "cord_density", "rubber_density")):
        return "kg/m^3"
    if leaf.startswith(("E", "G", "cord_E", "rubber_E")):
        return "Pa"
    return "-"


def _resolve(name, definition, where):
    """(kind, slots, current values, unit, leaf key) of a parameter name."""
    parts = name.split(".")
    head = parts[0]
    mats = definition.setdefault("materials", {})
    if head == "materials":
        if len(parts) != 3:
            raise ModelError(f"{where}: '{name}' is not materials.NAME.KEY")
        m, k = parts[1], parts[2]
        if m not in mats:
            raise ModelError(f"{where}: there is no material {m!r}; the definition has {sorted(mats)}")
        if k not in mats[m]:
            raise ModelError(f"{where}: material {m!r} has no key {k!r}; it has {sorted(mats[m])}")
        return "definition", [["materials", m, k]], [mats[m][k]], _units_of(k), k
    if head == "plies":
        plies = definition.get("plies", {})
        if len(parts) != 3:
            raise ModelError(f"{where}: '{name}' is not plies.NAME.KEY")
        if parts[1] not in plies:
            raise ModelError(f"{where}: there is no ply {parts[1]!r}; the definition has {sorted(plies)}")
        if parts[2] not in PLY_KEYS:
            raise ModelError(f"{where}: ply key {parts[2]!r} is not one of {list(PLY_KEYS)}")
        return "definition", [["plies", parts[1], parts[2]]], [plies[parts[1]][parts[2]]], _units_of(parts[2]), parts[2]
    if head == "regions":
        return _resolve_region(name, parts, definition, where)
    # a setting
    obj = ROLLING_SETTINGS
    try:
        for p in parts:
            obj = getattr(obj, p)
    except AttributeError:
        obj = None
    if not _number(obj):
        raise ModelError(f"{where}: '{name}' is not a parameter; parameters are {PARAMETER_HELP}")
    if not isinstance(obj, float):
        raise ModelError(f"{where}: the setting '{name}' is an integer, not a parameter to fit")
    if name == "pressure.inflation":
        raise ModelError(f"{where}: the inflation pressure is each measurement's condition ('pressure' of a "
                         "target), not a parameter")
    unit = {row[0]: row[2] for row in describe(ROLLING_SETTINGS)}.get(name, "")
    return "setting", [name], [obj], unit, parts[-1]


def _resolve_region(name, parts, definition, where):
    regs = definition.get("regions", [])
    names = [str(r.get("name")) for r in regs]
    if len(parts) < 3:
        raise ModelError(f"{where}: '{name}' is not regions.PATTERN.KEY")
    pattern = parts[1]
    hit = [i for i, n in enumerate(names) if fnmatch.fnmatchcase(n, pattern)]
    if not hit:
        raise ModelError(f"{where}: no region matches {pattern!r}; the regions are {names}")
    rest = parts[2:]
    if rest[0] == "layers":
        if len(rest) != 3 or not rest[1].isdigit() or rest[2] not in LAYER_KEYS:
            raise ModelError(f"{where}: '{name}' is not regions.PATTERN.layers.K.KEY with K from 1 and KEY one "
                             f"of {list(LAYER_KEYS)}")
        k = int(rest[1]) - 1
        slots, cur = [], []
        for i in hit:
            layers = regs[i].get("layers")
            if not isinstance(layers, list):
                raise ModelError(f"{where}: region {names[i]!r} is not layered (it has material and thickness): "
                                 f"use regions.{names[i]}.thickness")
            if not 0 <= k < len(layers):
                raise ModelError(f"{where}: region {names[i]!r} has {len(layers)} layers, not layer {k + 1}")
            if rest[2] == "thickness" and any("z" in l for l in layers):
                raise ModelError(f"{where}: region {names[i]!r} places its layers by z, so a layer's thickness "
                                 "cannot change alone (the stack must stay centred); leave z out to stack them")
            slots.append(["regions", i, "layers", k, rest[2]])
            cur.append(layers[k].get(rest[2], 0.0))
        return "definition", slots, cur, _units_of(rest[2]), rest[2]
    if len(rest) != 1:
        raise ModelError(f"{where}: '{name}' is not regions.PATTERN.KEY")
    key = rest[0]
    if key in REGION_KEYS:
        slots, cur = [], []
        for i in hit:
            if key == "thickness" and "layers" in regs[i]:
                raise ModelError(f"{where}: region {names[i]!r} is layered: its thickness is its layers'; use "
                                 f"regions.{names[i]}.layers.K.thickness")
            slots.append(["regions", i, key])
            cur.append(regs[i].get(key, {"fibre_angle": 0.0, "shear_factor": 5.0 / 6.0}.get(key)))
        return "definition", slots, cur, _units_of(key), key
    if key not in MATERIAL_KEYS:
        raise ModelError(f"{where}: region key {key!r} is not one of {list(REGION_KEYS)} or a material key "
                         f"{list(MATERIAL_KEYS)}")
    mats = definition["materials"]
    by_mat = {}
    for i in hit:
        if "layers" in regs[i]:
            raise ModelError(f"{where}: region {names[i]!r} is layered: name its materials or plies "
                             "(materials.NAME.KEY, plies.NAME.KEY)")
        by_mat.setdefault(regs[i]["material"], []).append(i)
    slots, cur = [], []
    for m, idx in by_mat.items():
        if key not in mats[m]:
            raise ModelError(f"{where}: material {m!r} of region {names[idx[0]]!r} has no key {key!r}; "
                             f"it has {sorted(mats[m])}")
        users = [i for i, r in enumerate(regs) if r.get("material") == m]
        target = m
        if set(users) != set(idx):          # other regions share it: these regions get their own copy
            target = f"{m}_{names[idx[0]]}"
            while target in mats:
                target += "_"
            mats[target] = copy.deepcopy(mats[m])
            for i in idx:
                regs[i]["material"] = target
        slots.append(["materials", target, key])
        cur.append(mats[target][key])
    return "definition", slots, cur, _units_of(key), key


# -- targets --------------------------------------------------------------------------------------
def _parse_targets(items, source, rig):
    if not isinstance(items, list) or not items:
        raise ModelError(f"{source}: no [[targets]]: give at least one, with name, measure (one of "
                         f"{', '.join(MEASURES)}), value and unit")
    out, names = [], set()
    depth = float(rig.get("press_depth", RigSettings.press_depth))
    for n, t in enumerate(items):
        where = f"{source} [[targets]] #{n + 1}"
        if not isinstance(t, dict):
            raise ModelError(f"{where}: must be a table")
        if "name" in t:
            where += f" {t['name']!r}"
        m = t.get("measure")
        if m not in MEASURES:
            raise ModelError(f"{where}: measure = {m!r} is not one of {list(MEASURES)}")
        spec = MEASURES[m]
        bad = sorted(set(t) - set(_TARGET_KEYS) - set(spec.options))
        if bad:
            raise ModelError(f"{where}: unknown keys {bad}; a {m} target takes {list(_TARGET_KEYS)} and the "
                             f"conditions {list(spec.options)}")
        name = t.get("name", f"{m} #{n + 1}")
        if not isinstance(name, str) or name in names:
            raise ModelError(f"{where}: name = {name!r} must be a string, unique among the targets")
        names.add(name)
        if not _number(t.get("value")):
            raise ModelError(f"{where}: value = {t.get('value')!r} must be a finite number")
        unit = t.get("unit")
        if unit not in spec.units:
            raise ModelError(f"{where}: unit = {unit!r} is not one of {list(spec.units)} for {m}")
        w = t.get("weight", 1.0)
        if not _number(w) or w < 0:
            raise ModelError(f"{where}: weight = {w!r} must be a number >= 0")
        value = float(t["value"])
        sc = t.get("scale", abs(value))
        if not _number(sc) or sc <= 0:
            raise ModelError(f"{where}: scale = {sc!r} must be a number > 0 [{unit}] (the default |value| is 0 "
                             "for a zero target: give a scale)")
        fit = t.get("fit", True)
        if not isinstance(fit, bool):
            raise ModelError(f"{where}: fit = {fit!r} must be true or false")
        opts = {}
        for k, default in spec.options.items():
            v = t.get(k, default)
            if v is None:
                raise ModelError(f"{where}: a {m} target needs '{k}' ({spec.what})")
            opts[k] = _condition(k, v, spec, where, depth)
        out.append(Target(name, m, value, unit, float(w), float(sc), fit, opts))
    return out


def _condition(k, v, spec, where, depth):
    if k in spec.choices:
        if v not in spec.choices[k]:
            raise ModelError(f"{where}: {k} = {v!r} is not one of {list(spec.choices[k])}")
        return v
    if k == "mode":
        ok = (v in modal.REFERENCE_MODES or v == "breathing n=0"
              or any(v.startswith(p) and v[len(p):].isdigit() for p in ("in-plane ring n=", "out-of-plane ring n="))
              if isinstance(v, str) else False)
        if not ok:
            raise ModelError(f"{where}: mode = {v!r} is not a mode class: one of {list(modal.REFERENCE_MODES)}, "
                             "'breathing n=0', 'in-plane ring n=N', 'out-of-plane ring n=N'")
        return v
    if k in ("pressures", "load_range"):
        if not (isinstance(v, list) and len(v) >= 2 and all(_number(x) and x >= 0 for x in v)):
            raise ModelError(f"{where}: {k} = {v!r} must be a list of at least two numbers >= 0 "
                             f"[{'Pa' if k == 'pressures' else 'N'}]")
        if k == "load_range" and (len(v) != 2 or v[0] >= v[1]):
            raise ModelError(f"{where}: load_range = {v!r} must be [low, high] [N] with low < high")
        if k == "pressures" and sum(x >= 1e5 - 1e-9 for x in v) < 2:
            raise ModelError(f"{where}: pressures = {v!r}: the growth is the slope over the pressures >= 1 bar "
                             "(1e5 Pa); give at least two of them")
        return [float(x) for x in v]
    if k == "n_modes":
        if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
            raise ModelError(f"{where}: n_modes = {v!r} must be an integer >= 1")
        return v
    if not _number(v) or v < 0 or (k in ("load", "speed", "distance", "deflection") and v <= 0):
        unit = {"pressure": "Pa", "load": "N", "speed": "m/s", "distance": "m", "deflection": "m"}.get(k, "")
        raise ModelError(f"{where}: {k} = {v!r} must be a number {'>= 0' if k == 'pressure' else '> 0'} [{unit}] "
                         "(conditions are SI)")
    if k == "deflection" and v >= depth:
        raise ModelError(f"{where}: deflection = {v!r} m is beyond the rig's press-down depth {depth:g} m "
                         "(conditions are SI: 10 mm is 0.010); raise [identify] rig.press_depth")
    if k == "pressure" and v > 1e7:
        raise ModelError(f"{where}: pressure = {v!r} Pa is above 100 bar: conditions are SI (2.5 bar is 2.5e5)")
    return float(v)
