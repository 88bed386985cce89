"""The tire on its rim as the outside world names it: one table of the FMU's variables.

Each :class:`Variable` gives the name, the type, the causality, the unit, the default and
the description, and for a parameter the :mod:`tire_core.settings` entry it sets or the
part of the set-up it makes (mesh, road, tire).  The FMU registers its variables from
this table (fmu/shelltire_slave.py) and publishes its outputs with :func:`output_values`;
the co-simulation reads its input and output names from it (cosim/tires.py) and builds
its monolithic reference with :func:`build_element`, from the same parameter names.  A
default that is a setting is read from :mod:`tire_core.settings`, so the FMU, cosim and
tire_core cannot disagree on it.
"""
import math
from dataclasses import dataclass

from .errors import ModelError
from .settings import COSIM_MESH, COSIM_SETTINGS, FMU_NAMES, SPIN_INERTIA, Settings, fmu_parameters_over

REAL, INTEGER, STRING = "Real", "Integer", "String"
INPUT, OUTPUT, PARAMETER = "input", "output", "parameter"


@dataclass(frozen=True)
class Variable:
    """One FMU variable.  ``setting``: the dotted :class:`~tire_core.settings.Settings`
    name a parameter sets (its default is read from there), else None."""
    name: str
    kind: str
    causality: str
    unit: str
    description: str
    default: object = None
    setting: str = None

    @property
    def text(self):
        """The description with the unit in brackets (the FMU's: pythonfmu has no unit
        attribute)."""
        return f"{self.description} [{self.unit}]"


def _settings_default(path):
    obj = COSIM_SETTINGS
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _inputs():
    what = {"pos": ("rim centre position", "m"),
            "rot": ("rim orientation, unit quaternion (scalar e0 first), component", "1"),
            "lin_vel": ("rim centre velocity", "m/s"), "ang_vel": ("rim angular velocity", "rad/s")}
    start = {"rim.pos.z": 0.30, "rim.rot.e0": 1.0}
    out = []
    for group, comps in (("pos", "xyz"), ("rot", ("e0", "e1", "e2", "e3")), ("lin_vel", "xyz"), ("ang_vel", "xyz")):
        text, unit = what[group]
        for c in comps:
            name = f"rim.{group}.{c}"
            out.append(Variable(name, REAL, INPUT, unit, f"{text} {c}, global frame", start.get(name, 0.0)))
    out.append(Variable("rim.drive_torque", REAL, INPUT, "N.m", "torque on the wheel about its axle, > 0 driving "
                        "forward, held over the step: a signed torque (a brake that holds the wheel at lock-up "
                        "is the master's to model, by the sign of rim.spin_rate); with rim.spin = free only (with the input spin it must "
                        "be 0: the master applies its torques to its own wheel)", 0.0))
    return out


def _xyz(name, kind, unit, text):
    return [(f"{name}.{c}", kind, unit, text.format(c=c)) for c in "xyz"]


