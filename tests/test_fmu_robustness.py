"""The ShellTire FMU under hostile or careless masters (issue 13, points 5-7): several
fmpy runs in one process, serialized states that were damaged or forged, states of
another set-up, refused fmi2SetReal calls, the last successful time of a restored
state, and a road profile with a NaN in it.

Every FMU here uses the small mesh (32 x 8) and at most a few 1 ms steps."""
import hashlib
import importlib.util
import json
import struct
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
from fmpy import simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime  # noqa: E402

import tire_core.data  # noqa: E402
from tire_core.errors import ModelError  # noqa: E402
from tire_core.experiments import inflate, lowest_point  # noqa: E402
from tire_core.tire import build_tire  # noqa: E402

MESH = {"mesh.n_around": 32, "mesh.n_across": 8}
H = 1e-3

# the FMU logger, its records and the instance wrapper are tests/test_fmu.py's
from test_fmu import CALLBACKS, LOG, Tire  # noqa: E402


def logged(text, status=3):
    return any(s == status and text in m for s, m in LOG)


@pytest.fixture(scope="module")
def z_rim():
    """A rim height 15 mm below first contact on flat ground at z = 0 [m]."""
    tire = build_tire(n_around=MESH["mesh.n_around"], n_across=MESH["mesh.n_across"])
    return -float(lowest_point(tire, inflate(tire, 2.5e5).state)[2]) - 0.015


class Slave(Tire):
    """tests/test_fmu.py's Tire, stepping at 1 ms with the rim centre at x = speed t at
    each step's start (no spin), and giving its serialized state."""

    def step(self, n=1):
        """``n`` steps of ``H``."""
        for _ in range(n):
            self.set(**{"rim.pos.x": self.speed * self.t})
            self.s.doStep(self.t, H)
            self.t += H
        return self

    def blob(self):
        st = self.s.getFMUstate()
        data = bytes(self.s.serializeFMUstate(st))
        self.s.freeFMUstate(st)
        return data

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


@pytest.fixture(scope="module")
def taken(md, unzipdir, vr, z_rim):
    """A serialized state taken at t = 2 ms of a tire rolling at 1 m/s, and the outputs
    of the 2 steps that followed it."""
    a = Slave(md, unzipdir, vr, name="taken").init(**{"rim.pos.z": z_rim, "rim.lin_vel.x": 1.0})
    a.step(2)
    blob = a.blob()
    ref = []
    for _ in range(2):
        a.step()
        ref.append(a.get("rim.force.x", "rim.force.z"))
    a.close()
    return blob, np.array(ref)


# -- the serialized format, as far as these tests forge it --------------------------------------
# one framing: magic, u32 header length, JSON header (with the list of arrays), the raw
# little-endian float64 arrays, and a sha256 over everything before it
_MAGIC = b"SHELLTIRE-STATE\x00"


def _split(blob):
    assert blob.startswith(_MAGIC), blob[:20]
    (hl,) = struct.unpack_from("<I", blob, len(_MAGIC))
    start = len(_MAGIC) + 4
    return json.loads(blob[start:start + hl]), start + hl


def _join(header, body):
    hb = json.dumps(header).encode()
    data = _MAGIC + struct.pack("<I", len(hb)) + hb + body
    return data + hashlib.sha256(data).digest()


def forge_array(blob, name, index, value):
    """``blob`` with element ``index`` of array ``name`` set to ``value``, and a valid checksum."""
    header, pos = _split(blob)
    body = bytearray(blob[pos:-32])
    off = 0
    for k, shape in header["arrays"]:
        if k == name:
            flat = int(np.ravel_multi_index(index, shape))
            struct.pack_into("<d", body, off + 8 * flat, value)
            return _join(header, bytes(body))
        off += 8 * int(np.prod(shape))
    raise KeyError(name)


def forge_header(blob, change):
    header, pos = _split(blob)
    change(header)
    return _join(header, blob[pos:-32])


def array_offset(blob, name):
    header, pos = _split(blob)
    for k, shape in header["arrays"]:
        if k == name:
            return pos
        pos += 8 * int(np.prod(shape))
    raise KeyError(name)


# -- point 5: fmpy.simulate_fmu twice in one process --------------------------------------------
def _sim(fmu_file, z, pressure):
    return simulate_fmu(str(fmu_file), stop_time=2 * H, output_interval=H, output=["rim.force.z"],
                        start_values=dict(MESH, **{"rim.pos.z": z, "inflation_pressure": pressure}))["rim.force.z"]


