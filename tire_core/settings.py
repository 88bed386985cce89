"""Settings of a tire on its rim, with their defaults, units and sources in one place.

Each setting is a field of a frozen dataclass whose metadata gives its unit, what values
are valid and where its default comes from; :func:`describe` lists them all.  A value
that is not valid is refused when the object is made (:class:`~tire_core.errors.ModelError`
naming the setting, the value and what is valid)::

    >>> from tire_core.settings import Settings, ContactSettings
    >>> s = Settings(contact=ContactSettings(points_per_edge=3))
    >>> s.contact.points_per_edge, s.contact.friction.model
    (3, 'brush')
    >>> ContactSettings(penalty=-1.0)
    Traceback (most recent call last):
    ...
    tire_core.errors.ModelError: contact penalty = -1.0 must be finite and > 0 [N/m^3] (setting contact.penalty)

The groups:

* :class:`FrictionSettings` -- the friction law of the contact points;
* :class:`ContactSettings` -- the penalty contact with the road (and its friction);
* :class:`PressureSettings` -- the inflation pressure (one cavity semantics, stated there);
* :class:`SolverSettings` -- the time stepping: step, Newton tolerance and limits, the
  plausibility limits of the rim inputs and how they are extrapolated;
* :class:`ViscoelasticSettings` -- the rubber damping with a constant loss factor;
* :class:`Settings` -- all of them, with the shell's damping and gravity: what
  :class:`~tire_core.tire_on_rim.TireOnRim` is made from;
* :class:`MeshSettings` -- the resolution of the revolved mesh (:data:`TIRE_CORE_MESH`
  for the standalone solver, :data:`COSIM_MESH` for the FMU and the co-simulation).

:meth:`Settings.from_fmu` and :meth:`Settings.fmu_values` translate from and to the FMU's
parameter names (:data:`FMU_NAMES`).
"""
import math
from dataclasses import dataclass, field, fields, is_dataclass, replace

from .errors import ModelError
from .viscoelastic import make_prony

#: standard gravity [m/s^2] (ISO 80000-3)
STANDARD_GRAVITY = 9.80665
#: a guess of the tire's static vertical stiffness [N/m], 250 N/mm: the default tire at
#: 2.5 bar (tests/test_tire.py).  Only a start: the secant iteration of an
#: initialization at a vertical load starts from it, and the co-simulation master
#: estimates the static deflection from it for the initial spin
VERTICAL_STIFFNESS_GUESS = 2.5e5


def _setting(default, unit, valid, source, label):
    """A dataclass field with its unit, validity, source and a label for messages as
    metadata.  ``valid``: ``"> 0"``, ``">= 0"``, ``"int >= n"`` or a tuple of the
    allowed strings."""
    return field(default=default, metadata={"unit": unit, "valid": valid, "source": source, "label": label})


def _group(cls):
    return field(default_factory=cls, metadata={"group": True})


def _check(prefix, obj):
    """Validate every field of a settings object against its metadata; ints and floats
    are stored as such (1 -> 1.0 for a float setting)."""
    for f in fields(obj):
        v = getattr(obj, f.name)
        name = f"{prefix}.{f.name}" if prefix else f.name
        if f.metadata.get("group"):
            if not isinstance(v, f.default_factory):
                raise ModelError(f"{name} must be a {f.default_factory.__name__}, got {type(v).__name__}")
            continue
        valid, unit, label = f.metadata["valid"], f.metadata["unit"], f.metadata["label"]
        if isinstance(valid, tuple):
            if v not in valid:
                raise ModelError(f"{label} {v!r} is not one of {', '.join(valid)} (setting {name})")
            continue
        number = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if valid.startswith("int"):
            lo = int(valid.split(">=")[1])
            if not number or v != int(v) or v < lo:
                raise ModelError(f"{label} = {v!r} must be an integer >= {lo} (setting {name})")
            object.__setattr__(obj, f.name, int(v))
            continue
        if not (number and (v > 0 if valid == "> 0" else v >= 0)):
            raise ModelError(f"{label} = {v!r} must be finite and {valid} [{unit}] (setting {name})")
        object.__setattr__(obj, f.name, float(v))



#: spin inertia [kg m^2] of the rim, hub and brake disc that a free-spinning wheel turns
#: with the tire (the tire's own inertia, 0.80 / 0.86 kg m^2 for the paper's / the calibrated tire, is in the shell
#: model): the quarter car's I_w, ``cosim.vehicle.QuarterCar.spin_inertia``, its estimate
#: for a 17-inch alloy wheel with a 300 mm disc (cosim/vehicle.py).  tire_core does not
#: import cosim; tests/test_free_spin.py checks that the two agree.
SPIN_INERTIA = 0.6

