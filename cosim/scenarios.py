"""Ready scenarios: the quarter vehicle on the ShellTire FMU.

* :func:`cleat` -- over the 10 x 20 mm cleat at 20 and 40 km/h (the standard cleat test,
  here with the vehicle's suspension instead of a fixed axle);
* :func:`drop` -- the quarter vehicle released at rest with the tread above the road,
  settling to static equilibrium;
* :func:`sine` -- a sine road; :func:`random_road` -- an ISO 8608 random road.

Each writes ``<name>.csv`` (the recorder's columns), ``<name>.png`` (wheel forces Fx, Fz,
sprung and unsprung accelerations, tire deflection against time) and
``<name>_summary.json``, prints the summary, and shows a progress bar.  From the command
line: ``python -m cosim cleat`` (see ``python -m cosim --help``).
"""
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tire_core.settings import COSIM_MESH, COSIM_SETTINGS

from .master import Master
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


def run(name, road, t_end, speed, out=None, drop_height=None, x0=0.0, vehicle=None, mesh=DEFAULT_MESH, step=1e-3,
        coupling="gauss-seidel", iterate=False, fmu=None, build=True, direct=False, tire_parameters=None,
        progress=True, plot=True, ground=0.0):
    """Run one scenario; see the module docstring.  ``direct=True`` calls the solver
    directly instead of through the FMU (the monolithic path, same parameters)."""
    vehicle = vehicle or QuarterCar(speed=speed)
    params = _tire_parameters(mesh, road, tire_parameters)
    tire = DirectTire(params) if direct else FmuTire(ensure_fmu(fmu, build), params, instance_name=name)
    master = Master(vehicle, tire, step=step, coupling=coupling, iterate=iterate)
    t0 = time.perf_counter()
    master.initialize(x0=x0, drop_height=drop_height, ground=ground)
    t_init = time.perf_counter() - t0
    n = int(round(t_end / step))
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=n, desc=name, unit="step", leave=True)
        except ImportError:           # tqdm is an extra: run without a bar
            bar = None
    try:
        rec = master.run(t_end, progress=None if bar is None else bar.update)
    finally:
        if bar is not None:
            bar.close()
        tire.close()
    summary = summarize(name, rec, master, vehicle, t_init)
    summary["Fx caveat"] = fx_caveat(params)
    result = ScenarioResult(name, rec, summary)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        result.files.append(rec.write_csv(out / f"{name}.csv"))
        (out / f"{name}_summary.json").write_text(json.dumps(summary, indent=2))
        result.files.append(out / f"{name}_summary.json")
        if plot:
            result.files.append(plot_record(rec, out / f"{name}.png", title=summary["title"],
                                            caveat=summary["Fx caveat"]))
    return result


def summarize(name, rec, master, vehicle, t_init):
    t = rec.array("t [s]")
    Fz, Fx = rec.array("Fz [N]"), rec.array("Fx [N]")
    sim = float(t[-1] - t[0])
    tm = master.timing()
    s = {"title": name, "simulated [s]": sim, "communication step [s]": master.H, "coupling": master.coupling,
         "iterate": master.iterate, "weight (m_s + m_u) g [N]": vehicle.weight,
         "peak Fz [N]": float(Fz.max()), "min Fz [N]": float(Fz.min()), "final Fz [N]": float(Fz[-1]),
         "Fx range [N]": [float(Fx.min()), float(Fx.max())],
         "peak |a_s| [m/s^2]": float(np.abs(rec.array("a_s [m/s^2]")).max()),
         "peak |a_u| [m/s^2]": float(np.abs(rec.array("a_u [m/s^2]")).max()),
         "max tire deflection [m]": float(rec.array("tire deflection [m]").max()),
         "steps": master.steps, "discarded steps": master.discards,
         "coupling iterations per step": master.coupling_iterations / max(master.steps, 1),
         "unconverged coupling steps": master.unconverged, "initialization wall [s]": t_init,
         "run wall [s]": tm["wall"], "real-time factor": tm["wall"] / sim if sim > 0 else float("nan"),
         "share of wall time in the master": tm["master_share"]}
    return s


def print_summary(s):
    w = max(len(k) for k in s)
    for k, v in s.items():
        if isinstance(v, float):
            v = f"{v:.6g}"
        elif isinstance(v, list):
            v = ", ".join(f"{x:.6g}" for x in v)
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


def plot_record(rec, path, title="", caveat=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = rec.array("t [s]") * 1e3
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    ax[0].plot(t, rec.array("Fz [N]") / 1e3, label="Fz")
    ax[0].set_ylabel("Fz [kN]")
    ax[1].plot(t, rec.array("Fx [N]") / 1e3, color="C1", label="Fx")
    ax[1].set_ylabel("Fx [kN]")
    if caveat:
        ax[1].text(0.01, 0.97, caveat, transform=ax[1].transAxes, va="top", fontsize=7, color="C3",
                   bbox=dict(facecolor="white", alpha=0.8, edgecolor="C3"))
    ax[2].plot(t, rec.array("a_s [m/s^2]"), label="sprung")
    ax[2].plot(t, rec.array("a_u [m/s^2]"), label="unsprung")
    ax[2].set_ylabel("vertical acceleration [m/s²]")
    ax[2].legend()
    ax[3].plot(t, rec.array("tire deflection [m]") * 1e3, color="C2")
    ax[3].set_ylabel("tire deflection [mm]")
    ax[3].set_xlabel("t [ms]")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].set_title(f"{title}: wheel forces (tire on rim, ISO 8855)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- the scenarios ---------------------------------------------------------------------------
def cleat(speed_kmh=20.0, height=0.010, width=0.020, approach=0.25, beyond=0.30, **kw):
    """Over a cleat ``height`` x ``width`` [m] at ``speed_kmh``: the cleat ``approach`` [m]
    ahead of the wheel centre at the start, the run ends when it is ``beyond`` [m]
    behind it."""
    v = check_number("speed_kmh", speed_kmh, unit="km/h") / 3.6
    for name, value in (("height", height), ("width", width), ("approach", approach), ("beyond", beyond)):
        check_number(name, value, unit="m")
    _check_run(kw, (approach + beyond) / v)
    road = {"road.type": "cleat", "road.height": height, "road.width": width, "road.x": approach}
    name = kw.pop("name", f"cleat_{speed_kmh:g}kmh")
    return run(name, road, (approach + beyond) / v, v, **kw)


def drop(height=0.02, duration=0.6, vehicle=None, **kw):
    """The quarter vehicle at rest, tread ``height`` [m] above flat ground, released."""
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
