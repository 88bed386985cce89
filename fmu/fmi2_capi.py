"""Python side of ShellTire's own FMI 2.0 co-simulation C layer (fmu/native/fmi2.c).

This file is copied into an FMU as ``resources/fmi2_capi.py`` and imported by
the C layer, so it must not import anything from the ``fmu`` package: only the
standard library and (lazily) pythonfmu plus the slave's own module.

Protocol (every call is one method call on the :class:`Adapter` object that
:func:`instantiate` returned, made with the GIL held):

* a method returns an ``int`` FMI status (0 OK, 1 Warning, 2 Discard,
  3 Error, 4 Fatal) or a tuple ``(status, payload)``;
* a method never raises: every exception from the slave (``BaseException``
  included, so a slave's ``sys.exit`` does not end the host) becomes status 3
  and a pending log record ``"<fmi2Function>: <ExceptionType>: <message>"``;
* after each call the C layer calls :meth:`Adapter.drain_logs`, which returns
  the pending ``[(status, category, message)]`` that should reach the
  importer's logger: warnings, discards, errors and fatals always; OK-level
  records only when logging is on and their category is enabled.

What the slave (a ``pythonfmu.fmi2slave.Fmi2Slave`` subclass) must provide is
pythonfmu's own interface: ``__init__(**kwargs)`` taking ``instance_name``,
``resources`` and ``visible``; ``setup_experiment(start, stop|None, tol|None)``,
``enter_initialization_mode()``, ``exit_initialization_mode()``,
``do_step(t, h) -> bool``, ``terminate()``; ``get_real(vrs)`` /
``set_real(vrs, values)`` and the Integer/Boolean/String variants; the state
hooks ``_get_fmu_state() -> obj``, ``_set_fmu_state(obj)``,
``_fmu_state_to_bytes(obj) -> bytes`` and ``_fmu_state_from_bytes(bytes) -> obj``
(static or ordinary methods), and optionally ``_fmu_state_time(obj) -> float``, the
communication time a state was taken at (else fmi2LastSuccessfulTime stays as it was
when a deserialized state is set); ``log_queue`` of pythonfmu ``LogMsg`` records
(``.status``, ``.category``, ``.msg``).  fmi2Set* on an output, local or independent
variable is refused here, naming it, before the slave is called.
"""
from __future__ import annotations

import importlib
import inspect
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

# An interpreter started by the C layer for a C host has no sys.argv; some packages read it.
if not hasattr(sys, "argv"):
    sys.argv = [""]

# causalities whose variables fmi2Set* must refuse, with how to name them
_NOT_SETTABLE = {"output": "an output", "local": "a local variable", "independent": "the independent variable",
                 "calculatedParameter": "a calculated parameter"}

# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = 0, 1, 2, 3

_CATEGORY_FOR_STATUS = {
    OK: "logAll",
    WARNING: "logStatusWarning",
    DISCARD: "logStatusDiscard",
    ERROR: "logStatusError",
    FATAL: "logStatusFatal",
}


def _exception_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def find_slave_class(resources_dir: Path):
    """The Fmi2Slave subclass defined in the module named by resources/slavemodule.txt."""
    module_file = resources_dir / "slavemodule.txt"
    try:
        module_name = module_file.read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise RuntimeError(f"cannot read {module_file}: {exc}") from None
    if not module_name:
        raise RuntimeError(f"{module_file} names no module")
    module = importlib.import_module(module_name)
    # The base class as the slave module sees it (the FMU embeds a pythonfmu copy;
    # a Python host may already have imported its own, which then wins).
    from pythonfmu.fmi2slave import Fmi2Slave

    candidates = [
        obj
        for _, obj in inspect.getmembers(module, inspect.isclass)
        if issubclass(obj, Fmi2Slave)
        and obj is not Fmi2Slave
        and obj.__module__ == module.__name__
        and not inspect.isabstract(obj)
    ]
    if not candidates:
        raise RuntimeError(f"module {module_name!r} defines no concrete Fmi2Slave subclass")
    if len(candidates) > 1:
        # the most derived one, as pythonfmu's builder picks it
        depth = {c: len(inspect.getmro(c)) for c in candidates}
        best = max(depth.values())
        candidates = [c for c in candidates if depth[c] == best]
        if len(candidates) > 1:
            names = ", ".join(sorted(c.__name__ for c in candidates))
            raise RuntimeError(f"module {module_name!r} defines several Fmi2Slave subclasses: {names}")
    return candidates[0]


