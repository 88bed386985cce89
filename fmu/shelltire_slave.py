"""ShellTire: the shell finite-element tire as an FMI 2.0 co-simulation slave (pythonfmu).

Inputs are the rim's motion, outputs the force and moment that the tire puts on the rim
(global frame, ISO 8855: X forward, Y left, Z up; the moment about the rim centre), as
DESIGN.md "The FMU, seen from outside" fixes them.  pythonfmu has no unit attribute, so
each description ends with the unit in brackets.

Life cycle
    ``__init__`` only registers variables (the builder runs it).  Leaving initialization
    mode builds the mesh, compiles the kernels (numba, cached on disk), inflates the
    tire, and presses it statically onto the road at the initial rim pose.  ``do_step``
    integrates in equal substeps no longer than ``solver.dt``; the inputs are the rim's
    state at the communication point, and the rim moves on a C1 blend from where the
    last step left it to where they extrapolate it (second order, the acceleration from
    the last two velocity inputs; :class:`tire_core.rim.RimMotion`).  Any communication
    step size is accepted; inputs that jump beyond ``solver.max_rim_acceleration`` are
    refused.
Failures
    A step that does not converge returns False (fmi2Discard) with the state left as it
    was at the start of the step and the reason logged.  Invalid inputs and parameters
    raise, which the ShellTire FMI layer (fmu/native) returns as fmi2Error with the
    message naming the value.
State
    ``_get_fmu_state`` copies the whole solver state with the inputs, the parameters
    and the time.  The serialized form is :mod:`tire_core.state_io`'s (one framing: a
    JSON header, raw float64 arrays and a sha256; never pickle).  Restoring checks the
    checksum, the finiteness of every array and stored input, the shapes and the unit
    length of directors and quaternions, and, for a state of another set-up, says which
    parameters differ.
Several FMUs in one process
    Python imports a module once per process, so every instance runs the code of the
    first ShellTire imported, even after the folder it came from is gone (fmpy deletes
    its extraction after each ``simulate_fmu``).  So each instance reads its data from
    its own ``resources`` folder, and an FMU whose bundled code differs from the code
    already imported (another build) is refused at instantiation, naming the files.
    The compiled kernels outlive the extraction: tire_core caches them keyed to their
    source, not to the folder (:mod:`tire_core.numba_cache`), so every later run of the
    same sources, in any process, loads them.
"""
import copy
import hashlib
import importlib.util
import json
import math
import sys
import time
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_IN, _OUT, _PAR = Fmi2Causality.input, Fmi2Causality.output, Fmi2Causality.parameter
#: the name of the build manifest in an FMU's resources: sha256 of every bundled code
#: and data file (:func:`build_manifest`)
MANIFEST = "build_manifest.json"
_CACHE_FILES = (".pyc", ".nbi", ".nbc")


def build_manifest(resources_dir):
    """sha256 of the files whose content makes a ShellTire build, by path under
    ``resources_dir``: the slave module, the FMI adapter and ``tire_core``.

    Parameters
    ----------
    resources_dir : path-like
        An FMU's resources folder (or any folder laid out like one).

    Returns
    -------
    dict
        ``{relative path: sha256 hex}``; files that are missing are left out.
    """
    root = Path(resources_dir)
    files = [root / "shelltire_slave.py", root / "fmi2_capi.py"]
    files += sorted((root / "tire_core").rglob("*"))
    return {f.relative_to(root).as_posix(): hashlib.sha256(f.read_bytes()).hexdigest() for f in files
            if f.is_file() and "__pycache__" not in f.parts and f.suffix not in _CACHE_FILES}