@dataclass(frozen=True)
class FrictionSettings:
    """Friction between the tread and the road (:class:`tire_core.contact.Contact`).

    Friction acts in dynamics only; static press-downs are frictionless."""
    coefficient: float = _setting(1.0, "-", ">= 0",
                                  "dry asphalt, Pacejka 2012 ch. 1: peak coefficients 0.8-1.2", "friction coefficient")
    model: str = _setting("brush", "-", ("brush", "viscous"),
                          "README 'Friction: the brush law': the brush law refactorizes 4x less often than "
                          "the viscous one and its slip stiffness does not grow with speed", "friction model")
    tread_stiffness: float = _setting(1.0e8, "N/m^3", "> 0",
                                      "brush law: tread rubber's shear modulus (about 1 MPa) over its depth "
                                      "(about 10 mm)", "tread stiffness")
    v_reg: float = _setting(0.05, "m/s", "> 0",
                            "viscous law: below it friction is viscous; at 20 km/h the slip stiffness is then "
                            "110 F_z", "regularisation velocity v_reg")

    def __post_init__(self):
        _check("contact.friction", self)


@dataclass(frozen=True)
class ContactSettings:
    """Penalty contact of the outer surface with the road (paper eq. 15-19)."""
    points_per_edge: int = _setting(4, "-", "int >= 2",
                                    "in-element points (DESIGN.md point 5): on 96 x 20, 3 per edge (10.5 mm "
                                    "apart) put a -1000 N excursion into the 20 km/h cleat's Fx that 4 (7 mm) "
                                    "and the 128 x 26 mesh do not show; 2 = the paper's nodal rule", "contact points per edge")
    penalty: float = _setting(2.0e9, "N/m^3", "> 0",
                              "keeps the penetration below about 1 mm at the rated load of the default tire "
                              "(tests/test_tire.py); footprint pressures 0.2-0.4 MPa mean, 1 MPa peak", "contact penalty")
    friction: FrictionSettings = _group(FrictionSettings)

    def __post_init__(self):
        _check("contact", self)


@dataclass(frozen=True)
class PressureSettings:
    """Inflation pressure: a constant gauge pressure on a closed cavity.

    The one cavity semantics of tire_core: the rim band (:meth:`tire_core.tire.Tire.rim_band`)
    closes the cavity between the beads, and the air presses on it as on the shell, at
    the same constant gauge pressure, in the static inflation, in the static press-down
    and in the dynamics.  The air's force on the rim band goes to the bead nodes, and
    so into the rim force, as the rim passes it on; the load is conservative with the
    potential ``-p V`` (V the cavity volume), which the time integrator keeps exactly.
    In statics the band's nodes are the held beads, so the band changes the bead
    reactions only, by forces with no resultant and no moment about the axle; the
    equilibrium of the shell is that of an open cavity.  The pressure does not follow a
    gas law: a press-down changes the volume by well under 1 %, and the pressure of an
    isothermal gas by about as much.
    """
    inflation: float = _setting(2.5e5, "Pa", ">= 0", "passenger-car cold inflation, 2.5 bar gauge", "inflation pressure")
    inflation_steps: int = _setting(4, "-", "int >= 1",
                                    "load steps of the static inflation 0 -> p; the solver halves as needed", "inflation load steps")

    def __post_init__(self):
        _check("pressure", self)


