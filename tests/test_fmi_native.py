"""ShellTire's own FMI 2.0 co-simulation layer (fmu/native/fmi2.c + fmu/fmi2_capi.py).

A tiny pythonfmu slave (tests/fmu_fixtures/spring_slave.py) is built into an
FMU with pythonfmu's builder, our layer is swapped in, and the FMU is driven
by fmpy (in this process), by a C host (tests/c_host/host.c, a subprocess)
and by libcosimpy (OSP libcosim, a subprocess).
"""
from __future__ import annotations

import csv
import ctypes
import io
import json
import math
import os
import shutil
import site
import struct
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
    fmi2LastSuccessfulTime,
)
from fmpy.fmi1 import FMICallException  # noqa: E402

from fmu.native.build import BuildError, compile_library, install_into_fmu, model_identifier  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fmu_fixtures" / "spring_slave.py"
HOST_C = ROOT / "tests" / "c_host" / "host.c"
STATE_MAGIC = b"SPRMASS1"

pytestmark = pytest.mark.skipif(
    not (sys.platform.startswith("linux") and shutil.which("gcc")), reason="needs Linux and gcc"
)

FMI_FUNCTIONS = """fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset
fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize
fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives
fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus
fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus""".split()


# --------------------------------------------------------------------------
# logger: one callbacks struct for the module.  No fmpy logger proxy: it keeps one
# process-wide pointer to the last Python logger registered, which dangles once that
# logger is collected.  The FMU passes its text as the format with '%' doubled.

LOG: list[tuple[str, int, str, str]] = []


def _logger(env, name, status, category, message):
    LOG.append((name.decode(), int(status), category.decode(), message.decode(errors="replace").replace("%%", "%")))


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(_logger)
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)


def logs(name, min_status=0):
    return [r for r in LOG if r[0] == name and r[1] >= min_status]


# --------------------------------------------------------------------------
# fixtures

@pytest.fixture(scope="module")
def fmu_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu")
    # build in a child process, so that neither the slave module nor pythonfmu gets
    # imported here from the source tree: the FMU must bring its own copies
    code = textwrap.dedent(
        f"""
        from pythonfmu.builder import FmuBuilder
        p = FmuBuilder.build_FMU({str(FIXTURE)!r}, dest={str(out)!r},
                                 canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        print(p)
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=out, timeout=120)
    assert proc.returncode == 0, proc.stderr
    path = Path(proc.stdout.strip().splitlines()[-1])
    with zipfile.ZipFile(path) as zf:
        before = {n: zf.read(n) for n in zf.namelist()}
    install_into_fmu(path)
    path.with_suffix(".before.json").write_text(json.dumps({n: len(b) for n, b in before.items()}))
    (out / "win64.dll").write_bytes(before["binaries/win64/SpringMass.dll"])
    (out / "pythonfmu.so").write_bytes(before["binaries/linux64/SpringMass.so"])
    return path


@pytest.fixture(scope="module")
def md(fmu_file):
    return read_model_description(str(fmu_file))


@pytest.fixture(scope="module")
def unzipdir(fmu_file, tmp_path_factory):
    return extract(str(fmu_file), unzipdir=str(tmp_path_factory.mktemp("unzipped")))


@pytest.fixture(scope="module")
def vr(md):
    return {v.name: v.valueReference for v in md.modelVariables}


_counter = [0]


def new_slave(md, unzipdir, name=None, logging_on=False, guid=None):
    _counter[0] += 1
    name = name or f"spring{_counter[0]}"
    s = FMU2Slave(guid=guid or md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate(callbacks=CALLBACKS, loggingOn=logging_on)
    return s


def start(s, vr, start_time=0.0, **params):
    s.setupExperiment(startTime=start_time)
    s.enterInitializationMode()
    if params:
        s.setReal([vr[k] for k in params], list(params.values()))
    s.exitInitializationMode()


def run(s, vr, n, h, t0=0.0, outputs=("x", "v")):
    rows = []
    for i in range(n):
        s.doStep(t0 + i * h, h)
        rows.append(s.getReal([vr[o] for o in outputs]))
    return rows


def closed_form(t, m, k, c, u):
    """Step response of m x'' + c x' + k x = k u from rest (underdamped)."""
    wn = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    wd = wn * math.sqrt(1.0 - zeta**2)
    e = math.exp(-zeta * wn * t)
    x = u * (1.0 - e * (math.cos(wd * t) + zeta * wn / wd * math.sin(wd * t)))
    v = u * e * wn**2 / wd * math.sin(wd * t)
    return x, v


# --------------------------------------------------------------------------
# build

def test_library_exports_fmi2_and_does_not_link_libpython(tmp_path):
    lib = compile_library(tmp_path / "layer.so")
    dyn = subprocess.run(["readelf", "-d", "-W", str(lib)], capture_output=True, text=True, check=True).stdout
    assert "libpython" not in dyn
    syms = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True,
                          check=True).stdout.split()
    exported = {s for s in syms if s.startswith("fmi2")}
    assert exported == set(FMI_FUNCTIONS)
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(lib)], capture_output=True, text=True,
                               check=True).stdout
    assert " Py" not in undefined and "_Py" not in undefined
    dll = ctypes.CDLL(str(lib))
    dll.fmi2GetVersion.restype = dll.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    assert dll.fmi2GetVersion() == b"2.0"
    assert dll.fmi2GetTypesPlatform() == b"default"


