"""The tire as the master sees it: the ShellTire FMU through fmpy's ``FMU2Slave``
(:class:`FmuTire`), or the same solver called directly (:class:`DirectTire`, for the
monolithic reference and the overhead benchmark).  Both have one interface:

``initialize(position, quaternion, velocity, omega, t0, vertical_load)`` -> outputs,
``set_inputs(...)``, ``step(t, h)`` -> True, or False for a discarded step (the tire
is then as it was at ``t``), ``outputs()``, ``get_state()``, ``set_state(s)``,
``free_state(s)``, ``close()``; ``wall`` is the time spent inside the tire [s].
"""
import hashlib
import os
import time
from pathlib import Path

import numpy as np

from tire_core.interface import INPUTS, INTEGER_OUTPUTS, REAL_OUTPUTS, build_element, check_parameters, \
    output_values


class TireError(RuntimeError):
    """The tire refused a call with fmi2Error (or worse); the message is its log."""


def _outputs(v):
    """The master's view of the tire's outputs, from ``{FMU output name: value}``."""
    return {"force": np.array([v["rim.force.x"], v["rim.force.y"], v["rim.force.z"]]),
            "moment": np.array([v["rim.moment.x"], v["rim.moment.y"], v["rim.moment.z"]]),
            "contact_force": np.array([v["contact.force.x"], v["contact.force.y"], v["contact.force.z"]]),
            "deflection": v["tire.deflection"], "energy": v["energy.total"], "rim_height": v["init.rim_height"],
            "unloaded_radius": v["tire.unloaded_radius"],
            "contact_points": int(v["contact.points"]), "iterations": int(v["solver.iterations"])}


def unzip_cached(fmu_path, cache=None):
    """Extract an FMU once into a directory named by its content hash and reuse it: the
    numba kernels of the bundled solver are then compiled once, not at every run."""
    from fmpy import extract
    fmu_path = Path(fmu_path)
    digest = hashlib.sha256(fmu_path.read_bytes()).hexdigest()[:16]
    root = Path(cache or os.environ.get("SHELLTIRE_CACHE", Path.home() / ".cache" / "shelltire")) / "fmu"
    target = root / f"{fmu_path.stem}-{digest}"
    if not (target / "modelDescription.xml").exists():
        import shutil
        target.parent.mkdir(parents=True, exist_ok=True)
        part = Path(f"{target}.part{os.getpid()}")
        extract(str(fmu_path), unzipdir=str(part))
        try:
            os.replace(part, target)
        except OSError:           # another process extracted it first
            shutil.rmtree(part, ignore_errors=True)
    return target