@dataclass(frozen=True)
class SolverSettings:
    """The time stepping of a tire on a moving rim."""
    dt: float = _setting(1e-4, "s", "> 0",
                         "resolves the belt modes up to about 500 Hz with 20 steps per period and a 20 mm cleat "
                         "at 40 km/h with 18 steps; README table 'Time step, mesh and cost'", "internal step dt")
    rtol: float = _setting(1e-3, "-", "> 0",
                           "Newton tolerance relative to the force scale (about 6.6 kN at 2.5 bar): in the 20 km/h "
                           "cleat run it moves Fx and Fz by less than the time-step error, in a quarter of the "
                           "iterations of 1e-6 (bench/study_cleat.py prints the figures)", "Newton tolerance rtol")
    max_iterations: int = _setting(20, "-", "int >= 1", "Newton iterations allowed per internal step", "max_iterations")
    contraction: float = _setting(
        0.7, "-", "> 0",
        "a kept factorization is refreshed when an iteration does not cut the residual to this fraction: 0.7 in "
        "the standalone cleat run of bench/bench_cleat.py (96 x 20, dt 5e-4: 2.7 iterations and 0.08 "
        "factorizations a step; 0.3 took 2.0 and 0.23 and 1.3 times as long); the FMU's is 0.3 "
        "(COSIM_SETTINGS)", "contraction")
    max_halvings: int = _setting(4, "-", "int >= 0",
                                 "halvings of a failing internal step before the communication step is refused", "max_halvings")
    max_rim_acceleration: float = _setting(
        1.0e3, "m/s^2", "> 0",
        "about 100 g: a hub sees some 10 g over a cleat or a pothole; a mismatch d of the inputs over a step h "
        "needs 2 d / h^2, a zero-order hold of a rim accelerating at a leaves a h^2 / 2", "max_rim_acceleration")
    max_rim_angular_acceleration: float = _setting(
        1.0e5, "rad/s^2", "> 0",
        "braking from 100 km/h to lock in 50 ms takes some 2e3; over a cleat the quarter car's wheel swings at "
        "1e3-1e4 with the tire's wind-up mode; spin inputs left at zero at 100 km/h jump by 1.8e5", "max_rim_angular_acceleration")
    rim_extrapolation: str = _setting(
        "second", "-", ("second", "end"),
        "tire_core.rim.RimMotion: second = the inputs are the rim's state at the step's start, extrapolated to "
        "second order; end = its state at the step's end (a Gauss-Seidel master's)", "rim extrapolation")

    def __post_init__(self):
        _check("solver", self)
        if self.contraction >= 1.0:
            raise ModelError(f"contraction = {self.contraction!r} must be below 1: the residual must fall for a kept "
                             f"factorization to be kept (setting solver.contraction)")


@dataclass(frozen=True)
class ViscoelasticSettings:
    """Rubber damping with a loss factor that does not grow with frequency: a Prony
    series on the section stiffness fitted to a constant loss factor over a band
    (:mod:`tire_core.viscoelastic`), beside or instead of the Kelvin-Voigt ``damping``."""
    loss_factor: float = _setting(0.0, "-", ">= 0",
                                  "0 = off (the default until the calibration of issue 16); tread and sidewall "
                                  "compounds have tan delta 0.1-0.25 at 10-100 Hz (e.g. Gent, Engineering with "
                                  "Rubber, 3rd ed., 2012, ch. 4); it must be below 1", "loss factor")
    band_low: float = _setting(1.0, "Hz", "> 0",
                               "a rolling tire's strain cycle is once a revolution: 2.7 Hz at 5 m/s", "band_low")
    band_high: float = _setting(2000.0, "Hz", "> 0",
                                "the cleat's edges pass a point of the tread in about 0.5 ms at 20 km/h",
                                "band_high")
    terms_per_decade: int = _setting(2, "-", "int >= 1",
                                     "relaxation times per decade of frequency: 2 hold the loss factor within 5 % "
                                     "across the band (tests/test_viscoelastic.py)", "terms_per_decade")

    def __post_init__(self):
        _check("viscoelastic", self)
        if self.loss_factor >= 1.0:
            raise ModelError(f"viscoelastic loss factor = {self.loss_factor!r} must be below 1 (rubber: 0.05-0.3) "
                             f"(setting viscoelastic.loss_factor)")
        if self.band_high <= self.band_low:
            raise ModelError(f"viscoelastic band [{self.band_low!r}, {self.band_high!r}] Hz must have band_low < "
                             f"band_high (settings viscoelastic.band_low, viscoelastic.band_high)")

    def prony(self):
        """The :class:`~tire_core.viscoelastic.Prony` series, or None when off."""
        return make_prony(self.loss_factor, self.band_low, self.band_high, self.terms_per_decade)