def test_the_layer_is_checked_against_the_official_fmi2_headers(tmp_path):
    """fmpy ships the FMI 2.0 standard's headers; the layer is compiled against them, so
    a definition that strays from an official prototype does not build.  Without them,
    fmi2_abi.h's own declarations give the same library."""
    from fmu.native.build import C_SOURCE, HERE, header_flags, official_headers
    folder = official_headers()
    assert folder is not None and (folder / "fmi2Functions.h").is_file()   # fmpy is a dependency here
    flags = header_flags()
    assert "-DSHELLTIRE_OFFICIAL_FMI2_HEADERS" in flags and f"-I{folder}" in flags
    wrong = tmp_path / "wrong.c"
    wrong.write_text('#include "fmi2_abi.h"\nfmi2Status fmi2DoStep(fmi2Component c, double t) { return fmi2OK; }\n')
    out = subprocess.run(["gcc", "-c", "-std=c11", *flags, "-o", str(tmp_path / "w.o"), str(wrong)],
                         capture_output=True, text=True)
    assert out.returncode != 0 and "fmi2DoStep" in out.stderr, out.stderr
    own = tmp_path / "own.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-std=c11", "-Wall", "-Werror", "-fvisibility=hidden", f"-I{HERE}",
                    "-o", str(own), str(C_SOURCE), "-ldl", "-lpthread"], check=True, capture_output=True)
    syms = subprocess.run(["nm", "-D", "--defined-only", str(own)], capture_output=True, text=True,
                          check=True).stdout.split()
    assert {s for s in syms if s.startswith("fmi2")} == set(FMI_FUNCTIONS)


def test_compile_names_missing_compiler(tmp_path):
    with pytest.raises(BuildError, match="no-such-cc"):
        compile_library(tmp_path / "x.so", compiler="no-such-cc")


def test_install_swaps_only_linux64_binary(fmu_file):
    before = json.loads(fmu_file.with_suffix(".before.json").read_text())
    with zipfile.ZipFile(fmu_file) as zf:
        names = set(zf.namelist())
        assert model_identifier(fmu_file) == "SpringMass"
        assert names == set(before) | {"resources/fmi2_capi.py", "resources/guid.txt"}
        assert zf.read("resources/guid.txt").decode() == read_model_description(str(fmu_file)).guid
        ours = zf.read("binaries/linux64/SpringMass.so")
        assert ours != (fmu_file.parent / "pythonfmu.so").read_bytes()
        assert b"fmi2_capi" in ours
        assert zf.read("binaries/win64/SpringMass.dll") == (fmu_file.parent / "win64.dll").read_bytes()
        assert zf.read("resources/fmi2_capi.py") == (ROOT / "fmu" / "fmi2_capi.py").read_bytes()
        assert zf.read("resources/slavemodule.txt") == b"spring_slave"


# --------------------------------------------------------------------------
# fmpy, in this process

PARAMS = dict(m=2.0, k=50.0, c=1.2, u=0.3)