class FmuTire:
    """The ShellTire FMU driven through fmpy.

    Parameters
    ----------
    fmu : path of ShellTire.fmu
    parameters : dict
        FMU parameters by name (``{"mesh.n_around": 48, "road.type": "cleat", ...}``).
    unzip_dir : path, optional
        Where the FMU is extracted (default: a cache directory, see :func:`unzip_cached`).
    logging : bool
        fmi2Instantiate's loggingOn: with it the FMU's OK-level records arrive too, among
        them its initialization stages (``init stage: ...``, :meth:`stages`).
    on_log : callable(status, text), optional
        Called with each log record as it arrives (all are also kept in ``log``).
    """

    def __init__(self, fmu, parameters=None, instance_name="tire", unzip_dir=None, logging=False, on_log=None):
        from fmpy import read_model_description
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        import fmpy
        self.md = md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        unknown = sorted(set(parameters or {}) - set(self.vr))
        if unknown:
            raise ValueError(f"unknown FMU parameter(s) {unknown}; the FMU has "
                             f"{sorted(v.name for v in md.modelVariables if v.causality == 'parameter')}")
        self.log = []

        def logger(env, name, status, category, message):
            # the text comes as the format with '%' doubled; no fmpy logger proxy, which
            # is one per process and would dangle once this instance is collected
            text = message.decode(errors="replace").replace("%%", "%")
            self.log.append((int(status), text))
            if self.on_log is not None:
                self.on_log(int(status), text)
        self.on_log = on_log
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(logger)
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        d = unzip_dir or unzip_cached(fmu)
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=str(d), modelIdentifier=md.coSimulation.modelIdentifier,
                           instanceName=instance_name)
        self.s.instantiate(callbacks=self._cb, loggingOn=logging)
        self.parameters = dict(parameters or {})
        self._in = [self.vr[n] for n in INPUTS]
        self._out = [self.vr[n] for n in REAL_OUTPUTS]
        self._iout = [self.vr[n] for n in INTEGER_OUTPUTS]
        self.wall = 0.0

    def _call(self, f, *a):
        from fmpy.fmi1 import FMICallException
        t = time.perf_counter()
        try:
            return f(*a)
        except FMICallException as exc:
            if exc.status == 2:
                return False
            msgs = "; ".join(m for s, m in self.log[-5:] if s >= 2) or str(exc)
            raise TireError(f"{exc}: {msgs}") from None
        finally:
            self.wall += time.perf_counter() - t

    def _set_parameters(self, params):
        for k, v in params.items():
            kind = self.types[k]
            f = {"Real": self.s.setReal, "Integer": self.s.setInteger, "String": self.s.setString,
                 "Boolean": self.s.setBoolean}[kind]
            self._call(f, [self.vr[k]], [v])

    def initialize(self, position, quaternion, velocity, omega, t0=0.0, vertical_load=None):
        params = dict(self.parameters)
        if vertical_load is not None:
            params["init.vertical_load"] = float(vertical_load)
        self._set_parameters(params)
        self._call(self.s.setupExperiment, None, t0)
        self._call(self.s.enterInitializationMode)
        self.set_inputs(position, quaternion, velocity, omega)
        self._call(self.s.exitInitializationMode)
        return self.outputs()

    def set_inputs(self, position, quaternion, velocity, omega):
        vals = np.concatenate([position, quaternion, velocity, omega]).tolist()
        self._call(self.s.setReal, self._in, vals)

    def step(self, t, h):
        return self._call(self.s.doStep, t, h) is not False

    def outputs(self):
        values = dict(zip(REAL_OUTPUTS, self._call(self.s.getReal, self._out)))
        values.update(zip(INTEGER_OUTPUTS, self._call(self.s.getInteger, self._iout)))
        return _outputs(values)

    def stages(self):
        """The FMU's initialization stage records received so far (texts after
        ``init stage: ``), oldest first."""
        return [m.split("init stage: ", 1)[1] for _, m in self.log if m.startswith("init stage: ")]

    def get_state(self):
        return self._call(self.s.getFMUstate)

    def set_state(self, state):
        self._call(self.s.setFMUstate, state)

    def free_state(self, state):
        self._call(self.s.freeFMUstate, state)

    def reset(self):
        """Back to the instantiated state (fmi2Reset): initialize may be called again."""
        self._call(self.s.reset)

    def close(self):
        try:
            self.s.terminate()
        finally:
            self.s.freeInstance()


class DirectTire:
    """The force element called directly, with the FMU's interface (no FMI in between).

    ``parameters`` take the FMU's names and defaults (:mod:`tire_core.interface`); an
    unknown name or a bad value is refused here, naming it.
    """

    def __init__(self, parameters=None):
        self.parameters = dict(parameters or {})
        check_parameters(self.parameters)
        self.wall = 0.0
        self._inputs = None
        self.element = None

    def initialize(self, position, quaternion, velocity, omega, t0=0.0, vertical_load=None):
        t = time.perf_counter()
        params = dict(self.parameters)
        if vertical_load is not None:
            params["init.vertical_load"] = float(vertical_load)
        self.element = build_element(params)
        load = params.get("init.vertical_load", 0.0)
        self.element.initialize(position, quaternion, velocity, omega, t=t0, vertical_load=load if load > 0 else None)
        self.set_inputs(position, quaternion, velocity, omega)
        self._inputs[0][2] = self.element.initial_position[2]
        self.wall += time.perf_counter() - t
        return self.outputs()

    def set_inputs(self, position, quaternion, velocity, omega):
        self._inputs = [np.array(position, float), np.array(quaternion, float), np.array(velocity, float),
                        np.array(omega, float)]

    def step(self, t, h):
        from tire_core.errors import ConvergenceError
        w = time.perf_counter()
        try:
            self.element.advance(h, *self._inputs)
            return True
        except ConvergenceError:
            return False
        finally:
            self.wall += time.perf_counter() - w

    def outputs(self):
        return _outputs(output_values(self.element))

    def get_state(self):
        return self.element.get_state()

    def set_state(self, state):
        self.element.set_state(state)

    def free_state(self, state):
        pass

    def reset(self):
        self.element = None

    def close(self):
        pass
