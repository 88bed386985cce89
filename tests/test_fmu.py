"""The ShellTire FMU (issue 5): build and validation, fmpy's simulate_fmu and an own
FMU2Slave loop, the static force against the standalone solver, FMU state, failures and
several instances."""

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
from fmpy import simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,  # noqa: E402
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.validation import validate_fmu  # noqa: E402

from tire_core.experiments import inflate, lowest_point, press  # noqa: E402
from tire_core.force_element import TireForceElement  # noqa: E402
from tire_core.settings import COSIM_SETTINGS  # noqa: E402
from tire_core.tire import build_tire  # noqa: E402

MESH = {"mesh.n_around": 32, "mesh.n_across": 8, "tire.definition": "paper"}
DEFLECTION = 0.02
SPEED = 2.0

LOG = []


def _logger(env, name, status, category, message):
    # the FMU passes the text as the format with '%' doubled (no variadic arguments)
    LOG.append((int(status), message.decode(errors="replace").replace("%%", "%")))


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(_logger)
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)


@pytest.fixture(scope="module")
def tire():
    return build_tire("paper", n_around=MESH["mesh.n_around"], n_across=MESH["mesh.n_across"])


@pytest.fixture(scope="module")
def first_contact(tire):
    """Rim height at which the inflated tire first touches flat ground at z = 0 [m]."""
    return -float(lowest_point(tire, inflate(tire, 2.5e5).state)[2])


class Tire:
    """A ShellTire instance on fmpy's FMU2Slave, with names instead of value references."""

    def __init__(self, md, unzipdir, vr, name="tire", **params):
        self.vr = vr
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=CALLBACKS, loggingOn=False)
        self.s.setupExperiment(startTime=0.0)
        self.t = 0.0
        for k, v in dict(MESH, **params).items():
            if isinstance(v, str):
                self.s.setString([vr[k]], [v])
            elif isinstance(v, int):
                self.s.setInteger([vr[k]], [v])
            else:
                self.s.setReal([vr[k]], [float(v)])

    def set(self, **inputs):
        """Inputs by name, dotted or with ``__`` for the dots (``rim__pos__z``)."""
        names = [k.replace("__", ".") for k in inputs]
        self.s.setReal([self.vr[n] for n in names], [float(v) for v in inputs.values()])

    def init(self, **inputs):
        self.s.enterInitializationMode()
        self.set(**inputs)
        # the rim then moves at constant speed and spin: its pose at each step's start
        dotted = {k.replace("__", "."): v for k, v in inputs.items()}
        self.speed = dotted.get("rim.lin_vel.x", 0.0)
        self.omega = dotted.get("rim.ang_vel.y", 0.0)
        self.s.exitInitializationMode()
        return self

    def get(self, *names):
        return np.array(self.s.getReal([self.vr[n] for n in names]))

    def step(self, h):
        a = 0.5 * self.omega * self.t
        self.set(rim__pos__x=self.speed * self.t, rim__rot__e0=np.cos(a), rim__rot__e2=np.sin(a))
        self.s.doStep(self.t, h)
        self.t += h

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def rolling_inputs(z, R0, t=0.0):
    omega = SPEED / (R0 - DEFLECTION / 3)
    return {"rim__pos__x": SPEED * t, "rim__pos__z": z, "rim__lin_vel__x": SPEED, "rim__ang_vel__y": omega}


def test_the_fmu_validates_and_names_its_variables_with_units(fmu_file, md):
    assert validate_fmu(str(fmu_file)) == []
    assert md.modelName == "ShellTire" and md.fmiVersion == "2.0"
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    by = {v.name: v for v in md.modelVariables}
    for c in "xyz":
        assert by[f"rim.pos.{c}"].causality == "input" and by[f"rim.force.{c}"].causality == "output"
        assert by[f"rim.lin_vel.{c}"].causality == "input" and by[f"rim.moment.{c}"].causality == "output"
    for e in ("e0", "e1", "e2", "e3"):
        assert by[f"rim.rot.{e}"].causality == "input"
    assert by["rim.rot.e0"].start == "1.0" or float(by["rim.rot.e0"].start) == 1.0
    for name in ("inflation_pressure", "friction", "damping", "solver.dt", "mesh.n_around", "road.type"):
        assert by[name].causality == "parameter"
    # every variable states its unit in its description, e.g. "[N]"
    for v in md.modelVariables:
        assert v.description and v.description.rstrip().endswith("]"), v.name
    # the outputs are initial unknowns (calculated at initialization)
    assert {u.variable.name for u in md.initialUnknowns} == {u.variable.name for u in md.outputs}