def model_description_guid(resources_dir: Path) -> str:
    """The FMU's GUID: from resources/../modelDescription.xml, or else from
    resources/guid.txt (written by fmu.native.build.install_into_fmu), because an
    importer need not extract modelDescription.xml (fmpy's simulate_fmu does not)."""
    path = resources_dir.parent / "modelDescription.xml"
    copy = resources_dir / "guid.txt"
    if not path.is_file():
        try:
            guid = copy.read_text(encoding="utf-8").strip()
        except OSError:
            raise RuntimeError(f"cannot check the GUID: neither {path} nor {copy} exists") from None
        if not guid:
            raise RuntimeError(f"{copy} is empty")
        return guid
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RuntimeError(f"cannot read {path}: {exc}") from None
    guid = root.get("guid")
    if guid is None:
        raise RuntimeError(f"{path} has no guid attribute")
    return guid


class _Failed:
    """What instantiate hands back when no adapter could be made: only its logs matter."""

    def __init__(self, records):
        self._records = records

    def drain_logs(self):
        records, self._records = self._records, []
        return records


def instantiate(instance_name, resources_dir, guid, visible, logging_on):
    """Return ``(status, adapter)``; on failure ``(3, obj)`` where ``obj.drain_logs()`` explains why."""
    try:
        return OK, Adapter(instance_name, resources_dir, guid, visible, logging_on)
    except BaseException as exc:  # noqa: BLE001 - the host must never see a Python exception
        return ERROR, _Failed([(ERROR, "logStatusError", f"fmi2Instantiate: {_exception_text(exc)}")])


def _guarded(fmi_name, *, marks_error=False):
    """Turn every exception of the wrapped method into fmi2Error plus a log record."""

    def wrap(method):
        def call(self, *args):
            try:
                result = method(self, *args)
            except BaseException as exc:  # noqa: BLE001
                self._log(ERROR, "logStatusError", f"{fmi_name}: {_exception_text(exc)}")
                if marks_error and self._error_after is None:
                    self._error_after = fmi_name
                self._collect_slave_logs()
                return ERROR
            self._collect_slave_logs()
            status = result[0] if isinstance(result, tuple) else result
            if marks_error and status >= ERROR and self._error_after is None:
                self._error_after = fmi_name
            return result

        call.__name__ = method.__name__
        call.__doc__ = method.__doc__
        return call

    return wrap


def _getter(kind, convert):
    """The Adapter's fmi2Get<kind>: the slave's get_<kind> values, each converted."""
    @_guarded(f"fmi2Get{kind}")
    def get(self, vrs):
        return self._get(getattr(self.slave, f"get_{kind.lower()}"), vrs, convert)
    get.__name__ = f"get_{kind.lower()}"
    return get


def _setter(kind, convert):
    """The Adapter's fmi2Set<kind>: the values, each converted, to the slave's set_<kind>."""
    @_guarded(f"fmi2Set{kind}", marks_error=True)
    def set_(self, vrs, values):
        return self._set(f"fmi2Set{kind}", getattr(self.slave, f"set_{kind.lower()}"), vrs,
                         [convert(v) for v in values])
    set_.__name__ = f"set_{kind.lower()}"
    return set_