def test_simulation_matches_closed_form(md, unzipdir, vr):
    s = new_slave(md, unzipdir)
    try:
        start(s, vr, **PARAMS)
        h, n = 0.01, 200
        rows = run(s, vr, n, h, outputs=("x", "v", "f"))
        for i in (0, 49, 123, n - 1):
            x_ref, v_ref = closed_form((i + 1) * h, PARAMS["m"], PARAMS["k"], PARAMS["c"], PARAMS["u"])
            assert rows[i][0] == pytest.approx(x_ref, abs=1e-9)
            assert rows[i][1] == pytest.approx(v_ref, abs=1e-8)
            assert rows[i][2] == pytest.approx(PARAMS["k"] * (PARAMS["u"] - rows[i][0]), rel=1e-12)
        # the other value types go through too
        assert s.getInteger([vr["steps"]]) == [n]
        assert s.getBoolean([vr["damped"]]) == [True]
        assert s.getString([vr["label"]]) == [b"spring"]
        s.setString([vr["label"]], ["r\u00e4der"])
        assert s.getString([vr["label"]]) == ["r\u00e4der".encode()]
        s.setBoolean([vr["damped"]], [False])
        assert s.getBoolean([vr["damped"]]) == [False]
        s.terminate()
    finally:
        s.freeInstance()


def test_invalid_input_is_error_not_fatal_and_reset_recovers(md, unzipdir, vr):
    s = new_slave(md, unzipdir)
    try:
        start(s, vr, **PARAMS)
        run(s, vr, 3, 0.01)
        x_before = s.getReal([vr["x"]])
        with pytest.raises(FMICallException) as err:
            s.setReal([vr["u"]], [float("nan")])
        assert err.value.status == 3  # fmi2Error, not fmi2Fatal
        errors = logs(s.instanceName, 3)
        assert any("fmi2SetReal: ValueError" in m and "nan" in m for _, st, _, m in errors if st == 3), errors
        assert all(st == 3 for _, st, _, _ in errors)
        # still answers Get*, with the values it had
        assert s.getReal([vr["x"]]) == x_before
        # but refuses to step until reset
        with pytest.raises(FMICallException) as err:
            s.doStep(0.03, 0.01)
        assert err.value.status == 3
        assert "instance in error state after fmi2SetReal; call fmi2Reset" in logs(s.instanceName, 3)[-1][3]
        s.reset()
        start(s, vr, **PARAMS)
        rows = run(s, vr, 3, 0.01)
        assert rows[-1] == pytest.approx(list(closed_form(0.03, **PARAMS)), abs=1e-9)
        # an unknown value reference is an error naming it
        with pytest.raises(FMICallException) as err:
            s.getReal([999])
        assert err.value.status == 3
        assert "unknown value reference 999" in logs(s.instanceName, 3)[-1][3]
        # a non-positive mass: the slave's own message
        with pytest.raises(FMICallException):
            s.setReal([vr["m"]], [-1.0])
        assert "m must be positive, got -1.0" in logs(s.instanceName, 3)[-1][3]
    finally:
        s.freeInstance()


def test_too_large_step_is_discard_with_last_successful_time(md, unzipdir, vr):
    s = new_slave(md, unzipdir)
    try:
        t0 = 1.5
        start(s, vr, start_time=t0, max_step=0.05, **PARAMS)
        with pytest.raises(FMICallException) as err:
            s.doStep(t0, 0.1)
        assert err.value.status == 2  # fmi2Discard
        assert s.getRealStatus(fmi2LastSuccessfulTime) == t0
        discards = [r for r in logs(s.instanceName) if r[1] == 2]
        assert any("exceeds max_step" in m for *_, m in discards), discards
        # smaller steps go on from there
        s.doStep(t0, 0.05)
        s.doStep(t0 + 0.05, 0.05)
        assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(t0 + 0.1)
        assert s.getInteger([vr["steps"]]) == [2]
    finally:
        s.freeInstance()


