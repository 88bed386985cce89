"""A tiny pythonfmu slave for the FMI layer tests: a mass on a linear spring-damper.

The spring's far end is the input position ``u`` (held over a step):
``m x'' = k (u - x) - c x'``, integrated with RK4 substeps. ``max_step`` > 0
makes ``do_step`` refuse (return False, with a discard log) larger steps.
Setting a NaN raises ``ValueError`` naming the value. The FMU state has its
own byte format: a magic header plus packed doubles (no pickle).
"""
import math
import struct

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Boolean, Integer, Real, String
from pythonfmu.enums import Fmi2Status

STATE_MAGIC = b"SPRMASS1"
_STATE_FMT = "<8s8dq?"
STATE_SIZE = struct.calcsize(_STATE_FMT)


class SpringMass(Fmi2Slave):
    author = "ShellTire tests"
    description = "mass on a spring-damper driven by an input position"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._u = 0.0
        self._m = 1.0
        self._k = 40.0
        self._c = 0.8
        self.max_step = 0.0
        self.x = 0.0
        self.v = 0.0
        self.f = 0.0
        self.substeps = 20
        self.steps = 0
        self.damped = True
        self.label = "spring"
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("m", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("c", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("max_step", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("v", causality=Fmi2Causality.output))
        self.register_variable(Real("f", causality=Fmi2Causality.output))
        self.register_variable(Integer("steps", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("damped", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(String("label", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))

    @staticmethod
    def _finite(name, value):
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return value

    # validated setters: pythonfmu's default setter goes through these properties
    u = property(lambda self: self._u, lambda self, v: setattr(self, "_u", self._finite("u", v)))
    m = property(lambda self: self._m, lambda self, v: setattr(self, "_m", self._positive("m", v)))
    k = property(lambda self: self._k, lambda self, v: setattr(self, "_k", self._finite("k", v)))
    c = property(lambda self: self._c, lambda self, v: setattr(self, "_c", self._finite("c", v)))

    def _positive(self, name, value):
        value = self._finite(name, value)
        if value <= 0.0:
            raise ValueError(f"{name} must be positive, got {value!r}")
        return value

    def _rhs(self, x, v):
        c = self._c if self.damped else 0.0
        return v, (self._k * (self._u - x) - c * v) / self._m

    def do_step(self, current_time, step_size):
        if self.max_step > 0.0 and step_size > self.max_step:
            self.log(f"step size {step_size!r} exceeds max_step {self.max_step!r}", Fmi2Status.discard)
            return False
        h = step_size / self.substeps
        x, v = self.x, self.v
        for _ in range(self.substeps):
            k1x, k1v = self._rhs(x, v)
            k2x, k2v = self._rhs(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = self._rhs(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = self._rhs(x + h * k3x, v + h * k3v)
            x += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        self.x, self.v = x, v
        self.f = self._k * (self._u - x)
        self.steps += 1
        self.log(f"step {self.steps} to t={current_time + step_size:.6g}")
        return True

    # -- FMU state in our own byte format -----------------------------------
    def _get_fmu_state(self):
        return (self._u, self._m, self._k, self._c, self.max_step, self.x, self.v, self.f,
                self.steps, self.damped)

    def _set_fmu_state(self, state):
        (self._u, self._m, self._k, self._c, self.max_step, self.x, self.v, self.f,
         self.steps, self.damped) = state

    @staticmethod
    def _fmu_state_to_bytes(state):
        return struct.pack(_STATE_FMT, STATE_MAGIC, *state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        if len(data) != STATE_SIZE:
            raise ValueError(f"SpringMass state must be {STATE_SIZE} bytes, got {len(data)}")
        magic, *values = struct.unpack(_STATE_FMT, data)
        if magic != STATE_MAGIC:
            raise ValueError(f"not a SpringMass state (magic {magic!r})")
        return tuple(values)
