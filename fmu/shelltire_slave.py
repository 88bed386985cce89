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
Output
    With ``output.vtk_folder`` set, every ``output.vtk_interval``-th successful
    ``do_step`` ends by writing the tire's deformed mesh as a frame of a VTU time series
    named after the instance, with its ``.pvd`` index rewritten after each frame (so a
    host that crashes or stops early leaves a readable series;
    :class:`tire_core.vtk_output.VtkSeries`).  A master that rolls the FMU back with
    fmi2SetFMUstate and steps again replaces the frames from there on.  Writing only
    reads the state: the outputs are the same with and without it.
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

    def __init__(self, element_state, inputs, initialized, parameters, settings=None, time=0.0, output_steps=0):
        self.element_state = element_state
        self.inputs = dict(inputs)
        self.initialized = bool(initialized)
        self.parameters = dict(parameters)
        self.settings = dict(settings or {})
        self.time = float(time)
        self.output_steps = int(output_steps)   # communication steps done, for output.vtk_interval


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
        self._given = set()     # the parameters the importer set (the rest may take the tire's own settings)
        self._start_time = 0.0
        # every variable from tire_core's one table of them: name, type, causality, unit,
        # default, description (and the setting a parameter sets)
        from tire_core.interface import INPUT, OUTPUT, PARAMETER, VARIABLES, defaults
        kinds = {"Real": Real, "Integer": Integer, "String": String}
        self.inp, self.par = defaults(INPUT), defaults(PARAMETER)
        self.out = {v.name: v.default for v in VARIABLES if v.causality == OUTPUT}
        for v in VARIABLES:
            kind = kinds[v.kind]
            if v.causality == INPUT:
                self._reg(kind, v.name, _IN, v.text, self.inp, variability=Fmi2Variability.continuous)
            elif v.causality == PARAMETER:
                self._reg(kind, v.name, _PAR, v.text, self.par, variability=Fmi2Variability.fixed)
            else:
                var = Fmi2Variability.continuous if kind is Real else Fmi2Variability.discrete
                self.register_variable(kind(v.name, causality=_OUT, description=v.text, variability=var,
                                            getter=lambda name=v.name: self.out[name]), nested=False)
        self.element = None
        self.initialized = False
        self._vtk = None            # the VTK series of output.vtk_folder (None: no output)
        self._output_steps = 0      # communication steps done (output.vtk_interval counts them)

    # -- registration helpers -------------------------------------------------------------------
    def _reg(self, kind, name, causality, description, store, **kw):
        def setter(v, name=name):
            self._set(store, name, v)
        self._stores[name] = store
        self.register_variable(kind(name, causality=causality, description=description,
                                    getter=lambda name=name: store[name], setter=setter, **kw), nested=False)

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
        if store is self.par:
            self._given.add(name)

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
            if store is self.par:
                self._given.add(name)

    def set_real(self, vrs, values):
        self._set_all(Real, vrs, values)

    def set_integer(self, vrs, values):
        self._set_all(Integer, vrs, values)

    def set_string(self, vrs, values):
        self._set_all(String, vrs, values)

    # -- life cycle ----------------------------------------------------------------------------
    def exit_initialization_mode(self):
        """Build the mesh, inflate, press down; each stage is logged (category logAll,
        status OK) with its wall time and the part of it numba spent compiling kernels
        (none when they come from the disk cache).  The records reach the importer's
        logger when this call returns (FMI 2.0 has no way to report during a call)."""
        t0 = time.perf_counter()
        from tire_core.interface import build_element
        self._vtk = self._vtk_series()          # before the expensive part: a bad value fails at once
        load = self.par["init.vertical_load"]
        with _CompileClock() as clock:
            self.par.update(self._tire_parameters())    # (so the parameters read back what the tire runs with)
            self.element = build_element({**self.par, "tire.definition": self._definition() or ""},
                                         self._bundled_definition())
            m = self.element.model
            self._stage(f"mesh {self.par['mesh.n_around']} x {self.par['mesh.n_across']} built ({m.n_elements} "
                        f"elements, {m.n_dof} unknowns)", t0, clock)
            t1 = time.perf_counter()
            self.element.inflate()
            self._stage(f"inflated to {self.element.pressure_value:g} Pa (unloaded radius "
                        f"{self.element.unloaded_radius * 1e3:.1f} mm)", t1, clock)
            t2 = time.perf_counter()
            self.element.initialize(*self._rim_inputs(), t=self._start_time,
                                    vertical_load=load if load > 0 else None)
            what = (f"pressed down to the vertical load {load:g} N" if load > 0 else "placed at the rim pose")
            self._stage(f"{what} (rim height {self.element.initial_position[2]:.5f} m, "
                        f"{self.element.static_iterations} Newton iterations)", t2, clock)
        self.inp["rim.pos.z"] = float(self.element.initial_position[2])
        self._publish()
        self.initialized = True
        self.out["solver.init_time"] = time.perf_counter() - t0
        self.log(f"ShellTire initialized in {self.out['solver.init_time']:.1f} s: {m.n_elements} elements, "
                 f"{m.n_dof} unknowns, static rim force z {self.out['rim.force.z']:.1f} N",
                 Fmi2Status.ok, "logAll")

    def _stage(self, what, since, clock):
        """Log one initialization stage: ``init stage: <what> in <s> s (<s> s compiling kernels)``."""
        compiled = clock.take()
        self.log(f"init stage: {what} in {time.perf_counter() - since:.1f} s"
                 + (f" ({compiled:.1f} s of it compiling numba kernels)" if compiled >= 0.05 else ""),
                 Fmi2Status.ok, "logAll")

    def _tire_parameters(self):
        """The parameters with the tire definition's own settings (its ``[settings]``)
        for those the importer did not set (:func:`tire_core.settings.fmu_parameters_over`)."""
        from tire_core.settings import fmu_parameters_over
        from tire_core.tire import load_definition
        own = load_definition(self._definition()).settings
        return fmu_parameters_over(own, self.par, self._given)

    def _bundled_definition(self):
        """The bundled tire definition in this instance's own resources folder.

        Not the imported tire_core's copy: that may be in the extraction folder of an
        FMU that the host loaded and deleted before (fmpy's simulate_fmu in a loop),
        while this instance's folder lives as long as the instance.  None (the imported
        package's copy) outside an FMU."""
        from tire_core.tire import DEFAULT_TIRE
        return self._own_copy(DEFAULT_TIRE)

    def _own_copy(self, name):
        """This instance's own copy of the bundled file ``name`` (None outside an FMU)."""
        path = Path(self.resources or "") / "tire_core" / "data" / name
        return str(path) if self.resources and path.is_file() else None

    def _definition(self):
        """The tire definition to build: ``tire.definition`` (a path, or the name of a
        bundled tire, read from this instance's own copy), else the bundled default."""
        from tire_core.tire import bundled_name
        given = self.par["tire.definition"]
        if not given:
            return self._bundled_definition()
        name = bundled_name(given)
        return (self._own_copy(name) or given) if name is not None else given

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def _rim_inputs(self):
        i = self.inp
        return ([i["rim.pos.x"], i["rim.pos.y"], i["rim.pos.z"]],
                [i["rim.rot.e0"], i["rim.rot.e1"], i["rim.rot.e2"], i["rim.rot.e3"]],
                [i["rim.lin_vel.x"], i["rim.lin_vel.y"], i["rim.lin_vel.z"]],
                [i["rim.ang_vel.x"], i["rim.ang_vel.y"], i["rim.ang_vel.z"]])

    def _publish(self):
        from tire_core.interface import output_values
        self.out.update(output_values(self.element))

    def do_step(self, current_time, step_size):
        from tire_core.errors import ConvergenceError
        if not self.initialized:
            raise RuntimeError("do_step before the FMU was initialized (fmi2ExitInitializationMode)")
        t = self.element.state.t
        if abs(current_time - t) > 1e-9 * max(1.0, abs(t)):
            raise ValueError(f"do_step at t = {current_time!r} s, but the FMU is at t = {t!r} s; restore a state "
                             f"with fmi2SetFMUstate to go back")
        first = not getattr(self, "_stepped", False)
        w = time.perf_counter()
        try:
            if first:       # the first step compiles (or loads) the dynamics' kernels: say so
                with _CompileClock() as clock:
                    self.element.advance(step_size, *self._rim_inputs(), drive_torque=self.inp["rim.drive_torque"])
            else:
                self.element.advance(step_size, *self._rim_inputs(), drive_torque=self.inp["rim.drive_torque"])
        except ConvergenceError as exc:
            self.log(f"step discarded: {exc}", Fmi2Status.discard)
            return False
        if first:
            self._stepped = True
            self._stage("first step", w, clock)
        self._publish()
        self._output_steps += 1
        if self._vtk is not None and self._output_steps % self.par["output.vtk_interval"] == 0:
            self._write_frame()
        return True

    # -- VTK output (output.vtk_folder) ----------------------------------------------------------
    def _vtk_series(self):
        """The :class:`tire_core.vtk_output.VtkSeries` of ``output.vtk_folder``, named after
        the instance, or None when the folder is empty.  A bad interval, a folder that
        cannot be written or meshio missing raise, naming the value and what is valid
        (fmi2Error from fmi2ExitInitializationMode)."""
        import os
        folder, every = self.par["output.vtk_folder"].strip(), self.par["output.vtk_interval"]
        if every < 1:
            raise ValueError(f"output.vtk_interval = {every} must be an integer >= 1: the communication steps "
                             f"between VTK frames (an empty output.vtk_folder turns the output off)")
        if not folder:
            return None
        from tire_core.vtk_output import MESHIO_HINT, VtkSeries, series_name
        try:
            import meshio  # noqa: F401
        except ImportError:
            raise RuntimeError(f"output.vtk_folder = {folder!r} asks for VTK output, which needs meshio: "
                               f"{MESHIO_HINT}; or leave output.vtk_folder empty") from None
        try:
            os.makedirs(folder, exist_ok=True)
            probe = os.path.join(folder, f".shelltire_probe_{os.getpid()}_{id(self)}")
            with open(probe, "w"):
                pass
            os.remove(probe)
        except OSError as exc:
            raise ValueError(f"output.vtk_folder = {folder!r} cannot be written ({exc.strerror or exc}): it must "
                             f"name a folder that exists or can be created and that this process may write "
                             f"in, or be empty for no VTK output") from None
        name = series_name(self.instance_name)
        self.log(f"VTK output: every {every} communication step(s) to {os.path.abspath(folder)} "
                 f"({name}_<k>.vtu, index {name}.pvd)", Fmi2Status.ok, "logAll")
        return VtkSeries(folder, name)

    def _write_frame(self):
        """The tire's state now as a frame of the VTK series.  It only reads the state,
        so the outputs are the same with and without it.  A frame that cannot be written
        (disk full, folder gone) stops the output with a warning; the simulation goes
        on."""
        from tire_core.vtk_output import frame_fields
        el = self.element
        st = el.state
        try:
            self._vtk.add(st.t, el.model, st.X, st.D, frame_fields(el, st))
        except (OSError, ValueError, ImportError) as exc:
            self.log(f"VTK output stopped at t = {st.t!r} s, the frame could not be written to "
                     f"{self._vtk.folder!r}: {exc}; the simulation goes on without it", Fmi2Status.warning)
            self._vtk = None

    # -- FMU state -------------------------------------------------------------------------------
    def _get_fmu_state(self):
        if not self.initialized:
            return SlaveState(None, self.inp, False, self.par, time=self._start_time)
        return SlaveState(self.element.get_state(), self.inp, True, self.par, self.element.settings,
                          self.element.state.t, self._output_steps)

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
            self._output_steps = state.output_steps
            self._publish()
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
        n = el.rim.STATE_SIZE
        try:
            # the rim's own checks, unit quaternions included (a free spin's state holds the
            # wheel carrier's trajectory after the rim's)
            for k in range(0, min(len(es.rim), 2 * n) if el.spin == "free" else n, n):
                copy.copy(el.rim).set_state(es.rim[k:k + n])
        except ValueError as exc:
            raise ValueError(f"the FMU state's rim trajectory (array R) is refused: {exc}") from None

    def _fmu_state_to_bytes(self, state):
        from tire_core.state_io import encode
        return encode(state.element_state if state.initialized else None,
                      {"initialized": state.initialized, "time": state.time, "inputs": state.inputs,
                       "parameters": state.parameters, "settings": state.settings,
                       "output_steps": state.output_steps})

    def _fmu_state_from_bytes(self, blob):
        """Parse a serialized state and check it on its own (checksum, finiteness,
        shapes, inputs and parameters); whether it fits this model is checked when it
        is set."""
        from tire_core.state_io import decode
        es, head = decode(blob)
        try:
            initialized, t = head["initialized"], float(head["time"])
            inputs, params, settings = dict(head["inputs"]), dict(head["parameters"]), dict(head["settings"])
            steps = head.get("output_steps", 0)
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
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ValueError(f"malformed ShellTire FMU state header: output_steps = {steps!r} is not an integer >= 0")
        return SlaveState(es, inputs, initialized, params, settings, t, steps)


