"""Ready scenarios: the quarter vehicle on the ShellTire FMU.

* :func:`cleat` -- over the 10 x 20 mm cleat at 20 and 40 km/h (the standard cleat test,
  here with the vehicle's suspension instead of a fixed axle);
* :func:`drop` -- the quarter vehicle released at rest with the tread above the road, the
  suspension latched at its static length until touchdown (so both masses fall at -g),
  settling to static equilibrium;
* :func:`sine` -- a sine road; :func:`random_road` -- an ISO 8608 random road.

Each writes ``<name>.csv`` (the recorder's columns), ``<name>.png`` (wheel forces Fz, Fx,
sprung and unsprung accelerations each on its own axis, tire deflection against time,
with a distance axis, the cleat's entry and exit marked) and ``<name>_summary.json``,
prints each initialization stage with its time, then a progress bar (started after
the first step, which compiles), then the summary.  On request (``vtk=N``,
``animate=N``) the FMU writes the tire's deformed mesh every N communication steps to
``<out>/vtk/<name>.pvd`` (its ``output.vtk_folder``), and ``animate`` renders the frames
as ``<name>.gif`` after the run (:func:`frame_output`).  The cleat run goes on until the
response has settled after the cleat (:data:`SETTLE`); its bar counts to the expected
end, not to the cap (:class:`SettleBar`), and ends full.  From the command
line: ``python -m cosim cleat`` (see ``python -m cosim --help``).
"""
import json
import math
import os
import time
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tire_core.settings import COSIM_MESH, COSIM_SETTINGS

from .master import Master, Record
from .roads import ISO8608_GD, iso8608_profile, write_profile
from .tires import DirectTire, FmuTire
from .vehicle import QuarterCar

#: default tire mesh of the scenarios, the FMU's: 48 elements around, 10 across
#: (:data:`tire_core.settings.COSIM_MESH`, which says why)
DEFAULT_MESH = (COSIM_MESH.n_around, COSIM_MESH.n_across)
#: contact points per element edge, the FMU's (:data:`tire_core.settings.COSIM_SETTINGS`)
DEFAULT_CONTACT_POINTS = COSIM_SETTINGS.contact.points_per_edge
DEFAULT_FMU = Path("dist") / "ShellTire.fmu"
#: what the cleat's Fx needs to be within 10 % of the 256 x 24 reference of
#: bench/bench_fmu_cleat.py (the README table 'Accuracy and cost'): at least 128 elements
#: around (16 mm) and at least 768 contact points around the circumference (3 mm apart:
#: n_around (points per edge - 1)).  A plot from a setting below either says so
FX_MIN_AROUND, FX_MIN_POINTS_AROUND = 128, 768


@dataclass
class ScenarioResult:
    name: str
    record: object
    summary: dict
    files: list = field(default_factory=list)


