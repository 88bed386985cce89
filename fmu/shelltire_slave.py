"""ShellTire: the shell finite-element tire as an FMI 2.0 co-simulation slave (pythonfmu).

Inputs are the rim's motion, outputs the force and moment that the tire puts on the rim
(global frame, ISO 8855: X forward, Y left, Z up; the moment about the rim centre), as
DESIGN.md "The FMU, seen from outside" fixes them.  pythonfmu has no unit attribute, so
each description ends with the unit in brackets.

Life cycle
    ``__init__`` only registers variables (the builder runs it).  Leaving initialization
    mode builds the mesh, compiles the kernels (numba, cached on disk), inflates the
    tire, and presses it statically onto the road at the initial rim pose.  ``do_step``
    integrates in equal substeps no longer than ``solver.dt`` with the rim pose
    extrapolated from the inputs at the start of the step; any communication step size
    is accepted.
Failures
    A step that does not converge returns False (fmi2Discard) with the state left as it
    was at the start of the step and the reason logged.  Invalid inputs and parameters
    raise, which the ShellTire FMI layer (fmu/native) returns as fmi2Error with the
    message naming the value.
State
    ``_get_fmu_state`` copies the whole solver state; the serialized form is the plain
    binary format of :mod:`tire_core.force_element` (never pickle), checked against the
    model's fingerprint when it is restored.
"""
import json
import math
import struct
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_IN, _OUT, _PAR = Fmi2Causality.input, Fmi2Causality.output, Fmi2Causality.parameter
_STATE_MAGIC = b"SHELLTIRE-FMU\x00\x01\x00"


class SlaveState:
    """FMU state: the solver state and the inputs and parameters at the time it was taken."""

    def __init__(self, element_state, inputs, initialized):
        self.element_state = element_state
        self.inputs = dict(inputs)
        self.initialized = bool(initialized)