def test_info_logging_follows_logging_on_and_categories(md, unzipdir, vr):
    quiet = new_slave(md, unzipdir, logging_on=False)
    loud = new_slave(md, unzipdir, logging_on=True)
    try:
        for s in (quiet, loud):
            start(s, vr, **PARAMS)
            s.doStep(0.0, 0.01)
        assert logs(quiet.instanceName) == []
        assert any(st == 0 and m == "step 1 to t=0.01" for _, st, _, m in logs(loud.instanceName))
        n = len(logs(loud.instanceName))
        loud.setDebugLogging(True, ["logStatusError"])  # info ("logAll") now filtered
        loud.doStep(0.01, 0.01)
        assert len(logs(loud.instanceName)) == n
        loud.setDebugLogging(True, ["logAll"])
        loud.doStep(0.02, 0.01)
        assert logs(loud.instanceName)[-1][3] == "step 3 to t=0.03"
        loud.setDebugLogging(True, [])  # none given: all
        loud.doStep(0.03, 0.01)
        assert logs(loud.instanceName)[-1][3] == "step 4 to t=0.04"
        # unknown category: a warning (fmpy does not raise on warnings)
        loud.setDebugLogging(True, ["noSuchCategory"])
        assert logs(loud.instanceName)[-1][1] == 1 and "noSuchCategory" in logs(loud.instanceName)[-1][3]
    finally:
        quiet.freeInstance()
        loud.freeInstance()


def test_fmu_state_roundtrips(md, unzipdir, vr):
    s = new_slave(md, unzipdir)
    other = new_slave(md, unzipdir)
    try:
        start(s, vr, **PARAMS)
        run(s, vr, 10, 0.01)
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        assert blob.startswith(STATE_MAGIC) and b"pickle" not in blob
        assert len(blob) == struct.calcsize("<8s8dq?")
        reference = run(s, vr, 10, 0.01, t0=0.1)

        s.setFMUstate(state)
        assert run(s, vr, 10, 0.01, t0=0.1) == reference
        assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.2)
        s.setFMUstate(state)
        assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.1)

        # overwrite an existing state object (FMI: *FMUstate != NULL on entry)
        again = s.getFMUstate()
        same = ctypes.c_void_p(again.value)
        s.fmi2GetFMUstate(s.component, ctypes.byref(again))
        # the new state was made while the old one was alive, so it is elsewhere; the old one is gone
        assert again.value and again.value != same.value
        with pytest.raises(FMICallException):
            s.setFMUstate(same)
        s.freeFMUstate(again)
        assert again.value is None

        restored = s.deSerializeFMUstate(blob)
        s.setFMUstate(restored)
        assert run(s, vr, 10, 0.01, t0=0.1) == reference

        # serialized bytes move a state to another instance
        start(other, vr, **PARAMS)
        theirs = other.deSerializeFMUstate(blob)
        other.setFMUstate(theirs)
        assert run(other, vr, 10, 0.01, t0=0.1) == reference
        other.freeFMUstate(theirs)

        # garbage: fmi2Error with the slave's message, the instance lives on
        for bad, text in ((b"\x00" * len(blob), "not a SpringMass state"), (b"junk", "must be"), (b"", "got 0")):
            with pytest.raises(FMICallException) as err:
                s.deSerializeFMUstate(bad)
            assert err.value.status == 3
            assert "fmi2DeSerializeFMUstate: ValueError" in logs(s.instanceName, 3)[-1][3]
            assert text in logs(s.instanceName, 3)[-1][3]
        # a state pointer this instance never handed out
        bogus = fmi2FMUstate(0xDEADBEEF)
        with pytest.raises(FMICallException) as err:
            s.setFMUstate(bogus)
        assert err.value.status == 3
        # a state of another instance is not this instance's
        foreign = other.getFMUstate()
        with pytest.raises(FMICallException):
            s.setFMUstate(foreign)
        other.freeFMUstate(foreign)
        assert s.getReal([vr["x"]]) == reference[-1][:1]
        s.freeFMUstate(restored)
        s.freeFMUstate(state)
    finally:
        s.freeInstance()
        other.freeInstance()