@dataclass(frozen=True)
class Settings:
    """Everything a :class:`~tire_core.tire_on_rim.TireOnRim` is made from, but the tire
    and the road."""
    pressure: PressureSettings = _group(PressureSettings)
    contact: ContactSettings = _group(ContactSettings)
    solver: SolverSettings = _group(SolverSettings)
    damping: float = _setting(1.5e-4, "s", ">= 0",
                              "Kelvin-Voigt damping time: rubber loss factors 0.1-0.2; beta omega / 2 = 0.05 at "
                              "100 Hz, the first belt modes, so the ringing after a cleat decays in a few periods", "damping time")
    viscoelastic: ViscoelasticSettings = _group(ViscoelasticSettings)
    gravity: float = _setting(STANDARD_GRAVITY, "m/s^2", ">= 0",
                              "on the tire's own mass along -Z, ISO 80000-3 standard gravity; 0 switches it off", "gravity")

    def __post_init__(self):
        _check("", self)

    def with_(self, **changes):
        """A copy with settings changed by dotted name, e.g.
        ``s.with_(**{"contact.friction.coefficient": 0.8, "gravity": 0.0})``."""
        return _replace_dotted(self, changes)

    # -- the FMU's names ------------------------------------------------------------------
    @classmethod
    def from_fmu(cls, parameters):
        """Settings from FMU parameters by name (:data:`FMU_NAMES`); names that are not
        settings (mesh, road, tire, init) are ignored, missing ones take the FMU's
        defaults (:data:`COSIM_SETTINGS`).  A bad value's error names the FMU parameter
        beside the setting it sets."""
        try:
            return COSIM_SETTINGS.with_(**{FMU_NAMES[k]: v for k, v in parameters.items() if k in FMU_NAMES})
        except ModelError as exc:
            msg = str(exc)
            for k, path in FMU_NAMES.items():
                msg = msg.replace(f"(setting {path})", f"(FMU parameter {k}, setting {path})")
            raise ModelError(msg) from None

    def fmu_values(self):
        """``{FMU parameter name: value}`` of these settings."""
        return {k: _get_dotted(self, path) for k, path in FMU_NAMES.items()}


@dataclass(frozen=True)
class MeshSettings:
    """Resolution of the revolved tire mesh (:class:`tire_core.tire.Tire`)."""
    n_around: int = _setting(96, "-", "int >= 8",
                             "tire_core default: elements 21 mm long around; its accuracy on the cleat against "
                             "128 x 26 and its cost are in the README table 'Time step, mesh and cost'", "n_around")
    n_across: int = _setting(20, "-", "int >= 2", "elements across the section, bead to bead", "n_across")

    def __post_init__(self):
        _check("mesh", self)

    @classmethod
    def parse(cls, text):
        """A mesh from ``"AROUNDxACROSS"``, e.g. ``"48x10"`` (the command lines' form).

        >>> MeshSettings.parse("48x10")
        MeshSettings(n_around=48, n_across=10)
        """
        try:
            a, b = (int(v) for v in str(text).lower().split("x"))
        except ValueError:
            raise ModelError(f"mesh {text!r} must be AROUNDxACROSS, e.g. 48x10") from None
        try:
            return cls(a, b)
        except ModelError as exc:
            raise ModelError(f"mesh {text!r}: {exc}") from None


def mesh_argument(text):
    """The argparse type of a ``--mesh AROUNDxACROSS`` option (the rig's, the
    identification's, the co-simulation's): (around, across), checked by
    :meth:`MeshSettings.parse`, a bad value refused with its message."""
    import argparse
    try:
        m = MeshSettings.parse(text)
    except ModelError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return m.n_around, m.n_across


#: the standalone solver's mesh (tire_core.tire.build_tire, the CLIs)
TIRE_CORE_MESH = MeshSettings(96, 20)
#: the FMU's and the co-simulation's mesh, with :data:`COSIM_SETTINGS`: the cheapest
#: setting of the cleat study on the calibrated tire (bench/bench_fmu_cleat.py, both
#: rigs; the README table 'Accuracy and cost') whose Fz and Fx are within 3 % and 10 %
#: of the 256 x 24 reference: 16 mm elements around the tread, 24 across (Fz needs them:
#: 128 x 20 was 3.7-4.0 % off in Fz, 128 x 24 2.5-2.8 %), 16,000 unknowns (128 x 20: 13,440)
COSIM_MESH = MeshSettings(128, 24)

#: FMU parameter name -> dotted setting name
FMU_NAMES = {
    "inflation_pressure": "pressure.inflation",
    "friction": "contact.friction.coefficient",
    "contact.friction_model": "contact.friction.model",
    "contact.tread_stiffness": "contact.friction.tread_stiffness",
    "contact.penalty": "contact.penalty",
    "contact.points_per_edge": "contact.points_per_edge",
    "damping": "damping",
    "viscoelastic.loss_factor": "viscoelastic.loss_factor",
    "viscoelastic.band_low": "viscoelastic.band_low",
    "viscoelastic.band_high": "viscoelastic.band_high",
    "solver.dt": "solver.dt",
    "solver.rtol": "solver.rtol",
    "solver.max_iterations": "solver.max_iterations",
    "solver.contraction": "solver.contraction",
    "solver.max_halvings": "solver.max_halvings",
    "solver.max_rim_acceleration": "solver.max_rim_acceleration",
    "solver.max_rim_angular_acceleration": "solver.max_rim_angular_acceleration",
    "rim.extrapolation": "solver.rim_extrapolation",
    "gravity": "gravity",
}