def test_static_force_matches_the_standalone_solver(md, unzipdir, vr, tire, first_contact):
    """At a rim height 20 mm below first contact, Fz of the FMU is within 0.5 % of the
    standalone press-down (tire_core.experiments.press) to the same deflection, with the
    FMU's contact points (COSIM_SETTINGS)."""
    ref = press(tire, 2.5e5, "flat", DEFLECTION, steps=4, contact_points=COSIM_SETTINGS.contact.points_per_edge)
    t = Tire(md, unzipdir, vr, gravity=0.0).init(rim__pos__z=first_contact - DEFLECTION)
    Fz0 = t.get("rim.force.z")[0]
    for _ in range(3):
        t.step(1e-3)
    Fz = t.get("rim.force.z")[0]
    t.close()
    assert Fz0 == pytest.approx(ref.force[-1, 2], rel=5e-3)
    assert Fz == pytest.approx(ref.force[-1, 2], rel=5e-3)


def test_simulate_fmu_with_input_signals_equals_the_direct_solver(fmu_file, tire, first_contact):
    """fmpy's simulate_fmu with the rim rolling at 2 m/s as input signals gives the same
    rim force as the force element called directly with the same inputs."""
    z = first_contact - DEFLECTION
    h, n = 1e-3, 4
    omega = rolling_inputs(z, first_contact)["rim__ang_vel__y"]
    # rows at the communication points, where fmpy's interpolation gives the values exactly
    tk = h * np.arange(n + 2)
    signals = np.array([(t, SPEED * t, np.cos(0.5 * omega * t), np.sin(0.5 * omega * t), SPEED, omega) for t in tk],
                       dtype=[("time", float), ("rim.pos.x", float), ("rim.rot.e0", float), ("rim.rot.e2", float),
                              ("rim.lin_vel.x", float), ("rim.ang_vel.y", float)])
    res = simulate_fmu(str(fmu_file), fmi_type="CoSimulation", stop_time=n * h, output_interval=h,
                       start_values=dict(MESH, **{"rim.pos.z": z}), input=signals,
                       output=["rim.force.x", "rim.force.z", "rim.moment.y", "solver.iterations"])
    fe = TireForceElement(tire, COSIM_SETTINGS)          # the FMU's defaults
    from tire_core.rotation import quat_from_rotvec
    fe.initialize([0.0, 0.0, z], [1, 0, 0, 0], [SPEED, 0, 0], [0, omega, 0])
    direct = [fe.outputs["force"].copy()]
    for k in range(n):
        t = k * h
        fe.advance(h, [SPEED * t, 0.0, z], quat_from_rotvec([0.0, omega * t, 0.0]), [SPEED, 0, 0], [0, omega, 0])
        direct.append(fe.outputs["force"].copy())
    direct = np.array(direct)
    assert res["time"][-1] == pytest.approx(n * h)
    assert np.allclose(res["rim.force.z"], direct[:, 2], rtol=1e-9, atol=1e-6)
    assert np.allclose(res["rim.force.x"], direct[:, 0], rtol=1e-9, atol=1e-6)
    assert res["rim.force.z"][-1] > 1e3
    assert np.all(res["solver.iterations"][1:] > 0)


def test_get_and_set_state_then_step_gives_identical_outputs(md, unzipdir, vr, first_contact):
    names = ("rim.force.x", "rim.force.z", "rim.moment.y", "energy.total")
    t = Tire(md, unzipdir, vr).init(**rolling_inputs(first_contact - DEFLECTION, first_contact))
    t.step(1e-3)
    st = t.s.getFMUstate()
    t0 = t.t
    t.step(1e-3)
    a = t.get(*names)
    t.s.setFMUstate(st)
    t.t = t0
    t.step(1e-3)
    b = t.get(*names)
    t.s.freeFMUstate(st)
    t.close()
    assert np.array_equal(a, b)