class Adapter:
    """One FMI instance: a pythonfmu slave plus the bookkeeping FMI asks for."""

    def __init__(self, instance_name, resources_dir, guid, visible, logging_on):
        self.instance_name = str(instance_name)
        self.resources_dir = Path(resources_dir)
        self.visible = bool(visible)
        self.logging_on = bool(logging_on)
        self.enabled_categories: set[str] = set()  # empty: all
        self._pending: list[tuple[int, str, str]] = []
        self._error_after: str | None = None
        self._terminated = False
        self._last_step_status = OK
        self._start_time = 0.0
        self._last_successful_time = 0.0

        if not self.resources_dir.is_dir():
            raise RuntimeError(f"resource directory {self.resources_dir} does not exist")
        expected = model_description_guid(self.resources_dir)
        if str(guid) != expected:
            raise RuntimeError(
                f"GUID mismatch: the importer passed {guid!r}, modelDescription.xml has {expected!r}"
            )
        self.slave_class = find_slave_class(self.resources_dir)
        self.slave = self._new_slave()
        self._collect_slave_logs()

    # -- helpers -----------------------------------------------------------
    def _new_slave(self):
        return self.slave_class(
            instance_name=self.instance_name, resources=str(self.resources_dir), visible=self.visible
        )

    def _log(self, status, category, message):
        self._pending.append((int(status), str(category), str(message)))

    def _collect_slave_logs(self):
        queue = getattr(getattr(self, "slave", None), "log_queue", None)
        if not queue:
            return
        records = list(queue)
        queue.clear()
        for rec in records:
            try:
                status = int(getattr(rec, "status", OK))
                category = getattr(rec, "category", None) or _CATEGORY_FOR_STATUS.get(status, "logAll")
                self._log(status, category, getattr(rec, "msg", str(rec)))
            except BaseException as exc:  # noqa: BLE001
                self._log(WARNING, "logStatusWarning", f"unreadable slave log record: {_exception_text(exc)}")

    def _forward(self, status, category):
        if status != OK:
            return True
        if not self.logging_on:
            return False
        enabled = self.enabled_categories
        return not enabled or "logAll" in enabled or category in enabled

    def drain_logs(self):
        """Pending records for the importer's logger (already filtered), oldest first."""
        self._collect_slave_logs()
        records, self._pending = self._pending, []
        return [r for r in records if self._forward(r[0], r[1])]

    def _require_no_error(self, fmi_name):
        if self._error_after is not None:
            raise RuntimeError(
                f"instance in error state after {self._error_after}; call fmi2Reset"
            )

    @staticmethod
    def _vrs(vrs):
        return [int(v) for v in vrs]

    def _check_vrs(self, vrs):
        known = getattr(self.slave, "vars", None)
        if known is None:
            return
        for vr in vrs:
            if vr not in known:
                raise KeyError(f"unknown value reference {vr}")

    # -- common functions ---------------------------------------------------
    @_guarded("fmi2SetDebugLogging")
    def set_debug_logging(self, logging_on, categories):
        self.logging_on = bool(logging_on)
        categories = [str(c) for c in categories]
        known = set(getattr(self.slave, "log_categories", {}) or {})
        unknown = [c for c in categories if known and c not in known]
        self.enabled_categories = {c for c in categories if c not in unknown}
        if unknown:
            self._log(WARNING, "logStatusWarning",
                      f"fmi2SetDebugLogging: unknown log categories {unknown}; known: {sorted(known)}")
            return WARNING
        return OK

    @_guarded("fmi2SetupExperiment")
    def setup_experiment(self, tolerance_defined, tolerance, start_time, stop_time_defined, stop_time):
        start = float(start_time)
        self._start_time = start
        self._last_successful_time = start
        self.slave.setup_experiment(
            start,
            float(stop_time) if stop_time_defined else None,
            float(tolerance) if tolerance_defined else None,
        )
        return OK

    @_guarded("fmi2EnterInitializationMode", marks_error=True)
    def enter_initialization_mode(self):
        self._require_no_error("fmi2EnterInitializationMode")
        self.slave.enter_initialization_mode()
        return OK

    @_guarded("fmi2ExitInitializationMode", marks_error=True)
    def exit_initialization_mode(self):
        self._require_no_error("fmi2ExitInitializationMode")
        self.slave.exit_initialization_mode()
        return OK

    @_guarded("fmi2Terminate")
    def terminate(self):
        self.slave.terminate()
        self._terminated = True
        return OK

    @_guarded("fmi2Reset")
    def reset(self):
        self.slave = None
        self.slave = self._new_slave()
        self._error_after = None
        self._terminated = False
        self._last_step_status = OK
        self._last_successful_time = self._start_time
        return OK

    # -- values ---------------------------------------------------------------
    def _get(self, method, vrs, convert):
        vrs = self._vrs(vrs)
        self._check_vrs(vrs)
        values = list(method(vrs))
        if len(values) != len(vrs):
            raise RuntimeError(f"slave returned {len(values)} values for {len(vrs)} value references")
        return OK, [convert(v) for v in values]

    get_real = _getter("Real", float)
    get_integer = _getter("Integer", int)
    get_boolean = _getter("Boolean", lambda b: 1 if b else 0)
    # bytes, so the C layer can hand out pointers into them until its next call
    get_string = _getter("String", lambda s: str(s).encode("utf-8"))

    def _check_settable(self, vrs):
        """Refuse, before the slave sees any value, a variable that no fmi2Set* may set."""
        known = getattr(self.slave, "vars", None) or {}
        for vr in vrs:
            var = known.get(vr)
            causality = getattr(getattr(var, "causality", None), "name", None)
            if causality in _NOT_SETTABLE:
                raise ValueError(f"{var.name} (value reference {vr}) is {_NOT_SETTABLE[causality]} and cannot be "
                                 f"set; only inputs and parameters can")

    def _set(self, fmi_name, method, vrs, values):
        self._require_no_error(fmi_name)
        vrs = self._vrs(vrs)
        self._check_vrs(vrs)
        self._check_settable(vrs)
        method(vrs, list(values))
        return OK

    set_real = _setter("Real", float)
    set_integer = _setter("Integer", int)
    set_boolean = _setter("Boolean", bool)
    set_string = _setter("String", str)

    # -- stepping ---------------------------------------------------------------
    @_guarded("fmi2DoStep", marks_error=True)
    def do_step(self, current_time, step_size, no_set_prior):
        self._require_no_error("fmi2DoStep")
        if self._terminated:
            raise RuntimeError("fmi2DoStep after fmi2Terminate")
        t, h = float(current_time), float(step_size)
        if not (math.isfinite(t) and math.isfinite(h)) or h < 0.0:
            raise ValueError(f"invalid communication point {t!r} / step size {h!r}")
        ok = self.slave.do_step(t, h)
        if not ok:  # pythonfmu: a falsy result (None included) means the step was not done
            self._last_step_status = DISCARD
            self._collect_slave_logs()  # the slave's reason first
            self._log(DISCARD, "logStatusDiscard",
                      f"fmi2DoStep: step from t={t!r} with h={h!r} not completed; "
                      f"last successful time {self._last_successful_time!r}")
            return DISCARD
        self._last_successful_time = t + h
        self._last_step_status = OK
        return OK

    # -- FMU state ----------------------------------------------------------------
    @_guarded("fmi2GetFMUstate")
    def get_fmu_state(self):
        return OK, _State(self.slave._get_fmu_state(), self._last_successful_time)

    @_guarded("fmi2SetFMUstate")
    def set_fmu_state(self, state):
        if not isinstance(state, _State):
            raise TypeError(f"not an FMU state of this FMU: {type(state).__name__}")
        self.slave._set_fmu_state(state.slave_state)
        if state.time is not None:  # None: a deserialized state of a slave that does not store its time
            self._last_successful_time = state.time
        # restoring a consistent state is a way out of the error state, like fmi2Reset
        self._error_after = None
        self._terminated = False
        return OK

    @_guarded("fmi2SerializeFMUstate")
    def serialize_fmu_state(self, state):
        if not isinstance(state, _State):
            raise TypeError(f"not an FMU state of this FMU: {type(state).__name__}")
        data = self.slave._fmu_state_to_bytes(state.slave_state)
        if not isinstance(data, (bytes, bytearray)):
            raise TypeError(f"_fmu_state_to_bytes returned {type(data).__name__}, not bytes")
        return OK, bytes(data)

    @_guarded("fmi2DeSerializeFMUstate")
    def deserialize_fmu_state(self, data):
        slave_state = self.slave._fmu_state_from_bytes(bytes(data))
        # the bytes are the slave's; a slave that stores the time says so through the
        # optional hook _fmu_state_time(state)
        hook = getattr(self.slave, "_fmu_state_time", None)
        when = None if hook is None else hook(slave_state)
        if when is not None and not math.isfinite(float(when)):
            raise ValueError(f"the deserialized state's time {when!r} is not finite")
        return OK, _State(slave_state, None if when is None else float(when))

    # -- status inquiry -------------------------------------------------------------
    @_guarded("fmi2GetStatus")
    def get_status(self, kind):
        if kind == DO_STEP_STATUS:
            return OK, self._last_step_status
        return self._no_status("fmi2GetStatus", kind), 0

    @_guarded("fmi2GetRealStatus")
    def get_real_status(self, kind):
        if kind == LAST_SUCCESSFUL_TIME:
            return OK, float(self._last_successful_time)
        return self._no_status("fmi2GetRealStatus", kind), 0.0

    @_guarded("fmi2GetIntegerStatus")
    def get_integer_status(self, kind):
        return self._no_status("fmi2GetIntegerStatus", kind), 0

    @_guarded("fmi2GetBooleanStatus")
    def get_boolean_status(self, kind):
        if kind == TERMINATED:
            return OK, 0  # the slave never asks the master to end the simulation
        return self._no_status("fmi2GetBooleanStatus", kind), 0

    @_guarded("fmi2GetStringStatus")
    def get_string_status(self, kind):
        return self._no_status("fmi2GetStringStatus", kind), b""

    def _no_status(self, fmi_name, kind):
        # FMI 2.0: a status that is not available for this kind gives fmi2Discard
        self._log(DISCARD, "logStatusDiscard",
                  f"{fmi_name}: status kind {kind} not available (steps are synchronous)")
        return DISCARD

    def free(self):
        try:
            self._collect_slave_logs()
        finally:
            self.slave = None
        return OK


class _State:
    """An FMU state handed to the importer: the slave's state plus the adapter's step time."""

    __slots__ = ("slave_state", "time")

    def __init__(self, slave_state, time):
        self.slave_state = slave_state
        self.time = time