def test_two_instances_are_independent(md, unzipdir, vr):
    a = new_slave(md, unzipdir)
    b = new_slave(md, unzipdir)
    try:
        start(a, vr, **PARAMS)
        start(b, vr, m=1.0, k=10.0, c=0.0, u=-1.0)
        rows_a, rows_b = [], []
        for i in range(50):  # interleaved
            a.doStep(i * 0.01, 0.01)
            b.doStep(i * 0.01, 0.01)
            rows_a.append(a.getReal([vr["x"], vr["v"]]))
            rows_b.append(b.getReal([vr["x"], vr["v"]]))
        assert rows_a[-1] == pytest.approx(list(closed_form(0.5, **PARAMS)), abs=1e-9)
        assert rows_b[-1][0] == pytest.approx(-1.0 + math.cos(math.sqrt(10.0) * 0.5), abs=1e-9)
        # an error in one leaves the other alone
        with pytest.raises(FMICallException):
            a.setReal([vr["u"]], [float("inf")])
        b.doStep(0.5, 0.01)
        assert b.getInteger([vr["steps"]]) == [51]
    finally:
        a.freeInstance()
        b.freeInstance()


def test_wrong_guid_or_type_or_location_fails_cleanly(md, unzipdir, vr):
    name = "wrongguid"
    with pytest.raises(Exception, match="Failed to instantiate"):
        new_slave(md, unzipdir, name=name, guid="{not-the-guid}")
    msg = logs(name, 3)[-1][3]
    assert "GUID mismatch" in msg and "{not-the-guid}" in msg and md.guid in msg

    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="SpringMass", instanceName="me")
    try:
        res = Path(unzipdir, "resources").as_uri().encode()
        assert s.fmi2Instantiate(b"me", 0, md.guid.encode(), res, ctypes.byref(CALLBACKS), 0, 0) is None
        assert "co-simulation only" in logs("me", 3)[-1][3]
        assert s.fmi2Instantiate(b"loc", 1, md.guid.encode(), b"http://example.invalid/res",
                                 ctypes.byref(CALLBACKS), 0, 0) is None
        assert "fmuResourceLocation" in logs("loc", 3)[-1][3]
        # a plain path and a percent-escaped URI are both accepted
        for i, loc in enumerate((str(Path(unzipdir, "resources")).encode(), res.replace(b"/resources", b"/%72esources"))):
            c = s.fmi2Instantiate(f"ok{i}".encode(), 1, md.guid.encode(), loc, ctypes.byref(CALLBACKS), 0, 0)
            assert c, logs(f"ok{i}")
            s.fmi2FreeInstance(c)
    finally:
        s.freeLibrary()


def test_fmpy_simulate_fmu_without_extracted_model_description(fmu_file, md, vr, tmp_path):
    # simulate_fmu extracts only resources/ and binaries/: the GUID check uses resources/guid.txt
    result = fmpy.simulate_fmu(str(fmu_file), fmi_type="CoSimulation", start_values=PARAMS, output=["x", "v"],
                               step_size=0.01, stop_time=0.5)
    assert result["time"][-1] == pytest.approx(0.5)
    x_ref, v_ref = closed_form(0.5, **PARAMS)
    assert result["x"][-1] == pytest.approx(x_ref, abs=1e-9)
    assert result["v"][-1] == pytest.approx(v_ref, abs=1e-8)
    # and a wrong GUID is still refused there
    partial = extract(str(fmu_file), unzipdir=str(tmp_path / "partial"),
                      include=lambda n: n.startswith(("resources", "binaries/")))
    assert not Path(partial, "modelDescription.xml").exists()
    with pytest.raises(Exception, match="Failed to instantiate"):
        new_slave(md, partial, name="partialguid", guid="{other}")
    msg = logs("partialguid", 3)[-1][3]
    assert "GUID mismatch" in msg and md.guid in msg
    s = new_slave(md, partial)
    s.freeInstance()