def test_serialized_state_continues_like_an_uninterrupted_run(md, unzipdir, vr, first_contact):
    names = ("rim.force.x", "rim.force.z", "rim.moment.y", "tire.deflection")
    inputs = rolling_inputs(first_contact - DEFLECTION, first_contact)
    a = Tire(md, unzipdir, vr, name="a").init(**inputs)
    a.step(1e-3)
    st = a.s.getFMUstate()
    blob = a.s.serializeFMUstate(st)
    a.s.freeFMUstate(st)
    ref = []
    for k in range(2):
        a.step(1e-3)
        ref.append(a.get(*names))
    a.close()
    b = Tire(md, unzipdir, vr, name="b").init(**inputs)
    st = b.s.deSerializeFMUstate(bytes(blob))
    b.s.setFMUstate(st)
    b.s.freeFMUstate(st)
    b.t = 1e-3
    got = []
    for k in range(2):
        b.step(1e-3)
        got.append(b.get(*names))
    # a forged blob (a pickle that would run code) and a truncated one are refused
    for bad in (b"\x80\x04\x95cos\nsystem\n(S'echo hacked'\ntR.", bytes(blob)[: len(blob) // 3]):
        with pytest.raises(FMICallException) as e:
            b.s.deSerializeFMUstate(bad)
        assert e.value.status == 3
    b.close()
    assert np.array_equal(np.array(ref), np.array(got))


def test_a_state_from_another_model_is_refused(md, unzipdir, vr, first_contact):
    a = Tire(md, unzipdir, vr, name="a").init(rim__pos__z=first_contact - 0.01)
    blob = a.s.serializeFMUstate(a.s.getFMUstate())
    a.close()
    b = Tire(md, unzipdir, vr, name="b", **{"mesh.n_around": 24}).init(rim__pos__z=first_contact - 0.01)
    st = b.s.deSerializeFMUstate(bytes(blob))
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        b.s.setFMUstate(st)
    assert e.value.status == 3
    assert any("another model" in m for _, m in LOG), LOG
    b.close()


def test_a_step_that_does_not_converge_is_discarded_and_rolled_back(md, unzipdir, vr, first_contact):
    """One Newton iteration and no halving cannot follow a rim starting to move into the
    road at 0.5 m/s (a plausible 500 m/s^2 over the 1 ms step) to a tolerance of 1e-8:
    fmi2Discard, the reason logged, and the outputs those of the start of the step; the
    master may then retry (here with the rim at rest), which succeeds."""
    z = first_contact - 0.01
    t = Tire(md, unzipdir, vr, **{"solver.max_iterations": 1, "solver.max_halvings": 0,
                                  "solver.rtol": 1e-8}).init(rim__pos__z=z)
    before = t.get("rim.force.z", "energy.total")
    t.set(rim__lin_vel__z=-0.5)
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        t.step(1e-3)
    t.t = 0.0
    assert e.value.status == 2
    assert any(s == 2 and "no convergence" in m for s, m in LOG)
    assert np.array_equal(t.get("rim.force.z", "energy.total"), before)
    t.set(rim__lin_vel__z=0.0)
    t.step(1e-3)
    assert t.get("rim.force.z")[0] == pytest.approx(before[0], rel=1e-6)
    t.close()


@pytest.mark.parametrize("inputs, message", [
    ({"rim__pos__z": float("nan")}, "rim.pos.z = nan"),
    ({"rim__rot__e0": 1.001}, "unit quaternion"),
    ({"rim__pos__z": 0.05}, "below the rim radius"),
])
def test_invalid_inputs_give_fmi2error_naming_the_value(md, unzipdir, vr, first_contact, inputs, message):
    t = Tire(md, unzipdir, vr).init(rim__pos__z=first_contact - 0.01)
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        t.set(**inputs)
        t.s.doStep(0.0, 1e-3)
    assert e.value.status == 3
    assert any(s == 3 and message in m for s, m in LOG), LOG
    t.s.freeInstance()


@pytest.mark.parametrize("par, value, message", [
    ("road.type", "gravel", "road.type = 'gravel'"),
    ("contact.friction_model", "sticky", "friction model 'sticky' is not one of brush, viscous (FMU parameter "
                                         "contact.friction_model, setting contact.friction.model)"),
    ("contact.tread_stiffness", -1.0, "tread stiffness = -1.0 must be finite and > 0"),
    ("rim.extrapolation", "third", "(FMU parameter rim.extrapolation, setting solver.rim_extrapolation)"),
    ("rim.spin", "wheel", "wheel spin (rim.spin) 'wheel' is not one of input, free"),
    ("rim.spin_inertia", 0.0, "spin inertia (rim.spin_inertia) 0.0 must be a finite number > 0"),
])
def test_bad_parameters_fail_initialization_with_an_error(md, unzipdir, vr, first_contact, par, value, message):
    t = Tire(md, unzipdir, vr, **{par: value})
    LOG.clear()
    with pytest.raises(FMICallException) as e:
        t.init(rim__pos__z=first_contact - 0.01)
    assert e.value.status == 3
    assert any(message in m for _, m in LOG), LOG
    t.s.freeInstance()


def test_instances_in_one_process_are_independent(md, unzipdir, vr, first_contact):
    """Two instances at different pressures stepped in turn give what each gives alone."""
    z = first_contact - DEFLECTION

    def run(ts, n=2):
        out = {id(t): [] for t in ts}
        for _ in range(n):
            for t in ts:
                t.step(1e-3)
                out[id(t)].append(t.get("rim.force.z")[0])
        return [out[id(t)] for t in ts]

    a = Tire(md, unzipdir, vr, name="a").init(rim__pos__z=z, rim__lin_vel__x=1.0)
    b = Tire(md, unzipdir, vr, name="b", inflation_pressure=2.0e5).init(rim__pos__z=z, rim__lin_vel__x=1.0)
    fa, fb = run([a, b])
    a.close(), b.close()
    alone = Tire(md, unzipdir, vr, name="alone").init(rim__pos__z=z, rim__lin_vel__x=1.0)
    (fa_alone,) = run([alone])
    alone.close()
    assert fa == fa_alone
    assert fb[-1] < fa[-1] - 100.0      # softer at 2.0 bar: less force at the same deflection


def test_initialization_at_a_vertical_load(md, unzipdir, vr, first_contact):
    """init.vertical_load: the FMU finds the rim height of that static load, reports it
    in init.rim_height, and stays in equilibrium there."""
    t = Tire(md, unzipdir, vr, **{"init.vertical_load": 4000.0}).init(rim__pos__z=0.5)
    z = t.get("init.rim_height")[0]
    assert t.get("rim.force.z")[0] == pytest.approx(4000.0, rel=2e-4)
    assert first_contact - 0.03 < z < first_contact - 0.005
    t.set(rim__pos__z=z)
    t.step(1e-3)
    assert t.get("rim.force.z")[0] == pytest.approx(4000.0, rel=1e-3)
    t.close()


def test_the_free_spin_runs_inside_the_fmu(md, unzipdir, vr, first_contact):
    """rim.spin = free: the master holds the carrier's pose (no spin in its inputs) and
    gives a drive torque; the FMU spins the wheel up in the air, reports its spin rate and
    angle, and the spin is part of the FMU state (a rollback steps the same)."""
    z = first_contact + 0.05             # in the air
    t = Tire(md, unzipdir, vr, **{"rim.spin": "free", "gravity": 0.0}).init(rim__pos__z=z, rim__ang_vel__y=10.0)
    assert t.get("rim.spin_rate")[0] == pytest.approx(10.0)
    t.omega = 0.0                        # the carrier does not turn: the inputs hold its pose
    t.set(rim__ang_vel__y=0.0, rim__drive_torque=100.0)
    rates = []
    for _ in range(5):
        t.step(1e-3)
        rates.append(t.get("rim.spin_rate")[0])
    # 5 ms of 100 N m: the rim alone (I_w 0.6 kg m^2) would gain 0.83 rad/s, rim and tire
    # turning rigidly (the paper tire's 0.80 kg m^2 added) 0.36; the sidewalls' wind-up lets
    # the rim lead the tread, in between
    assert rates[0] > 10.0 and 0.36 * 0.6 < rates[-1] - 10.0 < 0.83
    assert t.get("rim.spin_angle")[0] == pytest.approx(10.0 * 5e-3, rel=0.05)
    state = t.s.getFMUstate()
    t0 = t.t
    t.step(1e-3)
    a = t.get("rim.spin_rate", "rim.moment.y")
    t.s.setFMUstate(state)
    t.t = t0
    t.step(1e-3)
    assert np.array_equal(t.get("rim.spin_rate", "rim.moment.y"), a)
    t.s.freeFMUstate(state)
    t.close()