#: the parameters, then the outputs: (name, type, unit, description[, default]); a
#: parameter without a default sets the tire_core setting of settings.FMU_NAMES and has
#: its default
_PARAMETERS = [
        ("inflation_pressure", REAL, "Pa", "inflation pressure, gauge"),
        ("tire.definition", STRING, "-", "tire definition TOML file, or the name of a bundled tire (calibrated, paper, "
         "layered); empty = the bundled calibrated 225/45 R17", ""),
        ("tire.size", STRING, "-", "tire size string such as '205/55 R16' applied to the definition; empty = "
                                   "the definition's own", ""),
        ("mesh.n_around", INTEGER, "-", "elements around the circumference", COSIM_MESH.n_around),
        ("mesh.n_across", INTEGER, "-", "elements across the section, bead to bead", COSIM_MESH.n_across),
        ("road.type", STRING, "-", "road: flat, cleat, step, ramp, sine or profile (a CSV file x,h)", "flat"),
        ("road.z0", REAL, "m", "road base height", 0.0),
        ("road.height", REAL, "m", "cleat, step or ramp height", 0.010),
        ("road.width", REAL, "m", "cleat width along X", 0.020),
        ("road.x", REAL, "m", "cleat centre, step or ramp start along X", 1.0),
        ("road.edge", REAL, "m", "rounding length of cleat and step edges", 0.002),
        ("road.length", REAL, "m", "ramp length along X", 1.0),
        ("road.amplitude", REAL, "m", "sine road amplitude", 0.01),
        ("road.wavelength", REAL, "m", "sine road wavelength", 1.0),
        ("road.phase", REAL, "rad", "sine road phase", 0.0),
        ("road.file", STRING, "-", "profile road: CSV with columns x [m], h [m] at uniform x spacing", ""),
        ("friction", REAL, "-", "Coulomb friction coefficient tire-road"),
        ("contact.friction_model", STRING, "-", "friction law: brush (tread as a tangential spring, capped by "
                                                "Coulomb) or viscous (velocity-regularised Coulomb)"),
        ("contact.tread_stiffness", REAL, "N/m3", "tangential stiffness of the tread per unit area, brush "
                                                  "friction law"),
        ("damping", REAL, "s", "Kelvin-Voigt material damping time of the shell"),
        ("viscoelastic.loss_factor", REAL, "-", "rubber loss factor held constant over the band by a Prony series "
                                                "on the section stiffness; 0 = off"),
        ("viscoelastic.band_low", REAL, "Hz", "lower end of the band of the constant loss factor"),
        ("viscoelastic.band_high", REAL, "Hz", "upper end of the band of the constant loss factor"),
        ("contact.penalty", REAL, "N/m3", "contact pressure per unit penetration"),
        ("contact.points_per_edge", INTEGER, "-", "contact points per element edge"),
        ("solver.dt", REAL, "s", "largest internal time step"),
        ("solver.rtol", REAL, "-", "Newton tolerance relative to the force scale"),
        ("solver.max_iterations", INTEGER, "-", "Newton iterations allowed per internal step"),
        ("solver.contraction", REAL, "-", "Newton refreshes its kept factorization when an iteration does not cut "
                                          "the residual to this fraction (below 1)"),
        ("solver.max_halvings", INTEGER, "-", "halvings of a failing internal step before the step is discarded"),
        ("solver.max_rim_acceleration", REAL, "m/s2", "largest rim acceleration with which a step absorbs a "
                                                      "mismatch of the inputs with the last step's extrapolation; "
                                                      "a larger jump of the rim inputs is refused (fmi2Error)"),
        ("solver.max_rim_angular_acceleration", REAL, "rad/s2", "the same for the rim's rotation"),
        ("rim.extrapolation", STRING, "-", "what the rim inputs of a step are: second = the rim's state at the "
                                           "communication point, extrapolated to second order with the "
                                           "acceleration from the last two velocity inputs; end = the rim's "
                                           "state at the end of the step (a Gauss-Seidel master that has "
                                           "advanced the rim already)"),
        ("rim.spin", STRING, "-", "the wheel's spin about the rim's axle (its y axis): input = given by the rim "
                                  "inputs, as the rest of the pose; free = the wheel spins on its bearing inside the "
                                  "FMU with rim.spin_inertia, driven by the tire and rim.drive_torque (stable at any "
                                  "step, where a master's own explicit spin integration may not be); the rim inputs "
                                  "then give the wheel carrier's motion, their spin about the axle set aside except "
                                  "at initialization, where it starts the spin (outputs rim.spin_rate, "
                                  "rim.spin_angle)", "input"),
        ("rim.spin_inertia", REAL, "kg.m2", "spin inertia of rim, hub and brake about the axle, with rim.spin = "
                                            "free (the tire's own is in the shell model)", SPIN_INERTIA),
        ("init.vertical_load", REAL, "N", "static vertical rim force to start from: the rim height is found at "
                                          "initialization (output init.rim_height); 0 = start at the input "
                                          "rim.pos.z", 0.0),
        ("gravity", REAL, "m/s2", "gravity on the tire's own mass along -Z"),
        ("output.vtk_folder", STRING, "-", "folder (created if need be; relative to the host's working directory) "
                                           "for the tire's deformed mesh as a VTU time series with a .pvd index "
                                           "(ParaView; needs meshio): displacement, director, contact pressure, "
                                           "tread deflection, membrane strains; empty = none", ""),
        ("output.vtk_interval", INTEGER, "-", "communication steps between the frames of output.vtk_folder, at the "
                                              "end of every such doStep; an integer >= 1", 1),
] + [None] + _xyz("rim.force", REAL, "N", "force of the tire on the rim, {c}, global frame") + _xyz(
    "rim.moment", REAL, "N.m", "moment of the tire on the rim about the rim centre, {c}, global frame") + _xyz(
    "contact.force", REAL, "N", "total force of the road on the tire, {c}, global frame") + [
        ("tire.deflection", REAL, "m", "unloaded outer radius minus the rim centre's height above the lower of "
                                       "the tread's lowest point and the road there (on a cleat road: the ground "
                                       "beside the cleat); negative in the air"),
        ("contact.points", INTEGER, "-", "contact points in contact at the end of the step"),
        ("solver.iterations", INTEGER, "-", "Newton iterations in the last communication step"),
        ("energy.kinetic", REAL, "J", "kinetic energy of the tire"),
        ("energy.strain", REAL, "J", "strain energy of the tire"),
        ("energy.pressure", REAL, "J", "potential of the inflation pressure, -p V"),
        ("energy.total", REAL, "J", "kinetic + strain + pressure potential"),
        ("init.rim_height", REAL, "m", "rim centre height at the start: the input rim.pos.z, or the height "
                                       "found for init.vertical_load; give it as rim.pos.z from then on"),
        ("tire.unloaded_radius", REAL, "m", "outer radius of the inflated tire, unloaded"),
        ("rim.spin_rate", REAL, "rad/s", "the wheel's spin rate about its axle at the end of the step: the free "
                                         "spin's state (rim.spin = free), else that of the rim inputs"),
        ("rim.spin_angle", REAL, "rad", "the wheel's spin angle about its axle: the free spin's, accumulated from "
                                        "the initial pose's (rim.spin = free); else the twist of the rim "
                                        "orientation about its axle, within (-2 pi, 2 pi]"),
        ("solver.init_time", REAL, "s", "wall time of the initialization (mesh, compile, inflate, press)"),
]