def for_tire(tire, base=None, changes=None):
    """The settings of a run of ``tire``: ``base`` (default ``Settings()``) with the
    tire's own settings (its definition's ``[settings]``, :attr:`tire_core.tire.Tire.settings`;
    a tire without them leaves ``base`` as it is) over it, and ``changes``
    (``{dotted name: value}``, what the caller asks for explicitly) over those.

    This is what a run gets when it is given no settings (:class:`~tire_core.tire_on_rim.TireOnRim`,
    :class:`~tire_core.rolling.RollingSetup`); a :class:`Settings` given explicitly is
    used as it is.

    >>> class T: settings = {"damping": 0.0, "viscoelastic.loss_factor": 0.18}
    >>> s = for_tire(T(), changes={"damping": 1e-4})
    >>> s.damping, s.viscoelastic.loss_factor
    (0.0001, 0.18)
    """
    s = Settings() if base is None else base
    own = dict(getattr(tire, "settings", None) or {})
    if own:
        s = s.with_(**own)
    if changes:
        s = s.with_(**dict(changes))
    return s


def fmu_parameters_over(tire_settings, parameters, given=()):
    """FMU ``parameters`` by name with a tire's own settings as their defaults: each
    dotted setting of ``tire_settings`` (its definition's ``[settings]``) sets its FMU
    parameter (:data:`FMU_NAMES`) unless the importer set that parameter (its name in
    ``given``).  A new dict; a tire setting that no FMU parameter carries is refused,
    naming it and the settings that can be carried."""
    by_setting = {v: k for k, v in FMU_NAMES.items()}
    missing = [k for k in tire_settings if k not in by_setting]
    if missing:
        raise ModelError(f"the tire's settings {missing} have no FMU parameter, so the FMU cannot apply them; "
                         f"a tire for the FMU may set {', '.join(sorted(by_setting))}")
    out = dict(parameters)
    for k, v in tire_settings.items():
        if by_setting[k] not in given:
            out[by_setting[k]] = v
    return out


def _get_dotted(obj, path):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _replace_dotted(obj, changes, prefix=""):
    own, nested = {}, {}
    names = {f.name: f for f in fields(obj)}
    for key, v in changes.items():
        head, _, rest = key.partition(".")
        if head not in names or (rest and not names[head].metadata.get("group")):
            raise ModelError(f"there is no setting {prefix + key!r}; {type(obj).__name__} has "
                             f"{', '.join(sorted(names))}")
        if rest:
            nested.setdefault(head, {})[rest] = v
        else:
            own[head] = v
    for head, sub in nested.items():
        own[head] = _replace_dotted(own.get(head, getattr(obj, head)), sub, f"{prefix}{head}.")
    return replace(obj, **own)


def describe(obj=None, prefix=""):
    """Rows ``(name, default, unit, valid, source)`` of every setting of ``obj``
    (default: ``Settings()`` and the mesh), for documentation and for tables."""
    if obj is None:
        return describe(Settings()) + describe(TIRE_CORE_MESH, "mesh")
    rows = []
    for f in fields(obj):
        name = f"{prefix}.{f.name}" if prefix else f.name
        v = getattr(obj, f.name)
        if is_dataclass(v):
            rows += describe(v, name)
        else:
            valid = f.metadata["valid"]
            rows.append((name, v, f.metadata["unit"], " or ".join(valid) if isinstance(valid, tuple) else valid,
                         f.metadata["source"]))
    return rows


#: the FMU's and the co-simulation's settings: the defaults but for the contact points
#: (8 per edge, 2.3 mm apart on :data:`COSIM_MESH`: the cleat's Fx needs points at most
#: about 3 mm apart) and the internal step (4e-4 s, three substeps of a 1 ms
#: communication step: on the free-spin cleat of bench/bench_fmu_cleat.py at c9268a2 it
#: gave Fz 2.4 % and Fx 6.2 % against the 256 x 24 reference, where 2e-4 s gave 2.2 % and
#: 5.6 % at 1.3 times the cost, and 5e-4 s 2.8 % and 6.9 %, too near the 3 % of Fz)
#: and Newton's refresh of its factorization (contraction 0.3, where the standalone runs
#: keep 0.7: the FMU keeps its factorization across communication steps whose rim motion
#: it blends anew each time, and on the free-spin cleat at these settings it ran at a
#: real-time factor of 69 / 65 / 53-57 / 54 / 71 at 0.7 / 0.5 / 0.3 / 0.2 / 0.1, with 2.6 /
#: 2.4 / 2.0 / 1.9 / 1.6 iterations a step and the same forces)
COSIM_SETTINGS = Settings().with_(**{"contact.points_per_edge": 8, "solver.dt": 4e-4, "solver.contraction": 0.3})