def _loaded_manifest():
    """:func:`build_manifest` of the code this process runs, and the tire_core folder it
    came from: this module, the FMI adapter and tire_core as imported (or as they will
    be).  Taken when this module is first imported, while the folder it came from
    still exists; (None, None) if tire_core cannot be found."""
    spec = importlib.util.find_spec("tire_core")
    if spec is None or not spec.submodule_search_locations:
        return None, None
    found = {}
    capi = sys.modules.get("fmi2_capi")
    for rel, path in (("shelltire_slave.py", Path(__file__)),
                      ("fmi2_capi.py", Path(capi.__file__) if getattr(capi, "__file__", None) else None)):
        if path is not None and path.is_file():
            found[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    pkg = Path(list(spec.submodule_search_locations)[0])
    found.update({k: v for k, v in build_manifest(pkg.parent).items() if k.startswith("tire_core/")})
    return found, pkg


_LOADED, _LOADED_FROM = _loaded_manifest()


def _check_same_build(resources):
    """Refuse an FMU whose bundled code is not the code this process has imported.

    Also points the imported tire_core at this FMU's copy when the folder it was
    imported from is gone, so that a module not imported yet is found there (the two
    copies are the same, file for file).
    """
    manifest_file = Path(resources) / MANIFEST
    if _LOADED is None or not manifest_file.is_file():
        return                      # not an FMU with a manifest (pythonfmu's builder runs the class too)
    try:
        theirs = json.loads(manifest_file.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RuntimeError(f"cannot read {manifest_file}: {exc}") from None
    # the adapter is compared only if it was imported from a file (not under pythonfmu's own library)
    differ = sorted(k for k in set(theirs) | set(_LOADED)
                    if theirs.get(k) != _LOADED.get(k) and (k in _LOADED or k != "fmi2_capi.py"))
    if differ:
        shown = ", ".join(differ[:6]) + (f" and {len(differ) - 6} more" if len(differ) > 6 else "")
        raise RuntimeError(f"another build of ShellTire is already imported in this process (tire_core from "
                           f"{_LOADED_FROM}); this FMU's resources {resources} differ in {shown}. Python imports "
                           f"a module once per process, so this FMU would run the other build's code: run it in "
                           f"a process of its own, or use FMUs built from the same sources")
    import tire_core
    own = Path(resources) / "tire_core"
    for pkg, folder in ((tire_core, own), (sys.modules.get("tire_core.data"), own / "data")):
        if pkg is not None and not any(Path(p).is_dir() for p in pkg.__path__):
            pkg.__path__[:] = [str(folder)]


class SlaveState:
    """FMU state: the solver state, the inputs, parameters and settings, and the time [s]."""

    def __init__(self, element_state, inputs, initialized, parameters, settings=None, time=0.0):
        self.element_state = element_state
        self.inputs = dict(inputs)
        self.initialized = bool(initialized)
        self.parameters = dict(parameters)
        self.settings = dict(settings or {})
        self.time = float(time)


class ShellTire(Fmi2Slave):
    author = "ShellTire developers"
    description = ("Geometrically exact shell finite-element tire (energy-momentum time stepping, follower "
                   "inflation pressure, penalty road contact with friction); input the rim motion, output the "
                   "force and moment of the tire on the rim. SI units, ISO 8855 axes.")
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if self.resources:
            _check_same_build(self.resources)
        self._stores = {}       # variable name -> the dict that holds it (inputs, parameters)
        self._start_time = 0.0
        # -- inputs: the rim pose and velocities (global frame) --
        self.inp = {"rim.pos.x": 0.0, "rim.pos.y": 0.0, "rim.pos.z": 0.30,
                    "rim.rot.e0": 1.0, "rim.rot.e1": 0.0, "rim.rot.e2": 0.0, "rim.rot.e3": 0.0,
                    "rim.lin_vel.x": 0.0, "rim.lin_vel.y": 0.0, "rim.lin_vel.z": 0.0,
                    "rim.ang_vel.x": 0.0, "rim.ang_vel.y": 0.0, "rim.ang_vel.z": 0.0}
        unit = {"pos": "m", "rot": "1", "lin_vel": "m/s", "ang_vel": "rad/s"}
        what = {"pos": "rim centre position", "rot": "rim orientation, unit quaternion (scalar e0 first), component",
                "lin_vel": "rim centre velocity", "ang_vel": "rim angular velocity"}
        for name in self.inp:
            _, group, comp = name.split(".")
            self._reg(Real, name, _IN, f"{what[group]} {comp}, global frame [{unit[group]}]", self.inp,
                      variability=Fmi2Variability.continuous)
        # -- parameters --
        self.par = {"inflation_pressure": 2.5e5, "tire.definition": "", "tire.size": "",
                    "mesh.n_around": 48, "mesh.n_across": 10,
                    "road.type": "flat", "road.z0": 0.0, "road.height": 0.010, "road.width": 0.020,
                    "road.x": 1.0, "road.edge": 0.002, "road.amplitude": 0.01, "road.wavelength": 1.0,
                    "road.phase": 0.0, "road.file": "",
                    "friction": None, "contact.friction_model": "brush", "contact.tread_stiffness": None, "damping": None, "contact.penalty": None,
                    "contact.points_per_edge": None,
                    "solver.dt": None, "solver.rtol": None, "solver.max_iterations": 20,
                    "solver.max_halvings": 4, "solver.max_rim_acceleration": None,
                    "solver.max_rim_angular_acceleration": None, "rim.extrapolation": "second", "gravity": None,
                    "init.vertical_load": 0.0}
        from tire_core import force_element as fe
        from tire_core.experiments import DEFAULT_PENALTY
        from tire_core.rolling import DEFAULT_DAMPING, DEFAULT_FRICTION, DEFAULT_RTOL
        from tire_core.contact import DEFAULT_TREAD_STIFFNESS
        self.par.update({"friction": DEFAULT_FRICTION, "contact.tread_stiffness": DEFAULT_TREAD_STIFFNESS,
                         "damping": DEFAULT_DAMPING, "contact.penalty": DEFAULT_PENALTY,
                         "contact.points_per_edge": fe.DEFAULT_DYNAMIC_CONTACT_POINTS, "solver.dt": fe.DEFAULT_STEP,
                         "solver.rtol": DEFAULT_RTOL, "gravity": fe.STANDARD_GRAVITY,
                         "solver.max_rim_acceleration": fe.MAX_RIM_ACCELERATION,
                         "solver.max_rim_angular_acceleration": fe.MAX_RIM_ANGULAR_ACCELERATION})
        P = self._param
        P(Real, "inflation_pressure", "inflation pressure, gauge [Pa]")
        P(String, "tire.definition", "tire definition TOML file; empty = the bundled 225/45 R17 [-]")
        P(String, "tire.size", "tire size string such as '205/55 R16' applied to the definition; empty = "
                               "the definition's own [-]")
        P(Integer, "mesh.n_around", "elements around the circumference [-]")
        P(Integer, "mesh.n_across", "elements across the section, bead to bead [-]")
        P(String, "road.type", "road: flat, cleat, step, ramp, sine or profile (a CSV file x,h) [-]")
        P(Real, "road.z0", "road base height [m]")
        P(Real, "road.height", "cleat, step or ramp height [m]")
        P(Real, "road.width", "cleat width along X [m]")
        P(Real, "road.x", "cleat centre, step or ramp start along X [m]")
        P(Real, "road.edge", "rounding length of cleat and step edges [m]")
        P(Real, "road.amplitude", "sine road amplitude [m]")
        P(Real, "road.wavelength", "sine road wavelength [m]; ramp length for a ramp [m]")
        P(Real, "road.phase", "sine road phase [rad]")
        P(String, "road.file", "profile road: CSV with columns x [m], h [m] at uniform x spacing [-]")
        P(Real, "friction", "Coulomb friction coefficient tire-road [-]")
        P(String, "contact.friction_model", "friction law: brush (tread as a tangential spring, capped by "
                                            "Coulomb) or viscous (velocity-regularised Coulomb) [-]")
        P(Real, "contact.tread_stiffness", "tangential stiffness of the tread per unit area, brush friction law "
                                           "[N/m3]")
        P(Real, "damping", "Kelvin-Voigt material damping time of the shell [s]")
        P(Real, "contact.penalty", "contact pressure per unit penetration [N/m3]")
        P(Integer, "contact.points_per_edge", "contact points per element edge [-]")
        P(Real, "solver.dt", "largest internal time step [s]")
        P(Real, "solver.rtol", "Newton tolerance relative to the force scale [-]")
        P(Integer, "solver.max_iterations", "Newton iterations allowed per internal step [-]")
        P(Integer, "solver.max_halvings", "halvings of a failing internal step before the step is discarded [-]")
        P(Real, "solver.max_rim_acceleration", "largest rim acceleration with which a step absorbs a mismatch of "
                                               "the inputs with the last step's extrapolation; a larger jump "
                                               "of the rim inputs is refused (fmi2Error) [m/s2]")
        P(Real, "solver.max_rim_angular_acceleration", "the same for the rim's rotation [rad/s2]")
        P(String, "rim.extrapolation", "what the rim inputs of a step are: second = the rim's state at the "
                                       "communication point, extrapolated to second order with the acceleration "
                                       "from the last two velocity inputs; end = the rim's state at the end of "
                                       "the step (a Gauss-Seidel master that has advanced the rim already) [-]")
        P(Real, "init.vertical_load", "static vertical rim force to start from: the rim height is found at "
                                      "initialization (output init.rim_height); 0 = start at the input rim.pos.z [N]")
        P(Real, "gravity", "gravity on the tire's own mass along -Z [m/s2]")
        # -- outputs --
        self.out = {k: 0.0 for k in ("rim.force.x", "rim.force.y", "rim.force.z", "rim.moment.x", "rim.moment.y",
                                     "rim.moment.z", "contact.force.x", "contact.force.y", "contact.force.z",
                                     "tire.deflection", "energy.kinetic", "energy.strain", "energy.pressure",
                                     "energy.total", "solver.init_time", "init.rim_height", "tire.unloaded_radius")}
        self.out.update({"contact.points": 0, "solver.iterations": 0})
        O = self._output
        for c in "xyz":
            O(Real, f"rim.force.{c}", f"force of the tire on the rim, {c}, global frame [N]")
        for c in "xyz":
            O(Real, f"rim.moment.{c}", f"moment of the tire on the rim about the rim centre, {c}, global frame [N.m]")
        for c in "xyz":
            O(Real, f"contact.force.{c}", f"total force of the road on the tire, {c}, global frame [N]")
        O(Real, "tire.deflection", "unloaded outer radius minus the rim centre's height above the lowest point "
                                   "of the tread [m]")
        O(Integer, "contact.points", "contact points in contact at the end of the step [-]")
        O(Integer, "solver.iterations", "Newton iterations in the last communication step [-]")
        O(Real, "energy.kinetic", "kinetic energy of the tire [J]")
        O(Real, "energy.strain", "strain energy of the tire [J]")
        O(Real, "energy.pressure", "potential of the inflation pressure, -p V [J]")
        O(Real, "energy.total", "kinetic + strain + pressure potential [J]")
        O(Real, "init.rim_height", "rim centre height at the start: the input rim.pos.z, or the height "
                                   "found for init.vertical_load; give it as rim.pos.z from then on [m]")
        O(Real, "tire.unloaded_radius", "outer radius of the inflated tire, unloaded [m]")
        O(Real, "solver.init_time", "wall time of the initialization (mesh, compile, inflate, press) [s]")
        self.element = None
        self.initialized = False

    # -- registration helpers -------------------------------------------------------------------
    def _reg(self, kind, name, causality, description, store, **kw):
        def setter(v, name=name):
            self._set(store, name, v)
        self._stores[name] = store
        self.register_variable(kind(name, causality=causality, description=description,
                                    getter=lambda name=name: store[name], setter=setter, **kw), nested=False)

    def _param(self, kind, name, description):
        self._reg(kind, name, _PAR, description, self.par, variability=Fmi2Variability.fixed)

    def _output(self, kind, name, description):
        var = Fmi2Variability.continuous if kind is Real else Fmi2Variability.discrete
        self.register_variable(kind(name, causality=_OUT, description=description, variability=var,
                                    getter=lambda name=name: self.out[name]), nested=False)

    def _checked(self, store, name, v):
        """The value ``v`` for variable ``name`` as it would be stored; raises if refused."""
        if store is None:
            raise ValueError(f"{name} is an output of ShellTire and cannot be set; only inputs and parameters can")
        if store is self.par and self.initialized:
            raise ValueError(f"parameter {name} cannot change after initialization (tried {v!r})")
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"{name} = {v!r} is not finite; every input and parameter must be a finite number")
        old = store[name]
        if isinstance(old, int) and not isinstance(old, bool):
            v = int(v)
        return v

    def _set(self, store, name, v):
        store[name] = self._checked(store, name, v)

    def _set_all(self, kind, vrs, values):
        """fmi2Set*: every value is checked before any is applied, so that a refused
        call changes nothing."""
        staged = []
        for vr, v in zip(vrs, values):
            var = self.vars[vr]
            if not isinstance(var, kind):
                raise TypeError(f"{var.name} (value reference {vr}) is a {type(var).__name__}, not a {kind.__name__}")
            store = self._stores.get(var.name)
            staged.append((store, var.name, self._checked(store, var.name, v)))
        for store, name, v in staged:
            store[name] = v

    def set_real(self, vrs, values):
        self._set_all(Real, vrs, values)

    def set_integer(self, vrs, values):
        self._set_all(Integer, vrs, values)

    def set_string(self, vrs, values):
        self._set_all(String, vrs, values)

    # -- life cycle ----------------------------------------------------------------------------
    def _road(self):
        from tire_core.road import Cleat, Flat, Ramp, Sine, Step
        p = self.par
        t = p["road.type"].strip().lower()
        z0 = p["road.z0"]
        if t == "flat":
            return Flat(z0)
        if t == "cleat":
            return Cleat(p["road.height"], p["road.width"], x=p["road.x"], edge=p["road.edge"], z0=z0)
        if t == "step":
            return Step(p["road.height"], x=p["road.x"], edge=p["road.edge"], z0=z0)
        if t == "ramp":
            return Ramp(p["road.height"], x0=p["road.x"], x1=p["road.x"] + p["road.wavelength"], z0=z0)
        if t == "sine":
            return Sine(p["road.amplitude"], p["road.wavelength"], p["road.phase"], z0=z0)
        if t == "profile":
            return _profile_road(p["road.file"], z0)
        raise ValueError(f"road.type = {p['road.type']!r} is not one of flat, cleat, step, ramp, sine, profile")

    def exit_initialization_mode(self):
        t0 = time.perf_counter()
        from tire_core.force_element import TireForceElement
        from tire_core.tire import build_tire
        p = self.par
        road = self._road()             # first: a bad road file fails before the mesh is built
        tire = build_tire(p["tire.definition"] or self._bundled_definition(), size=p["tire.size"] or None,
                          n_around=p["mesh.n_around"], n_across=p["mesh.n_across"])
        self.element = TireForceElement(tire, p["inflation_pressure"], road=road, friction=p["friction"],
                                        tread_stiffness=p["contact.tread_stiffness"],
                                        friction_model=p["contact.friction_model"],
                                        damping=p["damping"], penalty=p["contact.penalty"],
                                        contact_points=p["contact.points_per_edge"], dt=p["solver.dt"],
                                        gravity=p["gravity"], rtol=p["solver.rtol"],
                                        max_iter=p["solver.max_iterations"], max_halvings=p["solver.max_halvings"],
                                        max_rim_acceleration=p["solver.max_rim_acceleration"],
                                        max_rim_angular_acceleration=p["solver.max_rim_angular_acceleration"],
                                        rim_extrapolation=p["rim.extrapolation"])
        load = p["init.vertical_load"]
        self.element.initialize(*self._rim_inputs(), t=self._start_time,
                                vertical_load=load if load > 0 else None)
        self.out["init.rim_height"] = float(self.element.initial_position[2])
        self.inp["rim.pos.z"] = self.out["init.rim_height"]
        self.out["tire.unloaded_radius"] = float(self.element.unloaded_radius)
        self._publish(self.element.outputs)
        self.initialized = True
        self.out["solver.init_time"] = time.perf_counter() - t0
        self.log(f"ShellTire initialized in {self.out['solver.init_time']:.1f} s: {tire.model.n_elements} elements, "
                 f"{tire.model.n_dof} unknowns, static rim force z {self.out['rim.force.z']:.1f} N",
                 Fmi2Status.ok, "logAll")

    def _bundled_definition(self):
        """The bundled tire definition in this instance's own resources folder.

        Not the imported tire_core's copy: that may be in the extraction folder of an
        FMU that the host loaded and deleted before (fmpy's simulate_fmu in a loop),
        while this instance's folder lives as long as the instance.  None (the imported
        package's copy) outside an FMU."""
        from tire_core.tire import DEFAULT_TIRE
        path = Path(self.resources or "") / "tire_core" / "data" / DEFAULT_TIRE
        return str(path) if self.resources and path.is_file() else None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def _rim_inputs(self):
        i = self.inp
        return ([i["rim.pos.x"], i["rim.pos.y"], i["rim.pos.z"]],
                [i["rim.rot.e0"], i["rim.rot.e1"], i["rim.rot.e2"], i["rim.rot.e3"]],
                [i["rim.lin_vel.x"], i["rim.lin_vel.y"], i["rim.lin_vel.z"]],
                [i["rim.ang_vel.x"], i["rim.ang_vel.y"], i["rim.ang_vel.z"]])

    def _publish(self, o):
        out = self.out
        for k, c in enumerate("xyz"):
            out[f"rim.force.{c}"] = float(o["force"][k])
            out[f"rim.moment.{c}"] = float(o["moment"][k])
            out[f"contact.force.{c}"] = float(o["contact_force"][k])
        out["tire.deflection"] = o["deflection"]
        out["contact.points"] = int(o["contact_points"])
        out["solver.iterations"] = int(o["iterations"])
        out["energy.kinetic"] = o["kinetic"]
        out["energy.strain"] = o["strain"]
        out["energy.pressure"] = o["pressure_potential"]
        out["energy.total"] = o["kinetic"] + o["strain"] + o["pressure_potential"]

    def do_step(self, current_time, step_size):
        from tire_core.errors import ConvergenceError
        if not self.initialized:
            raise RuntimeError("do_step before the FMU was initialized (fmi2ExitInitializationMode)")
        t = self.element.state.t
        if abs(current_time - t) > 1e-9 * max(1.0, abs(t)):
            raise ValueError(f"do_step at t = {current_time!r} s, but the FMU is at t = {t!r} s; restore a state "
                             f"with fmi2SetFMUstate to go back")
        try:
            o = self.element.advance(step_size, *self._rim_inputs())
        except ConvergenceError as exc:
            self.log(f"step discarded: {exc}", Fmi2Status.discard)
            return False
        self._publish(o)
        return True

    # -- FMU state -------------------------------------------------------------------------------
    def _get_fmu_state(self):
        if not self.initialized:
            return SlaveState(None, self.inp, False, self.par, time=self._start_time)
        return SlaveState(self.element.get_state(), self.inp, True, self.par, self.element.settings,
                          self.element.state.t)

    @staticmethod
    def _fmu_state_time(state):
        """The communication time at which ``state`` was taken [s] (for the FMI layer's
        fmi2LastSuccessfulTime after a deserialized state is set)."""
        return state.time

    def _set_fmu_state(self, state):
        """Restore ``state``; everything is checked before anything changes."""
        if not isinstance(state, SlaveState):
            raise TypeError(f"not a ShellTire FMU state: {type(state).__name__}")
        if state.initialized != self.initialized:
            raise ValueError("the FMU state was taken " + ("after" if state.initialized else "before") +
                             " initialization and this instance is " + ("" if self.initialized else "not ") +
                             "initialized")
        inputs = {k: self._checked(self.inp, k, v) for k, v in self._known(state.inputs, self.inp, "input").items()}
        if state.initialized:
            self._check_fits(state)
            self.element.set_state(state.element_state)
            self._publish(self.element.outputs)
        else:
            params = self._known(state.parameters, self.par, "parameter")
            self.par.update({k: self._checked(self.par, k, v) for k, v in params.items()})
            self._start_time = state.time
        self.inp.update(inputs)

    @staticmethod
    def _known(values, reference, what):
        if set(values) != set(reference):
            extra, missing = sorted(set(values) - set(reference)), sorted(set(reference) - set(values))
            raise ValueError(f"the FMU state's {what}s do not match ShellTire's: unknown {extra}, missing {missing}")
        return values

    def _check_fits(self, state):
        """Refuse a solver state that does not fit this instance's model, saying why."""
        es, el = state.element_state, self.element
        if es.fingerprint != el.fingerprint:
            differ = _differences(state.parameters, self.par) or _differences(state.settings, el.settings)
            why = "; ".join(differ) if differ else ("the parameters are the same, so the tire geometry differs "
                                                    "(the tire definition file's content, or another tire_core)")
            raise ValueError(f"the FMU state is of another model or set-up: {why}")
        n = el.model.n_nodes
        if es.dynamic.X.shape[0] != n:
            raise ValueError(f"the FMU state has {es.dynamic.X.shape[0]} nodes, this model {n}")
        rows = 0 if es.dynamic.H is None else es.dynamic.H.shape[0]
        if rows not in (0, el.integrator.n_history):
            raise ValueError(f"the FMU state has {rows} rows of load history (tread deflections H), this model "
                             f"{el.integrator.n_history}")
        try:
            copy.copy(el.rim).set_state(es.rim)      # the rim's own checks, unit quaternions included
        except ValueError as exc:
            raise ValueError(f"the FMU state's rim trajectory (array R) is refused: {exc}") from None

    def _fmu_state_to_bytes(self, state):
        from tire_core.state_io import encode
        return encode(state.element_state if state.initialized else None,
                      {"initialized": state.initialized, "time": state.time, "inputs": state.inputs,
                       "parameters": state.parameters, "settings": state.settings})

    def _fmu_state_from_bytes(self, blob):
        """Parse a serialized state and check it on its own (checksum, finiteness,
        shapes, inputs and parameters); whether it fits this model is checked when it
        is set."""
        from tire_core.state_io import decode
        es, head = decode(blob)
        try:
            initialized, t = head["initialized"], float(head["time"])
            inputs, params, settings = dict(head["inputs"]), dict(head["parameters"]), dict(head["settings"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"malformed ShellTire FMU state header: {exc!r}") from None
        if not isinstance(initialized, bool) or initialized != (es is not None):
            raise ValueError(f"malformed ShellTire FMU state header: initialized = {initialized!r} with "
                             f"{'a' if es is not None else 'no'} solver state")
        if not math.isfinite(t) or (es is not None and t != es.dynamic.t):
            raise ValueError(f"ShellTire FMU state time {t!r} is not finite or not the solver state's")
        # the checks of fmi2SetReal & co., so a stored value cannot bypass them
        inputs = {k: self._checked(self.inp, k, float(v) if isinstance(v, (int, float)) else v)
                  for k, v in self._known(inputs, self.inp, "input").items()}
        for k, v in self._known(params, self.par, "parameter").items():
            if type(v) is not type(self.par[k]) and not (isinstance(v, int) and isinstance(self.par[k], float)):
                raise ValueError(f"ShellTire FMU state parameter {k} = {v!r} is not a {type(self.par[k]).__name__}")
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"ShellTire FMU state parameter {k} = {v!r} is not finite")
        return SlaveState(es, inputs, initialized, params, settings, t)


def _differences(stored, here):
    """'name A in the state, B here' for each entry that differs."""
    def show(v):
        return f"{v:.10g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)
    return [f"{k} {show(stored.get(k))} in the state, {show(here.get(k))} here"
            for k in sorted(set(stored) | set(here)) if stored.get(k) != here.get(k)]


def _profile_road(path, z0):
    """A longitudinal road profile from a CSV file of x [m], h [m] at uniform spacing.

    Read line by line, so that a bad entry is named by its data row and file line."""
    import numpy as np
    from tire_core.road import Grid
    if not path:
        raise ValueError("road.type = 'profile' needs road.file, a CSV file with columns x [m], h [m]")
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.readlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"road.file = {path!r} could not be read: {exc}") from None
    rows = []
    for line_no, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        cells = [c.strip() for c in text.split(",")]
        where = f"road.file = {path!r}, row {len(rows) + 1} (line {line_no})"
        if len(cells) < 2:
            raise ValueError(f"{where}: {text!r} has {len(cells)} column(s); need x [m], h [m]")
        try:
            values = [float(c) for c in cells[:2]]
        except ValueError:
            raise ValueError(f"{where}: {text!r} is not two numbers x [m], h [m]") from None
        for col, (label, v) in enumerate(zip(("x", "h"), values), 1):
            if not math.isfinite(v):
                raise ValueError(f"{where}, column {col} ({label}): {label} = {v!r}; every x and h must be a "
                                 f"finite number")
        rows.append(values)
    data = np.array(rows, float).reshape(-1, 2)
    if data.shape[0] < 4:
        raise ValueError(f"road.file = {path!r}: need at least 4 rows of x, h; got {data.shape[0]}")
    x, h = data[:, 0], data[:, 1]
    dx = np.diff(x)
    if np.any(dx <= 0) or np.ptp(dx) > 1e-6 * dx.mean():
        raise ValueError(f"road.file = {path!r}: x must increase at uniform spacing (spacing "
                         f"{dx.min():.6g}..{dx.max():.6g} m)")
    return Grid(x[0], -1.5, float(dx.mean()), 1.0, h + z0)