class ShellTire(Fmi2Slave):
    author = "ShellTire developers"
    description = ("Geometrically exact shell finite-element tire (energy-momentum time stepping, follower "
                   "inflation pressure, penalty road contact with friction); input the rim motion, output the "
                   "force and moment of the tire on the rim. SI units, ISO 8855 axes.")
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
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
                    "solver.max_halvings": 4, "gravity": None, "init.vertical_load": 0.0}
        from tire_core import force_element as fe
        from tire_core.experiments import DEFAULT_PENALTY
        from tire_core.rolling import DEFAULT_DAMPING, DEFAULT_FRICTION, DEFAULT_RTOL
        from tire_core.contact import DEFAULT_TREAD_STIFFNESS
        self.par.update({"friction": DEFAULT_FRICTION, "contact.tread_stiffness": DEFAULT_TREAD_STIFFNESS,
                         "damping": DEFAULT_DAMPING, "contact.penalty": DEFAULT_PENALTY,
                         "contact.points_per_edge": fe.DEFAULT_DYNAMIC_CONTACT_POINTS, "solver.dt": fe.DEFAULT_STEP,
                         "solver.rtol": DEFAULT_RTOL, "gravity": fe.STANDARD_GRAVITY})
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
        self.register_variable(kind(name, causality=causality, description=description,
                                    getter=lambda name=name: store[name], setter=setter, **kw), nested=False)

    def _param(self, kind, name, description):
        self._reg(kind, name, _PAR, description, self.par, variability=Fmi2Variability.fixed)

    def _output(self, kind, name, description):
        var = Fmi2Variability.continuous if kind is Real else Fmi2Variability.discrete
        self.register_variable(kind(name, causality=_OUT, description=description, variability=var,
                                    getter=lambda name=name: self.out[name]), nested=False)

    def _set(self, store, name, v):
        if store is self.par and self.initialized:
            raise ValueError(f"parameter {name} cannot change after initialization (tried {v!r})")
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"{name} = {v!r} is not finite; every input and parameter must be a finite number")
        old = store[name]
        if isinstance(old, int) and not isinstance(old, bool):
            v = int(v)
        store[name] = v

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
        tire = build_tire(p["tire.definition"] or None, size=p["tire.size"] or None,
                          n_around=p["mesh.n_around"], n_across=p["mesh.n_across"])
        self.element = TireForceElement(tire, p["inflation_pressure"], road=self._road(), friction=p["friction"],
                                        tread_stiffness=p["contact.tread_stiffness"],
                                        friction_model=p["contact.friction_model"],
                                        damping=p["damping"], penalty=p["contact.penalty"],
                                        contact_points=p["contact.points_per_edge"], dt=p["solver.dt"],
                                        gravity=p["gravity"], rtol=p["solver.rtol"],
                                        max_iter=p["solver.max_iterations"], max_halvings=p["solver.max_halvings"])
        load = p["init.vertical_load"]
        self.element.initialize(*self._rim_inputs(), t=getattr(self, "_start_time", 0.0),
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
        es = self.element.get_state() if self.initialized else None
        return SlaveState(es, self.inp, self.initialized)

    def _set_fmu_state(self, state):
        if not isinstance(state, SlaveState):
            raise TypeError(f"not a ShellTire FMU state: {type(state).__name__}")
        if state.initialized != self.initialized:
            raise ValueError("the FMU state was taken " + ("after" if state.initialized else "before") +
                             " initialization and this instance is " + ("" if self.initialized else "not ") +
                             "initialized")
        if state.initialized:
            self.element.set_state(state.element_state)
            self._publish(self.element.outputs)
        self.inp.update(state.inputs)

    @staticmethod
    def _fmu_state_to_bytes(state):
        from tire_core.force_element import state_to_bytes
        head = json.dumps({"inputs": state.inputs, "initialized": state.initialized}).encode("utf-8")
        body = state_to_bytes(state.element_state) if state.initialized else b""
        return _STATE_MAGIC + struct.pack("<I", len(head)) + head + body

    @staticmethod
    def _fmu_state_from_bytes(blob):
        from tire_core.force_element import state_from_bytes
        blob = bytes(blob)
        n = len(_STATE_MAGIC)
        if not blob.startswith(_STATE_MAGIC) or len(blob) < n + 4:
            raise ValueError(f"not a serialized ShellTire FMU state ({len(blob)} bytes, header "
                             f"{blob[:n]!r}, expected {_STATE_MAGIC!r})")
        (hl,) = struct.unpack_from("<I", blob, n)
        if hl > len(blob) - n - 4:
            raise ValueError(f"truncated ShellTire FMU state: header of {hl} bytes, {len(blob) - n - 4} present")
        try:
            head = json.loads(blob[n + 4:n + 4 + hl].decode("utf-8"))
            inputs = {str(k): float(v) for k, v in head["inputs"].items()}
            initialized = bool(head["initialized"])
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"malformed ShellTire FMU state header: {exc}") from None
        expected = {"rim.pos.x", "rim.pos.y", "rim.pos.z", "rim.rot.e0", "rim.rot.e1", "rim.rot.e2", "rim.rot.e3",
                    "rim.lin_vel.x", "rim.lin_vel.y", "rim.lin_vel.z", "rim.ang_vel.x", "rim.ang_vel.y",
                    "rim.ang_vel.z"}
        if set(inputs) != expected:
            raise ValueError(f"ShellTire FMU state has inputs {sorted(inputs)}, expected {sorted(expected)}")
        body = blob[n + 4 + hl:]
        es = state_from_bytes(body) if initialized else None
        return SlaveState(es, inputs, initialized)


def _profile_road(path, z0):
    """A longitudinal road profile from a CSV file of x [m], h [m] at uniform spacing."""
    import numpy as np
    from tire_core.road import Grid
    if not path:
        raise ValueError("road.type = 'profile' needs road.file, a CSV file with columns x [m], h [m]")
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise ValueError(f"road.file = {path!r} could not be read as CSV x,h: {exc}") from None
    if data.shape[1] < 2 or data.shape[0] < 4:
        raise ValueError(f"road.file = {path!r}: need at least 4 rows of x, h; got shape {data.shape}")
    x, h = data[:, 0], data[:, 1]
    dx = np.diff(x)
    if np.any(dx <= 0) or np.ptp(dx) > 1e-6 * dx.mean():
        raise ValueError(f"road.file = {path!r}: x must increase at uniform spacing (spacing "
                         f"{dx.min():.6g}..{dx.max():.6g} m)")
    return Grid(x[0], -1.5, float(dx.mean()), 1.0, h + z0)
