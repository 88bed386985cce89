"""The main job as a user sees it (issue 18 point 3): stage lines and the bar, the cleat
run's end when the response has settled, the plot's contents, the deflection as the
cleat passes under the centre, the drop's start, and the FMU's deterministic GUID.
Coarse meshes (24 x 6) throughout."""
import zipfile

import numpy as np
import pytest

from cosim import scenarios as sc
from cosim.master import Record
from cosim.vehicle import GRAVITY

MESH = (24, 6)


# -- point 6: the GUID ---------------------------------------------------------------------
def test_guid_is_the_sources_hash_and_an_unchanged_fmu_is_not_rebuilt(tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmu.build import build, fmu_guid, source_guid
    out = tmp_path / "ShellTire.fmu"
    build(out, quiet=True, validate=False)
    guid = source_guid()
    assert fmu_guid(out) == guid == source_guid()
    with zipfile.ZipFile(out) as z:
        assert z.read("resources/guid.txt").decode().strip() == guid
    old = extract(str(out), unzipdir=str(tmp_path / "old"))
    stamp = out.stat().st_mtime_ns
    assert build(out, quiet=True) == out and out.stat().st_mtime_ns == stamp      # up to date: kept
    build(out, quiet=True, validate=False, force=True)                          # rebuilt: the same GUID
    assert out.stat().st_mtime_ns != stamp and fmu_guid(out) == guid
    # a copy extracted before the rebuild instantiates with the new FMU's GUID
    md = read_model_description(str(out))
    s = FMU2Slave(guid=md.guid, unzipDirectory=old, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="old")
    s.instantiate()
    s.freeInstance()


def _build_into(out):
    from fmu.build import build
    build(out, quiet=True, validate=False, force=True)


def test_two_builds_at_the_same_time_do_not_collide(tmp_path):
    """Two processes building the same FMU at once (sweep workers, two shells) each
    build under a name of their own and rename atomically: both succeed, the FMU is
    whole and no part file is left (they once shared one part file and crashed)."""
    import multiprocessing as mp
    from fmu.build import fmu_guid, source_guid
    out = tmp_path / "ShellTire.fmu"
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_build_into, args=(out,)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(300)
    assert [p.exitcode for p in procs] == [0, 0]
    assert fmu_guid(out) == source_guid()
    with zipfile.ZipFile(out) as z:
        assert z.testzip() is None
    assert sorted(f.name for f in tmp_path.iterdir()) == ["ShellTire.fmu"]


# -- point 1: stage lines, the bar after the first step --------------------------------------
def test_stages_are_printed_with_times_and_the_bar_starts_after_the_first_step(capsys):
    r = sc.cleat(20.0, mesh=MESH, approach=0.1, beyond=0.01, progress=True)
    assert r.summary["tire"] == "calibrated" and "tire" not in r.summary["title"]     # the default
    out, err = capsys.readouterr()
    lines = out.splitlines()
    for text in ("tire: first initialization, in the air", "FMU: mesh 24 x 6 built", "FMU: inflated to",
                 "tire: initialization on the road", "FMU: pressed down to the vertical load",
                 "initialized in", "first step (compiles", "FMU: first step in", "first step in"):
        assert any(text in line for line in lines), (text, out)
    assert all(" s" in line for line in lines if "FMU:" in line)           # each with its time
    # the order: in the air, then on the road (pressing down), then the first step
    at = [next(i for i, line in enumerate(lines) if text in line) for text in
          ("first initialization", "FMU: pressed down", "cleat_20kmh: first step in")]
    assert at == sorted(at)
    # the bar opens at the first step done, without a rate measured over it
    first_bar = [chunk for chunk in err.replace("\r", "\n").splitlines() if "step" in chunk and "|" in chunk][0]
    assert " 1/" in first_bar and "?" in first_bar, first_bar
    stages = r.summary["FMU initialization stages"]
    assert len(stages) == 7 and stages[-1].startswith("first step in")


# -- point 2: the settling criterion ---------------------------------------------------------
def _record(t, fz, fx):
    rec = Record()
    for a, b, c in zip(t, fz, fx):
        rec.add(**{"t [s]": a, "Fz [N]": b, "Fx [N]": c})
    return rec


def test_settled_waits_for_a_decaying_transient_and_accepts_a_steady_ripple():
    W = 5000.0
    t = np.arange(0, 0.6, 1e-3)
    hop = 3000 * np.exp(-t / 0.05) * np.sin(2 * np.pi * 12 * t)       # a wheel hop decaying
    fz = W + hop
    at = [k for k in range(150, len(t)) if sc.settled(_record(t[:k], fz[:k], 0 * fz[:k]), 0.05, W)]
    assert at, "a decayed transient counts as settled"
    t_settled = t[at[0] - 1]
    assert abs(hop[t > t_settled - 0.1]).max() * 2 <= 0.05 * 3000 * 1.5 + 0.01 * W
    assert not sc.settled(_record(t[:200], fz[:200], 0 * fz[:200]), 0.05, W)
    # a steady ripple of rolling (not decaying), small against the transient, is settled
    ripple = 300 * np.sin(2 * np.pi * 65 * t)
    fx = np.where(t < 0.1, 3000 * np.sin(2 * np.pi * 30 * t), 0.0) + ripple
    assert sc.settled(_record(t, W + 0 * t, fx), 0.1, W)
    # ... but not a large one
    assert not sc.settled(_record(t, W + 0 * t, 4 * ripple + np.where(t < 0.1, 100.0, 0.0)), 0.1, W)


# -- point 2b: the bar of a run that stops when settled ---------------------------------------
def _hop(t, halving=0.1, amplitude=2e3, W=5e3):
    """Fz of a 12 Hz hop whose amplitude halves every ``halving`` [s] (no decay: None)."""
    decay = 1.0 if halving is None else 0.5 ** (t / halving)
    return W + amplitude * decay * np.sin(75 * t)


def test_settle_estimate_is_a_lower_bound_then_extrapolates_the_decay():
    W, rec = 5e3, Record()
    first, seen = None, {}
    for k, t in enumerate(np.arange(0.0, 1.0, 1e-3)):
        rec.add(**{"t [s]": t, "Fz [N]": _hop(t), "Fx [N]": 0.0})
        if k in (50, 150, 400):
            seen[k] = sc.settle_estimate(rec, 0.0, W)
        if first is None and sc.settled(rec, 0.0, W):
            first = t
    assert seen[50] == (pytest.approx(0.1), "earliest")         # settled() looks one window after the exit
    assert seen[150] == (pytest.approx(0.2), "earliest")        # a decay needs two windows after it
    t_est, how = seen[400]
    assert how == "decay" and abs(t_est - first) < 0.05, (t_est, first)      # settled() first holds at 0.601 s
    # a hop that does not decay, well above the bounds, is not estimated
    rec = Record()
    for t in np.arange(0.0, 0.4, 1e-3):
        rec.add(**{"t [s]": t, "Fz [N]": _hop(t, halving=None), "Fx [N]": 0.0})
    assert sc.settle_estimate(rec, 0.0, W) == (None, "not decaying")


class _Bar:
    """What SettleBar needs of a tqdm bar, recording each postfix."""

    def __init__(self, total, initial=1):
        self.total, self.n, self.postfix = total, initial, []

    def update(self, k=1):
        self.n += k

    def set_postfix_str(self, text, refresh=True):
        self.postfix.append(text)

    def refresh(self):
        pass


def _drive(halving, stop_when_settled=True):
    """A SettleBar over the hop, the cleat leaving at t = 0, the cap at 0.5 s."""
    cfg, W, step, cap = dict(sc.SETTLE), 5e3, 1e-3, 0.5
    rec = Record()
    for t in (0.0, step):            # the start and the first step, after which the bar opens
        rec.add(**{"t [s]": t, "Fz [N]": _hop(t, halving), "Fx [N]": 0.0})
    bar = _Bar(total=int(round(cap / step)))
    tracker = sc.SettleBar(bar, rec, step, 0.0, cap, W, cfg)
    stopped = False
    for k in range(2, int(round(cap / step)) + 1):
        t = k * step
        rec.add(**{"t [s]": t, "Fz [N]": _hop(t, halving), "Fx [N]": 0.0})
        tracker.update(1)
        assert bar.total > bar.n or k == int(round(cap / step)), (k, bar.total, bar.n)   # never an overrun bar
        if stop_when_settled and sc.settled(rec, 0.0, W):
            stopped = True
            break
    tracker.finish(stopped)
    return bar, tracker, stopped


def test_the_bar_counts_to_the_expected_end_not_to_the_cap():
    bar, tracker, stopped = _drive(halving=0.05)
    assert stopped and bar.n < 400
    n_cap = 500
    totals = [total for _, total in tracker.totals]
    assert totals[0] == 100 and totals[0] < n_cap        # first the earliest end: a window after the exit
    assert n_cap not in totals                               # never the cap's, the response decaying
    # from the decay the total is within 50 steps (50 ms) of where the run stopped ...
    decay = [total for n, total in tracker.totals if n > 200]
    assert decay and all(abs(total - bar.n) < 50 for total in decay[-3:]), (decay, bar.n)
    # ... and the bar ends full, saying why
    assert bar.n == bar.total and bar.postfix[-1].startswith("settled at")
    assert any("from the decay" in text for text in bar.postfix)


def test_a_response_that_does_not_settle_goes_to_the_cap_and_says_so():
    bar, tracker, stopped = _drive(halving=None)
    assert not stopped and bar.n == bar.total == 500
    assert tracker.totals[0][1] == 100                         # the earliest end first
    assert any("not decaying" in text for text in bar.postfix)
    assert bar.postfix[-1].startswith("not settled at the cap")


class _Recorded:
    """tqdm, its bars kept (the run's bar, looked at after it has closed)."""
    bars = []

    def __new__(cls, *args, **kwargs):
        import tqdm
        bar = tqdm.std.tqdm(*args, **kwargs)
        cls.bars.append(bar)
        return bar


@pytest.fixture(scope="module")
def cleat_run(tmp_path_factory):
    """The cleat at 20 km/h to the settled end, directly (no FMU), 24 x 6, on the paper's
    tire (on 24 x 6 the calibrated default loses its bead regions, and its response
    after the cleat still decays, by 5 % per 0.05 s, at the 0.5 s cap); with its bar,
    which is kept (``run.bars``)."""
    _Recorded.bars = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("tqdm.tqdm", _Recorded)
        r = sc.cleat(20.0, mesh=MESH, direct=True, progress=True, out=tmp_path_factory.mktemp("cleat"),
                     tire_parameters={"tire.definition": "paper"})
    r.bars = list(_Recorded.bars)
    return r


def test_the_settled_run_ends_its_bar_full(cleat_run):
    (bar,) = cleat_run.bars
    s = cleat_run.summary
    steps = s["steps"]
    assert s["settled"] and bar.n == bar.total == steps, (bar.n, bar.total, steps)
    t_out = s["cleat enters, leaves the tire at [s]"][1]
    n_cap = int(round((t_out + sc.SETTLE["cap"]) / s["communication step [s]"]))
    assert steps < n_cap
    assert "settled at" in str(bar.postfix)


def test_the_cleat_run_ends_settled_and_reports_the_settled_force(cleat_run):
    s = cleat_run.summary
    t_in, t_out = s["cleat enters, leaves the tire at [s]"]
    assert 0 < t_in < t_out < s["simulated [s]"] <= t_out + sc.SETTLE["cap"] + 1e-3
    assert s["simulated [s]"] >= t_out + sc.SETTLE["window"]
    assert s["settled"] and s["end"].startswith("settled")
    assert "final Fz [N]" not in s
    assert s["settled Fz (mean over the last window) [N]"] == pytest.approx(s["weight (m_s + m_u) g [N]"], rel=0.03)


# -- point 3: the plot's contents --------------------------------------------------------------
def test_plot_title_and_sampling_note(cleat_run):
    s = cleat_run.summary
    assert "mesh 24 x 6" in s["title"] and "20 km/h" in s["title"] and "communication step 1 ms" in s["title"]
    assert "tire paper" in s["title"] and s["tire"] == "paper"
    assert "substep" in s["output sampling"] and "does not output" in s["output sampling"]
    png = [f for f in cleat_run.files if str(f).endswith(".png")][0]
    assert png.stat().st_size > 10_000


def test_plot_has_own_axes_markers_and_a_distance_axis(cleat_run, tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    seen = {}
    monkeypatch.setattr(plt, "close", lambda fig: seen.setdefault("fig", fig))
    rec = cleat_run.record
    sc.plot_record(rec, tmp_path / "p.png", title="x", passage=(0.1, 0.3), cleat_x=0.2, note="n")
    fig = seen["fig"]
    main = [a for a in fig.axes if a.get_ylabel()]
    assert [a.get_ylabel() for a in main] == ["Fz [kN]", "Fx [kN]", "sprung acc. [m/s²]", "unsprung acc. [m/s²]",
                                            "tire deflection [mm]"]
    assert any("cleat centre" in c.get_xlabel() for a in fig.axes for c in a.child_axes)   # the distance axis
    assert all(len(a.lines) == 3 for a in main)                            # the curve and the two markers
    matplotlib.pyplot.close("all")


def test_the_distance_axis_continues_into_the_plot_margins():
    """The distance axis maps the whole time axis, its margins beyond the first and last
    sample too: at a constant speed it is linear everywhere (a clamped np.interp put the
    margin ticks 0.08 m and 0.17 m from their neighbours instead of 0.5 m)."""
    t = np.linspace(0.0, 400.0, 41)                  # [ms]
    x = 0.25 + 5.5e-3 * t                            # [m], 20 km/h
    q = np.array([-20.0, 0.0, 200.0, 400.0, 420.0])
    assert np.allclose(sc._extrapolating(q, t, x), 0.25 + 5.5e-3 * q, rtol=0, atol=1e-12)
    assert np.allclose(sc._extrapolating(0.25 + 5.5e-3 * q, x, t), q, rtol=0, atol=1e-9)
    assert sc._extrapolating(np.array([-20.0]), t, x)[0] < x[0]


# -- point 4: the deflection as the cleat passes under the centre ------------------------------
def test_deflection_has_no_jump_as_the_cleat_passes_under_the_centre(cleat_run):
    rec = cleat_run.record
    x, d = rec.array("x [m]"), rec.array("tire deflection [m]")
    near = np.abs(x - 0.25) < 0.06               # the cleat (at x = 0.25 m) within 60 mm of the centre
    assert near.sum() > 5
    jumps = np.abs(np.diff(d))[near[1:] & near[:-1]]
    # the rim moves by at most ~1 mm in a step here; the old measure jumped by 8 mm on this mesh
    dz = np.abs(np.diff(rec.array("z_u [m]")))[near[1:] & near[:-1]]
    assert jumps.max() < dz.max() + 1e-3, (jumps.max(), dz.max())


def test_deflection_at_rest_and_in_the_air():
    from cosim.tires import DirectTire
    tire = DirectTire({"mesh.n_around": MESH[0], "mesh.n_across": MESH[1], "road.type": "cleat",
                       "road.x": 1.0})
    out = tire.initialize([0.0, 0.0, 0.5], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])
    R0 = out["unloaded_radius"]
    assert out["deflection"] == pytest.approx(-(0.5 - R0), abs=1e-4)         # minus the clearance
    tire.reset()
    out = tire.initialize([0.0, 0.0, R0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], vertical_load=4000.0)
    travel = R0 - out["rim_height"]
    assert -1e-3 < out["deflection"] - travel < 0.0                           # rim travel less penetration


# -- point 5: the drop's start ---------------------------------------------------------------
def test_drop_starts_consistently_and_reports_the_landing():
    r = sc.drop(height=0.01, duration=0.12, mesh=MESH, direct=True, progress=False)
    rec, s = r.record, r.summary
    # a consistent start: the suspension latched at its static length, both masses in free
    # fall (a_s = a_u = -g) until the tire touches (before the latch, a_u(0) was -119 m/s^2:
    # the preloaded spring with nothing yet to react it)
    g = 9.80665
    assert rec.array("a_u [m/s^2]")[0] == pytest.approx(-g, abs=0.05 * g)
    assert rec.array("a_s [m/s^2]")[0] == pytest.approx(-g, abs=0.05 * g)
    t0 = rec.array("t [s]")
    air = t0 < s["touchdown [s]"] - 1e-9
    zs, zu = rec.array("z_s [m]"), rec.array("z_u [m]")
    assert np.ptp((zs - zu)[air]) < 1e-9                      # latched: the suspension keeps its length
    # the fall before touchdown is free: z_u = z_u(0) - g t^2 / 2 (the tire's own inertia
    # reaction on the rim is small)
    assert np.allclose(zu[air], zu[0] - 0.5 * g * t0[air] ** 2, atol=2e-5)
    assert 0.0 < s["touchdown [s]"] < 0.12
    assert "peak |a_u| after touchdown [m/s^2]" in s and "peak |a_u| [m/s^2]" not in s
    # a run of a fixed duration claims no settled value, and says so
    assert "final Fz [N]" not in s and "not a settled state" in s["end"] and "Fz at the end [N]" in s
    assert s["Fx caveat"] == ""                               # a drop has no Fx to caveat
    t = rec.array("t [s]")
    late = t >= s["touchdown [s]"]
    assert s["peak |a_u| after touchdown [m/s^2]"] == pytest.approx(np.abs(rec.array("a_u [m/s^2]")[late]).max())