def test_null_pointers_and_unsupported_functions_give_error(md, unzipdir, vr):
    s = new_slave(md, unzipdir)
    try:
        start(s, vr, **PARAMS)
        dll, c = s.dll, s.component
        assert dll.fmi2GetReal(c, None, 2, None) == 3
        assert dll.fmi2SetReal(c, None, 1, None) == 3
        assert dll.fmi2GetString(c, (ctypes.c_uint * 1)(vr["label"]), 1, None) == 3
        assert dll.fmi2SetString(c, (ctypes.c_uint * 1)(vr["label"]), 1, (ctypes.c_char_p * 1)(None)) == 3
        assert dll.fmi2GetFMUstate(c, None) == 3
        assert dll.fmi2SetFMUstate(c, None) == 3
        assert dll.fmi2SerializedFMUstateSize(c, None, None) == 3
        assert dll.fmi2DeSerializeFMUstate(c, None, 4, None) == 3
        assert dll.fmi2GetRealStatus(c, fmi2LastSuccessfulTime, None) == 3
        assert dll.fmi2SetDebugLogging(c, 1, 2, None) == 3
        assert dll.fmi2GetReal(c, None, 0, None) == 0  # nothing asked, nothing read
        # a Python exception raised in the C layer itself (invalid UTF-8): fmi2Error with its text
        label = (ctypes.c_uint * 1)(vr["label"])
        assert dll.fmi2SetString(c, label, 1, (ctypes.c_char_p * 1)(b"\xff\xfe")) == 3
        assert "fmi2SetString: UnicodeDecodeError" in logs(s.instanceName, 3)[-1][3]
        # strings handed out point into the instance's own buffer: readable after the call
        out = (ctypes.c_char_p * 2)()
        assert dll.fmi2GetString(c, (ctypes.c_uint * 2)(vr["label"], vr["label"]), 2, out) == 0
        assert list(out) == [b"spring", b"spring"]
        for fn in ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
                   "fmi2GetRealOutputDerivatives", "fmi2CancelStep"):
            args = (c,) if fn == "fmi2CancelStep" else (c, None, 0, None, None) if "Input" in fn or "Output" in fn \
                else (c, None, 0, None, 0, None, None)
            assert getattr(dll, fn)(*args) == 3
            assert f"{fn}: not supported" in logs(s.instanceName, 3)[-1][3]
        # status kinds that do not apply: discard; LastSuccessfulTime: OK
        value = ctypes.c_int(-1)
        assert dll.fmi2GetIntegerStatus(c, 0, ctypes.byref(value)) == 2
        assert s.getBooleanStatus(3) is False  # fmi2Terminated
        # still fine after all that
        s.doStep(0.0, 0.01)
        assert s.getInteger([vr["steps"]]) == [1]
        assert dll.fmi2GetReal(None, None, 0, None) == 3  # a NULL instance
    finally:
        s.freeInstance()


# --------------------------------------------------------------------------
# other hosts (subprocesses)

def _site_packages() -> list[str]:
    paths = list(site.getsitepackages()) if hasattr(site, "getsitepackages") else []
    purelib = sysconfig.get_paths()["purelib"]
    if purelib not in paths:
        paths.append(purelib)
    return paths


def _libpython() -> Path:
    return Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


def _fmpy_reference(md, unzipdir, vr, n, h, params, outputs):
    s = new_slave(md, unzipdir)
    try:
        start(s, vr, **params)
        return run(s, vr, n, h, outputs=outputs)
    finally:
        s.freeInstance()


@pytest.mark.parametrize("preload", [True, False], ids=["LD_PRELOAD", "recorded-libpython"])
def test_c_host_matches_fmpy(md, unzipdir, vr, c_host, preload):
    lib = _libpython()
    if preload and not lib.is_file():
        pytest.skip("this Python has no shared libpython")
    n, h = 40, 0.01
    params = dict(m=2.0, k=50.0, c=1.2, u=0.3)
    outputs = ("x", "v", "f")
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "SHELLTIRE_LIBPYTHON")}
    env["PYTHONPATH"] = os.pathsep.join(_site_packages() + [str(ROOT)])
    if preload:
        env["LD_PRELOAD"] = str(lib)
    sets = ",".join(f"{vr[k]}={v!r}" for k, v in params.items())
    cmd = [str(c_host), str(Path(unzipdir, "binaries", "linux64", "SpringMass.so")),
           Path(unzipdir, "resources").as_uri(), md.guid, str(n), repr(h), sets,
           ",".join(str(vr[o]) for o in outputs), "2"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.reader(io.StringIO(proc.stdout)))
    assert rows[0][0] == "time" and len(rows) == n + 1
    got = [[float(x) for x in r] for r in rows[1:]]
    ref1 = _fmpy_reference(md, unzipdir, vr, n, h, params, outputs)
    # instance 1 got every input scaled by 2 (m, k, c doubled: same dynamics; u doubled: linear)
    ref2 = _fmpy_reference(md, unzipdir, vr, n, h, {k: 2 * v for k, v in params.items()}, outputs)
    for i in range(n):
        assert got[i][0] == pytest.approx((i + 1) * h, abs=1e-12)
        assert got[i][1:4] == ref1[i]  # the same code: bit-identical
        assert got[i][4:7] == ref2[i]
    assert got[-1][4] == pytest.approx(2 * got[-1][1], rel=1e-12)