def check_number(name, value, lo=0.0, strict=True, unit=""):
    """``value`` as a float if it is finite and above ``lo`` (or at least ``lo`` when not
    ``strict``); else a ValueError naming the argument, the value and what is valid."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number [{unit}]") from None
    if not math.isfinite(v) or v < lo or (strict and v == lo):
        raise ValueError(f"{name} = {value!r} must be finite and {'>' if strict else '>='} {lo:g} [{unit}]")
    return v


def _check_run(kw, t_end=None):
    """The arguments that every scenario passes on to :func:`run`: the communication
    step, the mesh and (if given) the simulated time against the step."""
    step = check_number("step", kw.get("step", 1e-3), unit="s")
    mesh = kw.get("mesh", DEFAULT_MESH)
    if (len(mesh) != 2 or any(int(n) != n for n in mesh)) or mesh[0] < 8 or mesh[1] < 2:
        raise ValueError(f"mesh = {mesh!r} must be two integers (around, across), at least (8, 2)")
    if t_end is not None and t_end < step:
        raise ValueError(f"the simulated time {t_end:.6g} s is shorter than one communication step ({step:g} s)")


def _tire_parameters(mesh, road, extra):
    p = {"mesh.n_around": int(mesh[0]), "mesh.n_across": int(mesh[1]),
         "contact.points_per_edge": DEFAULT_CONTACT_POINTS}
    p.update(road)
    p.update(extra or {})
    return p


def ensure_fmu(fmu=None, build=True):
    """The FMU to use: ``fmu`` if given, else dist/ShellTire.fmu, built now if asked."""
    if fmu is not None:
        return Path(fmu)
    if build:
        from fmu.build import build as build_fmu
        return build_fmu(DEFAULT_FMU, quiet=True)
    if not DEFAULT_FMU.exists():
        raise FileNotFoundError(f"{DEFAULT_FMU} does not exist: build it with 'python -m fmu build'")
    return DEFAULT_FMU


def _say(text):
    print(text, flush=True)


def cleat_passage(road, rim_height, unloaded_radius, ground=0.0):
    """Wheel-centre positions x [m] at which the cleat enters and leaves the tire: where
    the unloaded tire's circle, at the static rim height, meets the cleat's top at its
    leading and trailing edge (None for a road without a cleat)."""
    if road.get("road.type") != "cleat":
        return None
    h, w, xc = road.get("road.height", 0.010), road.get("road.width", 0.020), road.get("road.x", 0.0)
    above = rim_height - ground - h
    reach = math.sqrt(max(unloaded_radius ** 2 - above ** 2, 0.0))
    return xc - 0.5 * w - reach, xc + 0.5 * w + reach


#: the settling criterion of the cleat run (:func:`settled`): a window [s] (longer than a
#: wheel-hop period, 84 ms) after the cleat has left the tire; ``fraction`` and ``floor``
#: (of the weight) bound what is left of the transient; ``steady``: what is left may be
#: the steady rolling ripple of the mesh instead, if it no longer decays (at least
#: ``steady`` of the window before) and is below ``ripple`` of the excursion; ``cap``:
#: the longest run after the cleat has left the tire [s]
SETTLE = {"window": 0.1, "fraction": 0.05, "floor": 0.01, "steady": 0.85, "ripple": 0.25, "cap": 0.5}


def _ptp_detrended(t, f):
    """max - min of ``f`` less its least-squares line in ``t``."""
    t = np.asarray(t) - t[0]
    f = np.asarray(f)
    return float(np.ptp(f - np.polyval(np.polyfit(t, f, 1), t)))


def _last_windows(t, t_exit, window):
    """The number of points ``n`` of the last ``window`` [s] of the times ``t``, and
    whether the window before it also lies after ``t_exit`` (None: not one window yet)."""
    if t[-1] - window < t_exit:
        return None, False
    n = 1
    while n < len(t) and t[-1 - n] >= t[-1] - window:
        n += 1
    return n, t[-1] - 2 * window >= t_exit and len(t) >= 2 * n


def settled(rec, t_exit, weight, window=SETTLE["window"], fraction=SETTLE["fraction"], floor=SETTLE["floor"],
            steady=SETTLE["steady"], ripple=SETTLE["ripple"]):
    """True when the cleat's response is over, from the last ``window`` [s], all after
    ``t_exit``: for both Fz and Fx, less their least-squares line (the body's slow
    1.2 Hz motion), the variation (max - min) is at most ``max(fraction * excursion,
    floor * weight)`` (the excursion being the force's largest departure from its value
    at the start), or it has stopped decaying (at least ``steady`` times that of the
    window before, which also lies after ``t_exit``) at no more than ``ripple`` times
    the excursion: the steady ripple of rolling on the mesh, not the cleat."""
    t = rec.columns["t [s]"]
    n, before = _last_windows(t, t_exit, window)
    if n is None:
        return False
    for name in ("Fz [N]", "Fx [N]"):
        col = rec.columns[name]
        excursion = float(np.max(np.abs(np.asarray(col) - col[0])))
        last = _ptp_detrended(t[-n:], col[-n:])
        if last <= max(fraction * excursion, floor * weight):
            continue
        if before and last <= ripple * excursion and last >= steady * _ptp_detrended(t[-2 * n:-n], col[-2 * n:-n]):
            continue
        return False
    return True


def settle_estimate(rec, t_exit, weight, window=SETTLE["window"], fraction=SETTLE["fraction"], floor=SETTLE["floor"],
                    steady=SETTLE["steady"], ripple=SETTLE["ripple"]):
    """When the run is expected to have :func:`settled` [s, simulated time], from the
    record so far, and on what grounds: ``(t, "earliest")`` before a decay can be
    measured (``t`` is then a lower bound: one window after ``t_exit``, where
    :func:`settled` first looks, or two windows after it, where the decay is first
    measured); ``(t, "decay")`` from the decay of Fz's and Fx's variation (less their
    trend, as :func:`settled` measures it) from the window before to the last one,
    extrapolated geometrically to the bound that :func:`settled` asks for; ``(None,
    "not decaying")`` when a force above its bound did not decay over the last window
    (the run may then go on to the cap).

    >>> rec = Record()
    >>> for t in np.arange(0.0, 0.4, 1e-3):     # a 12 Hz hop, its amplitude halved every 0.1 s
    ...     rec.add(**{"t [s]": t, "Fz [N]": 5e3 + 2e3 * 0.5 ** (t / 0.1) * np.sin(75 * t), "Fx [N]": 0.0})
    >>> t, how = settle_estimate(rec, 0.0, 5e3)
    >>> how, round(t, 2)                         # settled() first holds at 0.601 s
    ('decay', 0.58)
    """
    t = rec.columns["t [s]"]
    n, before = _last_windows(t, t_exit, window)
    if n is None:
        return t_exit + window, "earliest"
    if not before:
        return t_exit + 2 * window, "earliest"
    need = 0.0
    for name in ("Fz [N]", "Fx [N]"):
        col = rec.columns[name]
        excursion = float(np.max(np.abs(np.asarray(col) - col[0])))
        bound = max(fraction * excursion, floor * weight)
        last = _ptp_detrended(t[-n:], col[-n:])
        prev = _ptp_detrended(t[-2 * n:-n], col[-2 * n:-n])
        if last <= bound or (steady * prev <= last <= ripple * excursion):
            continue                                   # this force is settled already
        if last >= prev:
            return None, "not decaying"
        need = max(need, window * math.log(bound / last) / math.log(last / prev))
    return float(t[-1]) + need, "decay"


class SettleBar:
    """The progress of a run that ends when it has settled (:func:`run` with ``settle``):
    ``bar`` (a tqdm bar counting communication steps) gets as its total the steps to
    the expected end, never the cap's unless the response does not decay: first one
    window after the cleat has left the tire (the earliest end), then the end
    :func:`settle_estimate` extrapolates from the decay, re-estimated every tenth of a
    window; its postfix says which, and the cap.  :meth:`finish` sets the total to the
    steps run, so a run that stops settled ends the bar full."""

    def __init__(self, bar, record, step, t_exit, t_cap, weight, cfg):
        self.bar, self.record, self.step, self.t_exit, self.t_cap = bar, record, step, t_exit, t_cap
        self.weight = weight
        self.cfg = {k: cfg[k] for k in ("window", "fraction", "floor", "steady", "ripple")}
        self.n_cap = int(round(t_cap / step))
        self.every = max(1, int(round(0.1 * cfg["window"] / step)))
        self.totals = []                      # (steps done, total) at each change of the total
        self._since = self.every
        self._estimate()

    def _set_total(self, steps, text):
        steps = min(max(int(math.ceil(steps - 1e-9)), self.bar.n + 1), self.n_cap)
        if steps != self.bar.total:
            self.bar.total = steps
            self.totals.append((self.bar.n, steps))
        self.bar.set_postfix_str(text, refresh=False)

    def _estimate(self):
        t_end, how = settle_estimate(self.record, self.t_exit, self.weight, **self.cfg)
        cap = f"at most {self.t_cap:.3g} s"
        if how == "earliest":
            self._set_total(t_end / self.step, f"until settled: not before {t_end:.3g} s, {cap}")
        elif how == "decay" and t_end <= self.t_cap:
            self._set_total(t_end / self.step, f"until settled: about {t_end:.3g} s from the decay, {cap}")
        elif how == "decay":
            self._set_total(self.n_cap, f"until settled: decaying too slowly to settle before the cap, {cap}")
        else:
            self._set_total(self.n_cap, f"until settled: not decaying, so to the cap, {cap}")

    def update(self, k=1):
        self.bar.update(k)
        self._since += k
        if self._since >= self.every or self.bar.n >= self.bar.total:
            self._since = 0
            self._estimate()

    def finish(self, stopped):
        """The run is over: the total is the steps run (the bar full), the postfix why."""
        t = self.bar.n * self.step
        if self.bar.total != self.bar.n:
            self.bar.total = self.bar.n
            self.totals.append((self.bar.n, self.bar.n))
        self.bar.set_postfix_str(f"settled at {t:.3g} s" if stopped else
                                 f"not settled at the cap, {self.t_cap:.3g} s", refresh=False)
        self.bar.refresh()


def frame_output(vtk=None, animate=None, out=None, direct=False):
    """The FMU's VTK interval for ``vtk`` and ``animate`` (communication steps between
    frames; None or 0: none), or 0 for no frames; checked before any work.  With both,
    the FMU writes every ``vtk`` steps and the animation takes every
    ``animate / vtk``-th frame, so ``animate`` must be a multiple of ``vtk``.  Frames
    need an ``out`` folder, the FMU (not ``direct``) and meshio; the animation also
    matplotlib."""
    every = {}
    for name, n in (("vtk", vtk), ("animate", animate)):
        if n is None or n is False:
            continue
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise ValueError(f"{name} = {n!r} must be a whole number of communication steps >= 1 between frames "
                             f"(0 or None = none)")
        if n:
            every[name] = int(n)
    if not every:
        return 0
    asked = " and ".join(f"{k} = {v}" for k, v in every.items())
    if "vtk" in every and "animate" in every and every["animate"] % every["vtk"]:
        raise ValueError(f"animate = {every['animate']} must be a multiple of vtk = {every['vtk']}: the FMU writes "
                         f"one series, every vtk steps, and the animation takes frames of it")
    if out is None:
        raise ValueError(f"{asked}: the frames need an out folder (out=...)")
    if direct:
        raise ValueError(f"{asked}: the frames are written by the FMU; direct=True runs without it")
    try:
        import meshio  # noqa: F401
    except ImportError:
        from tire_core.vtk_output import MESHIO_HINT
        raise RuntimeError(f"{asked}: the FMU writes the frames with meshio, which is not installed: "
                           f"{MESHIO_HINT}") from None
    if "animate" in every:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise RuntimeError(f"animate = {every['animate']}: the animation needs matplotlib: pip install "
                               f"matplotlib (or pip install 'shelltire[plot]')") from None
    return every.get("vtk", every.get("animate"))


def _animation(pvd, params, path, every, title):
    """The GIF at ``path`` of every ``every``-th frame of the FMU's series ``pvd`` (the
    ``every``-th first: with frames every N steps, those of steps every*N, 2*every*N, ...),
    the contact patch evaluated on the force element of the run's ``params``; the number
    of frames."""
    from tire_core.cli.animate import frames_from_series, write_gif
    from tire_core.interface import build_element
    frames = frames_from_series(pvd, build_element(params), every=every, first=every - 1)
    write_gif(frames, path, title)
    return len(frames.t)


def run(name, road, t_end, speed, out=None, drop_height=None, x0=0.0, vehicle=None, mesh=DEFAULT_MESH, step=1e-3,
        coupling="gauss-seidel", iterate=False, fmu=None, build=True, direct=False, tire_parameters=None,
        progress=True, plot=True, ground=0.0, settle=None, vtk=None, animate=None):
    """Run one scenario; see the module docstring.  ``direct=True`` calls the solver
    directly instead of through the FMU (the monolithic path, same parameters).

    ``vtk`` / ``animate`` (communication steps between frames, None = none): the FMU
    writes the deformed tire to ``<out>/vtk`` (``<name>.pvd`` and its VTU frames), and
    with ``animate`` the frames are rendered as ``<out>/<name>.gif`` after the run
    (:func:`frame_output` says what may be combined).

    ``settle`` (a dict like :data:`SETTLE`, on a cleat road): end the run as soon as the
    response has :func:`settled` after the cleat has left the tire, at most ``cap`` [s]
    after that (and never after ``t_end``).  With ``progress`` each initialization
    stage is printed (the FMU's own stage times included), the first step (which
    compiles the dynamics' kernels) is timed on its own, and the bar starts after it; a
    run that stops when settled has a :class:`SettleBar`."""
    say = _say if progress else (lambda text: None)
    vehicle = vehicle or QuarterCar(speed=speed)
    params = _tire_parameters(mesh, road, tire_parameters)
    every = frame_output(vtk, animate, out, direct)
    if every:
        from tire_core.vtk_output import series_name
        params["output.vtk_folder"] = str((Path(out) / "vtk").resolve())
        params["output.vtk_interval"] = every
        pvd = Path(out) / "vtk" / f"{series_name(name)}.pvd"

    def on_log(status, text):
        if text.startswith("init stage: "):
            say("  FMU: " + text[len("init stage: "):])
    tire = (DirectTire(params) if direct else
            FmuTire(ensure_fmu(fmu, build), params, instance_name=name, logging=True, on_log=on_log))
    master = Master(vehicle, tire, step=step, coupling=coupling, iterate=iterate)
    t0 = time.perf_counter()
    say(f"{name}: initializing the quarter vehicle and the tire ({'direct' if direct else 'FMU'}, mesh "
        f"{params['mesh.n_around']} x {params['mesh.n_across']})")
    master.initialize(x0=x0, drop_height=drop_height, ground=ground, say=say)
    t_init = time.perf_counter() - t0
    say(f"{name}: initialized in {t_init:.1f} s")
    passage = cleat_passage(road, master.out["rim_height"], master.unloaded_radius, ground)
    stop = None
    if settle is not None and passage is not None and speed:
        cfg = dict(SETTLE, **settle)
        t_exit = (passage[1] - x0) / speed
        t_end = min(t_end, t_exit + cfg["cap"])
        kw = {k: cfg[k] for k in ("window", "fraction", "floor", "steady", "ripple")}
        stop = lambda rec: settled(rec, t_exit, vehicle.weight, **kw)          # noqa: E731
    n = int(round(t_end / step))
    bar = tracker = None
    try:
        w = time.perf_counter()
        say(f"{name}: first step (compiles or loads the dynamics' kernels) ...")
        master.run(step, stop=stop)
        t_first = time.perf_counter() - w
        say(f"{name}: first step in {t_first:.1f} s")
        if progress and n > 1 and not master.stopped:
            try:
                from tqdm import tqdm
                # a run that stops when settled counts to its expected end, not to the cap (SettleBar)
                bar = tqdm(total=n, initial=1, desc=name, unit="step", leave=True)
                if stop is not None:
                    tracker = SettleBar(bar, master.record, step, t_exit, t_end, vehicle.weight, cfg)
            except ImportError:           # tqdm is an extra: run without a bar
                bar = None
        if n > 1 and not master.stopped:
            master.run(t_end, progress=None if bar is None else (tracker or bar).update, stop=stop)
        if tracker is not None:
            tracker.finish(master.stopped)
    finally:
        if bar is not None:
            bar.close()
        tire.close()
    rec = master.record
    summary = summarize(name, rec, master, vehicle, t_init, speed=speed, params=params, passage=passage, x0=x0,
                        settle=None if stop is None else cfg, drop=drop_height is not None)
    summary["first step wall [s]"] = t_first
    if not direct:
        summary["FMU initialization stages"] = tire.stages()
    # a drop on flat ground has no Fx to speak of (its noise is 1e-8 of the weight)
    summary["Fx caveat"] = fx_caveat(params) if drop_height is None else ""
    if every:
        from tire_core.vtk_output import read_series
        n_frames = len(read_series(pvd)) if pvd.is_file() else 0
        summary["VTK series"] = (f"{pvd}: {n_frames} frames, one every {every} communication steps" if n_frames else
                                 f"no frame: the run had fewer than {every} communication steps")
    result = ScenarioResult(name, rec, summary)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        result.files.append(rec.write_csv(out / f"{name}.csv"))
        (out / f"{name}_summary.json").write_text(json.dumps(summary, indent=2))
        result.files.append(out / f"{name}_summary.json")
        if plot:
            result.files.append(plot_record(rec, out / f"{name}.png", title=summary["title"],
                                            caveat=summary["Fx caveat"], passage=passage, x0=x0,
                                            cleat_x=road.get("road.x") if passage else None,
                                            note=summary["output sampling"]))
    if every and n_frames:
        result.files.append(pvd)
        if animate:
            gif = out / f"{name}.gif"
            say(f"{name}: rendering the animation from {pvd} ...")
            count = _animation(pvd, params, gif, int(animate) // every, summary["title"])
            summary["animation"] = f"{gif}: {count} frames, one every {int(animate)} communication steps"
            (out / f"{name}_summary.json").write_text(json.dumps(summary, indent=2))
            result.files.append(gif)
    return result


def substep(params):
    """The FMU's internal step [s] for these parameters."""
    return float(params.get("solver.dt", COSIM_SETTINGS.solver.dt))


def summarize(name, rec, master, vehicle, t_init, speed=None, params=None, passage=None, x0=0.0, settle=None,
              drop=False):
    t = rec.array("t [s]")
    Fz, Fx = rec.array("Fz [N]"), rec.array("Fx [N]")
    a_s, a_u = rec.array("a_s [m/s^2]"), rec.array("a_u [m/s^2]")
    sim = float(t[-1] - t[0])
    tm = master.timing()
    params = params or {}
    dt = substep(params)
    sub = max(1, int(math.ceil(master.H / dt * (1 - 1e-12))))
    mesh = f"{params.get('mesh.n_around', DEFAULT_MESH[0])} x {params.get('mesh.n_across', DEFAULT_MESH[1])}"
    title = (f"{name}: mesh {mesh}" + (f", {speed * 3.6:g} km/h" if speed else "") +
             f", communication step {master.H * 1e3:g} ms, FMU step {dt * 1e3:g} ms")
    tire = params.get("tire.definition") or "calibrated"
    tire = os.path.basename(tire) if os.path.sep in tire else tire
    if tire != "calibrated":
        title += f", tire {tire}"
    s = {"title": title, "tire": tire, "simulated [s]": sim, "communication step [s]": master.H, "coupling": master.coupling,
         "iterate": master.iterate, "weight (m_s + m_u) g [N]": vehicle.weight,
         "output sampling": (f"every communication step ({master.H * 1e3:g} ms); the FMU integrates it in {sub} "
                             f"substep(s) of {master.H / sub * 1e3:.3g} ms, which FMI 2.0 co-simulation does not "
                             f"output (a smaller --step samples them, at the cost of more exchanges)"
                             if sub > 1 else f"every communication step ({master.H * 1e3:g} ms), the FMU's own step")}
    keep = np.ones(len(t), bool)
    if drop:
        # in the air the tire carries nothing; the results are those of the landing
        touch = np.flatnonzero(rec.array("contact Fz [N]") > 0.0)
        s["touchdown [s]"] = float(t[touch[0]]) if touch.size else None
        keep = t >= (t[touch[0]] if touch.size else np.inf)
        if not keep.any():
            keep[:] = True
    s.update({"peak Fz [N]": float(Fz.max()), "min Fz [N]": float(Fz.min())})
    if passage is not None and speed:
        s["cleat enters, leaves the tire at [s]"] = [float((passage[0] - x0) / speed), float((passage[1] - x0) / speed)]
    if settle is not None:
        last = t >= t[-1] - settle["window"]
        s["settled"] = bool(master.stopped)
        s["end"] = ((f"settled at {t[-1]:.3g} s: over the last {settle['window']:g} s Fz and Fx, less their trend, "
                     f"varied by less than {settle['fraction']:.0%} of their excursions (or {settle['floor']:.0%} of "
                     f"the weight), or no longer decayed, below {settle['ripple']:.0%} of them (rolling ripple)")
                    if master.stopped else
                    f"not settled {settle['cap']:g} s after the cleat left the tire (the cap): the run stops there")
        s["settled Fz (mean over the last window) [N]"] = float(Fz[last].mean())
    elif drop:
        s["end"] = (f"the duration asked for, {t[-1]:.3g} s: the landing and the body's first bounces, not a "
                    f"settled state (the body bounces at about 1-1.5 Hz; give a longer duration to see it settle)")
        s["Fz at the end [N]"] = float(Fz[-1])
    else:
        s["end"] = "the distance asked for (the excitation goes on to the end: no settled value)"
    s.update({
        "Fx range [N]": [float(Fx.min()), float(Fx.max())],
        ("peak |a_s| after touchdown [m/s^2]" if drop else "peak |a_s| [m/s^2]"): float(np.abs(a_s[keep]).max()),
        ("peak |a_u| after touchdown [m/s^2]" if drop else "peak |a_u| [m/s^2]"): float(np.abs(a_u[keep]).max()),
        "max tire deflection [m]": float(rec.array("tire deflection [m]").max()),
        "steps": master.steps, "discarded steps": master.discards,
        "coupling iterations per step": master.coupling_iterations / max(master.steps, 1),
        "unconverged coupling steps": master.unconverged, "initialization wall [s]": t_init,
        "run wall [s]": tm["wall"], "real-time factor": tm["wall"] / sim if sim > 0 else float("nan"),
        "share of wall time in the master": tm["master_share"]})
    return s


def print_summary(s):
    w = max(len(k) for k in s)
    for k, v in s.items():
        if isinstance(v, float):
            v = f"{v:.6g}"
        elif isinstance(v, list):
            v = ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v)
            v = v if len(v) < 200 else v[:200] + " ..."
        print(f"  {k:<{w}}  {v}")