def _parameters_and_outputs():
    out, causality = [], PARAMETER
    for row in _PARAMETERS:
        if row is None:             # the outputs follow
            causality = OUTPUT
            continue
        name, kind, unit, text, *default = row
        setting = FMU_NAMES.get(name) if causality == PARAMETER else None
        if causality == OUTPUT:
            value = 0 if kind == INTEGER else 0.0
        elif setting:
            value = _settings_default(setting)
        elif default:
            value = default[0]
        else:
            raise AssertionError(f"FMU parameter {name} has neither a default nor a setting")
        out.append(Variable(name, kind, causality, unit, text, value, setting))
    return out


#: every FMU variable, inputs, parameters and outputs, in the FMU's order
VARIABLES = tuple(_inputs() + _parameters_and_outputs())
BY_NAME = {v.name: v for v in VARIABLES}
INPUTS = tuple(v.name for v in VARIABLES if v.causality == INPUT)
PARAMETERS = tuple(v.name for v in VARIABLES if v.causality == PARAMETER)
OUTPUTS = tuple(v.name for v in VARIABLES if v.causality == OUTPUT)
REAL_OUTPUTS = tuple(n for n in OUTPUTS if BY_NAME[n].kind == REAL)
INTEGER_OUTPUTS = tuple(n for n in OUTPUTS if BY_NAME[n].kind == INTEGER)


def defaults(causality):
    """``{name: default}`` of the inputs or the parameters (a new dict)."""
    return {v.name: v.default for v in VARIABLES if v.causality == causality}