def test_c_host_wrong_guid_exits_cleanly(md, unzipdir, vr, c_host):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(_site_packages()))
    proc = subprocess.run([str(c_host), str(Path(unzipdir, "binaries", "linux64", "SpringMass.so")),
                           str(Path(unzipdir, "resources")), "bad-guid", "2", "0.01", "-", "5"],
                          capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 2
    assert "GUID mismatch" in proc.stderr and "bad-guid" in proc.stderr


LIBCOSIM_SCRIPT = r"""
import json, sys
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
fmu, n, h, sets, outs = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), json.loads(sys.argv[4]), json.loads(sys.argv[5])
log_output_level(CosimLogLevel.WARNING)
ex = CosimExecution.from_step_size(step_size=round(h * 1e9))
slaves = [CosimLocalSlave(fmu_path=fmu, instance_name=f"spring{i}") for i in range(2)]
idx = [ex.add_local_slave(s) for s in slaves]
ts = CosimObserver.create_time_series()
ex.add_observer(ts)
for k, i in enumerate(idx):
    for vr, val in sets.items():
        assert ex.real_initial_value(i, int(vr), val * (k + 1))
    for vr in outs:
        ts.start_time_series(i, vr, CosimVariableType.REAL)
assert ex.simulate_until(round(n * h * 1e9))
result = {}
for i in idx:
    result[i] = [list(ts.time_series_real_samples(i, vr, 1, n)[2]) for vr in outs]
# terminate and free the FMUs while the interpreter is alive
del ex, idx, ts
del slaves
import gc; gc.collect()
print("RESULT " + json.dumps(result))
"""


def test_libcosimpy_matches_fmpy(fmu_file, md, unzipdir, vr):
    pytest.importorskip("libcosimpy")
    n, h = 30, 0.01
    params = dict(m=2.0, k=50.0, c=1.2, u=0.3)
    outputs = ("x", "v")
    sets = json.dumps({str(vr[k]): v for k, v in params.items()})
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_SCRIPT, str(fmu_file), str(n), repr(h), sets,
                           json.dumps([vr[o] for o in outputs])], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert "error" not in proc.stderr.lower(), proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, proc.stdout + proc.stderr
    assert "error" not in proc.stdout.lower(), proc.stdout
    result = json.loads(lines[-1][len("RESULT "):])
    for k, key in enumerate(sorted(result)):
        scaled = {p: v * (k + 1) for p, v in params.items()}
        ref = _fmpy_reference(md, unzipdir, vr, n, h, scaled, outputs)
        series = result[key]
        for j, _ in enumerate(outputs):
            assert len(series[j]) == n
            # libcosim's step size comes from integer nanoseconds: equal to round-off
            assert series[j] == pytest.approx([row[j] for row in ref], rel=1e-12, abs=1e-15)


def test_c_host_without_any_libpython_gets_fatal_not_crash(md, unzipdir, c_host, tmp_path):
    from fmu.native.build import compiler_command

    cmd = [a if not a.startswith("-DSHELLTIRE_LIBPYTHON=") else '-DSHELLTIRE_LIBPYTHON=""'
           for a in compiler_command(tmp_path / "nolib.so")]
    subprocess.run(cmd, check=True, capture_output=True)
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "SHELLTIRE_LIBPYTHON")}
    env["PYTHONPATH"] = os.pathsep.join(_site_packages())
    args = [str(c_host), str(tmp_path / "nolib.so"), str(Path(unzipdir, "resources")), md.guid, "2", "0.01",
            "-", "5"]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 2, proc.stderr  # fmi2Instantiate returned NULL; no signal
    assert "[host0|4|logStatusFatal]" in proc.stderr and "no Python interpreter" in proc.stderr
    # $SHELLTIRE_LIBPYTHON names one
    lib = _libpython()
    if lib.is_file():
        env["SHELLTIRE_LIBPYTHON"] = str(lib)
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert len(proc.stdout.splitlines()) == 3