def test_simulate_fmu_twice_in_one_process_gives_each_run_its_own_answer(fmu_file, z_rim, tmp_path, monkeypatch):
    """fmpy deletes its extraction after each run, but the FMU's Python modules stay
    imported from the first one.  Here the imported tire_core's data folder is made to
    point into a folder that is gone, as it is after fmpy's first run; the later runs
    must read the tire from their own extraction and give their own answers."""
    first = _sim(fmu_file, z_rim, 2.5e5)
    gone = tmp_path / "gone" / "resources" / "tire_core" / "data" / "__init__.py"
    monkeypatch.setattr(tire_core.data, "__spec__",
                        importlib.util.spec_from_file_location("tire_core.data", gone))
    softer = _sim(fmu_file, z_rim, 2.0e5)
    again = _sim(fmu_file, z_rim, 2.5e5)
    assert np.array_equal(again, first)
    assert first[-1] > 1e3
    assert softer[-1] < first[-1] - 100.0          # softer at 2.0 bar at the same rim height


def test_a_second_build_in_the_same_process_is_refused_saying_why(fmu_file, md, vr, tmp_path):
    """An FMU whose bundled tire_core differs from the one this process has imported
    cannot run its own code here: fmi2Instantiate refuses it and names the file."""
    from fmu.build import build_manifest
    other = tmp_path / "Other.fmu"
    with zipfile.ZipFile(fmu_file) as src, zipfile.ZipFile(other, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info.filename)
            if info.filename == "resources/tire_core/road.py":
                data += b"\n# another build\n"
            dst.writestr(info, data)
    unz = tmp_path / "other"
    fmpy.extract(str(other), str(unz))
    (unz / "resources" / "build_manifest.json").write_text(json.dumps(build_manifest(unz / "resources")))
    LOG.clear()
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unz), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="other")
    with pytest.raises(Exception):
        s.instantiate(callbacks=CALLBACKS, loggingOn=False)
    assert logged("tire_core/road.py"), LOG
    assert logged("another build of ShellTire"), LOG