def check_parameters(parameters):
    """The parameters with the defaults filled in; an unknown name, a value of the wrong
    type or a number that is not finite is refused, naming it."""
    p = defaults(PARAMETER)
    for k, v in parameters.items():
        var = BY_NAME.get(k)
        if var is None or var.causality != PARAMETER:
            raise ModelError(f"unknown tire parameter {k!r}; known: {', '.join(PARAMETERS)}")
        if var.kind == STRING:
            if not isinstance(v, str):
                raise ModelError(f"{k} = {v!r} must be a string")
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ModelError(f"{k} = {v!r} must be a finite number [{var.unit}]")
        elif var.kind == INTEGER and v != int(v):
            raise ModelError(f"{k} = {v!r} must be an integer")
        p[k] = v if var.kind == STRING else int(v) if var.kind == INTEGER else float(v)
    return p


def road(p):
    """The road of FMU parameters ``p`` (:func:`tire_core.road.make_road`)."""
    from .road import make_road
    t = p["road.type"].strip().lower()
    z0 = p["road.z0"]
    specs = {
        "flat": lambda: {"z0": z0},
        "cleat": lambda: {"height": p["road.height"], "width": p["road.width"], "x": p["road.x"],
                          "edge": p["road.edge"], "z0": z0},
        "step": lambda: {"height": p["road.height"], "x": p["road.x"], "edge": p["road.edge"], "z0": z0},
        "ramp": lambda: {"height": p["road.height"], "x0": p["road.x"], "x1": p["road.x"] + p["road.length"],
                         "z0": z0},
        "sine": lambda: {"amplitude": p["road.amplitude"], "wavelength": p["road.wavelength"],
                         "phase": p["road.phase"], "z0": z0},
        "profile": lambda: {"file": p["road.file"], "z0": z0},
    }
    if t not in specs:
        raise ModelError(f"road.type = {p['road.type']!r} is not one of {', '.join(specs)}")
    if t == "profile" and not p["road.file"]:
        raise ModelError("road.type = 'profile' needs road.file, a CSV file with columns x [m], h [m]")
    return make_road({"type": t, **specs[t]()})


def build_element(parameters, definition=None):
    """The force element of FMU parameters by name (the defaults for those not given):
    the road, the tire and :class:`~tire_core.force_element.TireForceElement` with the
    settings.  ``definition``: the tire definition file to use when
    ``tire.definition`` is empty (the FMU passes its own resources' copy)."""
    from .force_element import TireForceElement
    from .tire import build_tire
    p = check_parameters(parameters)
    rd = road(p)                    # first: a bad road file fails before the mesh is built
    tire = build_tire(p["tire.definition"] or definition, size=p["tire.size"] or None,
                      n_around=p["mesh.n_around"], n_across=p["mesh.n_across"])
    # the tire's own settings for the parameters not given (as the FMU does,
    # :func:`~tire_core.settings.fmu_parameters_over`: a direct tire runs as the FMU)
    p = fmu_parameters_over(tire.settings, p, given=set(parameters))
    return TireForceElement(tire, road=rd, settings=Settings.from_fmu(p), spin=p["rim.spin"],
                            spin_inertia=p["rim.spin_inertia"])


def output_values(element):
    """``{output name: value}`` of the force element's last outputs (all outputs but
    ``solver.init_time``, which only the FMU measures)."""
    o = element.outputs
    out = {}
    for k, c in enumerate("xyz"):
        out[f"rim.force.{c}"] = float(o["force"][k])
        out[f"rim.moment.{c}"] = float(o["moment"][k])
        out[f"contact.force.{c}"] = float(o["contact_force"][k])
    out["tire.deflection"] = float(o["deflection"])
    out["contact.points"] = int(o["contact_points"])
    out["solver.iterations"] = int(o["iterations"])
    out["energy.kinetic"] = float(o["kinetic"])
    out["energy.strain"] = float(o["strain"])
    out["energy.pressure"] = float(o["pressure_potential"])
    out["energy.total"] = out["energy.kinetic"] + out["energy.strain"] + out["energy.pressure"]
    out["init.rim_height"] = float(element.initial_position[2])
    out["tire.unloaded_radius"] = float(element.unloaded_radius)
    out["rim.spin_rate"] = float(o["spin_rate"])
    out["rim.spin_angle"] = float(o["spin_angle"])
    return out