def fx_caveat(params):
    """The caveat of a plot whose Fx is not converged, from the FMU parameters of the run
    (empty if the mesh and the contact points are at least :data:`FX_CONVERGED`)."""
    na, nc = params.get("mesh.n_around", DEFAULT_MESH[0]), params.get("mesh.n_across", DEFAULT_MESH[1])
    pts = params.get("contact.points_per_edge", DEFAULT_CONTACT_POINTS)
    if na >= FX_MIN_AROUND and na * (pts - 1) >= FX_MIN_POINTS_AROUND:
        return ""
    return (f"Fx is not converged on {na} x {nc} with {pts} contact points per edge (it needs at least "
            f"{FX_MIN_AROUND} elements and {FX_MIN_POINTS_AROUND} contact points around): see the README, "
            f"'Accuracy and cost'")


def plot_record(rec, path, title="", caveat="", passage=None, x0=0.0, cleat_x=None, note=""):
    """Fz, Fx, the sprung and the unsprung acceleration (each on its own axis) and the
    tire deflection against time; the cleat's entry and exit into the tire marked
    (``passage``: wheel-centre x of both), a distance axis on top when the wheel moves
    (the wheel centre's x less ``cleat_x`` when given), ``note`` under the plot."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = rec.array("t [s]") * 1e3
    x = rec.array("x [m]")
    fig, ax = plt.subplots(5, 1, figsize=(8, 12), sharex=True)
    panels = [("Fz [N]", 1e-3, "Fz [kN]", "C0"), ("Fx [N]", 1e-3, "Fx [kN]", "C1"),
              ("a_s [m/s^2]", 1.0, "sprung acc. [m/s²]", "C4"), ("a_u [m/s^2]", 1.0, "unsprung acc. [m/s²]", "C3"),
              ("tire deflection [m]", 1e3, "tire deflection [mm]", "C2")]
    for a, (col, scale, label, color) in zip(ax, panels):
        a.plot(t, rec.array(col) * scale, color=color, lw=1.0)
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
    if caveat:
        ax[1].text(0.01, 0.97, textwrap.fill(caveat, 110), transform=ax[1].transAxes, va="top", fontsize=7,
                   color="C3", bbox=dict(facecolor="white", alpha=0.8, edgecolor="C3"))
    moving = len(x) > 1 and np.all(np.diff(x) > 0)
    if passage is not None and moving:
        for k, (xe, label) in enumerate(zip(passage, ("cleat enters the tire", "cleat leaves the tire"))):
            te = float(np.interp(xe, x, t))
            if t[0] <= te <= t[-1]:
                for a in ax:
                    a.axvline(te, color="k", ls="--" if k == 0 else ":", lw=0.9)
                ax[0].text(te, 0.02, " " + label, transform=ax[0].get_xaxis_transform(), fontsize=7,
                           rotation=90, va="bottom", ha="right")
    ax[-1].set_xlabel("t [ms]")
    if moving:
        ref = cleat_x if cleat_x is not None else x[0]
        sec = ax[0].secondary_xaxis("top", functions=(lambda tt: _extrapolating(tt, t, x - ref),
                                                      lambda xx: _extrapolating(xx, x - ref, t)))
        sec.set_xlabel("wheel centre x − cleat centre [m]" if cleat_x is not None else "distance travelled [m]")
    fig.suptitle(title + "\nwheel forces on the rim (ISO 8855), vertical accelerations, tire deflection", fontsize=9)
    if note:
        fig.text(0.01, 0.005, "Sampling: " + note, fontsize=6.5, wrap=True)
    fig.tight_layout(rect=(0, 0.025, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _extrapolating(q, xp, fp):
    """np.interp, but continued beyond the ends along the first and last segments (not
    held at the end values): a secondary axis maps the plot's margins too, and a clamped
    map put the ticks there at the wrong places."""
    q = np.asarray(q, float)
    out = np.interp(q, xp, fp)
    if len(xp) >= 2:
        lo, hi = q < xp[0], q > xp[-1]
        out = np.where(lo, fp[0] + (q - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0]), out)
        out = np.where(hi, fp[-1] + (q - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2]), out)
    return out


# -- the scenarios ---------------------------------------------------------------------------
def cleat(speed_kmh=20.0, height=0.010, width=0.020, approach=0.25, beyond=None, settle=None, **kw):
    """Over a cleat ``height`` x ``width`` [m] at ``speed_kmh``: the cleat ``approach`` [m]
    ahead of the wheel centre at the start.  With ``beyond`` [m] the run ends when the
    cleat is that far behind the wheel centre; by default (``beyond=None``) it ends when
    the response has settled after the cleat has left the tire (:func:`settled`, with
    :data:`SETTLE` updated by ``settle``), at most ``SETTLE["cap"]`` s after that."""
    v = check_number("speed_kmh", speed_kmh, unit="km/h") / 3.6
    for name, value in (("height", height), ("width", width), ("approach", approach)):
        check_number(name, value, unit="m")
    if beyond is not None:
        check_number("beyond", beyond, unit="m")
        t_end, settle = (approach + beyond) / v, None
    else:
        settle = dict(SETTLE, **(settle or {}))
        # the longest the run can be: the cleat leaves a tire of up to 0.5 m radius, then the cap
        t_end = (approach + 0.5 * width + 0.5) / v + settle["cap"]
    _check_run(kw, t_end)
    road = {"road.type": "cleat", "road.height": height, "road.width": width, "road.x": approach}
    name = kw.pop("name", f"cleat_{speed_kmh:g}kmh")
    return run(name, road, t_end, v, settle=settle, **kw)


def drop(height=0.02, duration=0.6, vehicle=None, **kw):
    """The quarter vehicle at rest, tread ``height`` [m] above flat ground, released with
    its suspension latched at its static length until the tire touches (:mod:`cosim.vehicle`)."""
    check_number("height", height, strict=False, unit="m")       # 0: released with the tread touching
    _check_run(kw, check_number("duration", duration, unit="s"))
    vehicle = vehicle or QuarterCar(speed=0.0)
    name = kw.pop("name", "drop")
    return run(name, {"road.type": "flat"}, duration, 0.0, drop_height=height, vehicle=vehicle, **kw)


def sine(amplitude=0.01, wavelength=1.0, speed_kmh=30.0, distance=2.0, **kw):
    """A sine road h = A sin(2 pi x / wavelength), starting at its zero crossing."""
    v = check_number("speed_kmh", speed_kmh, unit="km/h") / 3.6
    check_number("amplitude", amplitude, strict=False, unit="m")
    check_number("wavelength", wavelength, unit="m")
    _check_run(kw, check_number("distance", distance, unit="m") / v)
    road = {"road.type": "sine", "road.amplitude": amplitude, "road.wavelength": wavelength}
    name = kw.pop("name", f"sine_{speed_kmh:g}kmh")
    return run(name, road, distance / v, v, **kw)


def random_road(iso_class="C", speed_kmh=50.0, distance=3.0, seed=1, out=None, **kw):
    """An ISO 8608 random road of class ``iso_class``, drawn with ``seed``; its profile is
    written next to the results (``<name>_road.csv``) and read by the FMU."""
    if str(iso_class).upper() not in ISO8608_GD:
        raise ValueError(f"iso_class = {iso_class!r} is not an ISO 8608 road class, one of {sorted(ISO8608_GD)}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed = {seed!r} must be an integer >= 0")
    v = check_number("speed_kmh", speed_kmh, unit="km/h") / 3.6
    _check_run(kw, check_number("distance", distance, unit="m") / v)
    name = kw.pop("name", f"random_{iso_class}_{speed_kmh:g}kmh")
    folder = Path(out) if out is not None else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    x, h = iso8608_profile(iso_class, distance + 2.0, seed=seed)
    prof = write_profile(folder / f"{name}_road.csv", x, h)
    road = {"road.type": "profile", "road.file": str(prof.resolve())}
    return run(name, road, distance / v, v, out=out, **kw)


SCENARIOS = {"cleat": cleat, "drop": drop, "sine": sine, "random": random_road}