# -- point 6: integrity of serialized states ------------------------------------------------------
def test_a_flipped_byte_anywhere_in_a_state_is_refused_with_the_checksum_named(md, unzipdir, vr, taken):
    blob, _ = taken
    b = Slave(md, unzipdir, vr, name="b")
    for pos in (array_offset(blob, "X") + 8 * 100 + 3, len(blob) // 2, array_offset(blob, "R") + 9, 30):
        bad = bytearray(blob)
        bad[pos] ^= 0x10
        LOG.clear()
        with pytest.raises(FMICallException) as e:
            b.s.deSerializeFMUstate(bytes(bad))
        assert e.value.status == 3
        assert logged("checksum"), (pos, LOG)
    b.s.freeInstance()


def refused(md, unzipdir, vr, bad, *messages):
    """A fresh instance refuses the state ``bad`` with fmi2Error when it is deserialized,
    or at the latest when it is set, and logs each of ``messages``."""
    b = Slave(md, unzipdir, vr, name="b")
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        st = b.s.deSerializeFMUstate(bad)
        b.s.setFMUstate(st)
    assert e.value.status == 3
    assert all(logged(m) for m in messages), (messages, LOG)
    b.s.freeInstance()


@pytest.mark.parametrize("name, index", [("X", (5, 2)), ("D", (17, 0)), ("V", (3, 1)), ("W", (40, 2)),
                                         ("T", (8, 1, 0)), ("R", (2,))])
def test_nan_in_a_state_array_is_refused_naming_array_and_index(md, unzipdir, vr, taken, name, index):
    """A NaN with a valid checksum (a forged or buggy blob) is refused when the state is
    deserialized, or at the latest when it is set, and never reaches fmi2DoStep."""
    refused(md, unzipdir, vr, forge_array(taken[0], name, index, float("nan")),
            f"{name}[{', '.join(map(str, index))}] = nan")


def test_a_state_whose_directors_are_not_unit_is_refused(md, unzipdir, vr, taken):
    refused(md, unzipdir, vr, forge_array(taken[0], "D", (7, 2), 3.0), "D[7]", "unit")


@pytest.mark.parametrize("name, value, message", [
    ("rim.pos.x", float("nan"), "rim.pos.x = nan"),
    ("rim.ang_vel.y", float("inf"), "rim.ang_vel.y = inf"),
])
def test_a_non_finite_input_stored_in_a_state_is_refused(md, unzipdir, vr, taken, name, value, message):
    def change(header):
        header["inputs"][name] = value
    refused(md, unzipdir, vr, forge_header(taken[0], change), message)


@pytest.mark.parametrize("params, message", [
    ({"mesh.n_around": 24}, "mesh.n_around 32 in the state, 24 here"),
    ({"inflation_pressure": 2.0e5}, "inflation_pressure 250000 in the state, 200000 here"),
])
def test_a_state_of_another_set_up_is_refused_saying_what_differs(md, unzipdir, vr, taken, z_rim, params, message):
    blob, _ = taken
    b = Slave(md, unzipdir, vr, name="b", **params).init(**{"rim.pos.z": z_rim})
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        st = b.s.deSerializeFMUstate(blob)
        b.s.setFMUstate(st)
    assert e.value.status == 3
    assert logged(message), LOG
    b.close()


def test_a_restored_state_continues_bit_identically_and_knows_its_time(md, unzipdir, vr, taken, z_rim):
    """The state taken at 2 ms, set into an instance that has run on to 5 ms: the last
    successful time is 2 ms again, and the next steps repeat those of the original."""
    blob, ref = taken
    b = Slave(md, unzipdir, vr, name="b").init(**{"rim.pos.z": z_rim, "rim.lin_vel.x": 1.0})
    b.step(5)
    assert b.s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(5 * H)
    st = b.s.deSerializeFMUstate(blob)
    b.s.setFMUstate(st)
    b.s.freeFMUstate(st)
    assert b.s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(2 * H, abs=1e-15)
    b.t = 2 * H
    got = []
    for _ in range(2):
        b.step()
        got.append(b.get("rim.force.x", "rim.force.z"))
    b.close()
    assert np.array_equal(np.array(got), ref)


def test_the_state_format_checks_each_array(tmp_path):
    """state_io on its own: round trip, checksum, non-finite entries and shapes."""
    from tire_core.dynamics import DynamicState
    from tire_core.rim import RimMotion
    from tire_core.state_io import ForceElementState, state_from_bytes, state_to_bytes
    tire = build_tire(n_around=16, n_across=6)
    dyn = DynamicState.at_rest(tire.model, t=0.25)
    dyn.H = np.zeros((6, 3))
    s = ForceElementState(dyn, RimMotion(tire).get_state(), {"force": np.array([1.0, 2.0, 3.0])}, "abc")
    blob = state_to_bytes(s)
    back = state_from_bytes(blob, tire.model.n_nodes)
    assert back.dynamic.t == 0.25 and back.fingerprint == "abc"
    assert np.array_equal(back.dynamic.X, dyn.X) and np.array_equal(back.rim, s.rim)
    with pytest.raises(ModelError, match="checksum"):
        state_from_bytes(blob[:-1] + bytes([blob[-1] ^ 1]))
    with pytest.raises(ModelError, match=r"H\[4, 1\] = inf"):
        state_from_bytes(forge_array(blob, "H", (4, 1), float("inf")))
    with pytest.raises(ModelError, match="time"):
        state_from_bytes(forge_header(blob, lambda h: h.update(t=float("nan"))))
    with pytest.raises(ModelError, match="force"):
        state_from_bytes(forge_header(blob, lambda h: h["outputs"].update(force=[1.0, float("nan"), 3.0])))
    with pytest.raises(ModelError, match=f"R .*{RimMotion.STATE_SIZE}"):
        s2 = ForceElementState(dyn, np.zeros(RimMotion.STATE_SIZE + 1), {}, "abc")
        state_from_bytes(state_to_bytes(s2))


# -- point 7: smaller defects ----------------------------------------------------------------------
def test_set_real_on_an_output_names_the_variable(md, unzipdir, vr):
    b = Slave(md, unzipdir, vr, name="b")
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        b.s.setReal([vr["rim.force.z"]], [1.0])
    assert e.value.status == 3
    assert logged("rim.force.z"), LOG
    assert logged("is an output"), LOG
    b.s.freeInstance()


def test_a_refused_set_real_changes_nothing(md, unzipdir, vr):
    b = Slave(md, unzipdir, vr, name="b")
    before = b.get("rim.pos.x", "rim.pos.z")
    LOG.clear()
    with pytest.raises(FMICallException):
        b.s.setReal([vr["rim.pos.x"], vr["rim.pos.z"]], [0.123, float("nan")])
    assert logged("rim.pos.z = nan"), LOG
    assert np.array_equal(b.get("rim.pos.x", "rim.pos.z"), before)
    b.s.freeInstance()


def test_a_road_profile_with_a_nan_height_names_file_row_and_value(md, unzipdir, vr, z_rim, tmp_path):
    x = np.linspace(-1.0, 1.0, 50)
    h = 0.001 * np.sin(x)
    h[7] = np.nan
    path = tmp_path / "profile.csv"
    np.savetxt(path, np.column_stack([x, h]), delimiter=",", header="x [m], h [m]")
    b = Slave(md, unzipdir, vr, name="b", **{"road.type": "profile", "road.file": str(path)})
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        b.init(**{"rim.pos.z": z_rim})
    assert e.value.status == 3
    assert logged(str(path)), LOG
    assert logged("row 8"), LOG          # the 8th data row (0-based 7), line 9 of the file
    assert logged("line 9"), LOG
    assert logged("nan"), LOG
    b.s.freeInstance()


def test_grid_heights_with_a_nan_name_the_sample():
    from tire_core.road import Grid
    h = np.zeros((20, 5))
    h[11, 3] = np.nan
    with pytest.raises(ModelError, match=r"heights\[11, 3\] = nan"):
        Grid(0.0, 0.0, 0.1, 0.1, h)