class _CompileClock:
    """Wall time numba spends compiling kernels (``numba:compile`` events, which a load
    from the disk cache does not raise) while the context is open; :meth:`take` returns
    the time since the last take.  Without numba's event API it counts nothing."""

    def __init__(self):
        self.total, self._taken, self._depth, self._start, self._listener = 0.0, 0.0, 0, 0.0, None

    def __enter__(self):
        try:
            from numba.core import event
        except ImportError:
            return self
        clock = self

        class Listener(event.Listener):
            def on_start(self, ev):
                if clock._depth == 0:
                    clock._start = time.perf_counter()
                clock._depth += 1

            def on_end(self, ev):
                clock._depth -= 1
                if clock._depth == 0:
                    clock.total += time.perf_counter() - clock._start

        self._listener = Listener()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc):
        if self._listener is not None:
            from numba.core import event
            event.unregister("numba:compile", self._listener)
        return False

    def take(self):
        new, self._taken = self.total - self._taken, self.total
        return new


def _differences(stored, here):
    """'name A in the state, B here' for each entry that differs."""
    def show(v):
        return f"{v:.10g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)
    return [f"{k} {show(stored.get(k))} in the state, {show(here.get(k))} here"
            for k in sorted(set(stored) | set(here)) if stored.get(k) != here.get(k)]
